"""Gait-file validation and the command line: every bad input is one line, exit code 2, no folder."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hzd_mj.errors import SpecError
from hzd_mj.product.input.gait_file import SEED_F, load_spec, parse_spec, resolve_gait
from hzd_mj.product.run import pipeline

ROOT = Path(__file__).resolve().parents[1]
SEED = {"gait": {"seed_f": list(SEED_F)}}


BAD_SPECS = [
    ({"gait": {"seed_f": [1, 2]}}, "gait.seed_f"),
    ({"gait": {"bezer": {}}}, "gait.bezer"),
    ({**SEED, "simulatoin": {}}, "simulatoin"),
    ({**SEED, "model": {"Mt": -1}}, "model.Mt"),
    ({**SEED, "model": {"r": "one"}}, "model.r"),
    ({**SEED, "model": {"l": float("nan")}}, "model.l"),
    ({**SEED, "model": {"g": float("inf")}}, "model.g"),
    ({"gait": {"bezier": {"theta_plus": 0.2, "theta_minus": 0.2, "q2": [1, 2, 3, 4], "q3": [1, 2, 3, 4]}}}, "gait.bezier.theta_minus"),
    ({"gait": {"bezier": {"theta_plus": 0.2, "theta_minus": -0.2, "q2": [1, 2, 3], "q3": [1, 2, 3]}}}, "gait.bezier.q2"),
    ({"gait": {"bezier": {"theta_plus": 0.2, "theta_minus": -0.2, "q2": [1, 2, 3, 4], "q3": [1, 2, 3]}}}, "gait.bezier.q3"),
    ({"gait": {"optimize": {"from": {"optimize": {}}}}}, "gait.optimize.from.optimize"),
    ({"gait": {"optimize": {"from": SEED["gait"], "mu": -1}}}, "gait.optimize.mu"),
    ({**SEED, "simulation": {"guard": "foot"}}, "simulation.guard"),
    ({**SEED, "simulation": {"steps": 0}}, "simulation.steps"),
    ({**SEED, "simulation": {"steps": 2.5}}, "simulation.steps"),
    ({**SEED, "simulation": {"start": {"dq1_minus": 0}}}, "simulation.start.dq1_minus"),
    ({**SEED, "simulation": {"start": "somewhere"}}, "simulation.start"),
    ({**SEED, "controller": {"kp": [1, 2, 3]}}, "controller.kp"),
    ({**SEED, "controller": {"kd": -1}}, "controller.kd"),
    ({**SEED, "name": "../escape"}, "name"),
    ({"model": {}}, "gait"),
    ([1, 2], "gait file"),
    ({"gait": {"step_length": {"step_length": 3.0, "q3_minus": 3.5, "dq1_minus": -1, "q2_mid": [0.1], "q3_mid": [3.0]}}}, "gait.step_length.step_length"),
]
"""The bad-input catalog of the gait-file parser: (file content, the field its one-line error names)."""


@pytest.mark.parametrize("raw, field", BAD_SPECS)
def test_bad_spec_names_field(raw, field):
    with pytest.raises(SpecError) as err:
        spec = parse_spec(raw)
        resolve_gait(spec.gait, spec.model)
    message = str(err.value)
    assert message.startswith(field + ":"), message
    assert "\n" not in message


THEORY_ERRORS = [
    ({**SEED, "model": {"Mh": 1e308}}, "Mh", "model.Mh: 1e+308 is outside the supported range [0.001, 10000] (a hip mass between 1 g and 10 t)"),
    ({**SEED, "controller": {"kp": 1e308}}, "kp",
     "controller.kp: 1e+308 is outside the supported range [0, 1e+06] (a proportional gain up to 1e6 1/s^2)"),
    ({**SEED, "simulation": {"steps": 10**9}}, "steps", "simulation.steps: 1e+09 is outside the supported range [1, 1000] (at most 1000 steps)"),
    ({**SEED, "simulation": {"start": {"dq1_minus": -1e308}}}, "start.dq1_minus",
     "simulation.start.dq1_minus: -1e+308 is outside the supported range [-100, 100] (a joint rate within +-100 rad/s)"),
    ({"gait": {"optimize": {"from": SEED["gait"], "min_momentum_ratio": 1.5}}}, "min_momentum_ratio",
     "gait.optimize.min_momentum_ratio: must be in [0, 1), got 1.5"),
    ({"gait": {"step_length": {"step_length": 3.0, "q3_minus": 3.5, "dq1_minus": -1, "q2_mid": [0.1], "q3_mid": [3.0]}}},
     "step_length.step_length", "gait.step_length.step_length: must be between 0 and 2 r = 2 m, got 3.0"),
]
"""Errors the model and theory objects raise (``ParameterError``, naming their own parameter), as
the gait-file parser re-raises them: at the field's path in the file, the same text as ever."""


