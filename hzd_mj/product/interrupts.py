"""Termination signals as interruptions: SIGINT, SIGTERM and SIGHUP raise ``Interrupted`` (a
KeyboardInterrupt), so every cleanup runs, and a signal whose interruption Python swallowed
(raised inside a weakref callback or a __del__) is raised again at the next checkpoint
(``raise_pending``: stage boundaries, progress callbacks, before an output folder is put in
place). Cleanups registered with ``on_interrupt`` (an output folder's abort, registered before
the folder is claimed) run when the command ends any way but through their own commit, so an
interruption between a claim and the block that writes the folder leaves nothing either. A
second signal while the first one unwinds is recorded and does not interrupt the cleanup, and a
signal inside a ``deferred`` block (an output folder's renames) is raised when the block ends. In a
command's own process, once the body has ended (the exit code decided) a signal after an
interruption is ignored, a first one ends the process at once with 128 + its number, and one
arriving while the interpreter finalizes is discarded: never the default action (-2, -15). Standard library only.
"""

from __future__ import annotations

import atexit
import os
import signal
import sys
from contextlib import contextmanager

__all__ = ["SIGNALS", "Interrupted", "deferred", "off_interrupt", "on_interrupt", "raise_pending", "signals_as_interrupts"]

SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


class Interrupted(KeyboardInterrupt):
    """A termination signal turned into the same clean unwinding as Ctrl-C."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


_PENDING: list[int] = []
"""Signals received whose Interrupted may have been swallowed (raised inside a weakref callback
or a __del__, where Python only prints it): ``raise_pending`` raises them again."""


_DEFERRING: list[int] = [0]
"""How many ``deferred`` blocks are running: a signal then is recorded, and raised when they end."""


@contextmanager
def deferred():
    """A short sequence that a signal must not cut in the middle (renaming the replaced folder
    aside, the new one in, deleting the old one): a signal arriving inside is recorded and
    raised as ``Interrupted`` when the block has completed. A block that raises leaves the
    recorded signal to the command's end (cli.guarded reports it as the interruption it is)."""
    _DEFERRING[0] += 1
    try:
        yield
    finally:
        _DEFERRING[0] -= 1
    if not _DEFERRING[0]:
        raise_pending()


_CLEANUPS: list = []
"""Cleanups (callables) to run if the command ends before they are withdrawn (``off_interrupt``)."""


def on_interrupt(fn) -> None:
    """Run ``fn()`` when the command ends (an error, an interruption) before ``off_interrupt(fn)``."""
    _CLEANUPS.append(fn)


def off_interrupt(fn) -> None:
    """Withdraw a cleanup of ``on_interrupt`` (its work is done, or it ran)."""
    while fn in _CLEANUPS:
        _CLEANUPS.remove(fn)


def _run_cleanups(start: int) -> None:
    """Run (newest first) the cleanups registered since ``_CLEANUPS`` had ``start`` entries."""
    while len(_CLEANUPS) > start:
        fn = _CLEANUPS.pop()
        fn()


def _exit_now(signum, _frame) -> None:
    """After the body ended: the exit code is decided; a late signal ends the process with
    128 + its number (not by the default action, which shows as -15 or -2)."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError, RuntimeError):
            pass
    os._exit(128 + signum)


def _block_signals() -> None:
    """At exit (atexit runs before the interpreter puts the default actions back): termination
    signals are blocked, so one arriving while the interpreter finalizes is discarded instead
    of killing the process with -2 or -15; the exit code stays the one decided."""
    try:
        signal.pthread_sigmask(signal.SIG_BLOCK, SIGNALS)
    except (AttributeError, OSError, ValueError):
        pass


def _is_command() -> bool:
    """Whether this process is an hzd_mj command (``python -m hzd_mj.run``, ``hzd-mj-run``), not a
    program that calls a command's ``main`` in-process (a test), whose handlers are left alone."""
    spec = getattr(sys.modules.get("__main__"), "__spec__", None)
    name = getattr(spec, "name", "") or ""
    return name.startswith("hzd_mj") or os.path.basename(sys.argv[0] if sys.argv else "").startswith("hzd-mj-")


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
        first = not _PENDING
        for seen in (_PENDING, record if record is not None else []):
            if signum not in seen:
                seen.append(signum)
        if first and not _DEFERRING[0]:  # a second signal while the first unwinds: recorded, the cleanup goes on
            raise Interrupted(signum)

    def unraisable(info) -> None:  # an Interrupted raised in a __del__ or weakref callback
        if isinstance(info.exc_value, KeyboardInterrupt):
            return  # recorded in _PENDING: raise_pending raises it again where it can unwind
        previous_hook(info)

    start = len(_CLEANUPS)  # cleanups registered inside this block are its own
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
        try:
            _run_cleanups(start)  # whatever was claimed and not committed
        finally:
            command, received = _is_command(), bool(_PENDING)
            for sig, h in previous.items():
                # in a command the exit code is decided now: a late signal must not end the
                # process by its default action (-15, -2); after an interruption a second one
                # is ignored, so that the one line saying so is still printed
                signal.signal(sig, (signal.SIG_IGN if received else _exit_now) if command else h)
            if command:
                atexit.register(_block_signals)
            sys.unraisablehook = previous_hook
            _PENDING.clear()
