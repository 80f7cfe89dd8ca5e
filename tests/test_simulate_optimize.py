"""Oracle tests of the full-order hybrid simulation and of the gait optimization.

Oracles: the periodic orbit of the zero dynamics (a closed-loop run started on it must stay on
it), the restricted Poincaré map ``zeta -> delta^2 zeta - V_zero(theta-)`` (a run started on the
manifold off the fixed point must follow it step by step), the seed's reported behaviour (its
gait "sinks" 3.5 cm per step and its stance foot pulls on the ground), and the physical
requirements of a gait checked directly on a dense sample of the optimized orbit.
"""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest

from hzd_mj.errors import OptimizationError, ParameterError, SpecError
from hzd_mj.hzd import gait as gait_mod, optimize, simulate, zero_dynamics as zdyn
from hzd_mj.hzd.controller import ControllerParams
from hzd_mj.model import impact, kinematics
from hzd_mj.model.params import BipedParams

P = BipedParams()
GAINS = ControllerParams()
SEED_F = np.array([-0.3478, -3.0765, 0.1520, 0.3604, 0.5711, 2.8535, 2.8806, 3.2398])
MU = 0.6

# A run started exactly on the periodic orbit: the integrator (rtol 1e-10, atol 1e-11) and the
# event location keep the state on the orbit to ~1e-9; the outputs stay at ~1e-10.
TOL_ON_ORBIT = 1e-6
TOL_OUTPUT = 1e-6
TOL_OUTPUT_RATE = 1e-5
# The swing foot is exactly on the ground at s = 1 for the optimized gait (q2- = -2 q1-).
TOL_DROP = 1e-9
TOL_FOOT_ON_GROUND = 1e-12
# The seed's swing foot is 3.5 cm below the ground at s = 1 (seed section 4.4 "sinking").
SEED_SINK_RANGE = (0.034, 0.036)
# Constraint violations SLSQP accepts (optimize checks 1e-6 on scaled constraints).
TOL_CONSTRAINT = 1e-6


@pytest.fixture(scope="module")
def seed():
    return gait_mod.from_seed_f(SEED_F, P)


@pytest.fixture(scope="module")
def opt_result(seed):
    return optimize.optimize_gait(seed[0], seed[1], P)


@pytest.fixture(scope="module")
def opt(opt_result):
    zd = zdyn.analyze(opt_result.gait, P)
    return opt_result.gait, zd


def distance_to(q, dq, q_star, dq_star) -> float:
    return float(np.linalg.norm(np.concatenate([np.asarray(q) - q_star, np.asarray(dq) - dq_star])))


def own_swing_foot(q) -> np.ndarray:
    q1, q2 = q[..., 0], q[..., 1]
    return P.r * np.stack([np.sin(q1 + q2) - np.sin(q1), np.cos(q1) - np.cos(q1 + q2)], axis=-1)


# ---------------------------------------------------------------------------------------
# full-order simulation of the optimized gait


@pytest.fixture(scope="module")
def nominal_run(opt):
    gait, zd = opt
    q0, dq0 = simulate.pre_impact_start(gait, zd.dtheta_minus)
    return simulate.simulate(gait, P, GAINS, simulate.SimulationParams(steps=3), q0, dq0)


def test_pre_impact_start_is_on_the_manifold(opt):
    gait, zd = opt
    q0, dq0 = simulate.pre_impact_start(gait, zd.dtheta_minus)
    assert q0[0] == gait.theta_minus and dq0[0] == zd.dtheta_minus
    np.testing.assert_allclose(q0[1:], gait.alpha[:, -1], atol=1e-14)
    slope = gait.degree * (gait.alpha[:, -1] - gait.alpha[:, -2]) / gait.delta_theta
    np.testing.assert_allclose(dq0[1:], slope * zd.dtheta_minus, rtol=1e-13)