@pytest.mark.parametrize("raw, parameter, message", THEORY_ERRORS)
def test_theory_errors_are_named_at_their_gait_file_path(raw, parameter, message):
    with pytest.raises(SpecError) as err:
        spec = parse_spec(raw)
        resolve_gait(spec.gait, spec.model)
    assert str(err.value) == message
    assert type(err.value) is SpecError  # final: no ParameterError left to be renamed again
    assert message.split(": ", 1)[0].endswith("." + parameter)  # the file's section, then the theory's own name


def test_parameter_error_names_its_parameter_and_pickles():
    import pickle

    from hzd_mj.errors import ParameterError

    err = ParameterError("steps", "must be a positive integer, got 0")
    assert isinstance(err, SpecError) and str(err) == "steps: must be a positive integer, got 0"
    assert str(err.at("simulation")) == "simulation.steps: must be a positive integer, got 0"
    whole = ParameterError("", "the step has no length")
    assert str(whole) == "the step has no length" and str(whole.at("gait")) == "gait: the step has no length"
    back = pickle.loads(pickle.dumps(err))
    assert (type(back), back.parameter, back.reason, str(back)) == (ParameterError, err.parameter, err.reason, str(err))


def test_unknown_key_suggests_nearest():
    with pytest.raises(SpecError, match="did you mean 'simulation'"):
        parse_spec({**SEED, "simulatoin": {}})


def test_defaults():
    spec = parse_spec(SEED, default_name="x")
    assert spec.name == "x"
    assert spec.controller.kp == (250.0, 250.0) and spec.controller.kd == (25.0, 25.0)
    assert spec.simulation.steps == 10 and spec.simulation.guard == "foot_height" and spec.simulation.start == "fixed_point"


def test_invalid_json_reports_line_and_column(tmp_path):
    path = tmp_path / "bad.json"
    path.write_text('{\n  "gait": {"seed_f": [1, 2,]}\n}\n')
    with pytest.raises(SpecError, match=r"line 2, column \d+"):
        load_spec(path)


def test_missing_file():
    with pytest.raises(SpecError, match="no such gait file"):
        load_spec("/nonexistent/gait.json")


def _cli(*args, cwd=ROOT):
    return subprocess.run([sys.executable, "-m", "hzd_mj.run", *map(str, args)], cwd=cwd, capture_output=True, text=True, timeout=300)


@pytest.mark.slow
def test_cli_bad_inputs_exit_2_without_folder(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({**SEED, "simulation": {"guard": "nope"}}))
    out = tmp_path / "out"
    for args in ([bad, "--out", out], [tmp_path / "missing.json", "--out", out], [bad, "--steps", "0", "--out", out]):
        proc = _cli(*args)
        assert proc.returncode == 2, proc.stderr
        assert proc.stderr.strip().count("\n") == 0 and proc.stderr.startswith("error: ")
        assert "Traceback" not in proc.stderr
        assert not out.exists()
    assert [p.name for p in tmp_path.iterdir()] == ["bad.json"]  # no temporary folder left behind


@pytest.mark.slow
def test_cli_no_fixed_point_is_bad_input(tmp_path):
    gait = tmp_path / "nofp.json"
    # the seed's vector with its end point on the ground has no zero-dynamics orbit (K too large)
    f = list(SEED_F)
    f[4] = -2 * f[0]
    gait.write_text(json.dumps({"gait": {"seed_f": f}}))
    proc = _cli(gait, "--out", tmp_path / "o", "--no-mujoco", "--no-video")
    assert proc.returncode == 2, proc.stderr
    assert "no periodic orbit" in proc.stderr and not (tmp_path / "o").exists()


