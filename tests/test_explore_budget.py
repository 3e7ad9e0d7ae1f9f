"""The explore run's stop: the action budget (pure) and the Simulator monitor that ends the
run on it, on a stand-in diagram that exports the ACTOR diagram's two ports it reads."""

import numpy as np
import pytest

from actor_drake.actions.types import ActionResult, Outcome, TouchAction
from actor_drake.pipeline.explore import ActionBudget


def _results(*outcomes):
    return tuple(ActionResult(TouchAction([0, 0, 0.1], [1, 0, 0], action_id=i + 1), outcome)
                 for i, outcome in enumerate(outcomes))


def test_the_budget_counts_executed_actions_and_caps_the_attempts():
    budget = ActionBudget(actions=2, max_attempts_per_action=3)
    assert not budget.spent(())
    assert not budget.spent(_results(Outcome.CONTACT, Outcome.REJECTED))
    assert budget.spent(_results(Outcome.CONTACT, Outcome.REJECTED, Outcome.MISS))
    assert not budget.spent(_results(*[Outcome.REJECTED] * 5))
    assert budget.spent(_results(*[Outcome.REJECTED] * 6))


def test_the_monitor_ends_the_run_once_the_budget_is_spent_and_the_planner_took_the_last_result():
    pytest.importorskip("pydrake")
    from pydrake.common.value import AbstractValue
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder, LeafSystem

    from actor_drake.actions.free_space import reached_termination
    from actor_drake.pipeline.explore import budget_monitor

    outcomes = [Outcome.CONTACT, Outcome.REJECTED, Outcome.CONTACT, Outcome.MISS, Outcome.CONTACT]

    class Episode(LeafSystem):
        """A result every 0.1 s; the planner takes each in 0.05 s later."""

        def __init__(self):
            super().__init__()
            self.DeclareAbstractOutputPort("results", lambda: AbstractValue.Make(()),
                                           lambda c, o: o.set_value(_results(*outcomes[:self._count(c, 0.0)])))
            self.DeclareVectorOutputPort("num_decisions", 1,
                                         lambda c, o: o.SetAtIndex(0, 1.0 + self._count(c, 0.05)))
            self.DeclarePeriodicPublishEvent(0.01, 0.0, lambda context: None)

        @staticmethod
        def _count(context, delay_s):
            return min(len(outcomes), int(np.floor((context.get_time() - delay_s) / 0.1 + 1e-9)))

    builder = DiagramBuilder()
    episode = builder.AddSystem(Episode())
    builder.ExportOutput(episode.GetOutputPort("results"), "action_results")
    builder.ExportOutput(episode.GetOutputPort("num_decisions"), "num_decisions")
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.set_monitor(budget_monitor(diagram, ActionBudget(actions=3)))
    simulator.Initialize()
    assert reached_termination(simulator.AdvanceTo(10.0))
    # The third executed action is the fourth result (t = 0.4 s), taken in by the planner at 0.45 s.
    assert simulator.get_context().get_time() == pytest.approx(0.45)