def test_optimized_gait_walks_on_its_periodic_orbit(opt, nominal_run):
    gait, zd = opt
    res = nominal_run
    assert not res.fell and res.fall_reason is None and res.violations == []
    assert res.steps_completed == 3 and len(res.steps) == 3
    q_star, dq_star = simulate.pre_impact_start(gait, zd.dtheta_minus)
    for step in res.steps:
        assert step.duration == pytest.approx(zd.period_s, abs=TOL_ON_ORBIT)
        np.testing.assert_allclose(step.q_minus, q_star, atol=TOL_ON_ORBIT)
        np.testing.assert_allclose(step.dq_minus, dq_star, atol=TOL_ON_ORBIT)
        assert abs(step.stance_foot_drop_m) < TOL_DROP
        assert step.min_normal_force > 0 and step.max_friction_ratio <= MU
        assert step.old_foot_lift_velocity > 0
    assert np.max(np.abs(res.y)) < TOL_OUTPUT
    assert np.max(np.abs(res.dy)) < TOL_OUTPUT_RATE
    # the walk advances one step length per step, on flat ground
    feet = np.array([s.stance_foot_world for s in res.steps])
    np.testing.assert_allclose(np.diff(feet[:, 0]), zd.step_length_m, atol=TOL_ON_ORBIT)
    np.testing.assert_allclose(feet[:, 1], 0.0, atol=TOL_DROP)
    # the recorded trajectory is continuous in time and starts each step after the last
    assert np.all(np.diff(res.t) >= 0)
    assert res.t[-1] == pytest.approx(3 * zd.period_s, abs=3 * TOL_ON_ORBIT)


def test_run_samples_match_orbit_in_time(opt, nominal_run):
    gait, zd = opt
    res = nominal_run
    in_first = (res.step_index == 1) & (res.t > 0.02 * zd.period_s) & (res.t < 0.98 * zd.period_s)
    t = res.t[in_first]
    orb = zdyn.orbit_at(zd, zd.phase_at_time(t))
    np.testing.assert_allclose(res.q[in_first], orb.q, atol=TOL_ON_ORBIT)
    np.testing.assert_allclose(res.dq[in_first], orb.dq, atol=TOL_ON_ORBIT)
    np.testing.assert_allclose(res.u[in_first], orb.u, atol=1e-4 * np.max(np.abs(orb.u)))
    np.testing.assert_allclose(res.ground_force[in_first], orb.ground_force, atol=1e-4 * np.max(np.abs(orb.ground_force)))


def test_perturbed_start_follows_restricted_poincare_map_and_converges(opt):
    """Start on the manifold with dq1- scaled by 1.1: the seed's Figure 11 recovery.

    The optimum sits on its friction-cone constraint (|Ft|/Fn = mu somewhere in the step), so
    the faster first steps slightly exceed it: contact violations are recorded, not stopped.
    """
    gait, zd = opt
    n = 5
    q0, dq0 = simulate.pre_impact_start(gait, 1.1 * zd.dtheta_minus)
    sim = simulate.SimulationParams(steps=n, contact_violation="record")
    res = simulate.simulate(gait, P, GAINS, sim, q0, dq0)
    assert not res.fell and res.steps_completed == n
    q_star, dq_star = simulate.pre_impact_start(gait, zd.dtheta_minus)
    dist = [distance_to(q0, dq0, q_star, dq_star)] + [distance_to(s.q_minus, s.dq_minus, q_star, dq_star) for s in res.steps]
    assert all(b < a for a, b in zip(dist, dist[1:])), dist
    assert dist[-1] < 0.5 * dist[0]
    # on the manifold the full-order map is the restricted Poincaré map
    i_minus = float(zdyn.inertia(gait, np.asarray(gait.theta_minus), P))
    zeta = 0.5 * (i_minus * dq0[0]) ** 2
    for step in res.steps:
        zeta = zd.delta_zero**2 * zeta - zd.V_zero_minus
        assert step.dq_minus[0] == pytest.approx(-math.sqrt(2 * zeta) / abs(i_minus), rel=1e-6)
        assert step.q_minus[0] == pytest.approx(gait.theta_minus, abs=1e-6)
    assert np.max(np.abs(res.y)) < TOL_OUTPUT


