"""``python -m hzd_mj.run`` on a described robot's gait file (product/input/robot_gait_file,
product/run/robot_pipeline, records/robot_metrics, product/report/robot_report,
product/figures/robot_figures): parsed with one-line errors, run end to end on RABBIT and on a
robot described in a new file, every section and verdict written.

Oracles: the three-link biped's own pipeline (the seed's biped described in a robot file of its
own must give the three-link run's zero dynamics and orbit); the HZD identities (zeta* =
-V_zero(theta-)/(1 - delta^2); the closed loop from the fixed point returns to it, every analytic
step's period the orbit's); the rigid impact map (every MuJoCo footstrike within
``IMPACT_TOLERANCE``); and MuJoCo's own mass matrix (the model check).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hzd_mj.errors import SpecError
from hzd_mj.product.input import gait_file as gf
from hzd_mj.product.input.robot_gait_file import RobotRunSpec, parse_any, parse_robot_spec
from hzd_mj.tolerances import IMPACT_TOLERANCE

ROOT = Path(__file__).resolve().parents[1]
RABBIT_GAIT = json.loads((ROOT / "gaits" / "rabbit.json").read_text())
STORED = json.loads((ROOT / "docs" / "numbers" / "rabbit.json").read_text())


def _rabbit():
    """RABBIT's analytic model, the stored gait and its zero dynamics."""
    from hzd_mj.hzd import robot_gait as rg, robot_zero_dynamics as rz
    from hzd_mj.model.planar import model_of
    from hzd_mj.model.robot import load_robot

    model = model_of(load_robot("rabbit"))
    g = STORED["gait"]
    gait = rg.RobotGait(rg.outputs_of(model), g["theta_plus"], g["theta_minus"], np.array(g["alpha"]))
    return model, gait, rz.analyze(model, gait)


def _zd():
    return _rabbit()[2]


def _bezier_rabbit(**top) -> dict:
    """RABBIT with docs/numbers/rabbit.json's stored gait as an explicit bezier gait file."""
    return {"name": "rabbit_bezier", "robot": "rabbit", "gait": {"bezier": STORED["gait"]}, **top}


def test_the_shipped_rabbit_gait_file_parses_as_a_described_robots():
    spec = parse_any((ROOT / "gaits" / "rabbit.json").read_text(), ROOT / "gaits" / "rabbit.json")
    assert isinstance(spec, RobotRunSpec)
    assert spec.robot.name == "rabbit" and spec.gait.form == "optimize"
    o = spec.gait.data
    assert (o.speed, o.step_length, o.degree) == (0.75, 0.39, 5)
    assert o.free == (0, 1) and o.mid_step == {3: -0.6}  # q4, the swing knee, is output row 3 (q5 is undriven)
    assert spec.controller.kp == pytest.approx((400.0,) * 4) and spec.controller.kd == pytest.approx((40.0,) * 4)
    assert spec.footstrikes == 20 and spec.with_steps(3).footstrikes == 3


def test_a_gait_file_without_robot_or_naming_biped3_is_the_three_link_biped():
    text = (ROOT / "gaits" / "optimized.json").read_text()
    assert isinstance(parse_any(text, "optimized.json"), gf.RunSpec)
    raw = {**json.loads(text), "robot": "biped3"}
    assert isinstance(parse_any(json.dumps(raw), "optimized.json"), gf.RunSpec)


