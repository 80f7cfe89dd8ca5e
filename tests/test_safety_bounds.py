"""Bounds that bound work (issue 21): every documented range finishes in bounded time, and what
would not finish is refused before any work with one line naming the field (exit 2), for
``run`` and ``sweep`` alike. Each bound is tested at its edge: the bound itself runs to
completion (or, where running it is the point of the bound, is accepted by the planner), and
just past it is refused. MuJoCo's own warnings never reach MUJOCO_LOG.TXT in the cwd."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hzd_mj import limits
from hzd_mj.errors import SpecError

ROOT = Path(__file__).resolve().parents[1]
RESOLVED = ROOT / "gaits" / "optimized_resolved.json"


def gait(tmp_path: Path, name: str = "bound", **sections) -> Path:
    """The example's explicit gait with a one-step walk, sections updated key by key."""
    raw = json.loads(RESOLVED.read_text())
    raw.pop("render", None)
    raw["name"] = name
    raw["simulation"]["steps"] = 1
    raw["mujoco"]["steps"] = 1
    for key, value in sections.items():
        if isinstance(value, dict) and isinstance(raw.get(key), dict):
            raw[key].update(value)
        else:
            raw[key] = value
    path = tmp_path / f"{name}.json"
    path.write_text(json.dumps(raw))
    return path


def cli(module: str, *args, cwd: Path, timeout: float = 900) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", module, *map(str, args)], cwd=cwd, capture_output=True, text=True,
                          timeout=timeout)


def run(path: Path, tmp_path: Path, *extra) -> subprocess.CompletedProcess:
    return cli("hzd_mj.run", path, "--out", tmp_path / "out", "--no-video", "--quiet", *extra, cwd=tmp_path)


def assert_refused(proc: subprocess.CompletedProcess, field: str, folder: Path | None = None) -> None:
    """Exit 2 with one line on stderr naming ``field``, no traceback, no folder left."""
    assert proc.returncode == 2, (proc.returncode, proc.stdout[-2000:], proc.stderr[-2000:])
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("error: ") and field in lines[0], lines[0]
    assert "Traceback" not in proc.stderr
    if folder is not None:
        assert not folder.exists()


def assert_finished(proc: subprocess.CompletedProcess, tmp_path: Path) -> None:
    """The run completed (0: all checks passed, 1: the biped fell or a check failed) and wrote its folder."""
    assert proc.returncode in (0, 1), (proc.returncode, proc.stderr[-2000:])
    assert (tmp_path / "out" / "metrics.json").is_file()
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


def period_s() -> float:
    from hzd_mj.hzd import zero_dynamics
    from hzd_mj.product.input.gait_file import load_spec, resolve_gait

    spec = load_spec(RESOLVED)
    return zero_dynamics.analyze(resolve_gait(spec.gait, spec.model).gait, spec.model).period_s


# -- the controller's gains against the held control ------------------------------------------

CONTROL_DT = 1e-3
GAIN_EDGES = [  # (key, the largest gain the bound allows at CONTROL_DT, the other gain)
    ("kd", limits.MAX_KD_DT / CONTROL_DT, {"kp": 250.0}),
    ("kp", (limits.MAX_KP_DT / CONTROL_DT) ** 2, {"kd": 25.0}),
]


@pytest.mark.parametrize("key, edge, other", GAIN_EDGES, ids=[g[0] for g in GAIN_EDGES])
def test_gain_just_past_its_bound_is_refused(tmp_path, key, edge, other):
    path = gait(tmp_path, controller={key: edge * 1.01, **other}, mujoco={"control_dt": CONTROL_DT})
    assert_refused(run(path, tmp_path), f"controller.{key}", tmp_path / "out")


@pytest.mark.parametrize("gains", [{"kd": 1e4}, {"kp": 1e6, "kd": 1e4}], ids=["kd1e4", "kp1e6_kd1e4"])
def test_documented_upper_gains_at_the_default_control_dt_are_refused(tmp_path, gains):
    """The probe's hang: MuJoCo reset the diverging walk (time back to 0) and the pinned rung never ended."""
    assert_refused(run(gait(tmp_path, controller=gains), tmp_path), "controller.kd", tmp_path / "out")
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