def test_off_manifold_start_returns_to_manifold(opt):
    """dq2- and dq3- off the manifold: the PD law drives y to zero within the step."""
    gait, zd = opt
    q0, dq0 = simulate.pre_impact_start(gait, zd.dtheta_minus)
    dq0 = dq0 + np.array([0.0, 0.2, -0.1])
    res = simulate.simulate(gait, P, GAINS, simulate.SimulationParams(steps=3, contact_violation="record"), q0, dq0)
    assert res.steps_completed >= 2
    first = res.step_index == 1
    assert np.max(np.abs(res.dy[first][:3])) > 1e-2  # it did start off the manifold
    last = res.step_index == res.step_index[-1]
    assert np.max(np.abs(res.y[last])) < 1e-4


def test_extreme_start_falls_back_without_raising(opt):
    gait, _ = opt
    q0, dq0 = simulate.pre_impact_start(gait, -0.05)
    res = simulate.simulate(gait, P, GAINS, simulate.SimulationParams(steps=3), q0, dq0)
    assert res.fell and isinstance(res.fall_reason, str) and res.fall_reason
    assert "fell back" in res.fall_reason
    assert res.steps_completed == 0
    assert len(res.t) == len(res.q) == len(res.y) >= 2


def test_very_fast_start_falls_with_reason(opt):
    gait, _ = opt
    q0, dq0 = simulate.pre_impact_start(gait, -6.0)
    res = simulate.simulate(gait, P, GAINS, simulate.SimulationParams(steps=3), q0, dq0)
    assert res.fell and res.fall_reason
    assert res.steps_completed == 0


# ---------------------------------------------------------------------------------------
# the seed gait


def test_seed_gait_sinks_with_phase_guard(seed):
    gait, _ = seed
    zd = zdyn.analyze(gait, P)
    q0, dq0 = simulate.pre_impact_start(gait, zd.dtheta_minus)
    sim = simulate.SimulationParams(steps=10, guard="phase", contact_violation="record")
    res = simulate.simulate(gait, P, GAINS, sim, q0, dq0)
    assert not res.fell and res.steps_completed == 10
    sink = -own_swing_foot(gait.configuration(np.asarray(gait.theta_minus)))[1]
    for step in res.steps:
        assert SEED_SINK_RANGE[0] <= step.stance_foot_drop_m <= SEED_SINK_RANGE[1]
        assert step.stance_foot_drop_m == pytest.approx(sink, abs=1e-8)
        assert step.duration == pytest.approx(zd.period_s, abs=TOL_ON_ORBIT)
        assert step.min_normal_force < 0  # recorded, not stopped
    # the stance foot sinks 3.5 cm further every step
    feet = np.array([s.stance_foot_world for s in res.steps])
    np.testing.assert_allclose(feet[:, 1], -sink * np.arange(1, 11), atol=1e-7)
    assert res.violations and all("normal force" in v for v in res.violations)


def test_seed_gait_stops_on_negative_normal_force(seed):
    gait, _ = seed
    zd = zdyn.analyze(gait, P)
    q0, dq0 = simulate.pre_impact_start(gait, zd.dtheta_minus)
    res = simulate.simulate(gait, P, GAINS, simulate.SimulationParams(steps=10, guard="phase"), q0, dq0)
    assert res.fell
    assert "normal force" in res.fall_reason
    assert res.steps_completed == 0


