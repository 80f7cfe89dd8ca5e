"""Output folders that never destroy what is not hzd_mj's, and are complete or absent.

Every folder hzd_mj writes (a run, a comparison, a sweep) holds a marker file, ``.hzd_mj``:
JSON with the folder's kind and, once the folder is finished, the manifest of every file and
folder hzd_mj wrote into it, each file with its size and sha256 (``folders.manifest``). The
rules, for every command that writes a folder:

* **Checked before any work** (``OutputFolder.claim``): the path's name, that it is not a
  symbolic link (dangling or not), that no file stands where a folder must go, that the
  parent can be created and written (a read-only mount, a file in the path, a 300-character
  name all end here, in one line naming ``--out``). The temporary folder is created then.
* **One writer at a time.** The claim holds an exclusive lock (``fcntl.flock``) on
  ``.<name>.hzd_mj-lock`` beside the target until the folder is in place, so a second command
  on the same ``--out`` is refused at once. The kernel drops the lock when a process dies,
  even by SIGKILL. The lock file is created exclusively; a file of that name that is not a
  free hzd_mj lock is an error, never removed (``folders.lock_file``).
* **``--force`` replaces only what is proven hzd_mj's** (``folders.ownership_problem``): the
  marker's manifest lists every entry, nothing is there that it does not list, nothing listed
  has changed. Anything else is refused in one line naming what was found, whatever the path;
  no folder is ever recognised by its layout. ``/``, the home folder, the current folder and
  its ancestors and the repository holding this package are refused outright. The replaced
  folder is checked again just before it is renamed aside.
* **Atomic.** The results are written into ``.<name>.hzd_mj-tmp-<hex>`` beside the target and
  renamed into place at the end. A replaced folder is first renamed aside
  (``.<name>.hzd_mj-old-<hex>``), then the new one renamed in, and only then the old one
  deleted, its marker last (``folders.remove_own``). A signal during that sequence waits until
  it is done (``interrupts.deferred``), and the line then says the folder is complete
  (``interrupted_line``). A mount point, or a folder whose files cannot be deleted
  (read-only), is refused before any work: it could not be renamed aside, or would be left.
* **Removed under us.** A folder removed (``rm -r runs/``) while it is written is the output's
  fault (``errors.OutputGone``, exit 5), not a bug.
* **Recoverable at any moment** (``recover``, run by every claim for every name in the folder,
  under that name's lock): after a SIGKILL between the two renames the newest complete folder
  that is provably hzd_mj's and unchanged is renamed into place, and only the pieces it
  supersedes are deleted. A temporary folder still being written is deleted when its marker
  names its own inode. Nothing that is not provably hzd_mj's is ever touched.
* **Nothing left behind.** A failure or an interruption removes the temporary folder and the
  parent folders the claim created: the claim registers its cleanup (``interrupts.on_interrupt``)
  before it creates anything, so a signal between the claim and the writing block is covered.
* Folders are created with ``os.mkdir``, so the umask applies as for any folder (a report can
  be shared or served).
"""

from __future__ import annotations

import errno
import os
import secrets
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import SpecError
from ..folders import (
    LOCK_TAG,
    MARKER,
    OLD_TAG,
    TMP_TAG,
    check_name,
    gone_error,
    identity,
    lock_file,
    make_folders,
    ownership_problem,
    read_marker,
    remove_own,
    unlock_file,
    write_marker,
)

__all__ = ["COMMITTED", "clean_stale", "interrupted_line", "OutputFolder", "recover", "writing"]

COMMITTED: list[Path] = []
"""Every folder this process has put in place (``OutputFolder.commit``), in order."""


def interrupted_line(nothing: str):
    """The line a command prints when it is interrupted (``cli.guarded``'s ``interrupted``): its
    folder, when a signal came after it was put in place (the folder is complete), else
    ``nothing`` ("interrupted: no run folder written")."""
    start = len(COMMITTED)

    def line() -> str:
        done = COMMITTED[start:]
        return f"interrupted: after {done[-1]} was written (it is complete)" if done else nothing

    return line


def _protected(path: Path) -> str | None:
    """Why ``path`` may never be replaced, or None."""
    real = path.resolve()
    cwd = Path.cwd().resolve()
    home = Path.home().resolve()
    repo = Path(__file__).resolve().parents[2]  # the checkout (or site-packages) holding hzd_mj
    if real == Path(real.anchor):
        return "the file-system root"
    if real == home:
        return "your home folder"
    if real == cwd or real in cwd.parents:
        return "the current folder or one of its parents"
    if real == repo or real in repo.parents:
        return "the folder holding hzd_mj itself, or one of its parents"
    return None