BAD = [
    ({"robot": "rabbot"}, "robot: no shipped robot 'rabbot'"),
    ({"robot": 3}, "robot: expected a shipped robot's name"),
    ({"model": {"r": 1.0}}, "model"),
    ({"gait": {"seed_f": [0] * 8}}, "gait: unknown form 'seed_f' for a described robot"),
    ({"gait": {"bezier": {**STORED["gait"], "alpha": STORED["gait"]["alpha"][:3]}}}, "gait.bezier.alpha: must be 4 rows"),
    ({"gait": {"bezier": {**STORED["gait"], "alpha": [[0, 1, 2], [0, 1], [0, 1, 2], [0, 1, 2]]}}}, "gait.bezier.alpha[1]"),
    ({"gait": {"optimize": {"speed_mps": 0.7, "start": {"pose": {"q9": 0}, "free": ["q1", "q2"]}}}}, "gait.optimize.start.pose.q9"),
    ({"gait": {"optimize": {"speed_mps": 0.7, "start": {"pose": {}, "free": ["q1", "q1"]}}}}, "gait.optimize.start.free"),
    ({"gait": {"optimize": {"speed_mps": 0.7, "start": {"pose": {}, "free": ["q1", "q2"], "mid_step": {"q5": 1}}}}},
     "q5 is the undriven coordinate"),
    ({"gait": {"optimize": {"start": {"pose": {}, "free": ["q1", "q2"]}}}}, "gait.optimize.speed_mps: missing"),
    ({"controller": {"epsilon": 0.05, "kp": 100}}, "controller.epsilon: give either"),
    ({"controller": {"kp": [1, 2]}}, "controller.kp"),
    ({"controller": {"kp": -1, "kd": 1}}, "controller.kp: gains must be positive"),
    ({"simulation": {"poincare_epsilons": [0.1, -1]}}, "simulation.poincare_epsilons"),
    ({"simulation": {"guard": "phase"}}, "simulation.guard: unknown key"),
    ({"engine": {"name": "dart"}}, "engine: DART (dartpy 6.20) binds no joint armature, and rabbit's joints have one"),
    ({"engine": {"name": "drake", "solver": "continuous"}}, "engine: a described robot walks on Drake's discrete plant"),
    ({"engine": {"name": "drake"}, "mujoco": {"old_foot_frictionless": True}}, "mujoco.old_foot_frictionless: MuJoCo's switch, not Drake's"),
    ({"mujoco": {"coarse_timestep": 1e-4}}, "mujoco.coarse_timestep: not available for a described robot"),
    ({"mujoco": {"preset": "validaton"}}, "mujoco.preset"),
]


@pytest.mark.parametrize("edit, message", BAD, ids=[m.split(":")[0] + f"-{i}" for i, (_, m) in enumerate(BAD)])
def test_bad_described_robot_gait_files_are_one_line_naming_the_field(edit, message):
    raw = {**_bezier_rabbit(), **edit}
    with pytest.raises(SpecError) as err:
        spec = parse_any(json.dumps(raw), "x.json")
        from hzd_mj.model.planar import model_of
        from hzd_mj.product.run.robot_pipeline import resolve

        resolve(spec, model_of(spec.robot))
    text = str(err.value)
    assert message in text and "\n" not in text, text


def test_the_three_link_parser_names_the_command_that_reads_a_described_robot():
    with pytest.raises(SpecError, match="robot: 'rabbit': only python -m hzd_mj.run reads"):
        gf.parse_spec(_bezier_rabbit())


def test_a_robot_path_is_relative_to_the_gait_file(tmp_path):
    (tmp_path / "robots").mkdir()
    (tmp_path / "robots" / "mine.json").write_text((ROOT / "robots" / "rabbit.json").read_text())
    raw = {**_bezier_rabbit(), "robot": "robots/mine.json"}
    spec = parse_robot_spec(raw, base=tmp_path)
    assert spec.robot_file == tmp_path / "robots" / "mine.json" and spec.robot.name == "rabbit"


def test_the_described_robot_gait_schema_is_generated_and_accepts_the_shipped_file():
    jsonschema = pytest.importorskip("jsonschema")
    from hzd_mj.product.input import schema

    shipped = json.loads((schema.SCHEMA_DIR / "robot_gait.schema.json").read_text())
    assert shipped == schema.robot_gait_schema(), "regenerate: python -m hzd_mj.product.input.schema --write"
    v = jsonschema.Draft202012Validator(shipped)
    assert not list(v.iter_errors(RABBIT_GAIT))
    assert not list(v.iter_errors(_bezier_rabbit()))
    structural = [e for e, m in BAD if m.split(":")[0] in ("model", "gait", "simulation.guard", "mujoco.coarse_timestep", "mujoco.preset",
                                                          "render.slowmo") and "bezier" not in str(e) and "optimize" not in str(e)]
    assert len(structural) >= 5
    for edit in structural:  # structural errors: the schema refuses them too
        assert list(v.iter_errors({**_bezier_rabbit(), **edit})), edit


