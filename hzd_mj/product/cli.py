"""What every hzd_mj command does at its edge: exit codes, one-line errors, signals, crashes.

Exit codes (the README's table):

====  ===========================================================================
0     success
1     the run completed, but the biped fell or a check failed (the report says which)
2     bad input: one line naming the field or the path, and the fix; nothing written
3     the installed MuJoCo is outside the supported range (hzd_mj.engine.versions)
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

from ..errors import HzdError, OutputGone, UnsupportedEngineError
from .interrupts import Interrupted, raise_pending, signals_as_interrupts

__all__ = [
    "EXIT_BAD_INPUT", "EXIT_CHECK_FAILED", "EXIT_ENGINE", "EXIT_INTERNAL", "EXIT_OK", "EXIT_OUTPUT",
    "MAX_MESSAGE", "SUPPRESS_USAGE", "disk_errno_in", "disk_error", "gl_problem", "guarded", "one_line", "OneLineParser",
    "prepare_process", "RawDescription", "save_traceback", "Stage",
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
        """argparse's hook: ``message`` on one line, then exit EXIT_BAD_INPUT (never returns)."""
        self.exit(EXIT_BAD_INPUT, f"error: {one_line(message)} (see {self.prog} --help)\n")


class Stage:
    """The stage a command is in, for the one-line internal-error message."""

    def __init__(self, name: str = "start"):
        self.name = name

    def __call__(self, name: str) -> None:
        raise_pending()
        self.name = name


def save_traceback(command: str, stage: str) -> str:
    """Write the current exception's traceback to a file of its own; return its path.

    Args:
      command: the command's name ("run", "sweep"), in the file's name and first line.
      stage: the stage it was in (``Stage.name``).
    Returns:
      The file's path (in HZD_MJ_CRASH_DIR, else the temporary folder), or "(not saved: why)".
    """
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    folder = os.environ.get("HZD_MJ_CRASH_DIR") or tempfile.gettempdir()
    text = (f"hzd_mj {command}, stage {stage}, {datetime.datetime.now().isoformat()}\n"
            f"command line: {' '.join(sys.argv)}\n\n{traceback.format_exc()}")
    try:
        fd, path = tempfile.mkstemp(prefix=f"hzd_mj-{command}-{stamp}-", suffix=".traceback.txt", dir=folder)
        with os.fdopen(fd, "w", encoding="utf-8", errors="backslashreplace") as f:
            f.write(text)
        return path
    except OSError as err:
        return f"(not saved: {err.strerror})"


# ---------------------------------------------------------------------------------------------
# the process's environment: standard streams, MUJOCO_GL, matplotlib's folders


class _TolerantStream:
    """A standard stream that cannot crash its command: text the terminal's encoding lacks is
    escaped (``\\xb5``), and once the reader has gone (a closed pipe: ``| head``) the rest is
    dropped, so that the command still finishes its folder and ends with its own exit code."""

    def __init__(self, stream):
        self._stream = stream
        self._gone = False

    def _dropped(self) -> None:
        self._gone = True
        try:  # the interpreter's own flush at exit must not find the broken pipe either
            fd = self._stream.fileno()
            null = os.open(os.devnull, os.O_WRONLY)
            os.dup2(null, fd)
            os.close(null)
        except (OSError, ValueError, AttributeError):
            pass

    def write(self, text: str) -> int:
        if self._gone:
            return len(text)
        try:
            return self._stream.write(text)
        except BrokenPipeError:
            self._dropped()
            return len(text)

    def flush(self) -> None:
        if self._gone:
            return
        try:
            self._stream.flush()
        except BrokenPipeError:
            self._dropped()

    def isatty(self) -> bool:
        return not self._gone and self._stream.isatty()

    def __getattr__(self, name: str):
        return getattr(self._stream, name)


def prepare_process() -> None:
    """Make the process safe to report from, whatever it was started with (idempotent; called by
    every command before it parses its arguments):

    * a closed descriptor 0, 1 or 2 (``2>&-``) is opened on /dev/null, so that no file the
      command opens takes its number (and a C library's warnings cannot land in it), and a
      missing ``sys.stdout``/``sys.stderr`` is one on /dev/null;
    * stdout and stderr escape what their encoding cannot show (ASCII, ``LC_ALL=C``), and
      survive a reader that has gone (``_TolerantStream``);
    * matplotlib gets a private folder for its configuration and font cache when the usual
      ones (under HOME) cannot be written, instead of warning on every import."""
    for fd in (0, 1, 2):
        try:
            os.fstat(fd)
        except OSError:
            try:
                null = os.open(os.devnull, os.O_RDWR)
                if null != fd:
                    os.dup2(null, fd)
                    os.close(null)
            except OSError:
                pass
    for name in ("stdout", "stderr"):
        stream = getattr(sys, name)
        if stream is None:
            stream = open(os.devnull, "w", encoding="utf-8")
        if isinstance(stream, _TolerantStream):
            continue
        if stream is getattr(sys, f"__{name}__", None) or stream.__class__.__module__ in ("io", "_io"):
            try:
                stream.reconfigure(errors="backslashreplace")
            except (AttributeError, ValueError, OSError):
                pass
            setattr(sys, name, _TolerantStream(stream))
    _private_matplotlib_folder()