def _pieces(parent: Path) -> dict[str, list[tuple[str, Path]]]:
    """Temporary and set-aside folders in ``parent``, by the name of the folder they are for:
    name -> [(tag, path)]."""
    out: dict[str, list[tuple[str, Path]]] = {}
    try:
        entries = list(os.scandir(parent))
    except OSError:
        return out
    for e in entries:
        for tag in (TMP_TAG, OLD_TAG):
            if e.name.startswith(".") and tag in e.name and e.is_dir(follow_symlinks=False):
                out.setdefault(e.name[1 : e.name.index(tag)], []).append((tag, Path(e.path)))
    return out


def _unfinished_ours(path: Path) -> bool:
    """A temporary folder a killed claim left: its marker says it is being written and names the
    folder's own inode (a marker copied or forged into another folder does not match)."""
    marker = read_marker(path)
    try:
        ino = os.lstat(path).st_ino
    except OSError:
        return False
    return marker is not None and marker.get("status") == "being written" and marker.get("folder_ino") == ino


def _written_ns(path: Path) -> int:
    marker = read_marker(path) or {}
    ns = marker.get("written_ns")
    return ns if isinstance(ns, int) and not isinstance(ns, bool) else -1


def recover(parent: Path, name: str, kind: str | None = None) -> list[Path]:
    """Put right what a killed command left of ``parent/name`` (call it holding that name's
    lock). A SIGKILL between renaming the old folder aside and renaming the new one in leaves
    both, complete: the newest one that is provably hzd_mj's and unchanged (``ownership_problem``)
    is renamed into place, and only then are the pieces it supersedes (provably hzd_mj's, older)
    deleted. A temporary folder still being written is deleted when its marker names its own
    inode. Anything else is left as it is. Returns what was removed.

    Args:
      parent: the folder holding ``name`` and its pieces.
      name: the output folder's name.
      kind: only complete folders of this kind ("run", "compare", "sweep") are put back; None: any.
    """
    target = parent / name
    complete: list[tuple[int, Path]] = []
    unfinished: list[Path] = []
    for tag, path in _pieces(parent).get(name, []):
        marker = read_marker(path)
        if marker is None:
            continue
        if tag == TMP_TAG and _unfinished_ours(path):
            unfinished.append(path)
        elif ownership_problem(path, str(marker.get("kind"))) is None and (kind is None or marker.get("kind") == kind):
            complete.append((_written_ns(path), path))
    complete.sort(key=lambda c: c[0], reverse=True)
    if complete and not target.exists() and not target.is_symlink():
        os.rename(complete[0][1], target)  # the newest complete folder is in place again
        complete = complete[1:]
    removed: list[Path] = []
    for path in unfinished:
        remove_own(path)
        removed.append(path)
    target_marker = read_marker(target) if target.is_dir() and not target.is_symlink() else None
    target_ns = _written_ns(target) if target_marker is not None else None
    for ns, path in complete:
        if target_ns is not None and ns <= target_ns:  # superseded by what is in place
            remove_own(path)
            removed.append(path)
    return removed


def clean_stale(parent: Path, holding: str | None = None) -> list[Path]:
    """``recover`` every folder name in ``parent`` that killed hzd_mj processes left pieces of,
    each under its own lock (``holding``: the name whose lock the caller holds already); a name
    whose lock is held by a live process, or has a file of the user's in its place, is skipped.
    Returns what was removed. Nothing that is not provably hzd_mj's is touched.

    Args:
      parent: the folder searched.
      holding: the name whose lock the caller holds, or None.
    """
    removed: list[Path] = []
    for name in sorted(_pieces(parent)):
        if name == holding:
            removed += recover(parent, name)
            continue
        lock = parent / f".{name}{LOCK_TAG}"
        try:
            fd = lock_file(lock)
        except (SpecError, OSError):
            continue
        if fd < 0:
            continue  # its writer is alive
        try:
            removed += recover(parent, name)
        finally:
            unlock_file(lock, fd)
    return removed


