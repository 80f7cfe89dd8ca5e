"""Choosing the engine of the physical walk: the gait file's ``engine`` section and ``--engine``,
the sweep's ``engine`` axis, and the walk loop on another engine (``engine_stepper``).

The stepper is checked where an independent answer exists without Drake or DART: MuJoCo itself
behind the ``ContactSim`` interface (``MujocoSim``, its own MjData stepped by mj_step) walked by
the same walk loop must give MuJoCo's own walk (the fleet's MjData, the contact sensors, MuJoCo's
energies) to round-off. The runs on Drake and DART are tests/test_engines.py's (their extras).
"""

from __future__ import annotations

import copy
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hzd_mj.engine import api
from hzd_mj.engine.walk import walker
from hzd_mj.engine.contact.contact_sim import MujocoSim
from hzd_mj.engine.settings import PRESETS, DartSettings, DrakeSettings, MujocoSettings
from hzd_mj.errors import SpecError
from hzd_mj.product.input import gait_file
from hzd_mj.product.input.sweep_file import parse_sweep
from hzd_mj.product.report import reader, report
from hzd_mj.product.report.verdicts import verdicts
from hzd_mj.records.metrics import Metrics

ROOT = Path(__file__).resolve().parents[1]
RECORDED = ROOT / "tests" / "recorded"


def _engine(section: dict, mujoco: MujocoSettings | None = None):
    return gait_file.parse_engine(section, mujoco or MujocoSettings())


def test_the_engine_section_builds_each_engines_settings_with_the_runs_friction_and_foot():
    mj = MujocoSettings(friction=0.7, foot_radius=0.003)
    assert _engine({"name": "mujoco"}, mj) is None
    drake = _engine({"name": "drake", "stiffness": 1e8, "solver": "tamsi"}, mj)
    assert drake == DrakeSettings(stiffness=1e8, solver="tamsi", friction=0.7, foot_radius=0.003)
    dart = _engine({"name": "dart", "timestep": 5e-5, "restitution": 0.2, "friction": 0.5}, mj)
    assert dart == DartSettings(timestep=5e-5, restitution=0.2, friction=0.5, foot_radius=0.003)


@pytest.mark.parametrize("section, message", [
    ({"timestep": 1e-4}, "engine.name: missing; one of mujoco, drake, dart"),
    ({"name": "drak"}, "engine.name: must be one of mujoco, drake, dart, got 'drak' (did you mean 'drake'?)"),
    ({"name": "drake", "restitution": 0.0}, "engine.restitution: a setting of dart, not of drake"),
    ({"name": "mujoco", "timestep": 1e-4}, "engine.timestep: a setting of drake and dart, not of mujoco (MuJoCo's are the mujoco section's)"),
    ({"name": "dart", "timestep": 3e-4}, "engine.timestep: the control period (mujoco.control_dt = 0.001 s) must be a whole number"),
    ({"name": "drake", "stiffness": -1}, "engine.stiffness: must be positive"),
    ({"name": "dart", "restitution": 2}, "engine.restitution: must be a number from 0 to 1"),
    ({"name": "dart", "split_impulse": 1}, "engine.split_impulse: expected true or false"),
    ({"name": "drake", "solver": "pgs"}, "engine.solver: must be one of sap, tamsi"),
    ([], "engine: expected a JSON object"),
])
def test_a_bad_engine_section_is_one_line_naming_the_field(section, message):
    with pytest.raises(SpecError) as err:
        _engine(section)
    assert str(err.value).startswith(message), str(err.value)
    assert "\n" not in str(err.value)


def test_engine_override_keeps_the_files_own_settings_for_the_same_engine():
    raw = json.loads((ROOT / "gaits" / "optimized.json").read_text())
    raw["engine"] = {"name": "dart", "timestep": 5e-5}
    spec = gait_file.parse_spec(raw)
    assert spec.engine_name == "dart" and spec.engine.timestep == 5e-5
    assert gait_file.engine_override(spec, "dart").engine.timestep == 5e-5  # the file's, not the default
    assert gait_file.engine_override(spec, "drake").engine == DrakeSettings(friction=spec.mujoco.friction)
    assert gait_file.engine_override(spec, "mujoco").engine is None


