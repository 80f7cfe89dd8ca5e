"""Tests of the sweep (``hzd_mj.sweep``, ``sweep_spec``, ``experiments``, ``sweep_report``).

Oracles: the impact map (the validation preset reproduces it within 1 % and MuJoCo's default
contact does not: docs/mujoco.md, GUIDE.md), the analytic full-order Poincaré eigenvalue
(the MuJoCo walk's must match it), identity of executors (local batch, serial, Ray) and of
resumed sweeps, and one-line errors for bad sweep files.
"""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest

from hzd_mj import sweep
from hzd_mj.errors import SpecError
from hzd_mj.product.input import sweep_file

ROOT = Path(__file__).resolve().parent.parent
GAIT = str(ROOT / "gaits" / "optimized_resolved.json")
TIMING = {"simulated_s"}  # deterministic; the wall-time columns below are not
WALL = {"wall_share_s", "wall_per_sim_s", "cost_s_per_sim_s"}
TOL = 0.01  # the project's impact tolerance (hzd_mj.tolerances.IMPACT_TOLERANCE)
# the MuJoCo walk's dominant Poincaré eigenvalue against the analytic full-order one
# (measured 0.692 +- 0.005 against 0.6896 with the shipped spans)
TOL_EIG = 0.03


def _write(tmp_path: Path, content: dict, name="s.json") -> Path:
    path = tmp_path / name
    path.write_text(json.dumps(content))
    return path


def _rows(folder: Path) -> list[dict]:
    with open(folder / "results.csv", newline="") as f:
        return list(csv.DictReader(f))


def _strip(rows):
    return [{k: v for k, v in r.items() if k not in WALL} for r in rows]


FOOTSTRIKE = {
    "name": "fs",
    "gait": GAIT,
    "experiment": {"kind": "footstrike", "random_states": 1, "lead_s": 0.05},
    "points": [{"preset": "validation"}, {"preset": "mujoco_default"}],
    "chunk": 1,
}


@pytest.fixture(scope="module")
def footstrike_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("fs")
    path = _write(tmp, FOOTSTRIKE)
    out = tmp / "out"
    code = sweep.main([str(path), "--out", str(out), "--quiet", "--threads", "2"])
    return path, out, code


@pytest.mark.slow
def test_footstrike_sweep_matches_the_impact_map_only_with_the_validation_contact(footstrike_run):
    _, out, code = footstrike_run
    assert code == 0
    rows = _rows(out)
    assert [r["point_id"] for r in rows] == ["0", "1"]
    val, default = rows
    assert val["status"] == "ok" and default["status"] == "ok"
    assert float(val["velocity_error"]) < TOL
    assert float(val["random_velocity_error_max"]) < 2 * TOL
    assert float(default["velocity_error"]) > 3 * TOL  # MuJoCo's default contact: ~10 % (GUIDE.md)
    assert float(default["restitution"]) > 0.05 > float(val["restitution"])
    assert val["timestep_s"] == "2.5e-05" and default["timestep_s"] == "0.002"
    for name in ("report.html", "report.md", "sweep.json", "cost_vs_accuracy.png"):
        assert (out / name).is_file(), name
    html = (out / "report.html").read_text()
    assert "cheapest setting within 1 %" in html and "data:image/png;base64" in html


@pytest.mark.slow
def test_serial_executor_gives_the_same_rows(footstrike_run, tmp_path):
    path, out, _ = footstrike_run
    out2 = tmp_path / "serial"
    assert sweep.main([str(path), "--out", str(out2), "--quiet", "--executor", "serial"]) == 0
    assert _strip(_rows(out2)) == _strip(_rows(out))


@pytest.mark.slow
def test_interrupted_sweep_resumes_without_recomputing(footstrike_run, tmp_path):
    path, out, _ = footstrike_run
    out2 = tmp_path / "resume"
    assert sweep.main([str(path), "--out", str(out2), "--quiet", "--limit", "1"]) == 0
    first = _rows(out2)
    assert len(first) == 1 and not (out2 / "report.html").exists()
    # a torn write (the process killed mid-line) loses at most that line
    with open(out2 / "results.csv", "a") as f:
        f.write('1,"{""preset"": ""mujoco_default""}",mujoco_default,0.0')
    assert sweep.main([str(path), "--out", str(out2), "--quiet"]) == 0
    rows = _rows(out2)
    assert rows[0] == first[0]  # not recomputed: even its wall-time columns are the same text
    assert _strip(rows) == _strip(_rows(out))
    assert (out2 / "report.html").is_file()


