"""The folders hzd_mj writes, recognised and proven: the ``.hzd_mj`` marker with the manifest
of every file and folder hzd_mj wrote (sizes and sha256), writes that never follow a link
(exclusive temporary files renamed in), names a file system can hold, and exclusive locks
(``fcntl.flock``, dropped by the kernel when a process dies). Standard library only: the
product's output folders (``product.outdir``) and the sweep store (``study.store``) are built
on it.
"""

from __future__ import annotations

import errno
import fcntl
import hashlib
import json
import os
import stat
import time
from pathlib import Path

from .errors import OutputGone, SpecError

__all__ = [
    "LEGACY_SWEEP", "LOCK_TAG", "LOCK_TEXT", "MARKER", "MAX_COMPONENT_BYTES", "MAX_PATH_BYTES", "OLD_TAG", "TMP_TAG",
    "check_folder", "check_name", "make_folders", "check_overwrite", "folder_kind", "gone_error", "identity", "lock_file", "manifest",
    "ownership_problem", "read_marker", "record_written", "remove_own", "unlock_file", "write_marker", "write_new",
    "written_files",
]

MARKER = ".hzd_mj"
"""The marker file's name: in every folder hzd_mj writes."""
TMP_TAG = ".hzd_mj-tmp-"
OLD_TAG = ".hzd_mj-old-"
LOCK_TAG = ".hzd_mj-lock"
LOCK_TEXT = b"hzd_mj lock\n"
"""What a lock file holds: a file of a lock's name with other content is not ours."""
MAX_COMPONENT_BYTES = 255
"""Longest file name most file systems take (ext4, xfs, tmpfs: NAME_MAX)."""
MAX_PATH_BYTES = 4000
"""Longest path accepted (Linux PATH_MAX is 4096, less room for the temporary names)."""
MAX_MANIFEST_ENTRIES = 100_000
"""Most entries a folder's manifest lists (a run writes about 30)."""
LEGACY_SWEEP = ("results.csv", "sweep.json")
"""All that a sweep folder written before the marker and the result store holds."""
LOCK_RETRIES = 50
"""Times a free lock file that is still empty is looked at again (its creator may be between
creating it and writing LOCK_TEXT), 10 ms apart, before it is called a file in the way."""


def _regular(st: os.stat_result) -> bool:
    return stat.S_ISREG(st.st_mode) and st.st_nlink == 1


def read_marker(path: Path) -> dict | None:
    """The marker's content when ``path`` holds a regular marker file (not a link, not a hard
    link), else None."""
    try:
        fd = os.open(path / MARKER, os.O_RDONLY | os.O_NOFOLLOW | os.O_CLOEXEC)
    except OSError:
        return None
    try:
        st = os.fstat(fd)
        if not _regular(st) or st.st_size > 20_000_000:
            return None
        with os.fdopen(fd, "rb", closefd=False) as f:
            data = json.loads(f.read().decode("utf-8"))
    except (OSError, ValueError):
        return None
    finally:
        os.close(fd)
    return data if isinstance(data, dict) and data.get("written_by") == "hzd_mj" else None


