"""benchmarks/bench.py runs through: its smallest mode, end to end, in a subprocess.

No timing is asserted (timings depend on the machine and its load); the test only keeps the
benchmark from rotting, as it did when closed_loop_rhs gained a push argument and when
bench_render set MUJOCO_GL after mujoco was imported.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SECTIONS = (
    "gait optimization from the seed's vector f",
    "full-order closed-loop simulation",
    "MuJoCo closed loop, validation preset",
    "MuJoCo closed loop, mujoco_default preset",
    "multi-rate stepping, validation preset",
    "engine versions: skipped",
    "sweep throughput",
    "Ray against local execution",
    "MuJoCo Warp executor",
    "offscreen rendering",
    "end to end",
    "where the time goes",
)


@pytest.mark.slow
def test_bench_smoke_runs_through():
    proc = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "bench.py"), "--smoke"], cwd=ROOT,
                          capture_output=True, text=True, timeout=600)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out[-3000:]
    assert "Traceback" not in out
    for section in SECTIONS:
        assert section in proc.stdout, section
    # the closed-loop baseline does the walk's contact-rich physics, not a fall through the floor
    for line in proc.stdout.splitlines():
        if "bare mj_step, same states" in line:
            share = float(line.split("ticks with contact:")[1].split("%")[0])
            assert share > 90.0, line


@pytest.mark.slow
def test_bench_engine_probe_runs_through():
    """The two-version probe (--only engines --other-python) imports hzd_mj in a subprocess of
    its own; run it against this same interpreter so that its imports cannot rot unseen."""
    proc = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "bench.py"), "--smoke", "--only", "engines",
                           "--other-python", sys.executable], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, (proc.stdout + proc.stderr)[-3000:]
    assert "MuJoCo versions, validation preset" in proc.stdout and "closed loop" in proc.stdout, proc.stdout