@pytest.mark.slow
@pytest.mark.parametrize("key, edge, other", GAIN_EDGES, ids=[g[0] for g in GAIN_EDGES])
def test_gain_at_its_bound_runs_to_completion(tmp_path, key, edge, other):
    path = gait(tmp_path, controller={key: edge, **other}, mujoco={"control_dt": CONTROL_DT})
    assert_finished(run(path, tmp_path), tmp_path)


@pytest.mark.slow
def test_documented_upper_gains_at_a_short_enough_control_dt_finish(tmp_path):
    """kp 1e6 and kd 1e4 with control_dt 5e-5 s (kd x T at its bound): the walk may fall, but it ends."""
    path = gait(tmp_path, controller={"kp": 1e6, "kd": 1e4}, mujoco={"control_dt": 5e-5})
    assert_finished(run(path, tmp_path), tmp_path)


def test_diverging_pinned_stance_ends_with_a_reason(tmp_path, monkeypatch):
    """The ladder's pinned rung with gains MuJoCo cannot integrate held (its reset sets time back
    to 0): it ends at the first warning, says why, and writes no MUJOCO_LOG.TXT."""
    from hzd_mj.engine.experiments import ladder
    from hzd_mj.hzd import zero_dynamics
    from hzd_mj.hzd.controller import ControllerParams
    from hzd_mj.product.input.gait_file import load_spec, resolve_gait

    monkeypatch.chdir(tmp_path)
    spec = load_spec(RESOLVED)
    zd = zero_dynamics.analyze(resolve_gait(spec.gait, spec.model).gait, spec.model)
    out = ladder.pinned_stance(zd, ControllerParams(kp=(1e6, 1e6), kd=(25.0, 25.0)), spec.mujoco)
    assert math.isnan(out["stance_time_s"])
    assert "MuJoCo" in out["reason"]
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


@pytest.mark.parametrize("executor", ["serial", "batch"])
def test_diverging_walk_ends_with_a_reason(tmp_path, monkeypatch, executor):
    from hzd_mj.engine.mujoco import mjcf
    from hzd_mj.engine.walk import walker
    from hzd_mj.hzd import zero_dynamics
    from hzd_mj.hzd.controller import ControllerParams
    from hzd_mj.product.input.gait_file import load_spec, resolve_gait

    monkeypatch.chdir(tmp_path)
    spec = load_spec(RESOLVED)
    g = resolve_gait(spec.gait, spec.model).gait
    zd = zero_dynamics.analyze(g, spec.model)
    orb = zero_dynamics.orbit_at(zd, np.array([0.0]))
    model = mjcf.build_model(spec.model, spec.mujoco)
    start = walker.Start(tuple(orb.q[0]), tuple(orb.dq[0]), 3)
    (result,) = walker.run_fleet([model], [spec.mujoco], [start], g, ControllerParams(kp=(1e6, 1e6), kd=(25.0, 25.0)),
                                 spec.model, zd.period_s, executor, 1)
    assert result.fell and result.fall_reason
    assert result.simulated_s < walker.STEP_TIME_FACTOR * zd.period_s * 4
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


def test_sweep_point_with_too_long_a_control_period_is_refused(tmp_path):
    raw = json.loads(RESOLVED.read_text())
    raw["controller"] = {"kp": 250.0, "kd": 400.0}  # kd x T = 0.4 at the gait's 1 ms
    (tmp_path / "g.json").write_text(json.dumps(raw))
    sweep = {"name": "gains", "gait": "g.json", "experiment": {"kind": "walk", "steps": 1},
             "grid": {"control_dt": [1e-3, 2e-3]}}
    (tmp_path / "s.json").write_text(json.dumps(sweep))
    assert_refused(cli("hzd_mj.sweep", "s.json", "--out", tmp_path / "sw", cwd=tmp_path), "point 1 (control_dt=0.002): controller.kd",
                   tmp_path / "sw")


# -- the analytic walk's samples ----------------------------------------------------------------