@pytest.mark.slow
def test_cli_refuses_existing_folder(tmp_path):
    out = tmp_path / "exists"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    proc = _cli(ROOT / "gaits" / "seed_phase_guard.json", "--out", out, "--no-mujoco", "--no-video")
    assert proc.returncode == 2 and "--force" in proc.stderr
    assert (out / "keep.txt").read_text() == "mine"


@pytest.mark.slow
def test_run_seed_phase_guard_end_to_end(tmp_path):
    """The seed example: runs, records the sinking in metrics.json, is deterministic."""
    out = tmp_path / "seed"
    proc = _cli(ROOT / "gaits" / "seed_phase_guard.json", "--out", out, "--steps", "3", "--no-mujoco", "--no-video", "--quiet")
    assert proc.returncode == 1, proc.stderr  # completes, but the 'physical gait' check fails
    m = json.loads((out / "metrics.json").read_text())
    drops = m["analytic"]["stance_foot_drop_per_step_m"]
    assert len(drops) == 3 and np.allclose(drops, 0.03505, atol=5e-5)
    assert m["zero_dynamics"]["fixed_point_exists"] and m["zero_dynamics"]["min_normal_force_N"] < 0
    failed = {c["name"] for c in m["checks"] if not c["passed"]}
    # the seed's orbit pulls on the ground, sinks 35 mm per step and puts the swing foot under the
    # ground after mid-stance: three FAIL verdicts, three failed checks
    assert failed == {"physical gait (contact, impulse, lift-off, foot on ground at s = 1)", "Sinking per step (analytic)", "Swing-foot clearance"}
    for name in ("gait.json", "gait_resolved.json", "trajectory_analytic.npz", "zero_dynamics_limit_cycle.png", "phase_portrait_q1.png", "joints_and_torques.png"):
        assert (out / name).is_file(), name
    traj = np.load(out / "trajectory_analytic.npz")
    assert traj["q"].shape == (len(traj["t"]), 3) and np.all(np.diff(traj["t"]) >= 0)
    same_time = np.flatnonzero(np.diff(traj["t"]) == 0)  # an impact: pre- and post-impact samples
    assert np.array_equal(same_time, np.flatnonzero(np.diff(traj["step_index"])))
    # determinism, and the resolved gait file runs on its own and gives the same metrics
    out2 = tmp_path / "resolved"
    proc2 = _cli(out / "gait_resolved.json", "--out", out2, "--steps", "3", "--quiet")
    assert proc2.returncode == 1, proc2.stderr
    m2 = json.loads((out2 / "metrics.json").read_text())
    assert m2["analytic"] == m["analytic"] and m2["zero_dynamics"] == m["zero_dynamics"]


@pytest.mark.slow
def test_run_function_optimized_walks(tmp_path):
    spec = load_spec(ROOT / "gaits" / "optimized.json")
    outcome = pipeline.run(spec, tmp_path, pipeline.Options(steps=3, mujoco=False, video=False))
    m = outcome.metrics
    assert outcome.exit_code == 0, [c for c in m["checks"] if not c["passed"]]
    assert m["analytic"]["steps_completed"] == 3 and not m["analytic"]["fell"]
    assert m["zero_dynamics"]["physical"]
    eig = m["analytic"]["poincare_eigenvalues"]
    assert eig[0] == pytest.approx(m["zero_dynamics"]["poincare_eigenvalue"], rel=1e-4)
    assert max(eig[1:]) < 1e-2
    assert json.loads((tmp_path / "gait_optimized.json").read_text())["gait"]["bezier"]["q2"]


@pytest.mark.slow
def test_interrupted_run_leaves_no_folder(tmp_path):
    """Ctrl-C in the middle of a run: exit 130, no run folder, no temporary folder, and not the
    runs/ parent the run created either."""
    import signal
    import time

    out = tmp_path / "runs" / "interrupted"
    proc = subprocess.Popen(
        [sys.executable, "-m", "hzd_mj.run", str(ROOT / "gaits" / "optimized.json"), "--out", str(out), "--no-video"],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    deadline = time.monotonic() + 120
    while not any(out.parent.glob(".interrupted.*")) and time.monotonic() < deadline:
        time.sleep(0.1)  # wait until the temporary folder exists: the run is under way
    time.sleep(2.0)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err
    assert not out.exists()
    assert not out.parent.exists(), "the runs/ parent the run made is removed too"