def check_folder(path: Path, deep: bool | None = None) -> None:
    """One-line SpecError, naming what it found, when ``path`` holds something hzd_mj never
    writes and would write through or over: a symbolic link, a hard link (a regular file with a
    second name), a FIFO or device, or a file at one of hzd_mj's temporary names (``.<name>.tmp``,
    ``.<name>.tmp-journal``),
    which hzd_mj creates exclusively and never removes when it is not its own. ``deep``: look in
    the subfolders too (default: when the folder carries the marker). The lock file
    (``.hzd_mj-lock``) is left to ``lock_file``.

    Args:
      path: the folder.
      deep: look in subfolders (True), only at the top (False), or None for "when marked".
    At most MAX_MANIFEST_ENTRIES entries are looked at.
    """
    if deep is None:
        deep = (path / MARKER).exists() or (path / MARKER).is_symlink()
    stack, seen = [path], 0
    while stack:
        folder = stack.pop()
        try:
            entries = list(os.scandir(folder))
        except OSError:
            continue
        for e in entries:
            seen += 1
            if seen > MAX_MANIFEST_ENTRIES:
                return
            rel = os.path.relpath(e.path, path)
            if e.name == LOCK_TAG and folder == path:
                continue
            st = e.stat(follow_symlinks=False)
            if stat.S_ISLNK(st.st_mode):
                raise SpecError(f"{path}: holds a symbolic link, {rel}; hzd_mj never writes or reads through a link:"
                                " move it away")
            if stat.S_ISDIR(st.st_mode):
                if deep:
                    stack.append(Path(e.path))
                continue
            if not stat.S_ISREG(st.st_mode):
                raise SpecError(f"{path}: holds {rel}, which is not a regular file; move it away")
            if st.st_nlink > 1:
                raise SpecError(f"{path}: {rel} is a hard link (it has {st.st_nlink} names); hzd_mj never writes into"
                                " or reads a file that has another name: move it away")
            if e.name.startswith(".") and (e.name.endswith(".tmp") or ".tmp-" in e.name):  # .x.tmp, .x.tmp-journal
                raise SpecError(f"{path}: holds {rel}, a file at one of hzd_mj's temporary names; hzd_mj creates those"
                                " itself and never removes a file it cannot prove is its own: move it away")


def folder_kind(path: Path) -> str | None:
    """The kind of hzd_mj folder ``path`` is ('run', 'compare', 'sweep') by its marker, or None
    when it has no marker (or is a symbolic link). A folder holding a link, a hard link or a file
    at a temporary name is refused (``check_folder``'s one-line SpecError): it cannot be written
    or read safely. The one folder recognised without the marker is a sweep folder from before
    the result store, holding exactly LEGACY_SWEEP: resuming it overwrites and removes nothing
    (its sweep.json must match the sweep file's digest; a damaged results.csv is moved aside).
    ``--force`` never goes by a layout: it needs the marker's manifest (``ownership_problem``)."""
    if path.is_symlink() or not path.is_dir():
        return None
    check_folder(path)
    marker = read_marker(path)
    if marker is not None:
        return str(marker.get("kind"))
    try:
        names = {e.name for e in os.scandir(path)}
    except OSError:
        return None
    return "sweep" if names - {LOCK_TAG} == set(LEGACY_SWEEP) else None


def write_new(path: Path, data: bytes, tmp: Path | None = None) -> None:
    """Write ``data`` to ``path`` through a temporary file created exclusively, without following
    a link (O_CREAT | O_EXCL | O_NOFOLLOW), then renamed over ``path`` (a rename replaces a link,
    it never writes through one). A file already at the temporary name, or a link, a hard link or
    a non-file at ``path``, is a one-line SpecError and is left as it is.

    Args:
      path: the file to write.
      data: its content.
      tmp: the temporary name, or None for ``.<name>.tmp`` beside ``path``.
    """
    tmp = tmp if tmp is not None else path.with_name(f".{path.name}.tmp")
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        st = None
    if st is not None and not _regular(st):
        what = "a symbolic link" if stat.S_ISLNK(st.st_mode) else "a hard link" if stat.S_ISREG(st.st_mode) else "not a file"
        raise SpecError(f"{path}: is {what}; hzd_mj writes only its own files, never through or over a link: move it away")
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | os.O_CLOEXEC, 0o666)
    except FileExistsError:
        raise SpecError(f"{tmp}: a file is in the way at hzd_mj's temporary name; hzd_mj never writes through or"
                        " removes a file it did not create: move it away") from None
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)  # created exclusively above: ours
        except OSError:
            pass
        raise