def _writable_folder(path: str) -> bool:
    try:
        os.makedirs(path, exist_ok=True)
    except OSError:
        return False
    return os.path.isdir(path) and os.access(path, os.W_OK | os.X_OK)


def _private_matplotlib_folder() -> None:
    """Point MPLCONFIGDIR at a folder of this user's under the temporary directory when
    matplotlib's own (``~/.config/matplotlib``, ``~/.cache/matplotlib``) cannot be written: a
    read-only or missing HOME. Must run before matplotlib is imported; says nothing."""
    if os.environ.get("MPLCONFIGDIR") or "matplotlib" in sys.modules:
        return
    home = os.path.expanduser("~")
    config = os.path.join(os.environ.get("XDG_CONFIG_HOME") or os.path.join(home, ".config"), "matplotlib")
    cache = os.path.join(os.environ.get("XDG_CACHE_HOME") or os.path.join(home, ".cache"), "matplotlib")
    if os.path.isdir(home) and _writable_folder(config) and _writable_folder(cache):
        return
    uid = os.getuid() if hasattr(os, "getuid") else 0
    private = os.path.join(tempfile.gettempdir(), f"hzd_mj-matplotlib-{uid}")
    try:
        os.mkdir(private, 0o700)
    except FileExistsError:
        pass
    except OSError:
        private = ""
    try:
        info = os.lstat(private) if private else None
        mine = info is not None and os.path.isdir(private) and not os.path.islink(private) and (
            not hasattr(os, "getuid") or info.st_uid == uid) and os.access(private, os.W_OK)
    except OSError:
        mine = False
    if not mine:
        try:
            private = tempfile.mkdtemp(prefix="hzd_mj-matplotlib-")
        except OSError:
            return
    os.environ["MPLCONFIGDIR"] = private


_GL_OFF = ("disable", "disabled", "off", "false", "0")
_GL_ON = ("enable", "enabled", "on", "true", "1")


def gl_problem() -> str | None:
    """Why ``MUJOCO_GL`` would make ``import mujoco`` fail (the values mujoco's gl_context
    accepts on this platform), or None. Checked before mujoco is imported."""
    import platform

    value = os.environ.get("MUJOCO_GL")
    if value is None:
        return None
    named = {"Linux": ("egl", "osmesa", "glfw", "glx"), "Windows": ("glfw", "wgl"), "Darwin": ("glfw", "cgl")}.get(
        platform.system(), ("glfw",))
    if value.lower().strip() in (*named, *_GL_ON, *_GL_OFF, ""):
        return None
    return (f"MUJOCO_GL={value!r}: not a rendering backend MuJoCo knows; set MUJOCO_GL to one of {', '.join(named)}"
            " (or unset it)")


def guarded(command: str, body: Callable[[Stage], int], interrupted: str | Callable[[], str]) -> int:
    """Run a command's ``body(stage)`` and turn every way it can end into an exit code and, for
    errors, one line on stderr (the last line the command prints). The environment is checked
    first (``gl_problem``): a bad MUJOCO_GL is bad input, before anything imports mujoco.
    ``interrupted``: the line for an interruption, or a function giving it then (what was
    written before the signal came: ``outdir.interrupted_line``).

    Args:
      command: the command's name, in an internal error's line and traceback file.
      body: the command, called with the ``Stage`` it reports its stages to; returns its exit code.
      interrupted: the line printed when a signal ends it.
    Returns:
      The exit code: ``body``'s, EXIT_BAD_INPUT, EXIT_ENGINE, EXIT_OUTPUT, EXIT_INTERNAL, or 128 +
      the signal's number.
    """
    prepare_process()
    stage = Stage()

    def say(text: str | Callable[[], str]) -> None:
        if callable(text):
            text = text()
        sys.stdout.flush()
        print(one_line(text), file=sys.stderr, flush=True)

    received: list[int] = []
    try:
        with signals_as_interrupts(received):
            problem = gl_problem()
            if problem is not None:
                raise HzdError(problem)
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
    """An OSError about the output medium (full, quota, read-only, permissions, the folder removed
    while being written), not a bug."""
    return isinstance(err, OutputGone) or err.errno in (errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EACCES, errno.EPERM,
                                                         errno.EIO, errno.EFBIG)


DISK_WORDS = (errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EROFS)
"""The disk errors another program (ffmpeg) reports in its own words, by their strerror."""


def disk_errno_in(err: BaseException) -> int | None:
    """The errno of a disk error that ``err`` carries or reports in words (ffmpeg's "No space left
    on device", as mediapy passes it on in a RuntimeError), looking through the exceptions it was
    raised from; None when it is about something else."""
    seen: set[int] = set()
    link: BaseException | None = err
    while link is not None and id(link) not in seen:
        seen.add(id(link))
        if isinstance(link, OSError) and disk_error(link):
            return link.errno
        text = str(link)
        for code in DISK_WORDS:
            if os.strerror(code) in text:
                return code
        link = link.__cause__ or link.__context__
    return None
