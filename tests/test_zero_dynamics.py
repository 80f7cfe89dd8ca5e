"""Oracle tests of the zero dynamics, its restricted Poincaré map and the periodic orbit.

Oracles, independent of the closed forms in ``zero_dynamics``: the one-degree-of-freedom
equations of motion integrated numerically in (theta, sigma) with sigma the angular momentum
about the stance foot (``dsigma/dt = -G1`` because D does not depend on q1); the impact map
applied to that numerical solution; scipy quadrature; the centre of mass differentiated in
time; the vectorized control law evaluated on the orbit.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp
from scipy.optimize import minimize_scalar

from hzd_mj.hzd import controller, gait as gait_mod, optimize, zero_dynamics as zdyn
from hzd_mj.model import dynamics, impact, kinematics
from hzd_mj.model.params import BipedParams

P = BipedParams()
SEED_F = np.array([-0.3478, -3.0765, 0.1520, 0.3604, 0.5711, 2.8535, 2.8806, 3.2398])

# DOP853 at rtol = atol = 1e-13 over one step of ~1 s: the period and sigma- are accurate to
# ~1e-11; the Chebyshev series of degree 48 are at round-off. Margin of a thousand.
ODE_RTOL = 1e-13
ODE_ATOL = 1e-12
TOL_PERIOD = 1e-8
TOL_REL = 1e-8
# scipy quad of a smooth integrand (epsabs 1e-11, epsrel 1e-12) vs the Chebyshev series: both ~1e-12 of
# V's scale O(1e3).
TOL_V_REL = 1e-10
# I' by a central difference with h = 1e-6: truncation ~1e-12, rounding ~eps/h ~ 1e-10,
# multiplied by dtheta^2 <= 9 and compared with |G1| ~ O(100) N m.
TOL_SIGMA_DOT = 1e-6
# u on the manifold: the feed-forward vs the PD law's inversion, O(100) N m, rounding only.
TOL_U_REL = 1e-9
# Fourth-order differences in time with h = 1e-3 s over steps of 0.4 to 1.3 s (rates up to
# ~16 rad/s in the motion's harmonics): first derivative truncation ~h^4/30 |q^(5)| ~ 3e-8,
# second ~h^4/90 |x^(6)| ~ 1e-7 m/s^2; rounding ~1e-14/h^2 ~ 1e-8 (phase_at_time inverts to
# 1e-14 in s). Force tolerance relative to the largest force (M g ~ 400 N).
FD_DT = 1e-3
TOL_GRF = 1e-6
# Velocity with h = 5e-4 s: truncation ~1e-8 rad/s, rounding ~1e-14/h ~ 1e-11.
FD_DT_VEL = 5e-4
TOL_VEL = 1e-7
# phase_at_time: Newton on a degree-48 Chebyshev series.
TOL_PHASE = 1e-12
# Trapezoid with 20001 points of a smooth function over one step: ~1e-9 relative.
TOL_TRAPZ_REL = 1e-6
# Positive work integrates |tau omega|, which has kinks where a joint power changes sign: Gauss
# quadrature then converges only algebraically (the package uses 256 nodes; 32 nodes were off by
# 2e-3 on the optimized gait), so the comparison keeps a margin for that.
TOL_WORK_REL = 5e-3
# Seed gait: the printed numbers give delta_zero = 0.82.
SEED_DELTA_ZERO = 0.82
SEED_DELTA_ZERO_TOL = 0.005


# ---------------------------------------------------------------------------------------
# fixtures and the oracle


@pytest.fixture(scope="module")
def seed():
    gait, dq1 = gait_mod.from_seed_f(SEED_F, P)
    return gait, dq1


@pytest.fixture(scope="module")
def optimized(seed):
    res = optimize.optimize_gait(seed[0], seed[1], P)
    return res.gait


@pytest.fixture(scope="module", params=["optimized", "seed"])
def gait(request, seed, optimized):
    return optimized if request.param == "optimized" else seed[0]


@pytest.fixture(scope="module")
def zd(gait):
    out = zdyn.analyze(gait, P)
    assert out.fixed_point_exists
    return out


def own_inertia(gait, theta) -> float:
    """I(theta): angular momentum about the stance foot per unit dtheta on the manifold."""
    theta = np.asarray(theta, dtype=float)
    q = gait.configuration(theta)
    return float(dynamics.angular_momentum_about_stance_foot(q, gait.configuration_derivative(theta), P))


def own_g1(gait, theta) -> float:
    return float(dynamics.gravity_vector(gait.configuration(np.asarray(theta, dtype=float)), P)[0])


def own_rhs(gait):
    def rhs(_t, x):
        theta, sigma = x
        return [sigma / own_inertia(gait, theta), -own_g1(gait, theta)]

    return rhs


def integrate_step(gait, sigma_plus: float, t_eval=None, t_max: float = 10.0):
    """From (theta+, sigma+) until theta reaches theta- (or the leg stops: sigma = 0)."""

    def reach(_t, x):
        return x[0] - gait.theta_minus

    reach.terminal = True

    def stop(_t, x):
        return x[1]

    stop.terminal = True
    return solve_ivp(
        own_rhs(gait),
        (0.0, t_max),
        [gait.theta_plus, sigma_plus],
        method="DOP853",
        rtol=ODE_RTOL,
        atol=ODE_ATOL,
        events=[reach, stop],
        t_eval=t_eval,
    )


def impact_sigma(gait, sigma_minus: float):
    """Apply the impact map to the manifold state at theta- with momentum sigma-."""
    theta = np.asarray(gait.theta_minus)
    q = gait.configuration(theta)
    dq = gait.configuration_derivative(theta) * (sigma_minus / own_inertia(gait, theta))
    q_plus, dq_plus, _ = impact.impact_map(q, dq, P)
    return float(dynamics.angular_momentum_about_stance_foot(q_plus, dq_plus, P)), q_plus, dq_plus


def sigma_from_zeta(gait, zeta: float, theta: float) -> float:
    """The sigma of kinetic-energy-like zeta = sigma^2/2 that moves theta toward theta-."""
    sgn = math.copysign(1.0, gait.delta_theta) * math.copysign(1.0, own_inertia(gait, theta))
    return sgn * math.sqrt(2.0 * zeta)


# ---------------------------------------------------------------------------------------
# the oracle ODE against analyze()


def test_inertia_is_angular_momentum_per_unit_rate(gait):
    theta = gait.theta(np.linspace(0.0, 1.0, 9))
    want = [own_inertia(gait, t) for t in theta]
    np.testing.assert_allclose(zdyn.inertia(gait, theta, P), want, rtol=1e-13)


def test_period_and_pre_impact_energy_match_numerical_zero_dynamics(gait, zd):
    sigma_plus = sigma_from_zeta(gait, zd.zeta_plus, gait.theta_plus)
    assert zd.dtheta_plus == pytest.approx(sigma_plus / own_inertia(gait, gait.theta_plus), rel=1e-12)
    sol = integrate_step(gait, sigma_plus)
    assert sol.status == 1 and len(sol.t_events[0]) == 1, "the oracle should reach theta-"
    t_minus = sol.t_events[0][0]
    sigma_minus = sol.y_events[0][0][1]
    assert t_minus == pytest.approx(zd.period_s, abs=TOL_PERIOD)
    assert 0.5 * sigma_minus**2 == pytest.approx(zd.zeta_minus, rel=TOL_REL)
    assert sigma_minus / own_inertia(gait, gait.theta_minus) == pytest.approx(zd.dtheta_minus, rel=TOL_REL)


def test_impact_scales_momentum_by_delta_zero_and_orbit_is_periodic(gait, zd):
    sigma_plus = sigma_from_zeta(gait, zd.zeta_plus, gait.theta_plus)
    first = integrate_step(gait, sigma_plus)
    sigma_minus = first.y_events[0][0][1]
    sigma_plus_2, q_plus, dq_plus = impact_sigma(gait, sigma_minus)
    assert sigma_plus_2 == pytest.approx(zd.delta_zero * sigma_minus, rel=1e-12)
    assert sigma_plus_2 == pytest.approx(sigma_plus, rel=TOL_REL)
    # the impact lands on the manifold (impact invariance) at dtheta+
    theta_p = np.asarray(gait.theta_plus)
    np.testing.assert_allclose(q_plus, gait.configuration(theta_p), atol=1e-12)
    np.testing.assert_allclose(dq_plus, gait.configuration_derivative(theta_p) * zd.dtheta_plus, rtol=TOL_REL, atol=1e-10)
    # one more step returns to the same pre-impact state in the same time
    second = integrate_step(gait, sigma_plus_2)
    assert second.y_events[0][0][1] == pytest.approx(sigma_minus, rel=TOL_REL)
    assert second.t_events[0][0] == pytest.approx(first.t_events[0][0], abs=TOL_PERIOD)


def test_phase_at_time_matches_numerical_zero_dynamics(gait, zd):
    t_eval = np.linspace(0.0, zd.period_s, 23)[1:-1]
    sol = integrate_step(gait, sigma_from_zeta(gait, zd.zeta_plus, gait.theta_plus), t_eval=t_eval)
    s_ode = gait.phase(sol.y[0])
    np.testing.assert_allclose(zd.phase_at_time(sol.t), s_ode, rtol=0, atol=1e-9)
    np.testing.assert_allclose(zd.time(s_ode), sol.t, rtol=0, atol=1e-9)


# ---------------------------------------------------------------------------------------
# V_zero, K and the sigma form of the unactuated row


def own_v(gait, s: float) -> float:
    val, _ = quad(
        lambda th: own_inertia(gait, th) * own_g1(gait, th),
        gait.theta_plus,
        float(gait.theta(s)),
        epsabs=1e-11,
        epsrel=1e-12,
        limit=200,
    )
    return val


def test_v_zero_matches_quadrature(gait, zd):
    s = np.array([0.0, 0.13, 0.37, 0.5, 0.71, 0.92, 1.0])
    want = np.array([own_v(gait, si) for si in s])
    scale = max(1.0, np.max(np.abs(want)))
    np.testing.assert_allclose(zd.V(s), want, rtol=0, atol=TOL_V_REL * scale)
    assert zd.V_zero_minus == pytest.approx(want[-1], abs=TOL_V_REL * scale)


def test_k_is_the_maximum_of_v_zero(gait, zd):
    grid = np.linspace(0.0, 1.0, 2001)
    v = zd.V(grid)
    i = int(np.argmax(v))
    best = v[i]
    if 0 < i < len(grid) - 1:
        res = minimize_scalar(lambda s: -own_v(gait, s), bounds=(grid[i - 1], grid[i + 1]), method="bounded",
                              options={"xatol": 1e-10})
        best = max(best, -res.fun)
    best = max(best, own_v(gait, 0.0), own_v(gait, 1.0))
    assert zd.K == pytest.approx(best, abs=1e-8 * max(1.0, abs(best)))


def test_theta_acceleration_agrees_with_momentum_balance(gait):
    """d sigma / dt = I'(theta) dtheta^2 + I ddtheta must equal -G1 at ANY (theta, dtheta)."""
    rng = np.random.default_rng(21)
    h = 1e-6
    for _ in range(12):
        theta = float(gait.theta(rng.uniform(0.0, 1.0)))
        dtheta = float(rng.uniform(-3.0, 3.0))
        ddtheta = float(zdyn.theta_acceleration(gait, np.asarray(theta), np.asarray(dtheta), P))
        di = (own_inertia(gait, theta + h) - own_inertia(gait, theta - h)) / (2 * h)
        sigma_dot = di * dtheta**2 + own_inertia(gait, theta) * ddtheta
        g1 = own_g1(gait, theta)
        assert sigma_dot == pytest.approx(-g1, abs=TOL_SIGMA_DOT * max(1.0, abs(g1)))