def _sha256(path: str) -> tuple[int, str] | None:
    """Size and sha256 of a regular file with one name, read without following a link."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_CLOEXEC)
    except OSError:
        return None
    with os.fdopen(fd, "rb") as f:
        if not _regular(os.fstat(f.fileno())):
            return None
        h, n = hashlib.sha256(), 0
        while chunk := f.read(1 << 20):
            h.update(chunk)
            n += len(chunk)
    return n, h.hexdigest()


def manifest(folder: Path) -> dict[str, dict]:
    """Every entry under ``folder`` but the marker, by relative path: ``{"type": "dir"}`` or
    ``{"type": "file", "size": bytes, "sha256": hex}`` (hashing a run's 5 MB of videos takes
    about 10 ms; sha256 runs at about 600 MB/s here). A link or a hard link raises SpecError."""
    check_folder(folder, deep=True)
    out: dict[str, dict] = {}
    for root, dirs, files in os.walk(folder):
        for d in dirs:
            out[os.path.relpath(os.path.join(root, d), folder)] = {"type": "dir"}
        for name in files:
            full = os.path.join(root, name)
            rel = os.path.relpath(full, folder)
            if rel == MARKER:
                continue
            got = _sha256(full)
            if got is None:
                raise SpecError(f"{folder}: {rel} is not a regular file with one name; it was not written by hzd_mj")
            out[rel] = {"type": "file", "size": got[0], "sha256": got[1]}
    return out


def ownership_problem(folder: Path, kind: str) -> str | None:
    """Why ``folder`` cannot be proven to be a ``kind`` folder hzd_mj wrote and nobody changed
    since, in a few words naming what was found, or None when it is: the marker is a regular
    file listing every entry with its size and sha256 (``manifest``), nothing is there that the
    marker does not list, and nothing listed has changed. A listed file that is gone is no
    obstacle: removing the rest loses nothing of anybody's.

    Args:
      folder: the folder.
      kind: the kind its marker must name.
    """
    if folder.is_symlink() or not folder.is_dir():
        return f"{folder} is not a folder"
    marker = read_marker(folder)
    if marker is None:
        return f"{folder} has no {MARKER} marker"
    if marker.get("kind") != kind:
        return f"{folder} is a {marker.get('kind')} folder, not a {kind} folder"
    listed = marker.get("manifest")
    if not isinstance(listed, dict):
        return f"{folder}'s {MARKER} marker does not list the files hzd_mj wrote (with their sizes and hashes)"
    try:
        found = manifest(folder)
    except SpecError as err:
        return str(err)
    for rel, entry in sorted(found.items()):
        want = listed.get(rel)
        if not isinstance(want, dict):
            return f"{folder} holds {rel}, which hzd_mj did not write"
        if want.get("type") != entry["type"] or (entry["type"] == "file" and (
                want.get("size") != entry["size"] or want.get("sha256") != entry["sha256"])):
            return f"{folder}/{rel} was changed since hzd_mj wrote it"
    return None


def write_marker(folder: Path, kind: str, files: list[str] | None = None, **extra) -> None:
    """Write the marker of a folder hzd_mj writes (exclusively through ``.hzd_mj.tmp``, renamed
    in). With ``files`` (a finished folder), the marker lists them and the manifest of every
    entry under the folder (``manifest``): what ``--force`` checks before it removes anything.

    Args:
      folder: the folder.
      kind: its kind (``"run"``, ``"compare"``, ``"sweep"``).
      files: the names of the files written (a finished folder), or None (being written).
      extra: more JSON entries for the marker.
    """
    from . import __version__

    data = {"written_by": "hzd_mj", "kind": kind, "hzd_mj_version": __version__, **extra}
    if files is not None:
        data["files"] = sorted(files)
        data["manifest"] = manifest(folder)
        data["written_ns"] = time.time_ns()
    else:
        check_folder(folder)
    write_new(folder / MARKER, (json.dumps(data, indent=1) + "\n").encode("utf-8"), tmp=folder / f"{MARKER}.tmp")


def check_overwrite(path: Path) -> None:
    """One-line SpecError before hzd_mj writes ``path`` again in a finished folder of its own
    (one whose marker has a manifest) when the file there is not the one hzd_mj wrote: not
    listed, or changed since (its size or sha256 differ). What is not hzd_mj's is never
    overwritten. A folder without a manifest (being written, a sweep) is not checked here."""
    marker = read_marker(path.parent)
    listed = marker.get("manifest") if marker else None
    if not isinstance(listed, dict) or not (path.exists() or path.is_symlink()):
        return
    want, got = listed.get(path.name), _sha256(str(path))
    if not isinstance(want, dict) or got is None or (want.get("size"), want.get("sha256")) != got:
        raise SpecError(f"{path}: is not the file hzd_mj wrote there (changed, replaced or added since); hzd_mj"
                        " never overwrites a file it cannot prove is its own: move it away")


def record_written(path: Path) -> None:
    """After hzd_mj rewrote ``path`` in a finished folder (a report written again), update that
    file's entry in the folder's manifest, so the folder stays provably hzd_mj's. A folder
    whose marker has no manifest (being written, a sweep) is left as it is."""
    folder = path.parent
    marker = read_marker(folder)
    if marker is None or not isinstance(marker.get("manifest"), dict):
        return
    got = _sha256(str(path))
    if got is None:
        return
    marker["manifest"][path.name] = {"type": "file", "size": got[0], "sha256": got[1]}
    if isinstance(marker.get("files"), list) and path.name not in marker["files"]:
        marker["files"] = sorted([*marker["files"], path.name])
    write_new(folder / MARKER, (json.dumps(marker, indent=1) + "\n").encode("utf-8"), tmp=folder / f"{MARKER}.tmp")


def written_files(folder: Path) -> list[str] | None:
    """The files the marker says hzd_mj wrote into ``folder`` (None without a marker list)."""
    marker = read_marker(folder)
    files = marker.get("files") if marker else None
    return [str(f) for f in files] if isinstance(files, list) else None


def check_name(path: Path, flag: str) -> None:
    """One-line SpecError for a path no file system here can hold.

    Args:
      path: the path (empty, a NUL, longer than MAX_PATH_BYTES, or a name longer than
        MAX_COMPONENT_BYTES - 40 bytes is refused).
      flag: the option the message names (``"--out"``).
    """
    raw = os.fsencode(str(path))
    if not str(path).strip():
        raise SpecError(f"{flag}: empty path; give a folder name")
    if b"\x00" in raw:
        raise SpecError(f"{flag}: the path contains a NUL character")
    if len(raw) > MAX_PATH_BYTES:
        raise SpecError(f"{flag}: the path is {len(raw)} bytes long; the limit is {MAX_PATH_BYTES}")
    for part in path.parts:
        n = len(os.fsencode(part))
        if n > MAX_COMPONENT_BYTES - 40:  # room for the temporary name's tags
            raise SpecError(f"{flag}: the name {part[:40]!r}... is {n} bytes long; use at most {MAX_COMPONENT_BYTES - 40}")


def make_folders(paths: list[Path]) -> list[Path]:
    """Create the folders ``paths`` (outermost first) and return the ones this call made. One
    that another process created in the meantime (two commands writing beside each other into
    a new parent) is used, not counted as made, as long as it is a real folder; on any other
    error the folders made so far are removed again and the error is raised."""
    made: list[Path] = []
    try:
        for p in paths:
            try:
                os.mkdir(p)
            except FileExistsError:
                if os.path.islink(p) or not os.path.isdir(p):
                    raise
                continue
            made.append(p)
    except OSError:
        for p in reversed(made):
            try:
                os.rmdir(p)
            except OSError:
                break
        raise
    return made


def lock_file(path: Path) -> int:
    """An exclusive lock (``fcntl.flock``) on the lock file ``path``, or -1 when another process
    holds it. The file is created exclusively (O_CREAT | O_EXCL | O_NOFOLLOW) holding LOCK_TEXT;
    one already there is taken over only when it is free and holds exactly LOCK_TEXT (left by a
    killed hzd_mj). Anything else at that name (a user's file, a link) is a one-line SpecError
    and is never removed."""
    for _ in range(LOCK_RETRIES):
        created = True
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | os.O_CLOEXEC, 0o644)
        except FileExistsError:
            created = False
            try:
                fd = os.open(path, os.O_RDWR | os.O_NOFOLLOW | os.O_CLOEXEC)
            except FileNotFoundError:
                continue  # released meanwhile: try to create it again
            except OSError as err:
                if err.errno == errno.ELOOP:
                    raise SpecError(f"{path}: a symbolic link is in the way at hzd_mj's lock name; move it away") from None
                raise
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            return -1
        except BaseException:
            os.close(fd)
            raise
        try:
            st = os.fstat(fd)
            same = st.st_ino == os.stat(path, follow_symlinks=False).st_ino
        except FileNotFoundError:
            same = False
        if not same:  # unlinked by its previous holder after we opened it
            os.close(fd)
            continue
        if created:
            os.write(fd, LOCK_TEXT)
            return fd
        content = os.pread(fd, len(LOCK_TEXT) + 1, 0)
        if _regular(st) and content == LOCK_TEXT:
            return fd  # a killed hzd_mj's lock: ours, and free
        os.close(fd)
        if content:
            break
        time.sleep(0.01)  # empty: its creator may not have written LOCK_TEXT yet
    raise SpecError(f"{path}: a file that is not an hzd_mj lock is in the way at hzd_mj's lock name;"
                    " hzd_mj never removes it: move it away")


def unlock_file(path: Path, fd: int) -> None:
    """Release a lock of ``lock_file`` and remove its file (only when the name is still it).

    Args:
      path: the lock file.
      fd: the descriptor ``lock_file`` returned (closed here).
    """
    try:
        if os.stat(path, follow_symlinks=False).st_ino == os.fstat(fd).st_ino:
            os.unlink(path)
    except OSError:
        pass
    os.close(fd)


def identity(path: Path) -> tuple[int, int] | None:
    """(device, inode) of the folder ``path``, or None when there is no folder there (any more)."""
    try:
        st = os.lstat(path)
    except OSError:
        return None
    return (st.st_dev, st.st_ino) if stat.S_ISDIR(st.st_mode) else None


def gone_error(path: Path, was: tuple[int, int] | None, name: Path | None = None) -> OutputGone | None:
    """The error to report when the folder ``path`` a command was writing (``identity`` ``was``
    when it began) has since been removed or replaced by someone else, or None when it is still
    there: a folder deleted under a command (``rm -r runs/``) makes every later write fail with
    FileNotFoundError, which is the output's fault (exit 5), not a bug. ``name``: the path the
    message names (default ``path``).

    Args:
      path: the folder.
      was: its ``identity`` when the command began (None: nothing to compare, no error).
      name: the path the error names, or None for ``path``.
    """
    if was is None or identity(path) == was:
        return None
    return OutputGone(errno.ENOENT, f"the folder {path} was removed (or replaced) by another program while this command was"
                      " writing it", str(name if name is not None else path))


def remove_own(folder: Path) -> OSError | None:
    """Delete a folder of hzd_mj's (proven by ``ownership_problem``, or a temporary folder it made)
    with its marker last: a SIGKILL midway leaves the marker and some of the files it lists, a
    folder the next command still proves hzd_mj's and deletes; a folder whose marker went first
    would be nobody's, kept for ever. Links are removed, never followed. Returns the first error
    (a read-only folder), with what could not be deleted left in place; None when it is gone."""
    first: list[OSError] = []
    top = os.fspath(folder)
    for root, dirs, files in os.walk(top, topdown=False):
        for name in [*files, *dirs]:
            path = os.path.join(root, name)
            if root == top and name == MARKER:
                continue
            try:
                if name in dirs and not os.path.islink(path):
                    os.rmdir(path)
                else:
                    os.unlink(path)
            except FileNotFoundError:
                pass
            except OSError as err:
                first.append(err)
    for last in (os.path.join(top, MARKER), top):
        if first:
            break
        try:
            os.rmdir(last) if last == top else os.unlink(last)
        except FileNotFoundError:
            pass
        except OSError as err:
            first.append(err)
    return first[0] if first else None