# ---------------------------------------------------------------------------------------------
# End to end (slow)


def _run(gait: dict, folder: Path, *args: str) -> tuple[subprocess.CompletedProcess, Path]:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{gait['name']}.json"
    path.write_text(json.dumps(gait, indent=1))
    out = folder / "run"
    proc = subprocess.run([sys.executable, "-m", "hzd_mj.run", str(path), "--out", str(out), "--quiet", *args],
                          cwd=folder, capture_output=True, text=True, timeout=900)
    return proc, out


@pytest.fixture(scope="module")
def rabbit_run(tmp_path_factory):
    gait = _bezier_rabbit(simulation={"steps": 3, "poincare_epsilons": [0.1, 0.05]}, mujoco={"steps": 8})
    return _run(gait, tmp_path_factory.mktemp("rabbit"))


@pytest.mark.slow
def test_rabbit_runs_end_to_end_with_every_section(rabbit_run):
    proc, out = rabbit_run
    assert "Traceback" not in proc.stderr, proc.stderr
    m = json.loads((out / "metrics.json").read_text())
    failed = [c for c in m["checks"] if not c["passed"]]
    assert proc.returncode == (1 if failed else 0), (proc.returncode, failed, proc.stderr)
    assert not failed, failed
    for name in ("gait.json", "gait_resolved.json", "robot.json", "robot_run.xml", "metrics.json", "report.md", "report.html",
                 "trajectory_analytic.npz", "trajectory_mujoco.npz", "robot_phase_portrait.png", "robot_joints.png",
                 "robot_torques.png", "robot_footstrikes.png"):
        assert (out / name).is_file(), name
    from hzd_mj.records.robot_metrics import RobotMetrics

    record = RobotMetrics.from_dict(m)
    assert record.as_dict() == m
    zd = m["zero_dynamics"]
    # the HZD identities, from the metrics alone
    assert zd["zeta_minus"] == pytest.approx(-zd["V_zero_minus"] / (1 - zd["delta_zero_squared"]), rel=1e-9)
    assert np.allclose(m["analytic"]["periods_s"], zd["period_s"], rtol=1e-6)
    assert m["analytic"]["poincare"][-1]["dominant"] == pytest.approx(zd["delta_zero_squared"], abs=1e-4)
    w = m["mujoco"]
    assert w["footstrikes_completed"] == 8 and all(f["velocity_error"] < IMPACT_TOLERANCE for f in w["footstrikes"])
    assert w["model_check"]["mass_matrix"] < 1e-12
    assert w["version"] == m["environment"]["mujoco"]
    report = (out / "report.md").read_text()
    for heading in ("## Verdicts", "## Gait", "## Zero dynamics and the closed loop", "## MuJoCo walk", "## Figures", "## Video"):
        assert heading in report, heading
    # the videos: the walk's, and the middle footstrike slowed down; the stances' table and verdict
    assert (out / "mujoco.mp4").is_file() and (out / "impact_slowmo.mp4").is_file()
    assert m["video"]["slowmo"]["footstrike"] == 5 and m["video"]["slowmo"]["frames"] > 100
    assert len(w["stances"]) == 8 and "Stances: 8 stances" in report and "| stance | side |" in report
    # the gait budget: every footstrike's four energies, its section and figure, available or saying why not
    b = w["budget"]
    assert len(b["e_pre"]) == 8 and (out / "robot_budget.png").is_file() and "## Gait budget" in report
    assert b["available"] or (b["reason"] and f"No budget: {b['reason']}." in report)
    # the resolved gait file runs on its own, from the run folder (its robot copied beside it)
    spec = parse_any((out / "gait_resolved.json").read_text(), out / "gait_resolved.json")
    assert isinstance(spec, RobotRunSpec) and spec.robot_file == out / "robot.json"
    assert np.array_equal(spec.gait.data[2], np.array(STORED["gait"]["alpha"]))