def _run(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "hzd_mj.run", *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("engine", ["drake", "dart"])
def test_a_run_on_a_missing_engine_is_one_line_with_its_install_command(engine, tmp_path):
    if api.engine_problem(engine) is None:
        pytest.skip(f"{engine} is installed here")
    r = _run(str(ROOT / "gaits" / "optimized.json"), "--engine", engine, "--out", str(tmp_path / "out"), cwd=tmp_path)
    assert r.returncode == 3, r.stderr
    lines = [line for line in r.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and f"pip install -e '.[{engine}]'" in lines[0], r.stderr
    assert not (tmp_path / "out").exists()  # refused before any work


def test_the_ablation_ladder_is_refused_on_another_engine(tmp_path):
    r = _run(str(ROOT / "gaits" / "optimized.json"), "--engine", "dart", "--ablation", "--out", str(tmp_path / "out"), cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    assert "--ablation: the ablation ladder walks MuJoCo without each of its ingredients" in r.stderr
    assert not (tmp_path / "out").exists()


def test_the_walk_loop_on_mujoco_behind_the_one_step_interface_is_mujocos_own_walk(optimized_zd):
    """MuJoCo's walk through ``engine_stepper`` (MujocoSim: its own MjData, forces from
    mj_contactForce, energies recomputed from the bookkeeping model) against the fleet's serial
    path (the contact sensors and mjData.energy): the same footstrikes at the same physics steps
    and the same comparison, to round-off. The two step the same model from the same states, so
    only the stepper's bookkeeping can differ."""
    zd, spec = optimized_zd
    settings = PRESETS["validation"]
    model = api.build_model(spec.model, settings)
    from hzd_mj.hzd import zero_dynamics

    orb = zero_dynamics.orbit_at(zd, np.array([0.0]))
    args = (zd.gait, spec.controller, spec.model, settings, orb.q[0], orb.dq[0], 3, zd.period_s)
    own = walker.walk(copy.copy(model), *args)
    through = walker.walk(copy.copy(model), *args, engine=MujocoSim(spec.model, settings))
    assert own.steps_completed == through.steps_completed == 3
    assert own.physics_steps == through.physics_steps
    for a, b in zip(own.strikes, through.strikes):
        assert a.t_contact == pytest.approx(b.t_contact, abs=1e-3 * settings.timestep)  # the same physics step (the times are summed apart)
        np.testing.assert_allclose(b.qvel_pre, a.qvel_pre, rtol=0, atol=1e-9)
        fa, fb = a.fine.arrays(), b.fine.arrays()
        np.testing.assert_allclose(fb["force"], fa["force"], rtol=0, atol=1e-6 * np.max(np.abs(fa["force"])))  # [N]
        np.testing.assert_allclose(fb["energy"], fa["energy"], rtol=1e-9, atol=1e-9)  # [J]
    ca = api.compare_walk(own, zd, spec.controller, settings, model).as_dict()
    cb = api.compare_walk(through, zd, spec.controller, settings, model).as_dict()
    for i, j in zip(ca["impacts"], cb["impacts"]):
        assert j["velocity_error"] == pytest.approx(i["velocity_error"], rel=1e-6)
        assert j["impact_duration_s"] == pytest.approx(i["impact_duration_s"], abs=1e-3 * settings.timestep)
        np.testing.assert_allclose(j["impulse_new_foot_Ns"], i["impulse_new_foot_Ns"], rtol=1e-6)


@pytest.fixture(scope="module")
def optimized_zd():
    from hzd_mj.hzd import zero_dynamics

    spec = gait_file.load_spec(ROOT / "gaits" / "optimized.json")
    return zero_dynamics.analyze(gait_file.resolve_gait(spec.gait, spec.model).gait, spec.model), spec


BUDGET = {  # the shape engine.experiments.budget.gait_budget writes for a converged walk (DART's, 100 us, optimized gait)
    "available": True, "converged": True, "steps_to_converge": 4, "convergence_rate": 0.585, "convergence_rate_uncertainty": 0.1,
    "convergence_rate_assumed": None, "footstrikes": 20, "footstrikes_needed": 8,
    "period_gap_measured": -0.00783, "period_gap_measured_uncertainty": 0.00016, "period_gap_predicted": -0.0081,
    "closure": 0.00028, "converged_period_s": 0.7333, "converged_period_uncertainty_s": 1.2e-4,
    "speed_gap_measured": 0.0084, "transient_median_period_gap": -0.0071,
    "contributions": {"impact_transient": -0.0070, "impact_ratio": -0.0052, "stance_contact": 0.0055,
                      "control_sampling": -0.0014, "residual": 0.00028},
}


def _as_engine_run(name: str, version: str) -> dict:
    """A recorded MuJoCo run's metrics re-filed as another engine's (the section under the
    engine's name, its record beside it, a converged walk's budget): what a run on that engine
    writes."""
    m = json.loads((RECORDED / "optimized.metrics.json").read_text())
    section = m.pop("mujoco")
    section["gait_budget"] = BUDGET
    for key in ("preset", "preset_label", "settings_warning"):
        section.pop(key, None)
    m.update({"engine": {"name": name, "version": version, "settings": {"timestep": 1e-4}}, "mujoco": None, name: section})
    return m


def test_the_verdicts_and_the_report_name_the_engine_that_walked(tmp_path):
    m = _as_engine_run("dart", "dartpy 6.20.0")
    rec = Metrics.from_dict(m)
    assert reader.engine_of(rec) == "dart" and reader.walk_section(rec) is rec.engine_walk
    assert reader.walk_section(rec).as_dict() == m["dart"]
    labels = [v.label for v in verdicts(Metrics.from_dict(m))]
    assert "DART walk" in labels and "DART vs ideal impact" in labels and "DART's limit cycle vs the HZD orbit" in labels
    assert not any("MuJoCo" in label for label in labels)
    walk = next(v for v in verdicts(Metrics.from_dict(m)) if v.label == "DART walk")
    n = m["dart"]["steps_completed"]
    assert walk.text.startswith(f"walks {n} of {n} footstrikes on dartpy 6.20.0 (timestep 0.0001 s)")
    budget = next(v for v in verdicts(Metrics.from_dict(m)) if v.label == "DART's limit cycle vs the HZD orbit")
    assert budget.status == "ok" and "footstrike head start -0.70" in budget.text
    assert "soft" not in budget.text  # a rigid contact's footstrike is not soft
    folder = tmp_path / "run"
    folder.mkdir()
    (folder / "metrics.json").write_text(json.dumps(m))
    report.write_report(folder)
    text = (folder / "report.md").read_text()
    assert "physical walk on dartpy 6.20.0" in text and "### DART summary" in text and "### DART footstrikes" in text


def test_a_folder_from_before_other_engines_is_mujocos():
    m = json.loads((RECORDED / "optimized.metrics.json").read_text())
    assert "engine" not in m
    rec = Metrics.from_dict(m)
    assert reader.engine_of(rec) == "mujoco" and reader.walk_section(rec) is rec.mujoco and rec.mujoco.as_dict() == m["mujoco"]
    assert "MuJoCo walk" in [v.label for v in verdicts(Metrics.from_dict(m))]


def _sweep(points: list[dict], kind: str = "walk") -> dict:
    return {"name": "t", "gait": str(ROOT / "gaits" / "optimized_resolved.json"), "experiment": {"kind": kind, "steps": 2},
            "points": points}


def test_the_sweeps_engine_axis_gives_each_point_its_engine_and_bookkeeping_settings():
    spec = parse_sweep(_sweep([{"engine": "mujoco"}, {"engine": "drake", "drake_stiffness": 1e8},
                               {"engine": "dart", "timestep": 5e-5, "dart_restitution": 0.1}]), ROOT / "sweeps" / "t.json")
    mj, drake, dart = spec.points
    assert mj.engine is None
    assert drake.engine == DrakeSettings(stiffness=1e8) and drake.settings.timestep == drake.engine.timestep
    assert dart.engine == DartSettings(timestep=5e-5, restitution=0.1) and dart.settings.timestep == 5e-5
    assert dart.settings.control_dt == PRESETS["validation"].control_dt
    assert spec.varied()[:2] == ["timestep", "engine"]


@pytest.mark.parametrize("points, kind, message", [
    ([{"engine": "dart", "drake_stiffness": 1e8}], "walk", "drake_stiffness is a setting of drake, and this point walks on dart"),
    ([{"drake_solver": "sap"}], "walk", "drake_solver is a setting of drake, and this point walks on mujoco"),
    ([{"engine": "dart"}], "poincare", "grid: the engine axis applies to walk and footstrike experiments"),
    ([{"engine": "drake", "push_force": 10.0}], "walk", "grid: a push on the torso is implemented on MuJoCo only"),
    ([{"engine": "bullet"}], "walk", "points[0].engine: must be one of mujoco, drake, dart"),
])
def test_a_bad_engine_point_is_one_line(points, kind, message):
    with pytest.raises(SpecError) as err:
        parse_sweep(_sweep(points, kind), ROOT / "sweeps" / "t.json")
    assert message in str(err.value), str(err.value)


def test_the_old_foot_released_counterfactual_takes_the_floor_off_the_old_foot(optimized_zd):
    """``mujoco.old_foot_released``: from the new foot's first contact the floor exerts nothing on
    the old stance foot (its impulse from then on is exactly 0), where without the switch it
    carries part of the footstrike (MuJoCo's second footstrike: about 0.03 N s). The rest of the
    walk is the walk loop's own."""
    import dataclasses

    zd, spec = optimized_zd
    from hzd_mj.hzd import zero_dynamics

    orb = zero_dynamics.orbit_at(zd, np.array([0.0]))
    impulses = {}
    for released in (False, True):
        settings = dataclasses.replace(PRESETS["validation"], old_foot_released=released)
        assert settings.as_dict().get("old_foot_released", False) is released  # recorded only when on
        model = api.build_model(spec.model, settings)
        walk = walker.walk(model, zd.gait, spec.controller, spec.model, settings, orb.q[0], orb.dq[0], 2, zd.period_s)
        strike = walk.strikes[1]
        fine = strike.fine.arrays()
        after = fine["t"] >= strike.t_contact - 0.5 * settings.timestep  # the force logged at a state acts over the step after it
        impulses[released] = np.abs(fine["force"][after, 1 - strike.new_leg, :]).sum(axis=0) * settings.timestep
    assert np.all(impulses[True] == 0.0)
    assert np.linalg.norm(impulses[False]) > 1e-2, impulses  # [N s]


def test_the_engines_page_shows_the_sweeps_own_tables():
    """docs/engines.md's walk and rigid-limit tables, and docs/numbers/engine_walks.json, are
    scripts/engine_walks.py's rendering of the engines sweep's rows as scripts/regenerate_docs.py
    keeps them (docs/numbers/sweeps/engines.csv): a number edited by hand, or a table left behind
    by a new sweep, fails here."""
    from hzd_mj.product.sweep import engines as mod

    out = mod.summarize(mod.walk_rows(mod.read_csv(ROOT / "docs" / "numbers" / "sweeps" / "engines.csv")))  # the sweep's rows, as regenerate_docs keeps them
    assert json.loads(json.dumps(out.as_dict())) == json.loads((ROOT / "docs" / "numbers" / "engine_walks.json").read_text())
    page = (ROOT / "docs" / "engines.md").read_text()
    for table in mod.tables(out).split("\n\n"):
        assert table in page
    assert len(out.rows) == len(json.loads((ROOT / "sweeps" / "engines.json").read_text())["points"])
