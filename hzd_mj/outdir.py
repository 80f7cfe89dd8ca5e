"""Output folders written atomically: under a temporary name beside the target, renamed at the
end, removed on any failure or Ctrl-C, so a folder is either complete or absent."""

from __future__ import annotations

import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path

from .errors import SpecError


def check_out_dir(out_dir: Path, force: bool) -> None:
    """Refuse an existing output folder unless ``force`` (one-line SpecError naming --out)."""
    if out_dir.exists() and not force:
        raise SpecError(f"--out: {out_dir} already exists; choose another folder or add --force to replace it")
    if out_dir.exists() and not out_dir.is_dir():
        raise SpecError(f"--out: {out_dir} exists and is not a folder")


@contextmanager
def atomic_folder(out_dir: Path):
    """Yield a temporary folder that becomes ``out_dir`` when the block completes."""
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", dir=out_dir.parent))
    try:
        yield tmp
        if out_dir.exists():
            shutil.rmtree(out_dir)
        tmp.rename(out_dir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
