"""The one run loop of the action stack (ActionStack.run), on a stand-in system: it stops
when done, when the Simulator's monitor ends the run, or after the timeout without
progress, which each finished action restarts."""

from types import SimpleNamespace

import pytest

pytest.importorskip("pydrake")
from pydrake.systems.analysis import Simulator  # noqa: E402
from pydrake.systems.framework import EventStatus, LeafSystem  # noqa: E402

from actor_drake.actions.episode import ActionStack, EpisodeConfig, RunEnd  # noqa: E402
from actor_drake.actions.free_space import reached_termination  # noqa: E402


class Ticking(LeafSystem):
    def __init__(self):
        super().__init__()
        self.DeclarePeriodicPublishEvent(0.01, 0.0, lambda context: None)


def loop(action_timeout_s=0.5, monitor_at_s=None):
    simulator = Simulator(Ticking())
    if monitor_at_s is not None:
        simulator.set_monitor(lambda context: EventStatus.ReachedTermination(None, "done")
                              if context.get_time() >= monitor_at_s - 1e-9 else EventStatus.DidNothing())
    simulator.Initialize()
    stack = SimpleNamespace(config=EpisodeConfig(poll_s=0.02, action_timeout_s=action_timeout_s),
                            advance=lambda sim, duration_s: reached_termination(
                                sim.AdvanceTo(sim.get_context().get_time() + duration_s)))
    return simulator, stack


def test_the_loop_stops_when_done_and_times_out_without_progress():
    simulator, stack = loop()
    assert ActionStack.run(stack, simulator, done=lambda: simulator.get_context().get_time() >= 0.1) == RunEnd.DONE
    assert simulator.get_context().get_time() == pytest.approx(0.1)
    assert ActionStack.run(stack, simulator) == RunEnd.TIMED_OUT
    assert simulator.get_context().get_time() == pytest.approx(0.6)


def test_progress_restarts_the_timeout_and_the_monitor_ends_the_run():
    # Without the restarts at 0.2, 0.4 and 0.6 s the loop would time out at 0.25 s.
    simulator, stack = loop(action_timeout_s=0.25, monitor_at_s=0.75)
    finished = iter([0.2, 0.4, 0.6])
    next_progress = [next(finished)]

    def progressed():
        if simulator.get_context().get_time() >= next_progress[0] - 1e-9:
            next_progress[0] = next(finished, float("inf"))
            return True
        return False

    assert ActionStack.run(stack, simulator, progressed=progressed) == RunEnd.TERMINATED
    assert simulator.get_context().get_time() == pytest.approx(0.75)
    simulator, stack = loop(action_timeout_s=0.25)
    next_progress = [0.2]
    finished = iter([])
    assert ActionStack.run(stack, simulator, progressed=progressed) == RunEnd.TIMED_OUT
    assert simulator.get_context().get_time() == pytest.approx(0.46)  # the first poll at or past 0.45 s


class SignalsItself(LeafSystem):
    """Sends a signal to its own process from inside a Drake call (its publish event, which
    the Simulator runs from C++), where Python's default handler would raise."""

    def __init__(self, signal_number, at_s):
        super().__init__()
        self.signal_number, self.at_s, self.finished_calls = signal_number, at_s, 0
        self.DeclarePeriodicPublishEvent(0.01, 0.0, self._publish)

    def _publish(self, context):
        import os

        if abs(context.get_time() - self.at_s) < 1e-9:
            os.kill(os.getpid(), self.signal_number)
        self.finished_calls += 1  # reached only if nothing was raised inside the call


@pytest.mark.parametrize("name", ["SIGINT", "SIGTERM"])
def test_a_signal_inside_a_drake_call_stops_the_loop_at_the_next_poll(name):
    """Issue 47: a Ctrl-C landing inside a Drake call ended in a TypeError from pybind11;
    now it is noted there, and the loop raises KeyboardInterrupt between two polls."""
    import signal

    number = getattr(signal, name)
    # (a test run in the background has SIGINT ignored: give both signals a handler)
    previous = {n: signal.signal(n, signal.default_int_handler) for n in (signal.SIGINT, signal.SIGTERM)}
    try:
        system = SignalsItself(number, at_s=0.13)
        simulator = Simulator(system)
        simulator.Initialize()
        polls = []
        stack = SimpleNamespace(config=EpisodeConfig(poll_s=0.05, action_timeout_s=10.0),
                                advance=lambda sim, duration_s: reached_termination(
                                    sim.AdvanceTo(sim.get_context().get_time() + duration_s)))
        with pytest.raises(KeyboardInterrupt):
            ActionStack.run(stack, simulator, progressed=lambda: polls.append(simulator.get_context().get_time()))
        assert simulator.get_context().get_time() == pytest.approx(0.15)  # the poll the signal came in, finished
        assert polls == pytest.approx([0.05, 0.1, 0.15])
        assert system.finished_calls == 16  # every publish to 0.15 s ran to its end
        assert signal.getsignal(number) is signal.default_int_handler  # the loop gave the handler back
    finally:
        for n, handler in previous.items():
            signal.signal(n, handler)
