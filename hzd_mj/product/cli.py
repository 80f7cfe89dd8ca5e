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
import errno
import os
import signal
import sys
import tempfile
import traceback
from typing import Callable

from ..errors import HzdError, UnsupportedEngineError
from ..limits import MAX_STEPS  # noqa: F401  (the command lines check --steps with it)
from .interrupts import Interrupted, raise_pending, signals_as_interrupts

__all__ = [
    "EXIT_BAD_INPUT", "EXIT_CHECK_FAILED", "EXIT_ENGINE", "EXIT_INTERNAL", "EXIT_OK", "EXIT_OUTPUT",
    "MAX_MESSAGE", "SUPPRESS_USAGE", "disk_error", "guarded", "one_line", "OneLineParser", "RawDescription",
    "save_traceback", "Stage",
]

SUPPRESS_USAGE = argparse.SUPPRESS
"""Each command's docstring holds its usage: argparse's own usage line would print it twice."""
RawDescription = argparse.RawDescriptionHelpFormatter

EXIT_OK = 0
EXIT_CHECK_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_ENGINE = 3
EXIT_INTERNAL = 4
EXIT_OUTPUT = 5
MAX_MESSAGE = 600
"""Longest error line [characters]; longer messages are cut (a user's input echoed back)."""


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
    stage = Stage()

    def say(text: str) -> None:
        sys.stdout.flush()
        print(one_line(text), file=sys.stderr, flush=True)

    received: list[int] = []
    try:
        with signals_as_interrupts(received):
            return body(stage)
    except Exception as err:
        if not received:
            return _ended_by(err, command, stage, say)
        say(interrupted)  # the signal surfaced as another exception (e.g. ImportError in a C extension's init)
        return 128 + received[0]
    except KeyboardInterrupt as err:
        say(interrupted)
        return 128 + (err.signum if isinstance(err, Interrupted) else signal.SIGINT)


def _ended_by(err: Exception, command: str, stage: Stage, say) -> int:
    """The exit code and one line for a command that ended with ``err`` (called while it is
    being handled, so that its traceback can be saved)."""
    if isinstance(err, UnsupportedEngineError):
        say(f"error: {err}")
        return EXIT_ENGINE
    if isinstance(err, HzdError):
        say(f"error: {err}")
        return EXIT_BAD_INPUT
    if isinstance(err, OSError) and disk_error(err):
        where = f" ({err.filename})" if err.filename else ""
        say(f"error: cannot write the output{where}: {err.strerror} (errno {err.errno}, {stage.name} stage);"
            " nothing half-written was kept")
        return EXIT_OUTPUT
    path = save_traceback(command, stage.name)  # a bug: one line, the traceback in a file
    detail = "" if isinstance(err, RecursionError) else f": {err}"
    say(f"internal error in {command} ({stage.name} stage): {type(err).__name__}{detail}; traceback saved to {path}")
    return EXIT_INTERNAL


def disk_error(err: OSError) -> bool:
    """An OSError about the output medium (full, quota, read-only, permissions), not a bug."""
    return err.errno in (errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EACCES, errno.EPERM, errno.EIO, errno.EFBIG)
