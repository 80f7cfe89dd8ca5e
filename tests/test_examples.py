"""End to end: every shipped gait file in gaits/ runs through the command line.

Each file is run with ``--steps 2`` (the analytic walk) and, because ``--steps`` does not
override a file's own ``mujoco.steps``, from a copy whose ``mujoco.steps`` is 2 as well. The
runs are started together in a module fixture (two at a time) and each test checks one run.
"""

from __future__ import annotations

import json
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from hzd_mj.product.run.summary import BIT_KEYS

pytestmark = pytest.mark.slow  # end-to-end runs of the command (the fast subset leaves them out)

ROOT = Path(__file__).resolve().parents[1]
GAIT_FILES = sorted(p for p in (ROOT / "gaits").glob("*.json") if "robot" not in json.loads(p.read_text()))
"""The three-link biped's shipped gait files (a described robot's, gaits/rabbit.json, is tests/test_robot_run.py's)."""
STEPS = 2
REQUIRED_FILES = ("gait.json", "gait_resolved.json", "metrics.json", "trajectory_analytic.npz")
MIN_FIGURES = 4
TIMEOUT_S = 600
RECORDED = ROOT / "tests" / "recorded"
"""metrics.json of every shipped gait as this module runs it (scripts/record_metrics.py writes them)."""
VERSIONS = BIT_KEYS
"""What the last bits depend on: the versions, the CPU model, its kernel-choosing flags and the BLAS
kernel (numpy's BLAS and MuJoCo choose kernels by CPU, and OPENBLAS_CORETYPE can force another
kernel on the same CPU). A recording that lacks one of them was made on a machine that cannot be
told apart from this one, and is not held to the bit."""


def _cli(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "hzd_mj.run", *args], cwd=cwd, capture_output=True, text=True, timeout=TIMEOUT_S
    )


def _short_copy(path: Path, folder: Path) -> Path:
    """The gait file with ``mujoco.steps`` cut to STEPS (``--steps`` only sets simulation.steps)."""
    raw = json.loads(path.read_text())
    if isinstance(raw.get("mujoco"), dict):
        raw["mujoco"]["steps"] = STEPS
    copy = folder / path.name
    copy.write_text(json.dumps(raw, indent=2) + "\n")
    return copy


@pytest.fixture(scope="module")
def example_runs(tmp_path_factory) -> dict[str, tuple[subprocess.CompletedProcess, Path]]:
    base = tmp_path_factory.mktemp("examples")
    inputs = base / "inputs"
    inputs.mkdir()

    def one(path: Path):
        out = base / "runs" / path.stem
        args = [str(_short_copy(path, inputs)), "--out", str(out), "--steps", str(STEPS), "--no-video", "--quiet"]
        return path.stem, (_cli(args, cwd=base), out)

    with ThreadPoolExecutor(max_workers=2) as pool:
        return dict(pool.map(one, GAIT_FILES))


def test_gait_files_are_shipped():
    names = {p.stem for p in GAIT_FILES}
    assert {"optimized", "step_length", "seed_phase_guard"} <= names, names


@pytest.mark.parametrize("path", GAIT_FILES, ids=[p.stem for p in GAIT_FILES])
def test_example_runs_end_to_end(path: Path, example_runs):
    proc, out = example_runs[path.stem]
    assert "Traceback" not in proc.stderr, proc.stderr
    assert proc.returncode in (0, 1), f"exit code {proc.returncode}: {proc.stderr}"
    for name in REQUIRED_FILES:
        assert (out / name).is_file(), f"{path.name}: {name} missing from {sorted(p.name for p in out.iterdir())}"
    figures = sorted(out.glob("*.png"))
    assert len(figures) >= MIN_FIGURES, f"{path.name}: only {[p.name for p in figures]}"
    m = json.loads((out / "metrics.json").read_text())
    assert m["name"] == json.loads(path.read_text())["name"]
    assert m["analytic"]["steps_completed"] <= STEPS
    expected = 0 if all(c["passed"] for c in m["checks"]) else 1
    assert proc.returncode == expected, [c for c in m["checks"] if not c["passed"]]
    if path.stem.startswith("optimized") or path.stem == "step_length":
        assert m["zero_dynamics"]["fixed_point_exists"], m["zero_dynamics"]
    if path.name == "optimized.json":
        assert proc.returncode == 0, [c for c in m["checks"] if not c["passed"]]
        assert m["mujoco"]["steps_requested"] == STEPS


@pytest.mark.parametrize("path", GAIT_FILES, ids=[p.stem for p in GAIT_FILES])
def test_every_fresh_metrics_json_fits_its_schema(path: Path, example_runs):
    """What a run writes is what hzd_mj/schemas/metrics.schema.json (from the records) says."""
    jsonschema = pytest.importorskip("jsonschema")
    schema = json.loads((ROOT / "hzd_mj" / "schemas" / "metrics.schema.json").read_text())
    _, out = example_runs[path.stem]
    jsonschema.Draft202012Validator(schema).validate(json.loads((out / "metrics.json").read_text()))


def test_seed_phase_guard_run_is_deterministic(tmp_path):
    gait = ROOT / "gaits" / "seed_phase_guard.json"
    results = []
    for k in range(2):
        out = tmp_path / f"run{k}"
        proc = _cli([str(gait), "--out", str(out), "--no-mujoco", "--no-video", "--quiet"], cwd=tmp_path)
        assert proc.returncode in (0, 1), proc.stderr
        assert "Traceback" not in proc.stderr, proc.stderr
        m = json.loads((out / "metrics.json").read_text())
        assert "environment" in m and set(m["stage_wall_time_s"]) >= {"gait design", "analytic walk"}
        m.pop("environment")
        m.pop("stage_wall_time_s")  # wall times: the one part of metrics.json a rerun changes
        results.append(m)
    assert results[0] == results[1]


def _numbers(obj, path=""):
    """Leaves of a metrics.json by path, wall times and the environment aside."""
    if isinstance(obj, dict):
        out = {}
        for k, v in obj.items():
            if k != "environment" and "wall" not in k:
                out.update(_numbers(v, f"{path}.{k}" if path else k))
        return out
    if isinstance(obj, list):
        out = {}
        for i, v in enumerate(obj):
            out.update(_numbers(v, f"{path}[{i}]"))
        return out
    return {path: obj}


@pytest.mark.parametrize("path", GAIT_FILES, ids=[p.stem for p in GAIT_FILES])
def test_metrics_are_bit_identical_to_the_recording(path: Path, example_runs):
    """A refactoring changes no number: every value of metrics.json equals the recorded one to
    the last bit, on the versions it was recorded with (other versions round differently)."""
    recorded_path = RECORDED / f"{path.stem}.metrics.json"
    assert recorded_path.is_file(), f"no recording for {path.name}: run python scripts/record_metrics.py"
    recorded = json.loads(recorded_path.read_text())
    _, out = example_runs[path.stem]
    fresh = json.loads((out / "metrics.json").read_text())
    env_r, env_f = recorded.get("environment", {}), fresh.get("environment", {})
    differ = [f"{k} {env_r.get(k)} (recorded) vs {env_f.get(k)}" for k in VERSIONS if env_r.get(k) != env_f.get(k)]
    if differ:
        pytest.skip("recorded on other versions: " + "; ".join(differ))
    a, b = _numbers(recorded), _numbers(fresh)
    assert a.keys() == b.keys(), sorted(a.keys() ^ b.keys())[:10]
    moved = [(k, a[k], b[k]) for k in a if a[k] != b[k]]
    assert not moved, moved[:10]