def test_seed_gait_foot_strikes_at_mid_stance_with_foot_height_guard(seed):
    gait, _ = seed
    zd = zdyn.analyze(gait, P)
    q0, dq0 = simulate.pre_impact_start(gait, zd.dtheta_minus)
    sim = simulate.SimulationParams(steps=10, guard="foot_height", contact_violation="record")
    res = simulate.simulate(gait, P, GAINS, sim, q0, dq0)
    assert res.fell and res.steps_completed == 0
    assert "struck the ground" in res.fall_reason
    # where it ended: the swing foot on the ground, next to the stance foot
    foot = own_swing_foot(res.q[-1])
    assert abs(foot[1]) < 1e-9
    assert abs(foot[0]) < simulate.MIN_STEP_FRACTION * P.r
    # and the default contact check catches the pulling foot first
    res_stop = simulate.simulate(gait, P, GAINS, simulate.SimulationParams(steps=10), q0, dq0)
    assert res_stop.fell and res_stop.fall_reason


def test_simulation_params_validation():
    for kwargs, field in [
        ({"steps": 0}, "steps"),
        ({"steps": 2.0}, "steps"),
        ({"guard": "time"}, "guard"),
        ({"contact_violation": "ignore"}, "contact_violation"),
        ({"mu": -0.1}, "mu"),
        ({"sample_dt": math.nan}, "sample_dt"),
        ({"start": 0.0}, "start"),
        ({"start": 1e9}, "start.dq1_minus"),
        ({"max_step_time": 1e9}, "max_step_time"),
    ]:
        # the theory names its own parameter; the gait file's "simulation." is the product's (test_spec_cli.py)
        with pytest.raises(ParameterError) as info:
            simulate.SimulationParams(**kwargs)
        assert isinstance(info.value, SpecError) and info.value.parameter == field
        assert str(info.value) == f"{field}: {info.value.reason}" and "simulation." not in info.value.reason


# ---------------------------------------------------------------------------------------
# gait optimization


def test_optimized_gait_has_stable_fixed_point(opt, opt_result):
    gait, zd = opt
    assert zd.fixed_point_exists and zd.stable and zd.inertia_sign_constant
    assert zd.delta_zero**2 <= 1 - optimize.STABILITY_MARGIN + TOL_CONSTRAINT
    assert opt_result.dtheta_minus == pytest.approx(zd.dtheta_minus, rel=1e-6)
    assert gait_mod.impact_invariance_residual(gait, P) < 1e-12
    assert opt_result.max_violation <= TOL_CONSTRAINT


def test_optimized_gait_respects_contact_and_friction(opt):
    gait, zd = opt
    orb = zdyn.orbit_at(zd, np.linspace(0.0, 1.0, 1001))
    ft, fn = orb.ground_force[:, 0], orb.ground_force[:, 1]
    assert np.min(fn) > 0
    assert np.max(np.abs(ft) / fn) <= MU + TOL_CONSTRAINT
    q_minus, dq_minus = simulate.pre_impact_start(gait, zd.dtheta_minus)
    det = impact.impact_details(q_minus, dq_minus, P)
    assert det.impulse[1] > 0
    assert abs(det.impulse[0]) <= MU * det.impulse[1]
    assert det.old_stance_foot_velocity[1] > 0, "the trailing foot must lift off after impact"
    assert det.energy_loss > 0


def test_optimized_gait_swing_foot_geometry(opt):
    gait, zd = opt
    q_minus = gait.configuration(np.asarray(gait.theta_minus))
    assert abs(own_swing_foot(q_minus)[1]) < TOL_FOOT_ON_GROUND
    assert own_swing_foot(q_minus)[0] > 0
    s = np.linspace(0.55, 0.95, 201)
    height = own_swing_foot(gait.configuration(gait.theta(s)))[:, 1]
    assert np.min(height) > 0
    np.testing.assert_allclose(kinematics.swing_foot(gait.configuration(gait.theta(s)), P)[:, 1], height, atol=1e-14)


def test_optimization_lowers_cost(opt, opt_result):
    _, zd = opt
    # the seed's vector is infeasible (its stance foot pulls), so the start has a violation
    assert opt_result.start_violation > 1e-3
    # from a feasible start (the optimum itself, perturbed inside the feasible set) the cost cannot rise
    again = optimize.optimize_gait(opt_result.gait, opt_result.dtheta_minus * 1.02, BipedParams())
    if again.start_violation == 0.0:
        assert again.cost_u2 <= again.start_cost_u2 + 1e-9
    assert again.cost_u2 == pytest.approx(opt_result.cost_u2, rel=1e-5)
    # the reported cost is the cost of the returned orbit (search at lower resolution)
    assert opt_result.cost_u2 == pytest.approx(zdyn.step_cost(zd)["u2_integral"], rel=1e-4)


