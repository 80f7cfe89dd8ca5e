"""benchmarks/bench.py runs through: its smallest mode, end to end, in a subprocess.

No timing is asserted (timings depend on the machine and its load); the test only keeps the
benchmark from rotting, as it did when closed_loop_rhs gained a push argument and when
bench_render set MUJOCO_GL after mujoco was imported, and keeps its --json record (what
scripts/regenerate_docs.py --only bench quotes from) whole: one section per benchmark, with
numbers, and the machine it ran on.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SECTIONS = (
    "gait optimization from the seed's vector f",
    "full-order closed-loop simulation",
    "analytic model from a description",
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


BENCHMARKS = ("optimization", "simulation", "robot_model", "mujoco", "multirate", "engines", "sweep", "ray", "warp", "render", "end_to_end",
              "ablation")
"""The --json record's sections: every benchmark a plain run runs (and "machine")."""


def _numbers(value) -> list[float]:
    """The numbers in a figure (a number, or a list or dict of them); booleans are not numbers."""
    if isinstance(value, dict):
        return [n for v in value.values() for n in _numbers(v)]
    if isinstance(value, list):
        return [n for v in value for n in _numbers(v)]
    return [value] if isinstance(value, (int, float)) and not isinstance(value, bool) else []


@pytest.mark.slow
def test_bench_smoke_runs_through(tmp_path):
    record = tmp_path / "bench.json"
    proc = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "bench.py"), "--smoke", "--json", str(record)], cwd=ROOT,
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
    # the --json record: one section per benchmark, each with its printed figures as numbers
    # (or why it was skipped), and the machine; nothing else is left beside it
    got = json.loads(record.read_text())
    assert set(got) == {*BENCHMARKS, "machine"}, sorted(got)
    for name in BENCHMARKS:
        figures = got[name]
        if "skipped" in figures:
            assert isinstance(figures["skipped"], str) and figures["skipped"] in proc.stdout, (name, figures)
            continue
        numbers = [n for v in figures.values() for n in _numbers(v)]
        assert len(numbers) >= 3 and all(math.isfinite(n) for n in numbers), (name, figures)
    assert got["sweep"]["batch_2_threads_sim_per_wall"] > 0 and got["mujoco"]["validation_ratio_min"] > 0
    machine = got["machine"]
    assert machine["size"] == "smoke" and machine["cpu_count"] >= 1 and machine["mujoco"] and machine["numpy"]
    assert len(machine["loadavg_start"]) == len(machine["loadavg_end"]) == 3
    assert [p.name for p in tmp_path.iterdir()] == ["bench.json"]


@pytest.mark.slow
def test_bench_engine_probe_runs_through():
    """The two-version probe (--only engines --other-python) imports hzd_mj in a subprocess of
    its own; run it against this same interpreter so that its imports cannot rot unseen."""
    proc = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "bench.py"), "--smoke", "--only", "engines",
                           "--other-python", sys.executable], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, (proc.stdout + proc.stderr)[-3000:]
    assert "MuJoCo versions, validation preset" in proc.stdout and "closed loop" in proc.stdout, proc.stdout
