"""Ctrl-C and SIGTERM taken at safe points.

Python runs a signal handler between two bytecodes of the main thread, wherever that is.
Inside a Drake call (a LeafSystem's output computed for the Simulator), the
KeyboardInterrupt that the default handler raises leaves pybind11 half-way through
converting arguments, and the run ends in an unrelated error (a ``TypeError`` from
``SetFromVector``) instead of the clean "interrupted" of the command line. While a
:class:`StopRequest` is entered, a signal only raises a flag; the loop that owns the
request calls :meth:`StopRequest.check` between its steps, where stopping is safe.
"""

from __future__ import annotations

import signal
import threading

#: The signals a StopRequest takes: Ctrl-C and a polite kill (a scheduler's, a container's).
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)

_active: list["StopRequest"] = []


class StopRequest:
    """While entered (in the main thread): SIGINT and SIGTERM are noted instead of stopping
    the process wherever it is, so that the loop can finish its step and stop
    (:attr:`requested`, :meth:`check`); a second signal stops at once. A signal the process
    ignores (SIGINT under ``nohup ... &``) stays ignored. Entered while another request is
    active, it shares that one's flag rather than installing handlers of its own."""

    def __init__(self):
        self._requested = False
        self._outer: StopRequest | None = None
        self._previous: dict = {}

    @property
    def requested(self) -> bool:
        return self._outer.requested if self._outer is not None else self._requested

    def check(self) -> None:
        """Raise KeyboardInterrupt here, at the caller's safe point, if a signal came."""
        if self.requested:
            raise KeyboardInterrupt

    def _note(self, signum, frame) -> None:
        if self._requested:
            raise KeyboardInterrupt
        self._requested = True

    def __enter__(self) -> "StopRequest":
        if _active:
            self._outer = _active[-1]
        elif threading.current_thread() is threading.main_thread():
            self._previous = {number: signal.signal(number, self._note) for number in STOP_SIGNALS
                              if signal.getsignal(number) is not signal.SIG_IGN}
        _active.append(self)
        return self

    def __exit__(self, *exc) -> None:
        _active.remove(self)
        for number, handler in self._previous.items():
            signal.signal(number, handler)
        self._previous = {}