def test_rhs_matches_oracle(gait):
    rng = np.random.default_rng(22)
    for _ in range(5):
        theta = float(gait.theta(rng.uniform(0.0, 1.0)))
        sigma = float(rng.uniform(-80.0, 80.0))
        np.testing.assert_allclose(zdyn.rhs(gait, theta, sigma, P), own_rhs(gait)(0.0, [theta, sigma]), rtol=1e-13)


# ---------------------------------------------------------------------------------------
# restricted Poincaré map


def oracle_poincare(gait, zeta_minus: float) -> float:
    """Pre-impact zeta -> next pre-impact zeta by the impact map and the integrated ODE."""
    sigma_minus = sigma_from_zeta(gait, zeta_minus, gait.theta_minus)
    sigma_plus, _, _ = impact_sigma(gait, sigma_minus)
    sol = integrate_step(gait, sigma_plus)
    assert sol.status == 1 and len(sol.t_events[0]) == 1
    return 0.5 * sol.y_events[0][0][1] ** 2


def test_poincare_map_converges_geometrically_with_ratio_delta_squared(gait, zd):
    assert zd.stable and zd.poincare_eigenvalue == pytest.approx(zd.delta_zero**2)
    zeta = 1.3 * zd.zeta_minus
    errors = [zeta - zd.zeta_minus]
    for _ in range(4):
        nxt = oracle_poincare(gait, zeta)
        assert nxt == pytest.approx(zd.delta_zero**2 * zeta - zd.V_zero_minus, rel=TOL_REL)
        zeta = nxt
        errors.append(zeta - zd.zeta_minus)
    ratios = np.array(errors[1:]) / np.array(errors[:-1])
    np.testing.assert_allclose(ratios, zd.delta_zero**2, rtol=1e-5)
    assert abs(errors[-1]) < 0.5 * abs(errors[0])


