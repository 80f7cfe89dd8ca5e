"""Termination signals as interruptions: SIGINT, SIGTERM and SIGHUP raise ``Interrupted`` (a
KeyboardInterrupt), so every cleanup runs, and a signal whose interruption Python swallowed
(raised inside a weakref callback or a __del__) is raised again at the next checkpoint
(``raise_pending``: stage boundaries, progress callbacks, before an output folder is put in
place). Standard library only.
"""

from __future__ import annotations

import signal
import sys
from contextlib import contextmanager

__all__ = ["SIGNALS", "Interrupted", "raise_pending", "signals_as_interrupts"]

SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


class Interrupted(KeyboardInterrupt):
    """A termination signal turned into the same clean unwinding as Ctrl-C."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


_PENDING: list[int] = []
"""Signals received whose Interrupted may have been swallowed (raised inside a weakref callback
or a __del__, where Python only prints it): ``raise_pending`` raises them again."""


def raise_pending() -> None:
    """Raise ``Interrupted`` again for a signal whose first raise was swallowed. Called at stage
    boundaries, in progress callbacks and before an output folder is put in place."""
    if _PENDING:
        raise Interrupted(_PENDING[0])


@contextmanager
def signals_as_interrupts(record: list[int] | None = None):
    """SIGINT, SIGTERM and SIGHUP raise ``Interrupted`` (a KeyboardInterrupt), so every
    ``finally`` and cleanup runs; the previous handlers come back afterwards. ``record`` gets
    every signal received: an exception raised while one was being delivered (an extension
    module's initialization turns it into ImportError) is an interruption too."""

    def handler(signum, _frame):
        for seen in (_PENDING, record if record is not None else []):
            if signum not in seen:
                seen.append(signum)
        raise Interrupted(signum)

    def unraisable(info) -> None:  # an Interrupted raised in a __del__ or weakref callback
        if isinstance(info.exc_value, KeyboardInterrupt):
            return  # recorded in _PENDING: raise_pending raises it again where it can unwind
        previous_hook(info)

    previous_hook = sys.unraisablehook
    sys.unraisablehook = unraisable
    previous = {}
    for sig in SIGNALS:
        try:
            previous[sig] = signal.signal(sig, handler)
        except (ValueError, OSError):  # not the main thread: leave the handlers alone
            pass
    try:
        yield
    finally:
        for sig, h in previous.items():
            signal.signal(sig, h)
        sys.unraisablehook = previous_hook
        _PENDING.clear()