@pytest.mark.slow
def test_a_folder_of_another_sweep_is_refused(footstrike_run, tmp_path, capsys):
    _, out, _ = footstrike_run
    other = _write(tmp_path, {**FOOTSTRIKE, "points": [{"preset": "validation"}]}, "other.json")
    before = (out / "results.csv").read_text()
    assert sweep.main([str(other), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: --out") and "different sweep" in err and len(err.strip().splitlines()) == 1
    assert (out / "results.csv").read_text() == before


@pytest.mark.slow
def test_ray_executor_gives_the_same_rows(footstrike_run, tmp_path):
    pytest.importorskip("ray")
    path, out, _ = footstrike_run
    out2 = tmp_path / "ray"
    # a local Ray cluster (2 CPUs), one task per chunk of one point
    assert sweep.main([str(path), "--out", str(out2), "--quiet", "--executor", "ray", "--threads", "2"]) == 0
    assert _strip(_rows(out2)) == _strip(_rows(out))


@pytest.mark.slow
def test_two_ray_drivers_resuming_one_sweep_at_once_keep_its_store_consistent(footstrike_run, tmp_path):
    """Two drivers resume the same interrupted sweep on Ray at the same moment: the second is
    refused in one line (the folder's lock), the first finishes every point, once each."""
    pytest.importorskip("ray")
    import subprocess
    import sys

    path, out, _ = footstrike_run
    folder = tmp_path / "resume"
    cmd = [sys.executable, "-m", "hzd_mj.sweep", str(path), "--out", str(folder), "--executor", "ray", "--threads", "2"]
    assert subprocess.run(cmd + ["--limit", "1", "--quiet"], capture_output=True, text=True, timeout=600).returncode == 0
    first = subprocess.Popen(cmd, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True)
    try:
        line = first.stderr.readline()
        assert line.startswith("resuming:"), line  # the first driver holds the folder from here on
        second = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
        assert second.returncode == 2, second.stderr
        assert second.stderr.count("\n") == 1 and "another hzd_mj sweep is working in this folder" in second.stderr
        first.stderr.read()
        assert first.wait(timeout=600) == 0
    finally:
        if first.poll() is None:
            first.kill()
    rows = _rows(folder)
    ids = [int(r["point_id"]) for r in rows]
    assert sorted(ids) == sorted(set(ids)) and len(ids) == len(_rows(out))
    assert _strip(rows) == _strip(_rows(out))


@pytest.mark.slow
def test_poincare_of_the_mujoco_walk_matches_the_analytic_eigenvalue(tmp_path):
    content = {
        "name": "pc",
        "gait": GAIT,
        "experiment": {"kind": "poincare", "steps": 4, "eps": [0.05, 0.1], "samples": 4, "iterations": 0},
        "points": [{"preset": "validation"}],
    }
    out = tmp_path / "out"
    assert sweep.main([str(_write(tmp_path, content)), "--out", str(out), "--quiet"]) == 0
    (row,) = _rows(out)
    assert row["status"] == "ok", row["failure"]
    assert abs(float(row["eig1_abs"]) - float(row["analytic_eig1_abs"])) < TOL_EIG
    assert float(row["analytic_eig1_abs"]) == pytest.approx(0.6896, abs=1e-3)
    assert all(float(row[f"eig{i}_abs"]) < 0.1 for i in range(2, 6))  # the fast modes
    assert (out / "eigenvalues.png").is_file()


@pytest.mark.slow
def test_walk_sweep_with_analytic_survival(tmp_path):
    content = {
        "name": "wk",
        "gait": GAIT,
        "experiment": {"kind": "walk", "steps": 2, "analytic": True},
        "grid": {"start_dq_scale": [1.0, 0.5], "push_force": [0.0, 400.0]},
        "chunk": 4,
    }
    out = tmp_path / "out"
    assert sweep.main([str(_write(tmp_path, content)), "--out", str(out), "--quiet"]) == 0
    rows = _rows(out)
    nominal = next(r for r in _rows(out) if json.loads(r["key"]) == {"start_dq_scale": 1.0, "push_force": 0.0})
    assert nominal["walked"] == "true" and nominal["analytic_walked"] == "true"
    assert float(nominal["worst_velocity_error"]) < TOL
    assert float(nominal["steady_penetration_m"]) > 0
    # the soft ground gives back a little of the impact's loss during the stance (docs/validation.md
    # section 3: 1.9 % of the impact map's loss at the validation contact), never more than the loss
    assert 0.0 < float(nominal["contact_work_fraction"]) < 0.05
    # MuJoCo omits (dJ/dt)v for contacts: on the pivoting leg it exceeds R f (section 3)
    assert float(nominal["stance_pivot_mps2"]) > float(nominal["stance_regularization_mps2"]) > 0
    shoved = next(r for r in _rows(out) if json.loads(r["key"]) == {"start_dq_scale": 1.0, "push_force": 400.0})
    assert shoved["walked"] == "false" and shoved["analytic_walked"] == "false"  # 400 N for 0.1 s: 40 N s on a 35 kg robot
    assert (out / "survival.png").is_file()
    assert len(rows) == 4


@pytest.mark.parametrize(
    "content, message",
    [
        ({"grid": {"timeconstant": [0.001]}}, "grid.timeconstant: unknown key; did you mean 'timeconst'?"),
        ({"grid": {"timeconst": [-1]}}, "grid.timeconst[0]: must be positive"),
        ({"grid": {"integrator": ["rk4"]}}, "grid.integrator[0]: must be one of Euler, implicit, implicitfast, RK4"),
        ({"points": [{"timeconst": 0.001, "stiffness": 1e5}]}, "give solref as timeconst/dampratio or as stiffness/damping"),
        ({"points": [{"stiffness": 1e5}]}, "give both stiffness and damping"),
        ({"experiment": {"kind": "footstrike"}, "points": [{"push_force": 10.0}]}, "start perturbations and pushes apply to walk"),
        ({"experiment": {"kind": "crawl"}}, "experiment.kind: must be one of footstrike, walk, poincare"),
        ({"gait": "nope.json"}, "gait: "),
        ({"points": [{"push_phase": 0.3}]}, "push_phase and push_duration need push_force"),
        ({"points": [{"timestep": 0.001, "control_dt": 0.0015}]}, "mujoco.control_dt: must be a whole number of timesteps"),
    ],
)
def test_bad_sweep_files_give_one_line_errors(tmp_path, content, message):
    raw = {"name": "bad", "gait": GAIT, "experiment": {"kind": "walk"}, **content}
    path = _write(tmp_path, raw)
    with pytest.raises(SpecError) as err:
        sweep_file.load_sweep(path)
    assert message in str(err.value)
    assert "\n" not in str(err.value)


def test_control_period_follows_a_coarse_timestep(tmp_path):
    raw = {"name": "cdt", "gait": GAIT, "experiment": {"kind": "walk"}, "grid": {"timestep": [2.5e-5, 0.002, 0.0015]}}
    spec = sweep_file.load_sweep(_write(tmp_path, raw))
    assert [p.settings.control_dt for p in spec.points] == [pytest.approx(1e-3), pytest.approx(0.002), pytest.approx(0.0015)]


@pytest.mark.slow
def test_cli_bad_input_is_one_line_and_writes_nothing(tmp_path):
    path = _write(tmp_path, {"name": "bad", "gait": GAIT, "experiment": {"kind": "walk"}, "grid": {"friction": "high"}})
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "hzd_mj.sweep", str(path), "--out", str(out)], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 2
    assert r.stderr.strip() == "error: grid.friction: expected a non-empty list of values"
    assert not out.exists()


def test_shipped_sweep_files_are_valid():
    files = sorted((ROOT / "sweeps").glob("*.json"))
    assert files, "sweeps/ ships the sweep files docs/validation.md is written from"
    for f in files:
        spec = sweep_file.load_sweep(f)
        assert spec.points, f


@pytest.mark.slow
def test_ctrl_c_keeps_the_finished_points_and_the_rerun_completes(tmp_path):
    """SIGINT after the first chunk is written: exit 130, one line, results.csv intact; the
    same command then finishes the sweep without recomputing that chunk."""
    import signal
    import time

    content = {**FOOTSTRIKE, "name": "ctrlc", "experiment": {"kind": "footstrike", "random_states": 0, "lead_s": 0.3},
               "points": [{"dampratio": d} for d in (5.0, 10.0, 20.0, 40.0)]}
    path = _write(tmp_path, content)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "hzd_mj.sweep", str(path), "--out", str(out), "--threads", "1"]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 180
    while not (out / "results.csv").exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    done = _rows(out)
    if proc.returncode == 0:  # the sweep finished before the signal arrived: nothing to resume
        assert len(done) == 4
        return
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "rerun the same command" in err
    assert 1 <= len(done) < 4
    again = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr
    assert f"resuming: {len(done)} of 4 points" in again.stderr
    rows = _rows(out)
    assert [r["point_id"] for r in rows] == ["0", "1", "2", "3"]
    assert rows[: len(done)] == done


@pytest.mark.slow
def test_ablation_sweep_walks_the_ladder_at_every_point(tmp_path):
    """The ``ablation`` experiment: one ladder per point (10 walks), its effects as columns, the
    sweep report's figure; four footstrikes a walk, so not converged, and the report says so."""
    content = {"name": "abl", "gait": GAIT, "experiment": {"kind": "ablation", "steps": 4}, "points": [{"dampratio": 10}]}
    out = tmp_path / "out"
    assert sweep.main([str(_write(tmp_path, content)), "--out", str(out), "--quiet"]) == 0
    (row,) = _rows(out)
    assert row["status"] == "ok" and row["ablation_walks"] == "10"
    for name in ("control_every_step", "small_foot", "fine_timestep", "law_through_footstrike"):
        assert abs(float(row[f"{name}_effect"])) < 0.02, name  # each well under the soft footstrike's few points
    assert float(row["base_gap"]) < -0.01 and row["all_converged"] == "false"
    assert (out / "ablation_effects.png").is_file()
    assert "ablation walks converged" in (out / "report.md").read_text()
