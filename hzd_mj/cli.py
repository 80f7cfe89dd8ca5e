"""What every hzd_mj command does at its edge: exit codes, one-line errors, signals, crashes.

Exit codes (the README's table):

====  ===========================================================================
0     success
1     the run completed, but the biped fell or a check failed (the report says which)
2     bad input: one line naming the field or the path, and the fix; nothing written
3     the installed MuJoCo is outside the supported range (hzd_mj.versions)
4     internal error (a bug): one line naming the stage and the exception, and the
      file where the full traceback was saved
5     the output could not be written (disk full, quota, read-only or permissions)
130   interrupted by Ctrl-C (SIGINT); 143 by SIGTERM, 129 by SIGHUP: nothing
      half-written is left, as for Ctrl-C
====  ===========================================================================

Only the standard library is imported here, so that a command can set its handlers up before
its heavy imports (numpy, matplotlib, mujoco): Ctrl-C during those imports is an interruption
like any other, not a traceback.
"""

from __future__ import annotations

import argparse
import datetime
import os
import signal
import sys
import tempfile
import traceback
from contextlib import contextmanager
from typing import Callable

from .errors import HzdError, UnsupportedEngineError
from .limits import MAX_STEPS  # noqa: F401  (the command lines check --steps with it)

SUPPRESS_USAGE = argparse.SUPPRESS
"""Each command's docstring holds its usage: argparse's own usage line would print it twice."""
RawDescription = argparse.RawDescriptionHelpFormatter

EXIT_OK = 0
EXIT_CHECK_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_ENGINE = 3
EXIT_INTERNAL = 4
EXIT_OUTPUT = 5
SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
MAX_MESSAGE = 600
"""Longest error line [characters]; longer messages are cut (a user's input echoed back)."""


class Interrupted(KeyboardInterrupt):
    """A termination signal turned into the same clean unwinding as Ctrl-C."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def one_line(text: object) -> str:
    """``text`` on one line: newlines and control characters escaped, cut to MAX_MESSAGE."""
    s = str(text)
    out = "".join(ch if ch.isprintable() else ch.encode("unicode_escape").decode("ascii") for ch in s)
    return out if len(out) <= MAX_MESSAGE else out[: MAX_MESSAGE - 3] + "..."


class OneLineParser(argparse.ArgumentParser):
    """argparse with a one-line error (exit 2) instead of the usage block and the error."""

    def error(self, message: str):  # noqa: D102 - argparse's hook
        self.exit(EXIT_BAD_INPUT, f"error: {one_line(message)} (see {self.prog} --help)\n")


class Stage:
    """The stage a command is in, for the one-line internal-error message."""

    def __init__(self, name: str = "start"):
        self.name = name

    def __call__(self, name: str) -> None:
        raise_pending()
        self.name = name


_PENDING: list[int] = []
"""Signals received whose Interrupted may have been swallowed (raised inside a weakref callback
or a __del__, where Python only prints it): ``raise_pending`` raises them again."""


def raise_pending() -> None:
    """Raise ``Interrupted`` again for a signal whose first raise was swallowed. Called at stage
    boundaries, in progress callbacks and before an output folder is put in place."""
    if _PENDING:
        raise Interrupted(_PENDING[0])


@contextmanager
def signals_as_interrupts():
    """SIGINT, SIGTERM and SIGHUP raise ``Interrupted`` (a KeyboardInterrupt), so every
    ``finally`` and cleanup runs; the previous handlers come back afterwards."""

    def handler(signum, _frame):
        if signum not in _PENDING:
            _PENDING.append(signum)
        raise Interrupted(signum)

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
        _PENDING.clear()


def save_traceback(command: str, stage: str) -> str:
    """Write the current exception's traceback to a file of its own; return its path."""
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    folder = os.environ.get("HZD_MJ_CRASH_DIR") or tempfile.gettempdir()
    text = (f"hzd_mj {command}, stage {stage}, {datetime.datetime.now().isoformat()}\n"
            f"command line: {' '.join(sys.argv)}\n\n{traceback.format_exc()}")
    try:
        fd, path = tempfile.mkstemp(prefix=f"hzd_mj-{command}-{stamp}-", suffix=".traceback.txt", dir=folder)
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        return path
    except OSError as err:
        return f"(not saved: {err.strerror})"


def guarded(command: str, body: Callable[[Stage], int], interrupted: str) -> int:
    """Run a command's ``body(stage)`` and turn every way it can end into an exit code and, for
    errors, one line on stderr (the last line the command prints)."""
    from .outdir import disk_error

    stage = Stage()

    def say(text: str) -> None:
        sys.stdout.flush()
        print(one_line(text), file=sys.stderr, flush=True)

    try:
        with signals_as_interrupts():
            return body(stage)
    except UnsupportedEngineError as err:
        say(f"error: {err}")
        return EXIT_ENGINE
    except HzdError as err:
        say(f"error: {err}")
        return EXIT_BAD_INPUT
    except KeyboardInterrupt as err:
        say(interrupted)
        return 128 + (err.signum if isinstance(err, Interrupted) else signal.SIGINT)
    except RecursionError:
        path = save_traceback(command, stage.name)
        say(f"internal error in {command} ({stage.name} stage): RecursionError; traceback saved to {path}")
        return EXIT_INTERNAL
    except OSError as err:
        if disk_error(err):
            where = f" ({err.filename})" if err.filename else ""
            say(f"error: cannot write the output{where}: {err.strerror} (errno {err.errno}, {stage.name} stage); nothing half-written was kept")
            return EXIT_OUTPUT
        path = save_traceback(command, stage.name)
        say(f"internal error in {command} ({stage.name} stage): {type(err).__name__}: {err}; traceback saved to {path}")
        return EXIT_INTERNAL
    except Exception as err:  # a bug: one line, the traceback in a file
        path = save_traceback(command, stage.name)
        say(f"internal error in {command} ({stage.name} stage): {type(err).__name__}: {err}; traceback saved to {path}")
        return EXIT_INTERNAL