@pytest.mark.parametrize(
    "torso, why",
    [(3.8, "K too large"), (4.0, "gravity does net negative work")],
)
def test_no_fixed_point_for_torso_leaning_back(torso, why):
    """The seed gait with the torso tilted far back: it cannot get over mid-stance."""
    f = SEED_F.copy()
    f[5:8] = torso
    gait, _ = gait_mod.from_seed_f(f, P)
    zd = zdyn.analyze(gait, P)
    assert zd.inertia_sign_constant
    assert not zd.fixed_point_exists and not zd.stable
    assert math.isnan(zd.period_s) and math.isnan(zd.zeta_minus)
    with pytest.raises(ValueError):
        zdyn.orbit_at(zd, np.array([0.5]))
    # the oracle agrees: the would-be fixed point of zeta- is either negative, or the leg
    # stops (sigma = 0) before theta- when started from it
    candidate = -own_v(gait, 1.0) / (1.0 - zd.delta_zero**2)
    if why == "gravity does net negative work":
        assert candidate < 0
    else:
        assert candidate > 0
        sol = integrate_step(gait, sigma_from_zeta(gait, zd.delta_zero**2 * candidate, gait.theta_plus))
        assert len(sol.t_events[1]) == 1 and len(sol.t_events[0]) == 0, "the stance leg should stop"