def sample_edge(sample_dt: float = 1e-5) -> int:
    """Most steps the sample budget allows at ``sample_dt`` (check_budget's estimate)."""
    return math.floor(limits.MAX_ANALYTIC_SAMPLES * sample_dt / min(1.5 * period_s(), 3.0))


@pytest.mark.parametrize("steps", ["edge+1", pytest.param(100, marks=pytest.mark.slow)])
def test_samples_just_past_the_budget_are_refused(tmp_path, steps):
    """(100 steps at 1e-5 s, 7.4e6 samples, was under the old budget and not done after 300 s.)"""
    n = sample_edge() + 1 if steps == "edge+1" else steps
    path = gait(tmp_path, simulation={"steps": n, "sample_dt": 1e-5})
    assert_refused(run(path, tmp_path, "--no-mujoco"), "simulation.sample_dt", tmp_path / "out")


@pytest.mark.slow
def test_samples_at_the_budget_run_to_completion(tmp_path):
    """The worst case the budget allows: a few minutes and under about 2 GB (limits.MAX_ANALYTIC_SAMPLES)."""
    path = gait(tmp_path, simulation={"steps": sample_edge(), "sample_dt": 1e-5})
    assert_finished(run(path, tmp_path, "--no-mujoco"), tmp_path)


# -- a sweep point's MuJoCo work ---------------------------------------------------------------

def walk_sweep(tmp_path: Path, steps: int, timestep: float, **experiment) -> Path:
    sweep = {"name": "work", "gait": str(RESOLVED), "experiment": {"kind": "walk", "steps": steps, **experiment},
             "grid": {"timestep": [2.5e-5, timestep]}}
    path = tmp_path / "work.json"
    path.write_text(json.dumps(sweep))
    return path


def test_sweep_of_unbounded_work_is_refused_before_any_work(tmp_path):
    """1000 footstrikes at 1 us, which run refuses: the sweep refuses the point when it is planned."""
    proc = cli("hzd_mj.sweep", walk_sweep(tmp_path, 1000, 1e-6), "--out", tmp_path / "sw", cwd=tmp_path)
    assert_refused(proc, "point 1 (timestep=1e-06)", tmp_path / "sw")


@pytest.mark.parametrize("past", [False, True], ids=["at", "past"])
def test_sweep_point_work_edge(tmp_path, past):
    """The planner accepts the largest walk one run may take and refuses one footstrike more
    (planning only: walking the edge is the 15 minutes the bound allows)."""
    from hzd_mj.product.input.sweep_file import load_sweep

    h = 1e-6
    steps = math.floor(limits.MAX_PHYSICS_STEPS * h / (1.1 * period_s()))
    path = walk_sweep(tmp_path, steps + past, h)
    if past:
        with pytest.raises(SpecError, match=r"^point 1 \(timestep=1e-06\): .*physics steps"):
            load_sweep(path)
    else:
        assert len(load_sweep(path).points) == 2


def test_sweep_analytic_walks_keep_the_sample_budget(tmp_path):
    raw = json.loads(RESOLVED.read_text())
    raw["simulation"]["sample_dt"] = 1e-5
    (tmp_path / "g.json").write_text(json.dumps(raw))
    sweep = {"name": "samples", "gait": "g.json", "experiment": {"kind": "walk", "steps": sample_edge() + 1, "analytic": True},
             "grid": {"timestep": [2.5e-5]}}
    (tmp_path / "s.json").write_text(json.dumps(sweep))
    assert_refused(cli("hzd_mj.sweep", "s.json", "--out", tmp_path / "sw", cwd=tmp_path), "experiment.analytic", tmp_path / "sw")


# -- gait files: a broken large file, the Bézier degree -------------------------------------------