@dataclass
class OutputFolder:
    """A claimed output folder: checked, locked, with its temporary folder created."""

    target: Path
    kind: str
    force: bool
    tmp: Path
    created: list[Path] = field(default_factory=list)  # parent folders this claim made
    lock_path: Path | None = None
    lock_fd: int = -1
    replaced: bool = False
    done: bool = False
    tmp_id: tuple[int, int] | None = None  # the temporary folder's (device, inode): removed under us if it changes

    @staticmethod
    def claim(target: Path | str, kind: str, force: bool = False, flag: str = "--out") -> "OutputFolder":
        """Every check of the target before any work; one-line SpecError on refusal. The claim
        is registered for cleanup on an interruption (``interrupts.on_interrupt``) before the
        first thing is created.

        Args:
          target: the output folder.
          kind: its kind, written in its marker ("run", "compare", "sweep").
          force: replace an existing folder that is provably hzd_mj's (--force).
          flag: the option the messages name.
        """
        from .interrupts import on_interrupt

        target = Path(target)
        check_name(target, flag)
        _check_target(target, kind, force, flag)
        parent = target.parent
        created: list[Path] = []
        probe = parent
        while not probe.exists() and not probe.is_symlink():
            created.append(probe)
            probe = probe.parent
        if probe.is_symlink() and not probe.exists():
            raise SpecError(f"{flag}: {probe} is a dangling symbolic link")
        if not probe.is_dir():
            raise SpecError(f"{flag}: {probe} is a file, so {target} cannot be a folder; choose another path")
        out = OutputFolder(target=target, kind=kind, force=force, tmp=Path(), created=[])
        on_interrupt(out.abort)
        try:
            out.created = make_folders(created[::-1])
            lock_path = parent / f".{target.name}{LOCK_TAG}"
            out.lock_fd = lock_file(lock_path)
            if out.lock_fd < 0:
                raise SpecError(f"{flag}: another hzd_mj command is writing {target} right now; wait for it or choose another --out")
            out.lock_path = lock_path
            clean_stale(parent, holding=target.name)
            _check_target(target, kind, force, flag)  # again: a recovered folder may be in place now
            out.tmp = parent / f".{target.name}{TMP_TAG}{secrets.token_hex(4)}"
            os.mkdir(out.tmp)
            out.tmp_id = identity(out.tmp)
            write_marker(out.tmp, kind, status="being written", pid=os.getpid(), folder_ino=os.lstat(out.tmp).st_ino)
        except OSError as err:
            out.abort()
            raise SpecError(f"{flag}: cannot write {target}: {err.strerror or err} (errno {err.errno})") from None
        except BaseException:
            out.abort()
            raise
        return out

    def commit(self, files: list[str] | None = None) -> None:
        """Put the finished folder in place: its marker lists every entry with its size and
        sha256; a replaced folder, checked again to be hzd_mj's and unchanged, is renamed aside
        first and deleted only once the new one is in place (``recover`` puts right a kill at
        any moment in between)."""
        from .interrupts import deferred, off_interrupt

        listing = sorted(p.name for p in self.tmp.iterdir() if p.name != MARKER) if files is None else files
        write_marker(self.tmp, self.kind, listing, status="complete")
        old = None
        if self.target.exists() or self.target.is_symlink():
            why = ownership_problem(self.target, self.kind) if self.force and not self.target.is_symlink() else "exists"
            if why is not None:
                raise SpecError(f"--out: {self.target} changed while the results were being written ({why});"
                                " they were not kept")
            old = self.target.parent / f".{self.target.name}{OLD_TAG}{secrets.token_hex(4)}"
        with deferred():  # a signal now waits until the new folder is in place and the old one gone (milliseconds)
            if old is not None:
                try:
                    os.rename(self.target, old)
                except OSError as err:
                    if err.errno not in (errno.EBUSY, errno.EXDEV):
                        raise
                    raise SpecError(f"--out: {self.target} cannot be renamed aside ({err.strerror}): a file system is"
                                    " mounted there; the new results were not kept: choose a folder inside it, or another"
                                    " --out") from None
                self.replaced = True
            try:
                os.rename(self.tmp, self.target)
            except BaseException:
                if old is not None:
                    try:
                        os.rename(old, self.target)  # the replaced folder back in place
                        self.replaced = False
                    except OSError:
                        pass  # left aside: the next command's recover puts it back
                raise
            self.done = True
            self.created = []
            COMMITTED.append(self.target)
            if old is not None and (failed := remove_own(old)) is not None:
                import sys

                print(f"warning: the replaced folder could not be deleted ({failed.strerror}): it is left as {old};"
                      " delete it yourself", file=sys.stderr, flush=True)
            self._release()
            off_interrupt(self.abort)

    def abort(self) -> None:
        """Remove the temporary folder and the parents the claim created; release the lock."""
        from .interrupts import off_interrupt

        if not self.done and self.tmp != Path() and self.tmp.is_dir() and not self.tmp.is_symlink():
            remove_own(self.tmp)
        self._release()  # the lock file lies in the parent: gone before the parents are
        if not self.done:
            for p in self.created[::-1]:  # innermost first
                try:
                    os.rmdir(p)
                except OSError:
                    break
            self.created = []
        off_interrupt(self.abort)

    def _release(self) -> None:
        if self.lock_fd >= 0 and self.lock_path is not None:
            unlock_file(self.lock_path, self.lock_fd)
        self.lock_fd, self.lock_path = -1, None