# ---------------------------------------------------------------------------------------
# the orbit's full state, inputs and ground force


def test_controller_on_orbit_gives_feed_forward(zd):
    orb = zdyn.orbit_at(zd, np.linspace(0.0, 1.0, 41))
    gains = controller.ControllerParams((300.0, 150.0), (30.0, 12.0))
    out = controller.control(zd.gait, gains, orb.q, orb.dq, P)
    np.testing.assert_allclose(out.y, 0.0, atol=1e-13)
    np.testing.assert_allclose(out.dy, 0.0, atol=1e-12)
    np.testing.assert_allclose(out.u, orb.u, rtol=0, atol=TOL_U_REL * np.max(np.abs(orb.u)))
    ddq = dynamics.forward_dynamics(orb.q, orb.dq, orb.u, P)
    np.testing.assert_allclose(ddq, orb.ddq, rtol=0, atol=1e-9 * max(1.0, np.max(np.abs(orb.ddq))))
    np.testing.assert_allclose(orb.motor_torque, orb.u @ dynamics.MOTOR_FROM_U.T, atol=1e-12)
    np.testing.assert_allclose(orb.swing_foot, kinematics.swing_foot(orb.q, P), atol=1e-15)


def _com_at_times(zd, t):
    s = zd.phase_at_time(t)
    return kinematics.center_of_mass(zd.gait.configuration(zd.gait.theta(s)), P)


