"""Output folders that never destroy what is not hzd_mj's, and are complete or absent.

Every folder hzd_mj writes (a run, a comparison, a sweep) holds a marker file, ``.hzd_mj``:
JSON with the folder's kind and the files hzd_mj wrote into it. The rules, for every command
that writes a folder:

* **Checked before any work** (``OutputFolder.claim``): the path's name, that it is not a
  symbolic link (dangling or not), that no file stands where a folder must go, that the
  parent can be created and written (a read-only mount, a file in the path, a 300-character
  name all end here, in one line naming ``--out``). The temporary folder is created then.
* **One writer at a time.** The claim holds an exclusive lock (``fcntl.flock``) on
  ``.<name>.hzd_mj-lock`` beside the target until the folder is in place, so a second command
  on the same ``--out`` is refused at once. The kernel drops the lock when a process dies,
  even by SIGKILL.
* **``--force`` replaces only a folder hzd_mj wrote**: one with the marker, or, for folders
  written before the marker existed, one whose every entry is a file of that kind's own
  layout. Anything else is refused whatever the path, and ``/``, the home folder, the current
  folder and its ancestors and the repository holding this package are refused outright.
* **Atomic.** The results are written into ``.<name>.hzd_mj-tmp-<hex>`` beside the target and
  renamed into place at the end. A replaced folder is first renamed aside
  (``.<name>.hzd_mj-old-<hex>``), then the new one renamed in, and only then the old one
  deleted, so an interruption at any moment leaves the old results or the new ones.
* **Nothing left behind.** A failure or an interruption removes the temporary folder and the
  parent folders the claim created. Temporary and set-aside folders left by a killed process
  (SIGKILL) are removed by the next claim in the same folder: they carry the marker, and their
  name's lock is free. Nothing without the marker is ever touched.
* Folders are created with ``os.mkdir``, so the umask applies as for any folder (a report can
  be shared or served).
"""

from __future__ import annotations

import os
import secrets
import shutil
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
    folder_kind,
    lock_file,
    read_marker,
    unlock_file,
    write_marker,
)

__all__ = ["clean_stale", "OutputFolder", "writing"]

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


def clean_stale(parent: Path) -> list[Path]:
    """Remove what killed hzd_mj processes left in ``parent``: temporary and set-aside folders
    that carry the marker and whose name's lock nobody holds, and their free lock files.
    Returns what was removed. Nothing without the marker is touched."""
    removed: list[Path] = []
    try:
        entries = list(os.scandir(parent))
    except OSError:
        return removed
    for e in entries:
        for tag in (TMP_TAG, OLD_TAG):
            if not (e.name.startswith(".") and tag in e.name) or not e.is_dir(follow_symlinks=False):
                continue
            name = e.name[1 : e.name.index(tag)]
            if read_marker(Path(e.path)) is None:
                continue
            lock = parent / f".{name}{LOCK_TAG}"
            fd = lock_file(lock)
            if fd < 0:
                continue  # its writer is alive
            try:
                shutil.rmtree(e.path, ignore_errors=True)
                removed.append(Path(e.path))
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

    @staticmethod
    def claim(target: Path | str, kind: str, force: bool = False, flag: str = "--out") -> "OutputFolder":
        """Every check of the target before any work; one-line SpecError on refusal."""
        target = Path(target)
        check_name(target, flag)
        if target.is_symlink():
            raise SpecError(f"{flag}: {target} is a symbolic link; give the real folder's path")
        if target.exists():
            if not target.is_dir():
                raise SpecError(f"{flag}: {target} exists and is not a folder; choose another path")
            if not force:
                raise SpecError(f"{flag}: {target} already exists; choose another folder or add --force to replace it")
            why = _protected(target)
            if why is not None:
                raise SpecError(f"{flag}: {target} is {why}; --force only replaces a folder hzd_mj wrote")
            found = folder_kind(target)
            if found is None:
                raise SpecError(f"{flag}: {target} is not a folder hzd_mj wrote (no {MARKER} marker, other files in it);"
                                " --force will not replace it: move it or choose another --out")
            if found != kind:
                raise SpecError(f"{flag}: {target} is a {found} folder, not a {kind} folder; --force will not replace it")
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
        try:
            for p in reversed(created):
                os.mkdir(p)
                out.created.append(p)
            out.lock_path = parent / f".{target.name}{LOCK_TAG}"
            out.lock_fd = lock_file(out.lock_path)
            if out.lock_fd < 0:
                out.lock_path = None
                raise SpecError(f"{flag}: another hzd_mj command is writing {target} right now; wait for it or choose another --out")
            clean_stale(parent)
            out.tmp = parent / f".{target.name}{TMP_TAG}{secrets.token_hex(4)}"
            os.mkdir(out.tmp)
            write_marker(out.tmp, kind, status="being written", pid=os.getpid())
        except OSError as err:
            out.abort()
            raise SpecError(f"{flag}: cannot write {target}: {err.strerror or err} (errno {err.errno})") from None
        except BaseException:
            out.abort()
            raise
        return out

    def commit(self, files: list[str] | None = None) -> None:
        """Put the finished folder in place (renaming any replaced one aside first)."""
        listing = sorted(p.name for p in self.tmp.iterdir() if p.name != MARKER) if files is None else files
        write_marker(self.tmp, self.kind, listing)
        old = None
        if self.target.exists() or self.target.is_symlink():
            if not self.force or folder_kind(self.target) != self.kind:
                raise SpecError(f"--out: {self.target} appeared while the results were being written; they were not kept")
            old = self.target.parent / f".{self.target.name}{OLD_TAG}{secrets.token_hex(4)}"
            os.rename(self.target, old)
            self.replaced = True
        os.rename(self.tmp, self.target)
        self.done = True
        self.created = []
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
        self._release()

    def abort(self) -> None:
        """Remove the temporary folder and the parents the claim created; release the lock."""
        if not self.done and self.tmp != Path() and self.tmp.is_dir() and not self.tmp.is_symlink():
            shutil.rmtree(self.tmp, ignore_errors=True)
        self._release()  # the lock file lies in the parent: gone before the parents are
        if not self.done:
            for p in self.created[::-1]:  # innermost first
                try:
                    os.rmdir(p)
                except OSError:
                    break
            self.created = []

    def _release(self) -> None:
        if self.lock_fd >= 0 and self.lock_path is not None:
            unlock_file(self.lock_path, self.lock_fd)
        self.lock_fd, self.lock_path = -1, None


@contextmanager
def writing(folder: OutputFolder):
    """Yield the claimed folder's temporary path; commit when the block completes, abort on any
    exception or interruption."""
    from .interrupts import raise_pending

    try:
        yield folder.tmp
        raise_pending()  # a signal whose interruption was swallowed: not committed
        folder.commit()
    except BaseException:
        folder.abort()
        raise


