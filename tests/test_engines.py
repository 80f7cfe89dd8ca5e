"""The three contact families on one biped: MuJoCo (soft convex constraint), Drake (compliant
point contact) and DART (rigid boxed LCP), each built from the same model parameters, checked
against the analytic model, and dropped onto the floor against the rigid plastic impact the
model layer computes from the same state (engine/drop.py says how the reference is carried to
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
from hzd_mj.engine.mjcf import POINT_INERTIA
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

SINGLE = {
    # name: (engine, settings, tolerance on the velocity error, measured)
    "mujoco validation": ("mujoco", PRESETS["validation"], 6e-3, 3.0e-3),
    "drake SAP default": ("drake", DrakeSettings(), 1.2e-2, 6.3e-3),
    "drake SAP stiff": ("drake", DrakeSettings(stiffness=1e9), 1e-3, 4.2e-4),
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
    "drake TAMSI": ("drake", DrakeSettings(friction=0.6, solver="tamsi"), 2.5e-2, 1.2e-2),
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
    """Measured, not explained: Drake's SAP, at any stiffness or timestep tried, sends the
    releasing old foot off at over twice the reference's normal speed 5 ms after touchdown, with
    less forward speed, 5.9-7.4 % off in the kinetic-energy norm, where TAMSI is 1.1-2 % off and
    MuJoCo and DART under 1 %. docs/engines.md gives the numbers; this test holds the
    finding to what it is, so a Drake that changes it is noticed."""
    case = api.drop_case("two_contact", P, 0.002, optimized_zd, mu=0.6)
    sap = api.drop_test(api.contact_sim(P, DrakeSettings(friction=0.6)), case, P)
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
# Walks through the one-step interface


def _walk_start(zd):
    from hzd_mj.hzd import zero_dynamics

    orb = zero_dynamics.orbit_at(zd, np.array([0.0]))
    return orb.q[0], orb.dq[0]


@pytest.mark.slow
def test_the_engine_agnostic_walk_on_mujoco_is_mujocos_own_walk(optimized_zd):
    """An independent oracle for contact_walk: the same gait walked on MuJoCo through the one-step
    interface and by MuJoCo's own walker (engine.walker, with its fine mode, fleets and feet)
    strikes the floor at the same instants, to a physics step (25 us)."""
    from hzd_mj.product.input.gait_file import load_spec

    spec = load_spec(ROOT / "gaits" / "optimized.json")
    st = PRESETS["validation"]
    q0, dq0 = _walk_start(optimized_zd)
    model = api.build_model(P, st)
    (ref,) = api.walk_fleet([model], [st], [api.Start(q=tuple(q0), dq=tuple(dq0), steps=3)], optimized_zd.gait, spec.controller, P,
                            optimized_zd.period_s)
    ours = api.walk_engine(api.contact_sim(P, st), optimized_zd.gait, spec.controller, P, q0, dq0, 3, control_dt=st.control_dt,
                           period_s=optimized_zd.period_s)
    t_ref = [s.t_contact for s in ref.strikes if s.done]
    assert len(ours.strikes) == 3 and not ours.fell
    assert np.allclose([s.t_contact for s in ours.strikes], t_ref, atol=0.5 * st.timestep)


@needs["dart"]
@pytest.mark.slow
def test_dart_walks_the_optimized_gait_with_impulsive_footstrikes(optimized_zd):
    """The gait walked in DART (rigid LCP, 100 us): no fall in 4 footstrikes, each resolved in two
    physics steps and within 0.1 % of the rigid impact, and the steps within 1 % of the HZD
    orbit's period (MuJoCo's validation preset is 1.7-3.2 % short over the same steps)."""
    from hzd_mj.product.input.gait_file import load_spec

    spec = load_spec(ROOT / "gaits" / "optimized.json")
    q0, dq0 = _walk_start(optimized_zd)
    w = api.walk_engine(api.contact_sim(P, DartSettings(friction=0.6)), optimized_zd.gait, spec.controller, P, q0, dq0, 4,
                        control_dt=1e-3, period_s=optimized_zd.period_s)
    assert not w.fell and len(w.strikes) == 4
    for s in w.strikes:
        assert s.t_end - s.t_contact <= 2 * 1e-4 + 1e-12
        assert s.velocity_error < 1e-3
    gaps = (w.periods() - optimized_zd.period_s) / optimized_zd.period_s
    assert np.all(np.abs(gaps) < 1e-2), gaps


def test_a_walk_refuses_a_control_period_the_timestep_does_not_divide(optimized_zd):
    from hzd_mj.product.input.gait_file import load_spec

    spec = load_spec(ROOT / "gaits" / "optimized.json")
    q0, dq0 = _walk_start(optimized_zd)
    with pytest.raises(ValueError, match="not a multiple"):
        api.walk_engine(api.contact_sim(P, PRESETS["validation"]), optimized_zd.gait, spec.controller, P, q0, dq0, 1,
                        control_dt=1.01e-3, period_s=optimized_zd.period_s)


@needs["drake"]
@pytest.mark.slow
def test_drake_walks_the_optimized_gait(optimized_zd):
    """The gait walked in Drake (SAP, 1e9 N/m, 100 us): no fall in 4 footstrikes, each resolved
    within 0.5 ms. (Without a collision filter between the feet, which Drake's MJCF parser does
    not take from contype/conaffinity, it fell at its first footstrike.)"""
    from hzd_mj.product.input.gait_file import load_spec

    spec = load_spec(ROOT / "gaits" / "optimized.json")
    q0, dq0 = _walk_start(optimized_zd)
    w = api.walk_engine(api.contact_sim(P, DrakeSettings(friction=0.6, stiffness=1e9)), optimized_zd.gait, spec.controller, P, q0, dq0,
                        4, control_dt=1e-3, period_s=optimized_zd.period_s)
    assert not w.fell and len(w.strikes) == 4
    assert all(s.t_end - s.t_contact <= 5e-4 for s in w.strikes)