def test_orbit_velocity_and_ground_force_match_time_differences(zd):
    t = np.linspace(0.05, 0.95, 9) * zd.period_s
    orb = zdyn.orbit_at(zd, zd.phase_at_time(t))
    np.testing.assert_allclose(orb.t, t, atol=TOL_PHASE)
    h = FD_DT
    c = {k: _com_at_times(zd, t + k * h) for k in (-2, -1, 0, 1, 2)}
    acc = (-c[2] + 16 * c[1] - 30 * c[0] + 16 * c[-1] - c[-2]) / (12 * h**2)
    want = P.total_mass * acc + np.array([0.0, P.total_mass * P.g])
    np.testing.assert_allclose(orb.ground_force, want, rtol=0, atol=TOL_GRF * np.max(np.abs(want)))
    # velocity of the configuration by the same stencil (first derivative)
    h = FD_DT_VEL
    qs = {k: zd.gait.configuration(zd.gait.theta(zd.phase_at_time(t + k * h))) for k in (-2, -1, 1, 2)}
    dq = (-qs[2] + 8 * qs[1] - 8 * qs[-1] + qs[-2]) / (12 * h)
    np.testing.assert_allclose(orb.dq, dq, rtol=0, atol=TOL_VEL * max(1.0, np.max(np.abs(orb.dq))))


def test_phase_at_time_inverts_time(zd):
    rng = np.random.default_rng(31)
    s = np.concatenate([[0.0, 1.0], rng.uniform(0.0, 1.0, 30)])
    t = zd.time(s)
    np.testing.assert_allclose(zd.phase_at_time(t), s, rtol=0, atol=TOL_PHASE)
    assert zd.time(np.array(0.0)) == pytest.approx(0.0, abs=1e-14)
    assert zd.time(np.array(1.0)) == pytest.approx(zd.period_s, abs=1e-14)
    assert np.all(np.diff(zd.time(np.linspace(0.0, 1.0, 201))) > 0)


def test_step_cost_matches_dense_trapezoid(zd):
    s = np.linspace(0.0, 1.0, 20001)
    orb = zdyn.orbit_at(zd, s)
    u2 = np.trapezoid(np.sum(orb.u**2, axis=1), orb.t)
    power = np.abs(orb.motor_torque[:, 0] * -orb.dq[:, 2]) + np.abs(orb.motor_torque[:, 1] * (orb.dq[:, 1] - orb.dq[:, 2]))
    work = np.trapezoid(power, orb.t)
    cost = zdyn.step_cost(zd)
    assert cost["u2_integral"] == pytest.approx(u2, rel=TOL_TRAPZ_REL)
    assert cost["period_s"] == pytest.approx(zd.period_s, rel=1e-10)
    assert cost["positive_work_J"] == pytest.approx(work, rel=TOL_WORK_REL)
    step = own_step_length(zd.gait)
    assert cost["mechanical_cot"] == pytest.approx(work / (P.total_mass * P.g * step), rel=TOL_WORK_REL)
    # the motor power equals the generalized power u . dq_b (virtual work)
    signed = orb.motor_torque[:, 0] * -orb.dq[:, 2] + orb.motor_torque[:, 1] * (orb.dq[:, 1] - orb.dq[:, 2])
    np.testing.assert_allclose(signed, np.sum(orb.u * orb.dq[:, 1:], axis=1), atol=1e-9)


def own_step_length(gait) -> float:
    q1, q2 = gait.theta_minus, float(gait.alpha[0, -1])
    return abs(P.r * (math.sin(q1 + q2) - math.sin(q1)))


# ---------------------------------------------------------------------------------------
# the seed gait


def test_seed_gait_has_stable_fixed_point_but_pulls_on_the_ground(seed):
    gait, _ = seed
    zd = zdyn.analyze(gait, P)
    assert zd.fixed_point_exists and zd.stable
    assert zd.delta_zero == pytest.approx(SEED_DELTA_ZERO, abs=SEED_DELTA_ZERO_TOL)
    assert zd.step_length_m == pytest.approx(own_step_length(gait), abs=1e-12)
    orb = zdyn.orbit_at(zd, np.linspace(0.0, 1.0, 401))
    assert np.min(orb.ground_force[:, 1]) < 0, "the seed's stance foot pulls on the ground"
    assert zd.speed_mps == pytest.approx(zd.step_length_m / zd.period_s)
