"""Record the metrics.json of every shipped gait, as tests/test_examples.py runs it, into
tests/recorded/ (run it only when a change is meant to change the numbers, and say why in the
commit):

    python scripts/record_metrics.py

tests/test_examples.py then checks that every number of a fresh run is bit-identical to the
recording, wall times aside, whenever the versions of MuJoCo, numpy, scipy and Python are the
recording's (others round differently; ci/lock.txt gives the recorded ones).
"""

from __future__ import annotations

import shutil
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parents[1] / "tests"
sys.path.insert(0, str(HERE))  # made exactly as tests/test_examples.py runs each gait

from test_examples import GAIT_FILES, RECORDED, STEPS, _cli, _short_copy  # noqa: E402


def main() -> int:
    RECORDED.mkdir(exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp)
        (base / "inputs").mkdir()
        for path in GAIT_FILES:
            out = base / "runs" / path.stem
            args = [str(_short_copy(path, base / "inputs")), "--out", str(out), "--steps", str(STEPS), "--no-video", "--quiet"]
            proc = _cli(args, cwd=base)
            if proc.returncode not in (0, 1):
                print(f"{path.name}: exit {proc.returncode}: {proc.stderr.strip()}", file=sys.stderr)
                return 1
            shutil.copyfile(out / "metrics.json", RECORDED / f"{path.stem}.metrics.json")
            print(f"recorded {path.stem}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