@pytest.mark.parametrize("body", ['\\"', "a", '\\\\'], ids=["escaped_quotes", "letters", "backslashes"])
def test_large_file_with_an_unterminated_string_is_refused(tmp_path, body):
    """5 MB with a string left open (escaped quotes made the old depth scan quadratic: 80 KB took a minute)."""
    text = '{"name": "x", "description": "' + body * (5_000_000 // len(body))
    path = tmp_path / "broken.json"
    path.write_text(text)
    assert len(text) <= limits.MAX_FILE_BYTES
    import time

    t0 = time.monotonic()
    assert_refused(cli("hzd_mj.run", path, "--out", tmp_path / "out", "--quiet", cwd=tmp_path), "invalid JSON", tmp_path / "out")
    assert time.monotonic() - t0 < 60, "the error path is linear in the file's size (80 KB once took 68 s)"


def elevated(coefficients: list[float], degree: int) -> list[float]:
    """The same Bézier polynomial written at a higher degree (degree elevation, exact)."""
    a = list(coefficients)
    while len(a) - 1 < degree:
        n = len(a)
        a = [a[0], *[(k / n) * a[k - 1] + (1 - k / n) * a[k] for k in range(1, n)], a[-1]]
    return a


def bezier_of_degree(degree: int) -> dict:
    b = json.loads(RESOLVED.read_text())["gait"]["bezier"]
    if degree > 100:  # far past the bound: any coefficients (the file stays small)
        return {"bezier": {**b, "q2": [0.1] * (degree + 1), "q3": [3.0] * (degree + 1)}}
    return {"bezier": {**b, "q2": elevated(b["q2"], degree), "q3": elevated(b["q3"], degree)}}


@pytest.mark.parametrize("degree", [limits.MAX_BEZIER_DEGREE + 1, 1100, 200000])
def test_bezier_degree_past_the_bound_is_refused(tmp_path, degree):
    path = gait(tmp_path, gait=bezier_of_degree(degree))
    assert_refused(run(path, tmp_path, "--no-mujoco"), "gait.bezier.q2", tmp_path / "out")


@pytest.mark.slow
def test_bezier_degree_at_the_bound_walks_the_same_gait(tmp_path):
    """The example gait elevated to the largest degree allowed: the same orbit, walked to the end."""
    path = gait(tmp_path, gait=bezier_of_degree(limits.MAX_BEZIER_DEGREE))
    proc = run(path, tmp_path, "--no-mujoco")
    assert proc.returncode == 0, proc.stderr[-2000:]
    metrics = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert metrics["zero_dynamics"]["period_s"] == pytest.approx(period_s(), rel=1e-9)
    assert metrics["analytic"]["steps_completed"] == 1


STEP_LENGTH = ROOT / "gaits" / "step_length.json"


def step_length_gait(tmp_path: Path, middle: int) -> Path:
    """The shipped step-length gait with ``middle`` free middle coefficients per output (its Bézier
    degree is middle + 3), a one-step walk."""
    raw = json.loads(STEP_LENGTH.read_text())
    raw.pop("render", None)
    body = raw["gait"]["step_length"]
    body["q2_mid"] = [body["q2_mid"][0]] * middle
    body["q3_mid"] = [body["q3_mid"][0]] * middle
    raw.setdefault("simulation", {})["steps"] = 1
    path = tmp_path / "step_length_degree.json"
    path.write_text(json.dumps(raw))
    return path


@pytest.mark.parametrize("middle", [limits.MAX_BEZIER_DEGREE - 2, 1097, 200000], ids=["edge+1", "degree1100", "degree200003"])
def test_step_length_degree_past_the_bound_is_refused(tmp_path, middle):
    """The degree bound holds for every gait form that sets a degree, not only explicit Bézier
    coefficients: the step-length form's middle coefficients made degree 1100 an internal error
    (OverflowError in the zero dynamics, exit 4) and 200003 a run past 200 s."""
    proc = run(step_length_gait(tmp_path, middle), tmp_path, "--no-mujoco")
    assert_refused(proc, "gait.step_length.q2_mid", tmp_path / "out")
    assert f"degree of {middle + 3}" in proc.stderr


@pytest.mark.slow
def test_step_length_degree_at_the_bound_runs_to_completion(tmp_path):
    proc = run(step_length_gait(tmp_path, limits.MAX_BEZIER_DEGREE - 3), tmp_path, "--no-mujoco")
    assert_finished(proc, tmp_path)
    metrics = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert metrics["gait"]["degree"] == limits.MAX_BEZIER_DEGREE