@pytest.mark.slow
def test_the_report_command_rewrites_a_described_robots_report(rabbit_run):
    _, out = rabbit_run
    before = (out / "report.md").read_text()
    (out / "report.md").unlink()
    proc = subprocess.run([sys.executable, "-m", "hzd_mj.report", str(out)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert (out / "report.md").read_text() == before


@pytest.mark.slow
def test_the_seed_biped_described_in_a_new_file_runs_like_the_three_link_pipeline(tmp_path):
    """The seed's biped as a robot file of its own (robots/biped3.json renamed: no code knows it)
    with the shipped optimized gait: its zero dynamics and orbit must be the three-link run's
    (``hzd.zero_dynamics`` on the hand-derived closed-form model) to round-off."""
    raw = json.loads((ROOT / "robots" / "biped3.json").read_text())
    raw["name"] = "my_biped"
    raw.pop("$schema", None)
    (tmp_path / "my_biped.json").write_text(json.dumps(raw))
    resolved = json.loads((ROOT / "gaits" / "optimized_resolved.json").read_text())
    b = resolved["gait"]["bezier"]
    from hzd_mj.hzd import zero_dynamics as zd3

    spec3 = gf.load_spec(ROOT / "gaits" / "optimized_resolved.json")
    z3 = zd3.analyze(gf.resolve_gait(spec3.gait, spec3.model).gait, spec3.model)  # the hand-derived closed-form model's
    gait = {"name": "my_biped_run", "robot": "my_biped.json",
            "gait": {"bezier": {"theta_plus": b["theta_plus"], "theta_minus": b["theta_minus"], "alpha": [b["q2"], b["q3"]]}},
            "controller": {"kp": resolved["controller"]["kp"], "kd": resolved["controller"]["kd"]},
            "simulation": {"steps": 2, "poincare_epsilons": [0.05]}, "mujoco": {"steps": 4}}
    proc, out = _run(gait, tmp_path, "--no-video")
    assert "Traceback" not in proc.stderr, proc.stderr
    m = json.loads((out / "metrics.json").read_text())
    assert m["robot"]["name"] == "my_biped" and m["robot"]["links"] == 3
    assert m["zero_dynamics"]["delta_zero_squared"] == pytest.approx(z3.delta_zero**2, rel=1e-9)
    assert m["zero_dynamics"]["period_s"] == pytest.approx(z3.period_s, rel=1e-8)
    assert m["mujoco"]["footstrikes_completed"] == 4
    assert all(f["velocity_error"] < IMPACT_TOLERANCE for f in m["mujoco"]["footstrikes"])


@pytest.mark.slow
def test_a_robot_described_in_a_new_file_is_designed_walked_and_reported(tmp_path):
    """A five-link biped no code knows (RABBIT's links with the TAC 2003 design's heavier torso,
    other centres of mass and inertias, no armature), by path, with gaits/rabbit.json's design
    target: designed, walked and reported with every check passing."""
    sys.path.insert(0, str(ROOT / "tests"))
    from test_robot import five_link_design

    raw = five_link_design()
    (tmp_path / "five_link_design.json").write_text(json.dumps(raw))
    gait = {**{k: v for k, v in RABBIT_GAIT.items() if k != "$schema"}, "name": "five_link_run", "robot": "five_link_design.json",
            "simulation": {"steps": 3, "poincare_epsilons": [0.05]}, "mujoco": {"steps": 6}}
    proc, out = _run(gait, tmp_path, "--no-video")
    assert proc.returncode == 0, proc.stderr
    m = json.loads((out / "metrics.json").read_text())
    assert m["robot"]["name"] == "five_link_design" and m["robot"]["total_mass_kg"] == pytest.approx(40.0)
    assert m["optimization"]["success"]
    assert m["zero_dynamics"]["speed_mps"] == pytest.approx(0.75, rel=1e-6)
    assert m["zero_dynamics"]["step_length_m"] == pytest.approx(0.39, rel=1e-6)
    assert all(f["velocity_error"] < IMPACT_TOLERANCE for f in m["mujoco"]["footstrikes"])
    assert (out / "robot.json").read_text() == (tmp_path / "five_link_design.json").read_text()


@pytest.mark.slow
def test_compare_puts_described_robots_runs_side_by_side_and_refuses_a_mix(rabbit_run, tmp_path):
    _, out = rabbit_run
    twin = tmp_path / "twin"
    import shutil

    shutil.copytree(out, twin)
    proc = subprocess.run([sys.executable, "-m", "hzd_mj.compare", str(out), str(twin), "--out", str(tmp_path / "cmp")],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    text = (tmp_path / "cmp" / "compare.md").read_text()
    m = json.loads((out / "metrics.json").read_text())
    assert "## Side by side" in text and (tmp_path / "cmp" / "robot_compare.png").is_file()
    w = m["mujoco"]
    assert f"| velocity error: median, worst | {100 * w['median_velocity_error']:.3g} %, {100 * w['worst_velocity_error']:.3g} %" in text
    three = tmp_path / "three"
    proc = subprocess.run([sys.executable, "-m", "hzd_mj.run", str(ROOT / "gaits" / "optimized_resolved.json"), "--no-mujoco", "--steps", "1",
                           "--out", str(three), "--quiet"], capture_output=True, text=True, timeout=300)
    assert proc.returncode in (0, 1), proc.stderr
    proc = subprocess.run([sys.executable, "-m", "hzd_mj.compare", str(out), str(three), "--out", str(tmp_path / "mixed")],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2 and "compare runs of one kind" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "mixed").exists()


@pytest.mark.slow
def test_replay_plays_a_described_robots_walk_from_its_own_mjcf(rabbit_run):
    """replay --check loads robot_run.xml and the walk's MuJoCo states at every control tick and
    steps every frame headless: as many footstrikes as the run recorded."""
    _, out = rabbit_run
    m = json.loads((out / "metrics.json").read_text())
    proc = subprocess.run([sys.executable, "-m", "hzd_mj.replay", str(out), "--check"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert f"{m['mujoco']['footstrikes_completed']} footstrikes: model and trajectory load and step" in proc.stdout, proc.stdout


@pytest.mark.slow
def test_dart_on_rabbit_and_a_ladder_that_cannot_finish_are_refused_before_any_work(tmp_path):
    gait = tmp_path / "g.json"
    gait.write_text(json.dumps(_bezier_rabbit()))
    for extra, message in ((["--engine", "dart"], "--engine dart: DART (dartpy 6.20) binds no joint armature"),
                           (["--ablation", "--engine", "drake"], "--ablation: the ablation ladder is MuJoCo's; Drake does not have it"),
                           (["--ablation", "all", "--steps", "1000"], "--ablation: 48 walks of 1000 footstrikes at timestep 2.5e-05 s"
                                                                       " would take about")):
        proc = subprocess.run([sys.executable, "-m", "hzd_mj.run", str(gait), "--out", str(tmp_path / "run"), *extra],
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode == 2 and message in proc.stderr, proc.stderr
        assert not (tmp_path / "run").exists()


def test_the_shipped_gait_file_asks_for_scripts_rabbits_design():
    """gaits/rabbit.json and scripts/rabbit.py (docs/numbers/rabbit.json) design the same gait:
    the same target, start and gains (the run's metrics, docs/numbers/rabbit.metrics.json, then
    have the stored gait's coefficients: tests/test_docs_numbers.py holds the page to both)."""
    sys.path.insert(0, str(ROOT / "scripts"))
    import rabbit as script

    spec = parse_any((ROOT / "gaits" / "rabbit.json").read_text(), ROOT / "gaits" / "rabbit.json")
    o = spec.gait.data
    t = script.TARGET
    assert (o.speed, o.step_length, o.mu, o.min_normal_force, o.clearance) == (t.speed, t.step_length, t.mu, t.min_normal_force,
                                                                              t.clearance)
    assert o.pose == script.START_POSE and o.mid_step == {3: script.SWING_KNEE_BUMP} and o.degree == 5
    assert spec.controller.epsilon == script.GAINS_EPS and spec.footstrikes == script.FOOTSTRIKES
    assert spec.mujoco.control_dt == script.CONTROL_DT
    stored = json.loads((ROOT / "docs" / "numbers" / "rabbit.metrics.json").read_text())
    assert np.allclose(stored["gait"]["alpha"], STORED["gait"]["alpha"], atol=1e-9, rtol=0)


def test_holding_the_torques_through_the_footstrike_holds_every_motor_until_the_transient_ends():
    """The ladder's law_through_footstrike on the described-robot walker: at every control tick
    from the new foot's first contact to the transient's end the motors keep the torques of the
    last tick before the contact (checked in the walk's log against its footstrikes' times),
    and the ticks outside the transients are the law's own (the same walk without the hold gives
    the same torques there up to the first footstrike)."""
    import dataclasses

    from hzd_mj.engine.walk.robot_walker import walk_on_mujoco
    from hzd_mj.engine.settings import PRESETS
    from hzd_mj.hzd import robot_walk as rw

    model, _gait, zd = _rabbit()
    gains = rw.Gains.critically_damped(4, 0.05)
    coarse = dataclasses.replace(PRESETS["validation"], timestep=2e-4, solref=(0.008, 10.0), control_dt=2e-3)
    held = walk_on_mujoco(model, zd, gains, 2, settings=dataclasses.replace(coarse, hold_torque_through_footstrike=True))
    free = walk_on_mujoco(model, zd, gains, 2, settings=coarse)
    assert not held.fell and len(held.footstrikes) == 2
    assert [j.name for j in model.robot.actuated] == ["hip_a", "hip_b", "knee_a", "knee_b"]
    t, tau_roles, stance = held.log["t"], held.log["tau"], held.log["stance"].astype(int)
    # each tick's torques per physical motor (role k of stance side s is motor k on side 0, its swapped motor on side 1)
    physical = np.where(stance[:, None] == 0, tau_roles, tau_roles[:, [1, 0, 3, 2]])
    for f in held.footstrikes:
        before = np.flatnonzero(t <= f.t_pre)[-1]
        inside = (t > f.t_pre) & (t < f.t_end)
        assert np.any(inside), "a 2 ms control period and an 8 ms contact: ticks fall inside every transient"
        assert np.array_equal(physical[inside], np.broadcast_to(physical[before], physical[inside].shape))
    first = held.footstrikes[0]
    assert free.footstrikes[0].t_pre == first.t_pre  # the same walk up to the first contact
    n = int(np.sum(t <= first.t_pre))
    assert np.array_equal(held.log["tau"][:n], free.log["tau"][:n])
    inside = np.flatnonzero((t > first.t_pre) & (t < first.t_end))
    assert not np.array_equal(held.log["tau"][inside], free.log["tau"][inside])  # the law's own reaction differs


def test_a_described_robots_ladder_is_the_three_link_ladder():
    """The described robot's ladder walks ablation.ablation_walks' walks at ablation.variant_settings'
    settings, and its cost estimate counts their physics steps and control updates."""
    from hzd_mj.engine.experiments import ablation, robot_ablation
    from hzd_mj.engine.settings import PRESETS

    zd = _zd()
    base = PRESETS["validation"]
    for subsets, walks in (("singles", 10), ("all", 48)):
        est = robot_ablation.estimate(base, zd, 20, subsets)
        assert est["walks"] == len(ablation.ablation_walks(subsets)) == walks
        steps = sum(20 * zd.period_s / ablation.variant_settings(base, w).timestep for w in ablation.ablation_walks(subsets))
        assert est["physics_steps"] == pytest.approx(steps, rel=1e-12)


@pytest.mark.slow
def test_a_described_robots_ablation_ladder_runs_and_reports_it(tmp_path):
    """--ablation on a coarse contact (a 0.2 ms step, tau 8 ms: the validation preset's h/tau; the
    law every 2 ms) to keep it short: the ladder's ten walks of 6 footstrikes (the run's own walk
    its base), each effect the base gap minus the walk's, the rigid limit the line through the
    three time constants at tau = 0, the interaction the whole less the single effects, and the
    report's section and figure."""
    from hzd_mj.engine.experiments import ablation

    gait = _bezier_rabbit(name="rabbit_ablation", simulation={"steps": 1, "poincare_epsilons": [0.05]},
                          mujoco={"steps": 6, "timestep": 2e-4, "solref": [0.008, 10], "control_dt": 2e-3})
    proc, out = _run(gait, tmp_path, "--no-video", "--ablation")
    assert proc.returncode == 0, proc.stderr
    m = json.loads((out / "metrics.json").read_text())
    ab = m["mujoco"]["ablation"]
    assert ab["cost"]["estimated"]["walks"] == 10 and ab["cost"]["estimated"]["footstrikes"] == 6  # printed before it started
    assert [w["walk"] for w in ab["walks"]] == [w.label for w in ablation.ablation_walks("singles")]
    assert ab["base"]["gap"] == ablation.walk_gap(np.array(m["mujoco"]["periods_s"]), _zd())["gap"]  # the run's walk is the base
    by = {w["walk"]: w for w in ab["walks"]}
    for name in ("control_every_step", "small_foot", "fine_timestep", "law_through_footstrike"):
        assert ab[name]["effect"] == pytest.approx(ab["base"]["gap"] - by[name]["gap"], abs=1e-15)
        assert not by[name]["fell"] and by[name]["worst_velocity_error"] < IMPACT_TOLERANCE
    rigid = [by["base"], by["base @ tau x 0.5"], by["base @ tau x 0.25"]]
    line = ablation.extrapolate([1.0, 0.5, 0.25], [w["gap"] for w in rigid], [w["gap_uncertainty"] for w in rigid])
    assert ab["rigid_impact"]["gap"] == pytest.approx(line["value"], abs=1e-15)
    singles = sum(ab[n]["effect"] for n in ablation.ABLATIONS)
    assert ab["interaction"] == pytest.approx(ab["ideal"]["effect"] - singles, abs=1e-15)
    assert ab["rigid_limit"] == ab["ideal"]["gap"] and ab["cost"]["walks"] == 9
    assert (out / "robot_ablation.png").is_file()
    report = (out / "report.md").read_text()
    assert "## What each ingredient does, by experiment" in report and "By experiment" in report


@pytest.mark.slow
def test_the_videos_ghost_is_the_orbit_on_the_walks_stance_foot():
    """The ghost (engine.api.RobotGhost) at the walk's start is the walk's own first state, the
    orbit just after its impact: same qpos to round-off; later it is the orbit at the same time
    into the step, on the stance side the walk's log has."""
    import mujoco

    from hzd_mj.engine import api
    from hzd_mj.engine.settings import PRESETS
    from hzd_mj.hzd import robot_gait as rg, robot_walk as rw, robot_zero_dynamics as rz
    from hzd_mj.model import robot as rb
    from hzd_mj.model.planar import model_of

    robot = rb.load_robot("rabbit")
    model = model_of(robot)
    g = STORED["gait"]
    zd = rz.analyze(model, rg.RobotGait(rg.outputs_of(model), g["theta_plus"], g["theta_minus"], np.array(g["alpha"])))
    w = api.walk_robot(model, zd, rw.Gains.critically_damped(4, 0.05), 2, PRESETS["validation"], frame_dt=1 / 30)
    m = mujoco.MjModel.from_xml_string(api.robot_mjcf(robot, PRESETS["validation"]))
    ghost = api.RobotGhost(model, zd, w, m)
    first = w.log["qpos"][0]
    d = mujoco.MjData(m)
    d.qpos[:] = first
    mujoco.mj_forward(m, d)
    x = float(d.site_xpos[m.site(ghost.foot_sites[0]).id][0])
    assert np.max(np.abs(ghost.qpos(0.0, x) - first)) < 1e-9
    t_after = w.footstrikes[0].t_end + 0.05
    assert ghost.side_at(t_after) == 1 and ghost.side_at(0.01) == 0


@pytest.mark.slow
def test_a_described_robots_stances_are_the_three_link_walkers_on_the_seed_biped():
    """The stance comparison (engine.experiments.robot_stances) against an independent one: the
    seed biped described as a robot, its shipped optimized gait walked by the described-robot
    walker, against the three-link walker's stances of the same gait (docs/numbers/
    optimized.metrics.json, engine.experiments.comparison: MuJoCo's own penetration and force
    logs, every physics step). Stances 2-5: the mid-stance penetration within 5 µm, the deepest
    within 30 µm, the slip under 30 µm on both; the cleanest stance's force error within 0.5
    points of M g of the other's."""
    from hzd_mj.engine import api
    from hzd_mj.hzd import robot_gait as rg, robot_walk as rw, robot_zero_dynamics as rz
    from hzd_mj.model.planar import PlanarModel
    from hzd_mj.model.robot import biped3

    spec = gf.load_spec(ROOT / "gaits" / "optimized_resolved.json")
    g3 = gf.resolve_gait(spec.gait, spec.model).gait
    model = PlanarModel(biped3(spec.model, spec.mujoco.foot_radius))
    gait = rg.RobotGait(rg.outputs_of(model), g3.theta_plus, g3.theta_minus, g3.alpha)
    zd = rz.analyze(model, gait)
    gains = rw.Gains(np.array(spec.controller.kp, float), np.array(spec.controller.kd, float))
    w = api.walk_robot(model, zd, gains, 5, spec.mujoco)
    mine = api.robot_stances(model, zd, w, spec.mujoco.foot_radius)[1:5]
    three = json.loads((ROOT / "docs" / "numbers" / "optimized.metrics.json").read_text())["mujoco"]["stances"][1:5]
    assert [x["step"] for x in mine] == [x["step"] for x in three] == [2, 3, 4, 5]
    for a, b in zip(mine, three):
        assert abs(a["steady_penetration_m"] - b["steady_penetration_m"]) < 5e-6
        assert abs(a["max_penetration_m"] - b["max_penetration_m"]) < 3e-5
        assert abs(a["slip_m"]) < 3e-5 and abs(b["slip_m"]) < 3e-5
    # a stance's force error counts the ticks at which the contact lets go (chaotic: which stances have them differs
    # between the two walkers); the cleanest stance of each agrees
    clean = min(x["normal_force_rms_error"] for x in mine)
    assert abs(clean - min(x["normal_force_rms_error"] for x in three)) < 5e-3 and clean < 0.01


@pytest.mark.slow
def test_the_slow_motion_footstrikes_forces_integrate_to_the_impact_maps_impulse():
    """The physics steps the walker keeps for the slow-motion video (``RobotMujocoWalk.fine``):
    the window around the footstrike's first contact, and the floor's force on the new foot over
    the contact transient, integrated, is the rigid impact map's impulse at the orbit's
    pre-impact state (the walk is near its fixed point) within 5 % plus the weight's impulse over
    the transient; the old foot carries none of it (it leaves the floor at the first contact)."""
    from hzd_mj.engine import api
    from hzd_mj.engine.settings import PRESETS
    from hzd_mj.engine.walk.robot_walker import FINE_WINDOW_S
    from hzd_mj.hzd import robot_walk as rw

    model, _gait, zd = _rabbit()
    w = api.walk_robot(model, zd, rw.Gains.critically_damped(4, 0.05), 3, PRESETS["validation"], fine_strike=2)
    f = w.fine
    assert f["index"] == 2 and f["t_contact"] - f["t"][0] >= FINE_WINDOW_S[0] - 1e-9
    assert f["t"][-1] >= f["t_contact"] + FINE_WINDOW_S[1] - 1e-9 and f["t_end"] == w.footstrikes[1].t_end
    t, h = f["t"], PRESETS["validation"].timestep
    after = t > f["t_contact"] + 1e-12
    new = int(f["stance"][np.flatnonzero(after)[0]])
    inside = (t >= f["t_contact"] - 1e-12) & (t <= f["t_end"] + 1e-12)
    impulse = f["force"][inside, new].sum(axis=0) * h
    rigid = model.impact(*rw.fixed_point_state(zd)).impulse
    weight = model.robot.total_mass * model.robot.gravity * (f["t_end"] - f["t_contact"])
    assert np.linalg.norm(impulse - rigid) < 0.05 * np.linalg.norm(rigid) + weight, (impulse, rigid)
    assert not np.any(f["force"][inside & after, 1 - new])