def _read_only_folder(folder: Path) -> Path | None:
    """The first folder under ``folder`` (itself included; hzd_mj's, so without links) whose
    entries this process cannot delete, or None."""
    effective = os.access in os.supports_effective_ids
    for root, _dirs, _files in os.walk(folder):
        if not os.access(root, os.W_OK | os.X_OK, effective_ids=effective):
            return Path(root)
    return None


MOUNTINFO = "/proc/self/mountinfo"
"""The kernel's list of this process's mounts (Linux), one a line, the mount point in field 5."""


def _mount_point(path: Path) -> bool:
    """Whether a file system is mounted at ``path``: ``os.path.ismount``, or a bind mount of a
    folder of the same file system, which only /proc/self/mountinfo (Linux) lists."""
    if os.path.ismount(path):
        return True
    try:
        with open(MOUNTINFO, encoding="utf-8", errors="surrogateescape") as f:
            lines = f.read().splitlines()
    except OSError:
        return False
    import re

    real = os.path.realpath(path)
    for line in lines:
        fields = line.split(" ")
        if len(fields) > 4 and re.sub(r"\\([0-7]{3})", lambda m: chr(int(m.group(1), 8)), fields[4]) == real:
            return True
    return False


def _check_target(target: Path, kind: str, force: bool, flag: str) -> None:
    """One-line SpecError unless ``target`` may be written: absent, or (with ``force``) a
    ``kind`` folder that is provably hzd_mj's and unchanged (``ownership_problem``)."""
    if target.is_symlink():
        raise SpecError(f"{flag}: {target} is a symbolic link; give the real folder's path")
    if not target.exists():
        return
    if not target.is_dir():
        raise SpecError(f"{flag}: {target} exists and is not a folder; choose another path")
    if not force:
        raise SpecError(f"{flag}: {target} already exists; choose another folder or add --force to replace it")
    why = _protected(target)
    if why is not None:
        raise SpecError(f"{flag}: {target} is {why}; --force only replaces a folder hzd_mj wrote")
    if _mount_point(target):
        raise SpecError(f"{flag}: {target} is a mount point (a file system is mounted there); --force replaces a folder by"
                        " renaming it aside, which a mount point cannot be: choose a folder inside it, or another --out")
    problem = ownership_problem(target, kind)
    if problem is not None:
        raise SpecError(f"{flag}: {target} is not a folder hzd_mj wrote, or not as it wrote it ({problem});"
                        " --force will not replace it: move it or choose another --out")
    locked = _read_only_folder(target)
    if locked is not None:
        raise SpecError(f"{flag}: {target} cannot be replaced: {locked} is read-only, so its files cannot be deleted"
                        f" (the old folder would be left behind); make it writable (chmod -R u+w {target}) or choose"
                        " another --out")


@contextmanager
def writing(folder: OutputFolder):
    """Yield the claimed folder's temporary path; commit when the block completes, abort on any
    exception or interruption."""
    from .interrupts import raise_pending

    try:
        yield folder.tmp
        raise_pending()  # a signal whose interruption was swallowed: not committed
        folder.commit()
    except BaseException as err:
        gone = gone_error(folder.tmp, folder.tmp_id, folder.target) if isinstance(err, Exception) and not folder.done else None
        folder.abort()
        if gone is not None:  # removed under us (rm -r runs/): the output's fault, not a bug
            raise gone from None
        raise


