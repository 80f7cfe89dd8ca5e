"""The folders hzd_mj writes, recognised: the ``.hzd_mj`` marker, each kind's own layout,
names a file system can hold, and exclusive locks (``fcntl.flock``, dropped by the kernel
when a process dies). Standard library only: the product's output folders
(``product.outdir``) and the sweep store (``study.store``) are built on it.
"""

from __future__ import annotations

import fcntl
import json
import os
import stat
from pathlib import Path

from .errors import SpecError

__all__ = [
    "LAYOUTS", "LOCK_TAG", "MARKER", "MAX_COMPONENT_BYTES", "MAX_PATH_BYTES", "OLD_TAG", "TMP_TAG",
    "check_name", "folder_kind", "lock_file", "read_marker", "unlock_file", "write_marker", "written_files",
]

MARKER = ".hzd_mj"
"""The marker file's name: in every folder hzd_mj writes."""
TMP_TAG = ".hzd_mj-tmp-"
OLD_TAG = ".hzd_mj-old-"
LOCK_TAG = ".hzd_mj-lock"
MAX_COMPONENT_BYTES = 255
"""Longest file name most file systems take (ext4, xfs, tmpfs: NAME_MAX)."""
MAX_PATH_BYTES = 4000
"""Longest path accepted (Linux PATH_MAX is 4096, less room for the temporary names)."""

LAYOUTS = {
    "run": {
        "required": ("metrics.json",),
        "names": ("metrics.json", "gait.json", "gait_resolved.json", "gait_optimized.json", "report.html", "report.md",
                  "trajectory_analytic.npz", "trajectory_mujoco.npz", "biped3_run.xml", "traceback.txt"),
        "suffixes": (".png", ".mp4"),
    },
    "compare": {"required": ("compare.html",), "names": ("compare.html", "compare.md"), "suffixes": (".png",)},
    "sweep": {"required": ("sweep.json",), "names": ("sweep.json", "results.csv", "results.sqlite", "report.html", "report.md"),
              "suffixes": (".png",)},
}
"""What each kind of folder holds, to recognise one written before the marker existed."""


def read_marker(path: Path) -> dict | None:
    """The marker's content when ``path`` holds a regular marker file, else None."""
    m = path / MARKER
    try:
        st = os.lstat(m)
        if not stat.S_ISREG(st.st_mode) or st.st_size > 1_000_000:
            return None
        data = json.loads(m.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) and data.get("written_by") == "hzd_mj" else None


def folder_kind(path: Path) -> str | None:
    """The kind of hzd_mj folder ``path`` is ('run', 'compare', 'sweep'), or None when it is not
    one (or is a symbolic link): by its marker, or by its kind's layout."""
    if path.is_symlink() or not path.is_dir():
        return None
    marker = read_marker(path)
    if marker is not None:
        return str(marker.get("kind"))
    try:
        entries = list(os.scandir(path))
    except OSError:
        return None
    names = {e.name for e in entries}
    for kind, layout in LAYOUTS.items():
        if not all(r in names for r in layout["required"]):
            continue
        if all(e.is_file(follow_symlinks=False) and (e.name in layout["names"] or e.name.endswith(layout["suffixes"]))
               for e in entries):
            return kind
    return None


def write_marker(folder: Path, kind: str, files: list[str] | None = None, **extra) -> None:
    """Write (atomically) the marker of a folder hzd_mj writes."""
    from . import __version__

    data = {"written_by": "hzd_mj", "kind": kind, "hzd_mj_version": __version__, **extra}
    if files is not None:
        data["files"] = sorted(files)
    tmp = folder / f"{MARKER}.tmp"
    tmp.write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")
    os.replace(tmp, folder / MARKER)


def written_files(folder: Path) -> list[str] | None:
    """The files the marker says hzd_mj wrote into ``folder`` (None without a marker list)."""
    marker = read_marker(folder)
    files = marker.get("files") if marker else None
    return [str(f) for f in files] if isinstance(files, list) else None


def check_name(path: Path, flag: str) -> None:
    """One-line SpecError for a path no file system here can hold."""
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


def lock_file(path: Path) -> int:
    """An exclusive lock on ``path`` (created if needed), or -1 when another process holds it."""
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            return -1
        try:  # the file may have been unlinked by its previous holder after we opened it
            if os.fstat(fd).st_ino == os.stat(path, follow_symlinks=False).st_ino:
                return fd
        except FileNotFoundError:
            pass
        os.close(fd)


def unlock_file(path: Path, fd: int) -> None:
    try:
        os.unlink(path)
    except OSError:
        pass
    os.close(fd)


