"""Tests of the MuJoCo twin's walk (``hzd_mj.twin``) and its footstrike comparison
(``hzd_mj.comparison``) on the optimized gait.

Oracles: the rigid plastic impact map (through ``velocity_error``, and MuJoCo's own energy and
contact impulses), the analytic period of the orbit, the control law evaluated here on the
logged states with the motor mapping re-derived here by virtual work, the control period, bit
identity of repeated runs, and the documented behaviour of MuJoCo's default contact (GUIDE.md:
restitution ~0.13-0.15, ~10 % velocity error).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from hzd_mj.engine.mujoco import coordinates, mjcf
from hzd_mj.engine.walk import walker
from hzd_mj.engine.experiments.comparison import compare
from hzd_mj.engine.settings import settings_from
from hzd_mj.hzd import controller
from hzd_mj.hzd.controller import ControllerParams
from hzd_mj.model.params import BipedParams

P = BipedParams()
GAINS = ControllerParams()
STEPS = 4

# The project's documented bound on a validation-preset footstrike (measured 0.007-0.017
# over the presets tried: 5e-5 s / solref (0.002, 5) and 2.5e-5 s / solref (0.001, 10)).
MAX_VELOCITY_ERROR = 0.02
# MuJoCo's kinetic-energy loss over the transient against the ideal map's (measured 0.98-0.99).
ENERGY_LOSS_RATIO_RANGE = (0.95, 1.05)
# Both references solve the same KKT system when the old foot lifts ("free"): rounding only.
TOL_TWO_CONTACT = 1e-9
# Total impulse of both feet over the transient against ideal + smooth (measured 0.019-0.037).
MAX_IMPULSE_ERROR = 0.05
# Peak penetration of a stiff overdamped strike (measured 0.7-1.4 mm), and no rebound (0.002-0.008).
MAX_PEAK_PENETRATION_M = 3e-3
MAX_RESTITUTION_VALIDATION = 0.05
# The MuJoCo walk speeds up slowly away from the analytic orbit (median period 3-6 % short
# over four steps); its first step starts on the orbit (0.5-1 % short).
PERIOD_REL = 0.10
FIRST_STEP_PERIOD_REL = 0.02
# Frictionless old foot: its tangential impulse must vanish (friction is mjMINMU = 1e-5 at most).
MAX_OLD_FOOT_TANGENTIAL_NS = 1e-9
# mujoco_default: GUIDE.md, "restitution of about 0.13 to 0.15", velocity error "near 10 %".
DEFAULT_RESTITUTION_RANGE = (0.08, 0.25)
MIN_DEFAULT_VELOCITY_ERROR = 0.03
# The twin's ControlLaw against controller.control: the same formulas, rounding only.
TOL_CONTROL_REL = 1e-9
# "Resting on the ground" (walker.walk docstring): at most twice MuJoCo's documented rest
# penetration g (1 - d0) timeconst^2 dampratio^2 (~10 um; 4/3 of it measured on two feet).
# The straight-legged scuff of the disabled swing foot is micrometres to a millimetre deep.
MAX_GRAZE_DEPTH_M = 0.02


def _walk(opt, settings, steps, gains=GAINS, dq_scale=1.0):
    gait, zd, q0, dq0 = opt
    model = mjcf.build_model(P, settings)
    result = walker.walk(model, gait, gains, P, settings, q0, dq_scale * dq0, steps, zd.period_s)
    return model, result


def _compare(opt, model, result, settings, gains=GAINS):
    return compare(result, opt[1], gains, settings, mjcf.Indices.of(model), model.opt.timestep).as_dict()


@pytest.fixture(scope="module")
def validation(opt):
    settings = settings_from("validation")
    model, result = _walk(opt, settings, STEPS)
    return model, result, _compare(opt, model, result, settings)


# ---------------------------------------------------------------------------------------
# the validation preset


@pytest.mark.slow
def test_validation_walk_completes(validation):
    _, r, cmp = validation
    assert not r.fell, r.fall_reason
    assert r.fall_reason is None
    assert r.steps_completed == STEPS
    assert len(cmp["impacts"]) == STEPS
    assert r.warnings == {}
    assert [i["new_stance_leg"] for i in cmp["impacts"]] == ["b", "a", "b", "a"]


@pytest.mark.slow
def test_validation_footstrikes_match_the_impact_map(validation):
    _, _, cmp = validation
    for imp in cmp["impacts"]:
        k = imp["index"]
        assert imp["velocity_error"] < MAX_VELOCITY_ERROR, (k, imp["velocity_error"])
        lo, hi = ENERGY_LOSS_RATIO_RANGE
        assert lo <= imp["energy_loss_ratio"] <= hi, (k, imp["energy_loss_ratio"])
        assert imp["impulse_total_error"] < MAX_IMPULSE_ERROR, (k, imp["impulse_total_error"])
        assert 0.0 < imp["peak_penetration_m"] < MAX_PEAK_PENETRATION_M, (k, imp["peak_penetration_m"])
        assert imp["restitution"] is not None and imp["restitution"] < MAX_RESTITUTION_VALIDATION
        assert not imp["transient_capped"]


def test_two_contact_reference_equals_ideal_map_when_old_foot_lifts(validation):
    _, _, cmp = validation
    free = [imp for imp in cmp["impacts"] if imp["two_contact_modes"] and imp["two_contact_modes"]["old"] == "free"]
    assert free, "no footstrike where the two-contact reference lifts the old foot"
    for imp in free:
        assert imp["velocity_error_two_contact"] == pytest.approx(imp["velocity_error"], abs=TOL_TWO_CONTACT)
        np.testing.assert_allclose(imp["dq_plus_two_contact"], imp["dq_plus_ideal"], atol=TOL_TWO_CONTACT)


def test_validation_step_period_matches_analytic(opt, validation):
    zd = opt[1]
    _, r, cmp = validation
    assert cmp["summary"]["period_s"] == pytest.approx(zd.period_s, rel=PERIOD_REL)
    assert r.strikes[0].t_contact == pytest.approx(zd.period_s, rel=FIRST_STEP_PERIOD_REL)


def test_stance_foot_starts_resting_on_the_ground(opt, validation):
    model, r, _ = validation
    settings = settings_from("validation")
    (timeconst, dampratio), d0 = settings.solref, settings.solimp[0]
    rest = P.g * (1 - d0) * timeconst**2 * dampratio**2
    start_pen = r.log["pen_a"][0]
    sunk = 2 * settings.foot_radius * (1 - math.cos(opt[2][0]))  # what the sign error gives
    assert start_pen <= 2 * rest, (start_pen, rest, sunk)


def test_grazes_are_reported(validation):
    _, r, _ = validation
    assert isinstance(r.grazes, list) and len(r.grazes) >= 1
    for graze in r.grazes:
        assert set(graze) >= {"step", "t_start", "depth_m"}
        assert graze["depth_m"] >= 0.0
        assert 1 <= graze["step"] <= STEPS
    assert max(g["depth_m"] for g in r.grazes) < MAX_GRAZE_DEPTH_M
    # the mid-stance scuff of a later step, not only something at the start of the walk
    strikes = [s.t_contact for s in r.strikes]
    mid_stance = [
        g for g in r.grazes if any(a < g["t_start"] < b for a, b in zip(strikes[:-1], strikes[1:]))
    ]
    assert mid_stance, r.grazes


def test_walk_restores_the_model(opt):
    settings = settings_from("validation", old_foot_frictionless=True)
    model = mjcf.build_model(P, settings)
    before = (model.geom_contype.copy(), model.geom_conaffinity.copy(), model.geom_friction.copy())
    gait, zd, q0, dq0 = opt
    walker.walk(model, gait, GAINS, P, settings, q0, dq0, 1, zd.period_s)
    np.testing.assert_array_equal(model.geom_contype, before[0])
    np.testing.assert_array_equal(model.geom_conaffinity, before[1])
    np.testing.assert_array_equal(model.geom_friction, before[2])


# ---------------------------------------------------------------------------------------
# the frictionless old-foot switch


@pytest.fixture(scope="module")
def frictionless(opt):
    settings = settings_from("validation", old_foot_frictionless=True)
    model, result = _walk(opt, settings, STEPS)
    return model, result, _compare(opt, model, result, settings)


@pytest.mark.slow
def test_frictionless_old_foot_still_walks(frictionless):
    _, r, cmp = frictionless
    assert not r.fell, r.fall_reason
    assert r.steps_completed == STEPS
    for imp in cmp["impacts"]:
        assert imp["velocity_error"] < MAX_VELOCITY_ERROR, (imp["index"], imp["velocity_error"])


@pytest.mark.slow
def test_frictionless_switch_removes_old_foot_friction(frictionless, validation):
    _, _, cmp = frictionless
    for imp in cmp["impacts"]:
        assert abs(imp["impulse_old_foot_Ns"][0]) < MAX_OLD_FOOT_TANGENTIAL_NS, (imp["index"], imp["impulse_old_foot_Ns"])
    baseline = [imp["velocity_error"] for imp in validation[2]["impacts"]]
    assert [imp["velocity_error"] for imp in cmp["impacts"]] != baseline


# ---------------------------------------------------------------------------------------
# MuJoCo's default contact


def test_mujoco_default_shows_the_documented_gap(opt, validation):
    settings = settings_from("mujoco_default")
    model, r = _walk(opt, settings, STEPS)
    if r.fell:
        assert isinstance(r.fall_reason, str) and r.fall_reason
    cmp = _compare(opt, model, r, settings)
    assert len(cmp["impacts"]) >= 1
    restitution = np.median([i["restitution"] for i in cmp["impacts"]])
    lo, hi = DEFAULT_RESTITUTION_RANGE
    assert lo <= restitution <= hi
    default_error = np.median([i["velocity_error"] for i in cmp["impacts"]])
    assert default_error > MIN_DEFAULT_VELOCITY_ERROR
    assert default_error > np.median([i["velocity_error"] for i in validation[2]["impacts"]])


# ---------------------------------------------------------------------------------------
# falls


@pytest.mark.slow
def test_no_feedback_falls_with_a_reason(opt):
    _, r = _walk(opt, settings_from("validation"), STEPS, gains=ControllerParams(kp=(0, 0), kd=(0, 0)))
    assert r.fell
    assert isinstance(r.fall_reason, str) and r.fall_reason
    assert r.steps_completed < STEPS


def test_slow_start_returns_a_result(opt):
    _, r = _walk(opt, settings_from("validation"), STEPS, dq_scale=0.2)
    assert isinstance(r, walker.WalkResult)
    assert r.steps_completed <= STEPS
    if r.fell:
        assert isinstance(r.fall_reason, str) and r.fall_reason
    assert len(r.log["t"]) > 0 and np.all(np.isfinite(r.log["qpos"]))


# ---------------------------------------------------------------------------------------
# the control law and its rate


def test_twin_applies_the_control_law(opt, validation):
    """ctrl at each tick = controller.control on the logged state, mapped to the hip motors by
    virtual work: the swing hip angle is q2 - q3 and the stance hip angle is -q3, so
    tau_swing = u2 and tau_stance = -u2 - u3."""
    gait = opt[0]
    model, r, _ = validation
    idx = mjcf.Indices.of(model)
    log = r.log
    stance = log["stance"].astype(int)
    states = [coordinates.seed_state(qp, qv, idx, s) for qp, qv, s in zip(log["qpos"], log["qvel"], stance)]
    q = np.array([s[0] for s in states])
    dq = np.array([s[1] for s in states])
    u = controller.control(gait, GAINS, q, dq, P).u
    expected = np.zeros_like(log["ctrl"])
    rows = np.arange(len(stance))
    expected[rows, stance] = -u[:, 0] - u[:, 1]
    expected[rows, 1 - stance] = u[:, 0]
    assert len(rows) > 1000
    scale = np.max(np.abs(expected))
    assert np.max(np.abs(log["ctrl"] - expected)) <= TOL_CONTROL_REL * scale


@pytest.mark.slow
def test_control_rate_is_separate_from_physics(opt):
    settings = settings_from("validation", control_dt=2e-3)
    per_tick = round(2e-3 / settings.timestep)  # 40 at 5e-5 s, 80 at 2.5e-5 s
    assert per_tick > 1 and settings.substeps == per_tick
    model, r = _walk(opt, settings, 2)
    assert not r.fell, r.fall_reason
    assert r.steps_completed == 2
    h = model.opt.timestep
    np.testing.assert_allclose(np.diff(r.log["t"]), settings.control_dt, atol=1e-9)
    updates = 0
    for strike in r.strikes:
        fine = strike.fine.arrays()
        np.testing.assert_allclose(np.diff(fine["t"]), h, atol=1e-9)  # every physics step
        tick = fine["tick"].astype(bool)
        on_grid = np.round(fine["t"] / h).astype(int) % per_tick == 0  # ticks at t = k control_dt
        np.testing.assert_array_equal(tick, on_grid)
        held = ~tick[1:]
        np.testing.assert_array_equal(fine["ctrl"][1:][held], fine["ctrl"][:-1][held])  # zero-order hold
        changed = np.any(fine["ctrl"][1:] != fine["ctrl"][:-1], axis=1)
        updates += int(np.count_nonzero(changed & tick[1:]))
    assert updates >= 1  # and it does update at ticks


@pytest.mark.slow
def test_walk_is_deterministic(opt):
    settings = settings_from("validation")
    _, a = _walk(opt, settings, 2)
    _, b = _walk(opt, settings, 2)
    assert a.log["qpos"].shape == b.log["qpos"].shape
    np.testing.assert_array_equal(a.log["qpos"], b.log["qpos"])
    np.testing.assert_array_equal(a.log["ctrl"], b.log["ctrl"])


LOADED_OLD_FOOT = dict(solref=(0.002, 10.0), timestep=5e-5)
"""A softer, more damped contact: its ~40 um steady penetration keeps the old stance foot loaded
for over a millisecond after the new foot strikes (docs/mujoco.md, 'the old stance foot')."""
LOADED_ERROR_MIN = 0.03
"""Measured 0.07-0.10 from the second footstrike on: the old foot's friction acts in the impact."""
SWITCHED_ERROR_MAX = 0.005
"""Measured 0.0040-0.0043 with the old foot frictionless (the issue's 0.5 % bound)."""


@pytest.mark.slow
def test_old_foot_friction_is_the_floor_when_the_old_foot_stays_loaded(opt):
    """The diagnostic switch isolates the cause: with the old foot loaded at impact its friction
    sets the error floor; without friction there, the same contact matches the map again."""
    errors = {}
    for switch in (False, True):
        settings = settings_from("validation", old_foot_frictionless=switch, **LOADED_OLD_FOOT)
        model, result = _walk(opt, settings, 3)
        assert result.steps_completed == 3, result.fall_reason
        impacts = _compare(opt, model, result, settings)["impacts"]
        errors[switch] = [i["velocity_error"] for i in impacts[1:]]  # strike 1 starts from a released foot
        held = [i["old_foot_liftoff_after_s"] for i in impacts[1:]]
        assert min(held) > 5 * settings.timestep  # the old foot really stays on the ground
    assert min(errors[False]) > LOADED_ERROR_MIN, errors
    assert max(errors[True]) < SWITCHED_ERROR_MAX, errors
