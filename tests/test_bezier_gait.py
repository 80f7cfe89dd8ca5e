"""Oracle tests of the Bézier polynomials, the gaits they define and the scalar control law.

Oracles: the Bernstein sum written out term by term, finite differences, the coordinate
description of the legs (own trigonometry), the relabeling matrix typed in from the seed
(eq. 23), and the vectorized control law / forward dynamics for the fast scalar path.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from hzd_mj.errors import ParameterError, SpecError
from hzd_mj.hzd import bezier, controller
from hzd_mj.hzd.gait import BezierGait, from_seed_f, from_step_length, impact_invariance_residual
from hzd_mj.model import dynamics, impact
from hzd_mj.model.params import BipedParams

# Bernstein sums of O(1) coefficients: only float rounding separates the two evaluations.
TOL_SUM = 1e-12
# Central difference of a degree <= 7 polynomial with O(1) coefficients, h = 1e-5:
# truncation ~h^2 |b'''| ~ 1e-8 at worst, rounding ~eps/h ~ 1e-11.
FD_STEP_1 = 1e-5
TOL_FD_1 = 1e-7
# Second central difference, h = 1e-4: truncation ~h^2 |b''''| ~ 1e-6, rounding ~eps/h^2 ~ 1e-8.
FD_STEP_2 = 1e-4
TOL_FD_2 = 1e-5
# Completing four coefficients from the impact map: a few 3x3 / 7x7 solves, rounding only.
TOL_INVARIANT = 1e-12
# Own trigonometry of O(1) angles vs the package's construction: rounding only.
TOL_TRIG = 1e-12
# The seed's swing foot is about 3.5 cm below the ground at s = 1 (its "sinking", sec. 4.4).
SEED_SINK_RANGE = (-0.036, -0.034)
# Perturbing a coefficient by 0.05 rad must show up far above the invariance tolerance.
PERTURBATION = 0.05
PERTURBED_RESIDUAL_MIN = 1e-3
# Scalar closed-form control law vs the vectorized numpy one: the same formulas in a different
# order, with cond(L_g L_f h) and cond(D) of at most ~1e3: a few hundred ulps.
TOL_LAW_REL = 1e-10

SEED_F = np.array([-0.3478, -3.0765, 0.1520, 0.3604, 0.5711, 2.8535, 2.8806, 3.2398])
R_TYPED = np.array([[1.0, 1.0, 0.0], [0.0, -1.0, 0.0], [0.0, -1.0, 1.0]])
P = BipedParams()


def direct_bezier(alpha: np.ndarray, s: float) -> np.ndarray:
    """sum_k alpha_k C(M, k) s^k (1 - s)^(M - k), term by term, for each row of alpha."""
    alpha = np.atleast_2d(alpha)
    m = alpha.shape[1] - 1
    out = np.zeros(alpha.shape[0])
    for k in range(m + 1):
        out += alpha[:, k] * math.comb(m, k) * s**k * (1.0 - s) ** (m - k)
    return out


def own_swing_foot(q1: float, q2: float, r: float) -> tuple[float, float]:
    """Swing foot from the stance foot: hip at r(-sin q1, cos q1), foot r below along q1 + q2."""
    hip = (-r * math.sin(q1), r * math.cos(q1))
    return hip[0] + r * math.sin(q1 + q2), hip[1] - r * math.cos(q1 + q2)


def bezier_slope(gait: BezierGait, end: int) -> np.ndarray:
    """dh/dtheta at s = 0 (end=0) or s = 1 (end=1) from the end-point property of Bézier curves."""
    a, m = gait.alpha, gait.degree
    diff = a[:, 1] - a[:, 0] if end == 0 else a[:, -1] - a[:, -2]
    return m * diff / (gait.theta_minus - gait.theta_plus)


# ---------------------------------------------------------------------------------------
# Bézier polynomials


@pytest.mark.parametrize("degree", [3, 4, 5, 6, 7])
def test_evaluate_matches_direct_bernstein_sum(degree):
    rng = np.random.default_rng(100 + degree)
    alpha = rng.uniform(-2.0, 2.0, size=(2, degree + 1))
    s = rng.uniform(0.0, 1.0, size=15)
    got = bezier.evaluate(alpha, s)
    assert got.shape == (15, 2)
    want = np.array([direct_bezier(alpha, float(si)) for si in s])
    np.testing.assert_allclose(got, want, rtol=0, atol=TOL_SUM)
    # a single row and a scalar s
    one = bezier.evaluate(alpha[0], 0.3)
    np.testing.assert_allclose(np.ravel(one), direct_bezier(alpha[:1], 0.3), rtol=0, atol=TOL_SUM)


@pytest.mark.parametrize("degree", [3, 4, 5, 6, 7])
def test_derivatives_match_finite_differences(degree):
    rng = np.random.default_rng(200 + degree)
    alpha = rng.uniform(-2.0, 2.0, size=(2, degree + 1))
    s = rng.uniform(0.05, 0.95, size=10)
    for si in s:
        h1, h2 = FD_STEP_1, FD_STEP_2
        fd1 = (direct_bezier(alpha, si + h1) - direct_bezier(alpha, si - h1)) / (2 * h1)
        fd2 = (direct_bezier(alpha, si + h2) - 2 * direct_bezier(alpha, si) + direct_bezier(alpha, si - h2)) / h2**2
        np.testing.assert_allclose(bezier.evaluate(alpha, si, order=1).ravel(), fd1, rtol=0, atol=TOL_FD_1)
        np.testing.assert_allclose(bezier.evaluate(alpha, si, order=2).ravel(), fd2, rtol=0, atol=TOL_FD_2)


@pytest.mark.parametrize("degree", [3, 5, 7])
def test_top_derivative_is_constant_finite_difference_of_coefficients(degree):
    """d^M b / ds^M = M! sum_k (-1)^(M-k) C(M, k) alpha_k everywhere; order M + 1 vanishes."""
    rng = np.random.default_rng(300 + degree)
    alpha = rng.uniform(-2.0, 2.0, size=(2, degree + 1))
    want = math.factorial(degree) * sum(
        (-1) ** (degree - k) * math.comb(degree, k) * alpha[:, k] for k in range(degree + 1)
    )
    s = np.array([0.0, 0.4, 1.0])
    got = bezier.evaluate(alpha, s, order=degree)
    np.testing.assert_allclose(got, np.tile(want, (3, 1)), rtol=1e-12, atol=1e-9)
    np.testing.assert_array_equal(bezier.evaluate(alpha, s, order=degree + 1), np.zeros((3, 2)))


@pytest.mark.parametrize("degree", [3, 4, 5, 6, 7])
def test_end_point_properties(degree):
    rng = np.random.default_rng(400 + degree)
    alpha = rng.uniform(-2.0, 2.0, size=(2, degree + 1))
    np.testing.assert_allclose(bezier.evaluate(alpha, 0.0).ravel(), alpha[:, 0], rtol=0, atol=TOL_SUM)
    np.testing.assert_allclose(bezier.evaluate(alpha, 1.0).ravel(), alpha[:, -1], rtol=0, atol=TOL_SUM)
    np.testing.assert_allclose(
        bezier.evaluate(alpha, 0.0, order=1).ravel(), degree * (alpha[:, 1] - alpha[:, 0]), rtol=0, atol=TOL_SUM
    )
    np.testing.assert_allclose(
        bezier.evaluate(alpha, 1.0, order=1).ravel(), degree * (alpha[:, -1] - alpha[:, -2]), rtol=0, atol=TOL_SUM
    )


def test_gait_desired_is_chain_rule_of_bezier_in_theta():
    """h_d(theta) = b(s(theta)): d/dtheta by central differences in theta."""
    gait, _ = from_seed_f(SEED_F, P)
    rng = np.random.default_rng(5)
    theta = gait.theta(rng.uniform(0.05, 0.95, size=8))
    h = 1e-6
    fd = (gait.desired(theta + h) - gait.desired(theta - h)) / (2 * h)
    np.testing.assert_allclose(gait.desired(theta, 1), fd, rtol=0, atol=1e-7)
    s = (theta - gait.theta_plus) / (gait.theta_minus - gait.theta_plus)
    want = np.array([direct_bezier(gait.alpha, float(si)) for si in s])
    np.testing.assert_allclose(gait.desired(theta), want, rtol=0, atol=TOL_SUM)
    q = gait.configuration(theta)
    np.testing.assert_array_equal(q[:, 0], theta)


# ---------------------------------------------------------------------------------------
# BezierGait validation


def _spec_error_message(**kwargs) -> str:
    """The message of the ``ParameterError`` (a ``SpecError``) ``BezierGait(**kwargs)`` raises:
    it names the gait's own parameter (``bezier.q2``), never a gait-file path (``gait.bezier.q2``,
    which the product adds: tests/test_spec_cli.py)."""
    with pytest.raises(ParameterError) as info:
        BezierGait(**kwargs)
    err = info.value
    assert isinstance(err, SpecError) and str(err) == f"{err.parameter}: {err.reason}"
    assert err.parameter.startswith("bezier") and "gait." not in str(err)
    return str(err)


def test_gait_rejects_degree_below_three():
    msg = _spec_error_message(theta_plus=0.2, theta_minus=-0.2, alpha=np.zeros((2, 3)))
    assert msg.startswith("bezier.q2: ") and "degree" in msg.lower()
    BezierGait(theta_plus=0.2, theta_minus=-0.2, alpha=np.zeros((2, 4)))  # degree 3 is fine


def test_gait_rejects_equal_theta_plus_and_minus():
    msg = _spec_error_message(theta_plus=0.2, theta_minus=0.2, alpha=np.zeros((2, 5)))
    assert "theta_minus" in msg and "theta_plus" in msg


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("row", [0, 1])
def test_gait_rejects_non_finite_coefficients(bad, row):
    alpha = np.zeros((2, 5))
    alpha[row, 2] = bad
    msg = _spec_error_message(theta_plus=0.2, theta_minus=-0.2, alpha=alpha)
    assert msg.startswith("bezier.") and ("q2", "q3")[row] in msg


@pytest.mark.parametrize("field", ["theta_plus", "theta_minus"])
def test_gait_rejects_non_finite_theta(field):
    kwargs = {"theta_plus": 0.2, "theta_minus": -0.2, "alpha": np.zeros((2, 5))}
    kwargs[field] = math.nan
    assert field in _spec_error_message(**kwargs)


def test_gait_rejects_wrong_number_of_outputs():
    msg = _spec_error_message(theta_plus=0.2, theta_minus=-0.2, alpha=np.zeros((3, 5)))
    assert msg.startswith("bezier: ")


def test_gait_coefficients_are_frozen():
    gait = BezierGait(theta_plus=0.2, theta_minus=-0.2, alpha=np.zeros((2, 5)))
    with pytest.raises(ValueError):
        gait.alpha[0, 0] = 1.0


# ---------------------------------------------------------------------------------------
# from_seed_f


def test_from_seed_f_end_points_follow_relabeling():
    gait, dq1 = from_seed_f(SEED_F, P)
    assert dq1 == SEED_F[1]
    assert gait.degree == 4
    np.testing.assert_array_equal(gait.alpha[0, 2:], SEED_F[2:5])
    np.testing.assert_array_equal(gait.alpha[1, 2:], SEED_F[5:8])
    assert gait.theta_minus == SEED_F[0]
    q_minus = np.array([SEED_F[0], SEED_F[4], SEED_F[7]])
    q_plus = R_TYPED @ q_minus
    assert gait.theta_plus == pytest.approx(q_plus[0], abs=TOL_TRIG)
    assert gait.alpha[0, 0] == pytest.approx(q_plus[1], abs=TOL_TRIG)
    assert gait.alpha[1, 0] == pytest.approx(q_plus[2], abs=TOL_TRIG)
    # the numbers themselves: theta+ = q1 + q2, a0 = -q2, g0 = q3 - q2
    assert gait.theta_plus == pytest.approx(-0.3478 + 0.5711, abs=TOL_TRIG)
    assert gait.alpha[1, 0] == pytest.approx(3.2398 - 0.5711, abs=TOL_TRIG)


def test_from_seed_f_is_impact_invariant():
    gait, _ = from_seed_f(SEED_F, P)
    assert impact_invariance_residual(gait, P) < TOL_INVARIANT
    # independently: the impact of a state on the manifold lands on the manifold's start
    q_minus = gait.configuration(np.asarray(gait.theta_minus))
    dq_minus = np.concatenate([[1.0], bezier_slope(gait, 1)]) * -2.0
    q_plus, dq_plus, _ = impact.impact_map(q_minus, dq_minus, P)
    np.testing.assert_allclose(q_plus, R_TYPED @ q_minus, rtol=0, atol=TOL_TRIG)
    np.testing.assert_allclose(dq_plus[1:] / dq_plus[0], bezier_slope(gait, 0), rtol=0, atol=TOL_INVARIANT)


def test_from_seed_f_swing_foot_sinks_about_3p5_cm():
    gait, _ = from_seed_f(SEED_F, P)
    x, y = own_swing_foot(gait.theta_minus, gait.alpha[0, -1], P.r)
    assert SEED_SINK_RANGE[0] <= y <= SEED_SINK_RANGE[1]
    assert x > 0.5  # a forward step of about 56 cm


@pytest.mark.parametrize("row, col", [(0, 1), (1, 1), (0, 0), (1, 0)])
def test_perturbed_gait_is_not_impact_invariant(row, col):
    gait, _ = from_seed_f(SEED_F, P)
    alpha = np.array(gait.alpha)
    alpha[row, col] += PERTURBATION
    bad = BezierGait(theta_plus=gait.theta_plus, theta_minus=gait.theta_minus, alpha=alpha)
    assert impact_invariance_residual(bad, P) > PERTURBED_RESIDUAL_MIN


# ---------------------------------------------------------------------------------------
# from_step_length

STEP_CASES = [
    # step_length, q3-, dq1-, dq2-, dq3-, q2_mid, q3_mid
    (0.5, 3.3, -1.2, 2.0, -0.3, (0.1,), (3.0,)),
    (0.35, 3.1, -0.8, -1.5, 0.4, (0.2, -0.1), (3.2, 3.0)),
    (0.7, 3.4, -2.0, 1.0, 0.0, (0.0, 0.3, 0.5), (3.3, 3.1, 3.2)),
]


@pytest.mark.parametrize("case", STEP_CASES)
def test_from_step_length_places_feet_on_ground_step_length_apart(case):
    a, q3m, dq1, dq2, dq3, mid2, mid3 = case
    gait = from_step_length(a, q3m, dq1, dq2, dq3, mid2, mid3, P)
    assert gait.degree == len(mid2) + 3
    q1, q2 = gait.theta_minus, gait.alpha[0, -1]
    x, y = own_swing_foot(q1, q2, P.r)
    assert x == pytest.approx(a, abs=TOL_TRIG)
    assert abs(y) < TOL_TRIG
    assert gait.alpha[1, -1] == pytest.approx(q3m, abs=TOL_TRIG)
    np.testing.assert_allclose(gait.alpha[0, 2:-2], mid2, rtol=0, atol=0)
    np.testing.assert_allclose(gait.alpha[1, 2:-2], mid3, rtol=0, atol=0)


@pytest.mark.parametrize("case", STEP_CASES)
def test_from_step_length_is_impact_invariant_and_reproduces_velocities(case):
    a, q3m, dq1, dq2, dq3, mid2, mid3 = case
    gait = from_step_length(a, q3m, dq1, dq2, dq3, mid2, mid3, P)
    assert impact_invariance_residual(gait, P) < TOL_INVARIANT
    np.testing.assert_allclose(bezier_slope(gait, 1), [dq2 / dq1, dq3 / dq1], rtol=0, atol=TOL_INVARIANT)
    # the manifold's own derivative agrees
    np.testing.assert_allclose(
        gait.desired(np.asarray(gait.theta_minus), 1), [dq2 / dq1, dq3 / dq1], rtol=0, atol=TOL_INVARIANT
    )


@pytest.mark.parametrize("bad", [0.0, -0.3, 2.0, 2.5, math.nan])
def test_from_step_length_rejects_invalid_step_length(bad):
    with pytest.raises(SpecError, match="step_length"):
        from_step_length(bad, 3.3, -1.2, 2.0, -0.3, (0.1,), (3.0,), P)


def test_from_step_length_rejects_zero_speed_and_mismatched_middles():
    with pytest.raises(SpecError, match="dq1_minus"):
        from_step_length(0.5, 3.3, 0.0, 2.0, -0.3, (0.1,), (3.0,), P)
    with pytest.raises(SpecError, match="q2_mid"):
        from_step_length(0.5, 3.3, -1.2, 2.0, -0.3, (0.1, 0.2), (3.0,), P)


# ---------------------------------------------------------------------------------------
# fast scalar control law vs the vectorized one


@pytest.mark.parametrize(
    "params, gains",
    [
        (P, controller.ControllerParams()),
        (BipedParams(r=0.8, l=0.35, m=3.2, Mh=11.0, Mt=7.5, g=9.5), controller.ControllerParams((90.0, 400.0), (7.0, 31.0))),
    ],
    ids=["default", "other"],
)
def test_scalar_control_law_equals_vectorized(params, gains):
    gait, _ = from_seed_f(SEED_F, params)
    law = controller.ControlLaw(gait, gains, params)
    rng = np.random.default_rng(11)
    n = 25
    theta = gait.theta(rng.uniform(-0.1, 1.1, size=n))
    q = gait.configuration(theta) + rng.uniform(-0.3, 0.3, size=(n, 3)) * np.array([0.0, 1.0, 1.0])
    dq = rng.uniform(-3.0, 3.0, size=(n, 3))
    vec = controller.control(gait, gains, q, dq, params)
    ddq_vec = dynamics.forward_dynamics(q, dq, vec.u, params)
    for i in range(n):
        out = law.evaluate(*q[i], *dq[i])
        u, ddq = np.array([out.u2, out.u3]), np.array([out.ddq1, out.ddq2, out.ddq3])
        y, dy, det = np.array([out.y2, out.y3]), np.array([out.dy2, out.dy3]), out.det
        scale_u = max(1.0, np.max(np.abs(vec.u[i])))
        np.testing.assert_allclose(u, vec.u[i], rtol=0, atol=TOL_LAW_REL * scale_u)
        np.testing.assert_allclose(ddq, ddq_vec[i], rtol=0, atol=TOL_LAW_REL * max(1.0, np.max(np.abs(ddq_vec[i]))))
        np.testing.assert_allclose(y, vec.y[i], rtol=0, atol=TOL_LAW_REL)
        np.testing.assert_allclose(dy, vec.dy[i], rtol=0, atol=TOL_LAW_REL * max(1.0, np.max(np.abs(dq[i]))))
        assert det == pytest.approx(vec.decoupling_det[i], rel=TOL_LAW_REL)
        np.testing.assert_array_equal(np.array(law(q[i], dq[i])), u)


def test_control_law_achieves_commanded_output_acceleration():
    """With u from the law, y'' = -Kp y - Kd y' (finite differences of y along the flow)."""
    gait, _ = from_seed_f(SEED_F, P)
    gains = controller.ControllerParams((120.0, 300.0), (10.0, 30.0))
    rng = np.random.default_rng(12)
    h = 1e-5
    for _ in range(6):
        theta = gait.theta(rng.uniform(0.1, 0.9))
        q = gait.configuration(np.asarray(theta)) + np.array([0.0, *rng.uniform(-0.2, 0.2, 2)])
        dq = rng.uniform(-2.0, 2.0, 3)
        out = controller.control(gait, gains, q, dq, P)
        ddq = dynamics.forward_dynamics(q, dq, out.u, P)

        def y_of(t):  # second-order Taylor path through (q, dq, ddq)
            qt = q + dq * t + 0.5 * ddq * t**2
            return qt[1:] - gait.desired(np.asarray(qt[0]))

        ddy = (y_of(h) - 2 * y_of(0.0) + y_of(-h)) / h**2
        want = -np.array(gains.kp) * out.y - np.array(gains.kd) * out.dy
        np.testing.assert_allclose(ddy, want, rtol=0, atol=1e-3 * max(1.0, np.max(np.abs(want))))
