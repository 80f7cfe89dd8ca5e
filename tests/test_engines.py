"""The three contact families on one biped: MuJoCo (soft convex constraint), Drake (compliant
point contact) and DART (rigid boxed LCP), each built from the same model parameters, checked
against the analytic model, and dropped onto the floor against the rigid plastic impact the
model layer computes from the same state (engine/contact/drop.py says how the reference is carried to
the comparison instant).

Drake and DART are optional extras: their tests skip here without them (``pip install -e
'.[drake]'``, ``'.[dart]'``); CI runs them in a fresh venv per extra. The tolerances are
stated with what each engine measured on MuJoCo 4.2.0, drake 1.51.1 and dartpy 6.20.0.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from hzd_mj.engine import api
from hzd_mj.engine.mujoco.mjcf import POINT_INERTIA
from hzd_mj.engine.settings import PRESETS, DartSettings, DrakeSettings
from hzd_mj.errors import UnsupportedEngineError
from hzd_mj.model.params import BipedParams

ROOT = Path(__file__).resolve().parents[1]
P = BipedParams()

needs = {name: pytest.mark.skipif(api.engine_problem(name) is not None, reason=str(api.engine_problem(name)))
         for name in ("drake", "dart")}

SETTINGS = {
    "mujoco": PRESETS["validation"],
    "drake": DrakeSettings(),
    "dart": DartSettings(),
}
ENGINE_PARAMS = [pytest.param("mujoco"), pytest.param("drake", marks=needs["drake"]), pytest.param("dart", marks=needs["dart"])]

MASS_MATRIX_TOL = 1.1e-9
"""The analytic model has point masses; every build carries the MJCF's point inertia
(``POINT_INERTIA`` = 1e-8 kg m^2 on each body's diagonal), which is 1.05e-9 of the largest
entry of De. The bias forces have none of it: round-off only."""
BIAS_TOL = 1e-12


@pytest.fixture(scope="module")
def optimized_zd():
    from hzd_mj.hzd import zero_dynamics
    from hzd_mj.product.input.gait_file import load_spec, resolve_gait

    spec = load_spec(ROOT / "gaits" / "optimized.json")
    return zero_dynamics.analyze(resolve_gait(spec.gait, spec.model).gait, spec.model)


@pytest.mark.parametrize("engine", ENGINE_PARAMS)
def test_every_engine_builds_the_analytic_biped(engine):
    """Mass matrix and bias forces, mapped to the seed's extended coordinates, against the
    analytic De and Ce dqe + Ge over 20 random states."""
    sim = api.contact_sim(P, SETTINGS[engine])
    err = api.engine_consistency(sim, P)
    assert POINT_INERTIA == 1e-8
    assert err["mass_matrix"] < MASS_MATRIX_TOL, err
    assert err["bias"] < BIAS_TOL, err


@pytest.mark.parametrize("engine", [pytest.param("drake", marks=needs["drake"]), pytest.param("dart", marks=needs["dart"])])
def test_drake_and_dart_have_mujocos_mass_matrix(engine):
    """The same state in MuJoCo's coordinates gives the same mass matrix and bias forces in each
    engine, to round-off (the three builds are one biped)."""
    ours, theirs = api.contact_sim(P, SETTINGS["mujoco"]), api.contact_sim(P, SETTINGS[engine])
    rng = np.random.default_rng(1)
    for _ in range(5):
        qpos, qvel = rng.normal(size=5) * 0.5, rng.normal(size=5)
        m0, b0 = ours.dynamics(qpos, qvel)
        m1, b1 = theirs.dynamics(qpos, qvel)
        assert np.max(np.abs(m1 - m0)) <= 1e-12 * np.max(np.abs(m0))
        assert np.max(np.abs(b1 - b0)) <= 1e-12 * np.max(np.abs(b0))


@pytest.mark.parametrize("engine", [pytest.param("drake", marks=needs["drake"]), pytest.param("dart", marks=needs["dart"])])
def test_a_biped_at_rest_on_one_foot_is_held_by_its_weight(engine):
    """The force each engine reports is the floor's push on the foot: standing still on leg a
    (leg b lifted), the vertical force settles to the weight, the horizontal to zero."""
    sim = api.contact_sim(P, SETTINGS[engine])
    rho = SETTINGS[engine].foot_radius
    qpos = np.array([0.0, -rho * 0.0, 0.0, 0.0, 0.3])
    sim.set_state(qpos, np.zeros(5))
    sim.set_torques(np.zeros(2))
    for _ in range(int(0.05 / sim.timestep)):
        sim.step()
    f = sim.foot_contacts()
    weight = P.total_mass * P.g
    assert f[0, 1] == pytest.approx(weight, rel=2e-2), f
    assert abs(f[0, 0]) < 1e-2 * weight and f[1, 1] == 0.0


# ---------------------------------------------------------------------------------------------
# Drop tests against the rigid impact

LAGGED_SINGLE, LAGGED_SINGLE_TOL = 4.05e-3, 8e-3
SAP_SINGLE, SAP_SINGLE_TOL = 4.2e-4, 1e-3
TAMSI_TWO, TAMSI_TWO_TOL = 1.82e-3, 5e-3
LAGGED_TWO, LAGGED_TWO_TOL = 1.83e-3, 5e-3
"""Drake's drops at 1e8 N/m and 500 s/m set on every geometry, as measured with drake 1.51.1
(scripts/engine_drops.py; docs/engines.md), and the tolerances they are held to."""

SINGLE = {
    # name: (engine, settings, tolerance on the velocity error, measured)
    "mujoco validation": ("mujoco", PRESETS["validation"], 6e-3, 3.0e-3),
    "drake kLagged (the default)": ("drake", DrakeSettings(), LAGGED_SINGLE_TOL, LAGGED_SINGLE),
    "drake SAP 1e8": ("drake", DrakeSettings(solver="sap"), SAP_SINGLE_TOL, SAP_SINGLE),
    "drake SAP stiff": ("drake", DrakeSettings(solver="sap", stiffness=1e9), 1e-3, 4.2e-4),
    "dart 1e-4": ("dart", DartSettings(), 1e-3, 4.7e-4),
    "dart 1e-4 small foot": ("dart", DartSettings(foot_radius=1e-4), 2e-4, 7.4e-5),
}


@pytest.mark.parametrize("name", [pytest.param(n, marks=needs.get(SINGLE[n][0], [])) for n in SINGLE])
def test_single_contact_drop_matches_the_rigid_impact(name):
    """One foot falls 1 cm at 0.3 m/s onto the floor, the other in the air: the post-impact
    velocity (5 ms on, against the reference carried there) within the stated tolerance, the
    floor's impulse over 10 ms within 1 % for the near-rigid contacts."""
    engine, settings, tol, _measured = SINGLE[name]
    case = api.drop_case("single", P, settings.foot_radius)
    r = api.drop_test(api.contact_sim(P, settings), case, P)
    assert r.engine == engine and r.settled
    assert r.velocity_error < tol, r
    if engine == "dart" or "stiff" in name:
        assert r.impulse_error < 1e-2, r


@needs["dart"]
def test_dart_footstrike_is_impulsive_and_its_error_shrinks_with_the_timestep():
    """A rigid LCP resolves the footstrike within two steps at any timestep, and its error
    shrinks as the timestep does (to the foot's roll on its 2 mm sphere)."""
    case = api.drop_case("single", P, 0.002)
    errors = []
    for h in (1e-3, 1e-4, 1e-5):
        r = api.drop_test(api.contact_sim(P, DartSettings(timestep=h)), case, P)
        assert r.steps <= 2
        errors.append(r.velocity_error)
    assert errors[0] > errors[1] > errors[2]
    small = api.drop_test(api.contact_sim(P, DartSettings(foot_radius=1e-4)), api.drop_case("single", P, 1e-4), P)
    assert small.velocity_error < 0.2 * errors[2]  # the roll on the sphere is most of what is left


@needs["dart"]
def test_dart_without_split_impulse_leaves_an_error():
    """Split impulse keeps the position correction out of the velocities: without it the
    post-impact error grows several-fold (counterfactual of the setting)."""
    case = api.drop_case("single", P, 0.002)
    with_split = api.drop_test(api.contact_sim(P, DartSettings()), case, P)
    without = api.drop_test(api.contact_sim(P, DartSettings(split_impulse=False)), case, P)
    assert without.velocity_error > 3 * with_split.velocity_error


TWO = {
    "mujoco validation": ("mujoco", dataclasses.replace(PRESETS["validation"], friction=0.6), 1.2e-2, 5.8e-3),
    "dart 1e-4": ("dart", DartSettings(friction=0.6), 5e-3, 2.3e-3),
    "drake TAMSI": ("drake", DrakeSettings(friction=0.6, solver="tamsi"), TAMSI_TWO_TOL, TAMSI_TWO),
    "drake kLagged (the default)": ("drake", DrakeSettings(friction=0.6), LAGGED_TWO_TOL, LAGGED_TWO),
}


@pytest.mark.parametrize("name", [pytest.param(n, marks=needs.get(TWO[n][0], [])) for n in TWO])
def test_two_contact_footstrike_matches_the_rigid_two_contact_impact(name, optimized_zd):
    """The optimized gait's own footstrike (leg a resting, leg b striking at the fixed point's
    pre-impact state) against the rigid impact with both feet unilateral Coulomb contacts
    (mu = 0.6): the old foot leaves the floor in the engine as in the reference."""
    engine, settings, tol, _measured = TWO[name]
    case = api.drop_case("two_contact", P, settings.foot_radius, optimized_zd, mu=0.6)
    assert case.old_foot_velocity[1] > 0  # the reference's old foot lifts off
    r = api.drop_test(api.contact_sim(P, settings), case, P)
    assert r.velocity_error < tol, r
    assert r.old_foot_velocity[1] > 0
    assert np.linalg.norm(r.old_foot_velocity - r.reference_old_foot_velocity) < 0.1 * np.linalg.norm(r.reference_old_foot_velocity)


@needs["drake"]
def test_drake_sap_lifts_the_old_foot_too_fast_on_the_two_contact_footstrike(optimized_zd):
    """Measured: Drake's SAP, at any stiffness or timestep tried, sends the releasing old foot off
    at over twice the reference's normal speed 5 ms after touchdown, with less forward speed,
    7.4 % off in the kinetic-energy norm (kSimilar 6.6 %), where kLagged and TAMSI at the same
    1e8 N/m and 500 s/m are 0.18 % off and MuJoCo and DART under 1 %. Drake's documentation says
    kSap and kSimilar glide in sliding contact and kLagged does not; docs/engines.md gives the
    numbers; this test holds the finding to what it is, so a Drake that changes it is noticed."""
    case = api.drop_case("two_contact", P, 0.002, optimized_zd, mu=0.6)
    sap = api.drop_test(api.contact_sim(P, DrakeSettings(friction=0.6, solver="sap")), case, P)
    tamsi = api.drop_test(api.contact_sim(P, DrakeSettings(friction=0.6, solver="tamsi")), case, P)
    assert sap.velocity_error > 3 * tamsi.velocity_error
    assert sap.old_foot_velocity[1] > 1.5 * sap.reference_old_foot_velocity[1]


def test_a_missing_engine_is_one_line_with_its_install_command(monkeypatch):
    """Without the extra, building the engine says so in one line, with the pip command."""
    import builtins

    real_import = builtins.__import__

    def no_drake(name, *a, **kw):
        if name.startswith("pydrake") or name.startswith("dartpy"):
            raise ImportError(f"No module named {name!r}")
        return real_import(name, *a, **kw)

    monkeypatch.setattr(builtins, "__import__", no_drake)
    for settings, extra in ((DrakeSettings(), "drake"), (DartSettings(), "dart")):
        with pytest.raises(UnsupportedEngineError) as err:
            api.contact_sim(P, settings)
        line = str(err.value)
        assert "\n" not in line and f"pip install -e '.[{extra}]'" in line


# ---------------------------------------------------------------------------------------------
# Walks: MuJoCo's walk loop on each engine (engine_stepper), and whole runs


def _twin(zd, settings, steps):
    from hzd_mj.hzd import zero_dynamics
    from hzd_mj.product.input.gait_file import load_spec

    spec = load_spec(ROOT / "gaits" / "optimized.json")
    orb = zero_dynamics.orbit_at(zd, np.array([0.0]))
    return api.walk_twin(P, spec.mujoco, zd.gait, spec.controller, zd, orb.q[0], orb.dq[0], steps, engine=settings)


@needs["dart"]
@pytest.mark.slow
def test_dart_walks_the_optimized_gait_with_impulsive_footstrikes(optimized_zd):
    """The gait walked in DART (rigid LCP, 100 us) through MuJoCo's walk loop: no fall in 4
    footstrikes, each over within three physics steps (the walk loop's transient ends at its
    earliest after 2e-4 s: footstrike.TRANSIENT_MIN_S) and within 0.5 % of the rigid impact
    (measured 0.34 %, the footstrike's one step), and the engine's own mass matrix checked."""
    tw = _twin(optimized_zd, DartSettings(), 4)
    assert tw.engine == "dart" and tw.engine_version.startswith("dartpy 6.20")
    assert tw.consistency["mass_matrix"] < MASS_MATRIX_TOL and tw.consistency["bias"] < BIAS_TOL
    assert not tw.walk.fell and tw.walk.steps_completed == 4
    for imp in tw.comparison.impacts:
        assert imp.impact_duration_s <= 3 * 1e-4 + 1e-9
        assert imp.velocity_error < 5e-3
    assert tw.settings.timestep == 1e-4 and tw.model.opt.timestep == 1e-4  # the bookkeeping model at the engine's step


@needs["drake"]
@pytest.mark.slow
def test_drake_walks_the_optimized_gait(optimized_zd):
    """The gait walked in Drake (SAP, 1e9 N/m, 100 us): no fall in 4 footstrikes, each resolved
    within 0.5 ms. (Without a collision filter between the feet, which Drake's MJCF parser does
    not take from contype/conaffinity, it fell at its first footstrike.)"""
    tw = _twin(optimized_zd, DrakeSettings(solver="sap", stiffness=1e9), 4)
    assert not tw.walk.fell and tw.walk.steps_completed == 4
    assert all(imp.impact_duration_s <= 5e-4 for imp in tw.comparison.impacts)


def test_a_walk_refuses_a_timestep_that_does_not_divide_the_control_period():
    from hzd_mj.engine.settings import walk_settings
    from hzd_mj.errors import SpecError

    with pytest.raises(SpecError, match=r"^dart\.timestep: the control period \(mujoco.control_dt = 0.001 s\) must be a whole number"):
        walk_settings(PRESETS["validation"], DartSettings(timestep=3e-4), "dart")


def _run(tmp_path, *args):
    import os
    import subprocess
    import sys

    out = tmp_path / "run"
    r = subprocess.run([sys.executable, "-m", "hzd_mj.run", str(ROOT / "gaits" / "optimized.json"), "--out", str(out), "--quiet", *args],
                       cwd=tmp_path, env={**os.environ, "PYTHONPATH": str(ROOT)}, capture_output=True, text=True, timeout=900)
    return r, out


@needs["dart"]
@pytest.mark.slow
def test_a_run_on_dart_writes_the_same_folder_as_mujocos(tmp_path):
    """``--engine dart``: the walk's section under ``dart`` with MuJoCo's keys (less its preset's),
    the engine's record, the same figures and report sections, and every check passed (DART's
    footstrikes are within the 1 % tolerance of the impact map)."""
    import json

    r, out = _run(tmp_path, "--engine", "dart", "--steps", "4", "--no-video")
    assert r.returncode == 0, r.stderr
    m = json.loads((out / "metrics.json").read_text())
    assert m["mujoco"] is None and m["engine"]["name"] == "dart" and m["engine"]["version"].startswith("dartpy 6.20")
    assert m["engine"]["settings"]["timestep"] == 1e-4
    recorded = json.loads((ROOT / "tests" / "recorded" / "optimized.metrics.json").read_text())["mujoco"]
    expected = set(recorded) - {"preset", "preset_label", "settings_warning"}
    assert expected <= set(m["dart"]), expected - set(m["dart"])
    assert m["dart"]["impacts_within_tolerance"] and m["dart"]["steps_completed"] == 4
    for name in ("impact_comparison.png", "impact_forces.png", "phase_portrait_q1_mujoco.png", "penetration_and_hip.png"):
        assert (out / name).is_file(), name
    text = (out / "report.md").read_text()
    assert "physical walk on dartpy 6.20" in text and "**OK** DART vs ideal impact" in text and "### DART footstrikes" in text


@needs["drake"]
@pytest.mark.slow
def test_a_run_on_drake_passes_at_its_default_and_fails_on_sap(tmp_path):
    """``--engine drake`` at the project's Drake defaults (kLagged, 1e8 N/m, 500 s/m): the run
    passes every check over 6 footstrikes (each 0.65-0.75 % off in the sweep) and records the
    settings it walked; the same run with ``"engine": {"name": "drake", "solver": "sap"}`` in the
    gait file completes (its folder is written) and exits 1 with the impact check failed, since
    SAP's footstrikes leave the biped about 11 % off the rigid impact map (its old foot lets go
    wrong: docs/engines.md)."""
    import json
    import os
    import subprocess
    import sys

    r, out = _run(tmp_path, "--engine", "drake", "--steps", "6", "--no-video")
    assert r.returncode == 0, r.stderr
    m = json.loads((out / "metrics.json").read_text())
    assert all(c["passed"] for c in m["checks"]), [c for c in m["checks"] if not c["passed"]]
    assert m["engine"]["settings"]["solver"] == "lagged" and m["engine"]["settings"]["stiffness"] == 1e8
    assert m["engine"]["settings"]["dissipation"] == 500.0 and m["drake"]["summary"]["worst_velocity_error"] < 0.01
    gait = json.loads((ROOT / "gaits" / "optimized.json").read_text())
    gait["engine"] = {"name": "drake", "solver": "sap"}
    path = tmp_path / "sap.json"
    path.write_text(json.dumps(gait))
    sap_out = tmp_path / "sap_run"
    r = subprocess.run([sys.executable, "-m", "hzd_mj.run", str(path), "--out", str(sap_out), "--quiet", "--steps", "6", "--no-video"],
                       cwd=tmp_path, env={**os.environ, "PYTHONPATH": str(ROOT)}, capture_output=True, text=True, timeout=900)
    assert r.returncode == 1, r.stderr
    m = json.loads((sap_out / "metrics.json").read_text())
    failed = [c for c in m["checks"] if not c["passed"]]
    assert [c["name"] for c in failed] == ["Drake footstrikes match the ideal impact within 1 %"]
    assert m["drake"]["summary"]["worst_velocity_error"] > 0.05
    assert "**FAIL** Drake vs ideal impact" in (sap_out / "report.md").read_text()


@needs["drake"]
@pytest.mark.slow
def test_drakes_footstrike_error_is_the_old_foots_contact(optimized_zd):
    """The counterfactual of docs/engines.md on the walk: SAP at 1e9 N/m with the old stance
    foot's contact through the footstrike is about 11 % off the rigid impact map; with that
    contact switched off at the new foot's first contact (``old_foot_released``, the rigid map's
    own assumption) the same contact is about 0.5 % off. Measured on 16 footstrikes: 10.89 %
    and 0.51 %; here 3, held to > 5 % and < 1 %."""
    from hzd_mj.hzd import zero_dynamics
    from hzd_mj.product.input.gait_file import load_spec

    spec = load_spec(ROOT / "gaits" / "optimized.json")
    orb = zero_dynamics.orbit_at(optimized_zd, np.array([0.0]))
    errors = {}
    for released in (False, True):
        mujoco = dataclasses.replace(spec.mujoco, old_foot_released=released)
        tw = api.walk_twin(P, mujoco, optimized_zd.gait, spec.controller, optimized_zd, orb.q[0], orb.dq[0], 3,
                           engine=DrakeSettings(solver="sap", stiffness=1e9))
        assert not tw.walk.fell and tw.walk.steps_completed == 3
        errors[released] = max(imp.velocity_error for imp in tw.comparison.impacts)
    assert errors[False] > 0.05 and errors[True] < 0.01, errors


@needs["drake"]
def test_the_old_foots_release_is_saps_not_compliant_point_contacts(optimized_zd):
    """The gait's two-contact footstrike on the same point contact (1e8 N/m, 500 s/m): SAP sends
    the old foot off wrong (7.42 % at mu = 0.6 in docs/engines.md), the continuous-time plant
    integrating the same Hunt-Crossley contact with error control does not (0.59 %; 1.76 % at
    50 s/m, a soft, bouncy contact), nor does kLagged, Drake's default (0.18 %). Held to > 4 %
    and < 1 %."""
    case = api.drop_case("two_contact", P, 0.002, optimized_zd, mu=0.6)
    sap = api.drop_test(api.contact_sim(P, DrakeSettings(friction=0.6, solver="sap", dissipation=500.0)), case, P)
    continuous = api.drop_test(api.contact_sim(P, DrakeSettings(friction=0.6, dissipation=500.0, solver="continuous", accuracy=1e-3)),
                               case, P)
    lagged = api.drop_test(api.contact_sim(P, DrakeSettings(friction=0.6)), case, P)
    assert sap.velocity_error > 0.04 and continuous.velocity_error < 0.01, (sap.velocity_error, continuous.velocity_error)
    assert lagged.velocity_error < 0.01, lagged.velocity_error
    assert abs(continuous.old_foot_velocity[0] - continuous.reference_old_foot_velocity[0]) < 0.05  # [m/s]: SAP's is 0.27 m/s short


@pytest.mark.parametrize("robot_name", ["biped3", "rabbit"])
@pytest.mark.parametrize("engine", ENGINE_PARAMS)
def test_every_engine_builds_every_described_robot(engine, robot_name):
    """Each engine's build of a robot from its description (engine.contact.robot_builds): its
    mass matrix and bias forces against the analytic model derived from the same description
    (model.planar, itself held to Pinocchio), over 20 random states on either stance side. DART
    (dartpy 6.20) binds no joint armature: RABBIT is refused there, and its geometry and masses
    are checked without the armature."""
    from hzd_mj.engine.contact import robot_builds
    from hzd_mj.model.planar import model_of
    from hzd_mj.model.robot import load_robot

    robot = load_robot(robot_name)
    build = {"mujoco": robot_builds.mujoco_dynamics, "drake": robot_builds.drake_dynamics, "dart": robot_builds.dart_dynamics}[engine]
    if engine == "dart" and any(j.armature for j in robot.joints):
        with pytest.raises(ValueError, match="binds no joint armature"):
            build(robot)
        robot = robot_builds.without_armature(robot)
    err = robot_builds.consistency(model_of(robot), build(robot))
    # each body without rotational inertia carries POINT_INERTIA, on entries no smaller than the total mass's
    bodies = len(robot.links) + sum(len(k.points) for k in robot.links)
    assert err["mass_matrix"] < 2 * POINT_INERTIA * bodies / robot.total_mass, err
    assert err["bias"] < BIAS_TOL, err


# ---------------------------------------------------------------------------------------------
# A described robot's walk on Drake and DART (engine.contact.robot_sims, engine.walk.robot_walker)


def _described(name: str):
    import json

    from hzd_mj.hzd import robot_gait as rg, robot_zero_dynamics as rz
    from hzd_mj.model import robot as rb
    from hzd_mj.model.planar import model_of

    robot = rb.load_robot(name)
    model = model_of(robot)
    g = json.loads((ROOT / "docs" / "numbers" / "rabbit.json").read_text())["gait"]
    gait = rg.RobotGait(rg.outputs_of(model), g["theta_plus"], g["theta_minus"], np.array(g["alpha"]))
    return model, rz.analyze(model, gait)


def test_the_analytic_foot_tips_are_mujocos_sites():
    """Drake's and DART's walks read the feet from the analytic model at the engine's state:
    at random states they are MuJoCo's foot sites and site velocities."""
    from hzd_mj.engine.contact.robot_sims import MujocoRobotSim, analytic_tips
    from hzd_mj.engine.mujoco.robot_mjcf import RobotIndex
    from hzd_mj.model import robot as rb
    from hzd_mj.model.planar import model_of

    for name in ("rabbit", "biped3"):
        robot = rb.load_robot(name)
        model, sim = model_of(robot), MujocoRobotSim(robot, PRESETS["validation"])
        rng = np.random.default_rng(3)
        for _ in range(10):
            n = len(robot.links) + 2
            qpos, qvel = rng.normal(size=n) * 0.5, rng.normal(size=n)
            sim.set_state(qpos, qvel)
            pos, vel = analytic_tips(model, RobotIndex.of(robot), qpos, qvel)
            assert np.max(np.abs(pos - sim.tips())) < 1e-12
            for side in (0, 1):
                assert abs(np.hypot(*vel[side]) - sim.tip_speed(side)) < 1e-11


@pytest.mark.slow
@needs["drake"]
def test_drake_walks_rabbit_with_every_footstrike_on_the_impact_map():
    """RABBIT (its armature as Drake's rotor inertia) on Drake at the project's defaults (kLagged,
    1e8 N/m, 500 s/m, 100 us): 4 footstrikes, each within the impact map's tolerance (measured
    with drake 1.51.1: 0.20-0.27 %)."""
    from hzd_mj.hzd.robot_walk import Gains
    from hzd_mj.tolerances import IMPACT_TOLERANCE

    model, zd = _described("rabbit")
    w = api.walk_robot(model, zd, Gains.critically_damped(4, 0.05), 4, PRESETS["validation"], engine=DrakeSettings())
    assert not w.fell and len(w.footstrikes) == 4 and w.engine == "drake"
    assert all(f.velocity_error < IMPACT_TOLERANCE for f in w.footstrikes), [f.velocity_error for f in w.footstrikes]
    assert api.robot_model_check(model, PRESETS["validation"], DrakeSettings())["mass_matrix"] < 1e-12
    _assert_stance_force_is_the_orbits(model, zd, w)


def _assert_stance_force_is_the_orbits(model, zd, w) -> None:
    """The engine's floor force on the stance foot (``RobotSim.foot_force``: its sign and frame)
    against the orbit's ground reaction at the same phase (``hzd.robot_zero_dynamics.orbit``), at
    the mid-stance ticks of every stance after the first: their mean (the impulse over the ticks'
    time, which a contact that lets go and catches the foot again keeps) within 2 % of M g,
    normal and tangential."""
    from hzd_mj.hzd.robot_zero_dynamics import orbit

    log, mg = w.log, model.robot.total_mass * model.robot.gravity
    t, s = np.asarray(log["t"]), zd.gait.phase(np.asarray(log["theta"]))
    force = np.asarray(log["force"])
    sel = (t > w.footstrikes[0].t_end) & (s > 0.25) & (s < 0.75)
    stance_end = np.zeros(len(t), bool)
    for a, b in zip([f.t_end for f in w.footstrikes], [f.t_pre for f in w.footstrikes[1:]] + [t[-1]]):
        stance_end |= (t >= a) & (t <= b)
    sel &= stance_end
    assert np.count_nonzero(sel) > 100
    err = np.abs(np.mean(force[sel] - orbit(zd, s[sel]).ground_force, axis=0)) / mg
    assert np.all(err < 0.02), err


@pytest.mark.slow
@needs["dart"]
def test_dart_walks_a_robot_without_armature_closer_to_the_impact_map_than_mujoco(tmp_path):
    """RABBIT's links without armature (DART binds none) with RABBIT's gait: on DART's rigid LCP
    every footstrike is nearer the rigid impact map than on MuJoCo's soft contact (measured:
    0.06-0.11 % against 0.17 %, dartpy 6.20.0 and MuJoCo 4.2.0)."""
    from hzd_mj.engine.contact.robot_builds import without_armature
    from hzd_mj.hzd import robot_gait as rg, robot_zero_dynamics as rz
    from hzd_mj.hzd.robot_walk import Gains
    from hzd_mj.model.planar import model_of

    rabbit, zd0 = _described("rabbit")
    model = model_of(without_armature(rabbit.robot))
    g = zd0.gait
    zd = rz.analyze(model, rg.complete_impact_invariant(model, rg.outputs_of(model), g.theta_minus, g.alpha[:, 2:]))
    assert zd.stable
    gains = Gains.critically_damped(4, 0.05)
    dart = api.walk_robot(model, zd, gains, 4, PRESETS["validation"], engine=DartSettings())
    mj = api.walk_robot(model, zd, gains, 4, PRESETS["validation"])
    assert len(dart.footstrikes) == len(mj.footstrikes) == 4
    assert max(f.velocity_error for f in dart.footstrikes) < min(f.velocity_error for f in mj.footstrikes)
    _assert_stance_force_is_the_orbits(model, zd, dart)
    _assert_stance_force_is_the_orbits(model, zd, mj)
    with pytest.raises(ValueError, match="binds no joint armature"):
        api.robot_model_check(rabbit, PRESETS["validation"], DartSettings())


@pytest.mark.slow
@needs["drake"]
def test_a_described_robots_run_on_drake_has_the_same_sections_under_drakes_name(tmp_path):
    import json
    import subprocess
    import sys

    gait = {"name": "rabbit_drake", "robot": "rabbit", "gait": {"bezier": json.loads((ROOT / "docs" / "numbers" / "rabbit.json").read_text())["gait"]},
            "simulation": {"steps": 2, "poincare_epsilons": [0.05]}, "mujoco": {"steps": 3}}
    path = tmp_path / "g.json"
    path.write_text(json.dumps(gait))
    proc = subprocess.run([sys.executable, "-m", "hzd_mj.run", str(path), "--engine", "drake", "--out", str(tmp_path / "run"), "--quiet",
                           "--no-video"], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    m = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert m["mujoco"] is None and m["engine"]["name"] == "drake" and m["drake"]["footstrikes_completed"] == 3
    assert {c["name"] for c in m["checks"]} >= {"drake walk completed", "drake model matches the analytic model", "footstrikes match the impact map"}
    report = (tmp_path / "run" / "report.md").read_text()
    assert "## Drake walk" in report and "physical walk on drake" in report
    # the resolved gait file reruns on Drake at the same settings, not on MuJoCo
    resolved = json.loads((tmp_path / "run" / "gait_resolved.json").read_text())
    assert resolved["engine"]["name"] == "drake" and resolved["engine"]["timestep"] == m["engine"]["settings"]["timestep"]
    from hzd_mj.product.input.robot_gait_file import parse_any

    again = parse_any(json.dumps(resolved), tmp_path / "run" / "gait_resolved.json")
    assert again.engine is not None and again.engine == parse_any(json.dumps({**gait, "engine": resolved["engine"]}), path).engine
