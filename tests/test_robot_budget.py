"""A described robot's gait budget (engine/experiments/robot_budget.py) and the zero dynamics'
energy and flow time it stands on (hzd/robot_zero_dynamics.py), against oracles that do not use
V_zero's series: the (theta, sigma) ODE integrated by scipy, and the full-order analytic closed
loop. RABBIT and the seed's biped from their descriptions."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from test_robot_hzd import _rabbit, _three_link

from hzd_mj.engine.experiments import robot_budget as rb
from hzd_mj.hzd import robot_walk as rw
from hzd_mj.hzd import robot_zero_dynamics as rz


def _robot(which):
    return _rabbit() if which == "rabbit" else _three_link(which)[2:]


def _ode_time(model, gait, e_start: float, e_end: float) -> float:
    """theta+ to theta- of d theta/dt = sigma / I, d sigma/dt = -G_N + g / (Delta theta I), which
    raises E by g = e_end - e_start linearly in s (dE/dt = sigma * g / (Delta theta I) = g ds/dt)."""
    N = gait.outputs.unactuated
    g, span = e_end - e_start, gait.delta_theta

    def inertia(theta):
        return float(rz.inertia(model, gait, np.asarray(theta)))

    def rhs(_t, x):
        i = inertia(x[0])
        return [x[1] / i, -float(model.gravity_vector(gait.configuration(np.asarray(x[0])))[N]) + g / (span * i)]

    i_plus = inertia(gait.theta_plus)
    sigma = math.copysign(math.sqrt(2.0 * e_start), span * i_plus)  # V_zero(theta+) = 0
    hit = lambda _t, x: x[0] - gait.theta_minus  # noqa: E731
    hit.terminal = True  # type: ignore[attr-defined]
    sol = solve_ivp(rhs, (0.0, 5.0), [gait.theta_plus, sigma], events=hit, rtol=1e-12, atol=1e-12, method="DOP853")
    assert sol.t_events[0].size, "the zero dynamics did not finish the step"
    return float(sol.t_events[0][0])


@pytest.mark.parametrize("which", ["rabbit", "optimized_resolved"])
@pytest.mark.parametrize("shift,gain", [(0.0, 0.0), (-0.03, 0.0), (0.02, -0.01)])
def test_the_flow_time_is_the_zero_dynamics_ode_s(which, shift, gain):
    model, gait = _robot(which)
    zd = rz.analyze(model, gait)
    e0 = zd.zeta_plus * (1.0 + shift)
    e1 = e0 + gain * zd.zeta_plus
    assert rz.flow_time(zd, e0, e1) == pytest.approx(_ode_time(model, gait, e0, e1), rel=1e-8)


def test_the_flow_time_is_infinite_when_the_robot_cannot_finish_the_step():
    model, gait = _rabbit()
    zd = rz.analyze(model, gait)
    assert math.isinf(rz.flow_time(zd, 0.5 * zd.K))


@pytest.mark.parametrize("which", ["rabbit", "optimized_resolved"])
def test_the_energy_is_constant_along_the_full_order_closed_loop_on_the_orbit(which):
    """From the orbit's post-impact state the full-order closed loop stays on the manifold, where
    E (sigma from D dq, V_zero from its series) is conserved and equal to zeta+."""
    model, gait = _robot(which)
    zd = rz.analyze(model, gait)
    q_minus, dq_minus = rw.fixed_point_state(zd)
    imp = model.impact(q_minus, dq_minus)
    st = rw.step(model, gait, rw.Gains.critically_damped(model.n - 1, 0.05), imp.q_plus, imp.dq_plus, sample_dt=0.01)
    assert st.ended == "guard"
    e = np.array([rz.energy(zd, q, rz.momentum(model, gait, q, dq)) for q, dq in zip(st.q, st.dq)])
    assert np.max(np.abs(e / zd.zeta_plus - 1.0)) < 1e-7
    # E before the impact and after it, through the impact map: E- = zeta- + V-, E+ = delta^2 zeta-
    e_minus = rz.energy(zd, q_minus, rz.momentum(model, gait, q_minus, dq_minus))
    assert e_minus == pytest.approx(zd.zeta_minus + zd.V_zero_minus, rel=1e-9)
    # the unpinned momentum with the foot at rest is the pinned one
    v = np.concatenate([imp.dq_plus, [0.0, 0.0]])
    assert rz.momentum(model, gait, imp.q_plus, v) == pytest.approx(rz.momentum(model, gait, imp.q_plus, imp.dq_plus), rel=1e-12)


def test_with_no_gains_the_budget_predicts_the_orbit():
    model, gait = _rabbit()
    zd = rz.analyze(model, gait)
    assert rb.fixed_point_energy(zd, {}) == pytest.approx(zd.zeta_plus, rel=1e-12)
    assert abs(rb.predicted_gap(zd, {})) < 1e-10
    # a loss of E per step lengthens the step, through the fixed point: each gain's sign and order
    assert rb.predicted_gap(zd, {"footstrike": -1.0}) > 0 and rb.predicted_gap(zd, {"stance": -1.0}) > 0


@pytest.mark.slow
def test_rabbits_budget_on_mujoco_predicts_its_converged_gap():
    """RABBIT's MuJoCo walk (20 footstrikes, the validation preset): the gains' fixed point is
    where the walk's energy converged (a check of the step-to-step map against the footstrikes
    themselves), and the predicted gap is the measured one within 0.5 points (measured here on
    MuJoCo 4.2.0: +2.571 against +2.784, a closure of +0.21 points, docs/robots.md)."""
    from hzd_mj.engine.walk.robot_walker import walk_on_mujoco

    model, gait = _rabbit()
    zd = rz.analyze(model, gait)
    walk = walk_on_mujoco(model, zd, rw.Gains.critically_damped(4, 0.05), 20)
    b = rb.robot_gait_budget(zd, walk.footstrikes, walk.periods_s)
    assert b["available"], b["reason"]
    late = np.array(b["e_end"][-5:])
    spread = math.sqrt(sum(v**2 for v in b["gain_uncertainties"].values())) / (1.0 - zd.delta_zero**2)
    assert abs(b["fixed_point_energy"] - float(np.mean(late))) < 3.0 * spread + float(np.std(late))
    assert abs(b["closure"]) < 0.005
    assert b["period_gap_predicted_uncertainty"] > 0.0 and b["steps_used"] == 10