def _assert_fails_on_constraints(info) -> None:
    """The error is the constraints' (a large violation), not a mere iteration limit."""
    found = re.search(r"violation ([0-9.eE+-]+)", str(info.value))
    assert found and float(found.group(1)) > 1e-3, str(info.value)


@pytest.mark.slow
def test_unreachable_speed_raises_optimization_error(opt_result):
    """5 m/s on 1 m legs (Froude number 2.5): the hip's centripetal acceleration would exceed g."""
    with pytest.raises(OptimizationError) as info:
        optimize.optimize_gait(
            opt_result.gait, opt_result.dtheta_minus, P, optimize.OptimizeSpec(target_speed_mps=5.0)
        )
    _assert_fails_on_constraints(info)


@pytest.mark.slow
def test_unreachable_speed_from_seed_raises_optimization_error(seed):
    gait, dq1 = seed
    with pytest.raises(OptimizationError) as info:
        optimize.optimize_gait(gait, dq1, P, optimize.OptimizeSpec(target_speed_mps=50.0))
    _assert_fails_on_constraints(info)


def test_reachable_target_speed_is_met(opt, opt_result):
    _, zd = opt
    target = round(1.1 * zd.speed_mps, 3)
    res = optimize.optimize_gait(opt_result.gait, opt_result.dtheta_minus, P, optimize.OptimizeSpec(target_speed_mps=target))
    zd2 = zdyn.analyze(res.gait, P)
    assert zd2.fixed_point_exists and zd2.stable
    assert zd2.speed_mps == pytest.approx(target, rel=1e-6)
    assert own_swing_foot(res.gait.configuration(np.asarray(res.gait.theta_minus)))[1] == pytest.approx(0.0, abs=1e-12)
    orb = zdyn.orbit_at(zd2, np.linspace(0.0, 1.0, 401))
    assert np.min(orb.ground_force[:, 1]) > 0


@pytest.mark.parametrize(
    "field, value",
    [
        ("mu", 0.0),
        ("mu", -0.5),
        ("mu", math.nan),
        ("mu", True),
        ("clearance_m", -0.01),
        ("clearance_m", math.inf),
        ("torque_limit_Nm", 0.0),
        ("target_speed_mps", -1.0),
        ("target_speed_mps", "fast"),
        ("nodes", 5),
        ("nodes", 24.0),
        ("max_iter", 0),
    ],
)
def test_invalid_optimize_spec_raises_spec_error(field, value):
    with pytest.raises(ParameterError) as info:  # a SpecError naming the option, not its gait-file path
        optimize.OptimizeSpec(**{field: value})
    assert isinstance(info.value, SpecError) and info.value.parameter == field
    assert str(info.value).startswith(f"{field}: ") and "gait." not in str(info.value)


def test_optimize_spec_accepts_defaults_and_options():
    spec = optimize.OptimizeSpec(torque_limit_Nm=80.0, target_speed_mps=0.4, clearance_m=0.0)
    assert dataclasses.replace(spec, nodes=8).nodes == 8


def test_optimization_is_deterministic(seed, opt_result):
    gait, dq1 = seed
    again = optimize.optimize_gait(gait, dq1, P)
    np.testing.assert_array_equal(again.gait.alpha, opt_result.gait.alpha)
    assert again.gait.theta_minus == opt_result.gait.theta_minus
    assert again.gait.theta_plus == opt_result.gait.theta_plus
    assert again.dtheta_minus == opt_result.dtheta_minus
    assert again.cost_u2 == opt_result.cost_u2
    assert again.iterations == opt_result.iterations
