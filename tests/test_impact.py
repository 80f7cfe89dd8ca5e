"""Oracle tests of the rigid plastic impact map.

Oracles: conservation of angular momentum about the impact point, impulse = change of linear
momentum, the sticking constraint, energy loss of a plastic impact, linearity in dq-, and
finite differences. Positions and velocities of the point masses are computed here from the
coordinate description, never from hzd_mj.kinematics.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from hzd_mj.model import dynamics, impact
from hzd_mj.model.params import BipedParams

# Momentum balance through a 7x7 KKT solve (cond ~1e3) of O(10) numbers: rounding only.
TOL_MOMENTUM_REL = 1e-12
# Exact identities (relabeling, linearity, batch vs loop): rounding only.
TOL_EXACT = 1e-12
# Energy of a plastic impact: K- - K+ >= 0 up to rounding of O(100) J energies.
TOL_ENERGY_REL = 1e-12
# d(dq+)/d(dq-): the map is linear, so a central difference (h = 1e-6) only adds rounding eps/h.
FD_STEP = 1e-6
TOL_FD_LINEAR = 1e-8
# d(dq+)/d(q-) at h = 1e-4 and h/2: truncation difference ~0.75 h^2 |f'''| ~ 1e-8, rounding ~1e-11.
FD_STEPS_Q = (1e-4, 5e-5)
TOL_FD_Q = 1e-7

DEFAULT = BipedParams()
OTHER = BipedParams(r=0.8, l=0.35, m=3.2, Mh=11.0, Mt=7.5, g=9.5)
ALL_PARAMS = [DEFAULT, OTHER]
PARAM_IDS = ["default", "other"]
GAIT_Q = np.array([-0.35, 0.7, math.pi + 0.35])
GAIT_DQ = np.array([-1.5, 0.3, 0.5])

HYP = settings(derandomize=True, max_examples=150, deadline=None)
angle = st.floats(-math.pi, math.pi, allow_nan=False, allow_infinity=False)
rate = st.floats(-6.0, 6.0, allow_nan=False, allow_infinity=False)
q1_ground = st.floats(-0.5, -0.1, allow_nan=False, allow_infinity=False)
torso = st.floats(math.pi - 1.0, math.pi + 1.0, allow_nan=False, allow_infinity=False)


# ---------------------------------------------------------------------------------------
# the test's own kinematics


def _u(a):
    return np.array([math.sin(a), -math.cos(a)])


def _du(a):
    return np.array([math.cos(a), math.sin(a)])


def bodies(q, dq, p):
    """(mass, position, velocity) of the four point masses, stance foot at the origin at rest,
    plus the swing foot's position and velocity."""
    q1, q2, q3 = (float(x) for x in q)
    w1, w2, w3 = (float(x) for x in dq)
    hip = -p.r * _u(q1)
    v_hip = -p.r * _du(q1) * w1
    sw, v_sw = _u(q1 + q2), _du(q1 + q2) * (w1 + w2)
    to, v_to = _u(q1 + q3), _du(q1 + q3) * (w1 + w3)
    masses = [
        (p.m, hip / 2, v_hip / 2),
        (p.Mh, hip, v_hip),
        (p.Mt, hip + p.l * to, v_hip + p.l * v_to),
        (p.m, hip + p.r / 2 * sw, v_hip + p.r / 2 * v_sw),
    ]
    return masses, hip + p.r * sw, v_hip + p.r * v_sw


def _cross(a, b):
    return a[0] * b[1] - a[1] * b[0]


def angular_momentum(masses, about, foot_velocity=np.zeros(2)):
    """Sum of m (x - about) x (v + foot_velocity), and a magnitude scale for tolerances."""
    h = sum(m * _cross(x - about, v + foot_velocity) for m, x, v in masses)
    scale = sum(m * np.linalg.norm(x - about) * np.linalg.norm(v + foot_velocity) for m, x, v in masses)
    return h, scale


def linear_momentum(masses, foot_velocity=np.zeros(2)):
    return sum(m * (v + foot_velocity) for m, _x, v in masses)


def kinetic(masses, foot_velocity=np.zeros(2)):
    return 0.5 * sum(m * float((v + foot_velocity) @ (v + foot_velocity)) for m, _x, v in masses)


def extended_mass_matrix_oracle(q, p):
    """De = sum m_i Je_i' Je_i with Je_i = [d v_i / d dq, I2], from the test's velocities."""
    de = np.zeros((5, 5))
    cols = [bodies(q, e, p)[0] for e in np.eye(3)]
    for i in range(4):
        j = np.column_stack([cols[k][i][2] for k in range(3)])
        je = np.hstack([j, np.eye(2)])
        de += cols[0][i][0] * je.T @ je
    return de


def _ground_state(q1, q3, dq):
    return np.array([q1, -2.0 * q1, q3]), np.asarray(dq, float)


# ---------------------------------------------------------------------------------------


def test_relabel_matrix_and_q_plus():
    rng = np.random.default_rng(0)
    np.testing.assert_array_equal(impact.R, [[1, 1, 0], [0, -1, 0], [0, -1, 1]])
    for _ in range(20):
        q = rng.uniform(-3, 3, size=3)
        dq = rng.uniform(-3, 3, size=3)
        q_plus, _, _ = impact.impact_map(q, dq, DEFAULT)
        expected = np.array([q[0] + q[1], -q[1], q[2] - q[1]])
        np.testing.assert_allclose(q_plus, expected, atol=TOL_EXACT)
        np.testing.assert_allclose(impact.relabel(q), expected, atol=TOL_EXACT)
        np.testing.assert_allclose(impact.relabel(impact.relabel(q)), q, atol=TOL_EXACT)  # swapping twice


@pytest.mark.parametrize("params", ALL_PARAMS, ids=PARAM_IDS)
def test_relabeling_is_geometrically_consistent(params):
    """In post-impact coordinates the bodies sit where they were, seen from the impact point."""
    rng = np.random.default_rng(1)
    for _ in range(20):
        q = rng.uniform(-3, 3, size=3)
        pre, foot, _ = bodies(q, np.zeros(3), params)
        post, new_swing_foot, _ = bodies(impact.relabel(q), np.zeros(3), params)
        # stance_leg_mass <-> swing_leg_mass swap; hip and torso keep their roles
        for (m0, x0, _), (m1, x1, _) in zip(pre, [post[3], post[1], post[2], post[0]]):
            assert m0 == m1
            np.testing.assert_allclose(x1 + foot, x0, atol=TOL_EXACT)
        np.testing.assert_allclose(new_swing_foot + foot, 0.0, atol=TOL_EXACT)


def _check_angular_momentum(q, dq, params):
    q_plus, dq_plus, _ = impact.impact_map(q, dq, params)
    pre, foot, _ = bodies(q, dq, params)
    post, _, _ = bodies(q_plus, dq_plus, params)
    h_minus, s_minus = angular_momentum(pre, about=foot)
    h_plus, s_plus = angular_momentum(post, about=np.zeros(2))  # new stance foot = impact point
    assert abs(h_plus - h_minus) <= TOL_MOMENTUM_REL * (1.0 + s_minus + s_plus)


@HYP
@given(q1=q1_ground, q3=torso, w1=rate, w2=rate, w3=rate)
def test_angular_momentum_about_impact_point_conserved_ground_states(q1, q3, w1, w2, w3):
    q, dq = _ground_state(q1, q3, [w1, w2, w3])
    for params in ALL_PARAMS:
        _check_angular_momentum(q, dq, params)


@HYP
@given(a=angle, b=angle, c=angle, w1=rate, w2=rate, w3=rate)
def test_angular_momentum_about_impact_point_conserved_arbitrary_states(a, b, c, w1, w2, w3):
    _check_angular_momentum(np.array([a, b, c]), np.array([w1, w2, w3]), OTHER)


def test_angular_momentum_conservation_is_not_vacuous():
    """Angular momentum about the *old* stance foot is not conserved: the check discriminates."""
    q, dq = GAIT_Q, GAIT_DQ
    q_plus, dq_plus, _ = impact.impact_map(q, dq, DEFAULT)
    pre, foot, _ = bodies(q, dq, DEFAULT)
    post, _, _ = bodies(q_plus, dq_plus, DEFAULT)
    h_minus, _ = angular_momentum(pre, about=np.zeros(2))
    h_plus, _ = angular_momentum([(m, x + foot, v) for m, x, v in post], about=np.zeros(2))
    assert abs(h_plus - h_minus) > 1e-3


@HYP
@given(a=angle, b=angle, c=angle, w1=rate, w2=rate, w3=rate)
def test_impulse_equals_change_of_linear_momentum(a, b, c, w1, w2, w3):
    q, dq = np.array([a, b, c]), np.array([w1, w2, w3])
    for params in ALL_PARAMS:
        q_plus, dq_plus, impulse = impact.impact_map(q, dq, params)
        pre, _, _ = bodies(q, dq, params)
        post, _, _ = bodies(q_plus, dq_plus, params)
        p_minus, p_plus = linear_momentum(pre), linear_momentum(post)
        # total_mass * v_com = sum m_i v_i
        v_com_minus = p_minus / params.total_mass
        v_com_plus = p_plus / params.total_mass
        scale = 1.0 + np.abs(p_minus).max() + np.abs(p_plus).max()
        np.testing.assert_allclose(
            params.total_mass * (v_com_plus - v_com_minus), impulse, atol=TOL_MOMENTUM_REL * scale * 10
        )


@pytest.mark.parametrize("params", ALL_PARAMS, ids=PARAM_IDS)
def test_new_stance_foot_at_rest_after_impact(params):
    rng = np.random.default_rng(2)
    for _ in range(30):
        q = rng.uniform(-3, 3, size=3)
        dq = rng.uniform(-5, 5, size=3)
        _, _, delta_e = impact.impact_matrices(q, params)
        dqe_plus = delta_e @ dq
        e2 = dynamics.extended_foot_jacobian(q, params, "swing_foot")
        np.testing.assert_allclose(e2 @ dqe_plus, 0.0, atol=TOL_EXACT * 10 * (1 + np.abs(dqe_plus).max()))
        # same with the test's own swing-foot velocity, in the ground frame
        _, _, v_foot = bodies(q, dqe_plus[:3], params)
        np.testing.assert_allclose(v_foot + dqe_plus[3:5], 0.0, atol=TOL_EXACT * 10 * (1 + np.abs(dqe_plus).max()))
        # impulse-momentum with the test's own De: De (dqe+ - dqe-) = E2' F2, dqe- = (dq-, 0, 0)
        _, delta_f, _ = impact.impact_matrices(q, params)
        de = extended_mass_matrix_oracle(q, params)
        lhs = de @ (dqe_plus - np.concatenate([dq, [0.0, 0.0]]))
        np.testing.assert_allclose(lhs, e2.T @ (delta_f @ dq), atol=1e-10 * (1 + np.abs(lhs).max()))


def test_extended_velocity_consistent_with_relabeled_velocity():
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = rng.uniform(-3, 3, size=3)
        dq = rng.uniform(-5, 5, size=3)
        delta_dq, _, delta_e = impact.impact_matrices(q, DEFAULT)
        np.testing.assert_allclose(delta_dq, impact.R @ delta_e[:3], atol=TOL_EXACT)
        # velocities of every mass agree whether computed in old (unpinned) or new (pinned) coordinates
        dqe_plus = delta_e @ dq
        old_frame, _, _ = bodies(q, dqe_plus[:3], DEFAULT)
        new_frame, _, _ = bodies(impact.relabel(q), delta_dq @ dq, DEFAULT)
        for (_, _, v0), (_, _, v1) in zip(old_frame, [new_frame[3], new_frame[1], new_frame[2], new_frame[0]]):
            np.testing.assert_allclose(v0 + dqe_plus[3:5], v1, atol=1e-10)


@HYP
@given(a=angle, b=angle, c=angle, w1=rate, w2=rate, w3=rate)
def test_plastic_impact_never_gains_energy(a, b, c, w1, w2, w3):
    q, dq = np.array([a, b, c]), np.array([w1, w2, w3])
    for params in ALL_PARAMS:
        det = impact.impact_details(q, dq, params)
        pre, _, _ = bodies(q, dq, params)
        k_minus = kinetic(pre)
        assert det.energy_loss >= -TOL_ENERGY_REL * (1.0 + k_minus)
        # exact plastic-impact loss: 1/2 (dqe- - dqe+)' De (dqe- - dqe+)
        _, _, delta_e = impact.impact_matrices(q, params)
        jump = np.concatenate([dq, [0.0, 0.0]]) - delta_e @ dq
        expected_loss = 0.5 * jump @ extended_mass_matrix_oracle(q, params) @ jump
        assert det.energy_loss == pytest.approx(expected_loss, abs=1e-10 * (1.0 + k_minus))


@HYP
@given(q1=q1_ground, q3=torso, w1=rate, w2=rate, w3=rate)
def test_energy_loss_ground_states(q1, q3, w1, w2, w3):
    q, dq = _ground_state(q1, q3, [w1, w2, w3])
    det = impact.impact_details(q, dq, DEFAULT)
    pre, _, _ = bodies(q, dq, DEFAULT)
    assert det.energy_loss >= -TOL_ENERGY_REL * (1.0 + kinetic(pre))


@pytest.mark.parametrize("params", ALL_PARAMS, ids=PARAM_IDS)
def test_impact_details_energies_match_point_masses(params):
    rng = np.random.default_rng(4)
    for _ in range(20):
        q = rng.uniform(-3, 3, size=3)
        dq = rng.uniform(-5, 5, size=3)
        det = impact.impact_details(q, dq, params)
        pre, _, _ = bodies(q, dq, params)
        post, _, _ = bodies(det.q_plus, det.dq_plus, params)
        assert det.kinetic_energy_minus == pytest.approx(kinetic(pre), rel=TOL_EXACT, abs=TOL_EXACT)
        assert det.kinetic_energy_plus == pytest.approx(kinetic(post), rel=TOL_EXACT, abs=TOL_EXACT)


@pytest.mark.parametrize("scale", [-2.5, 0.0, 0.3, 1.0, 7.0])
def test_impact_map_linear_in_velocity(scale):
    rng = np.random.default_rng(5)
    for _ in range(10):
        q = rng.uniform(-3, 3, size=3)
        dq = rng.uniform(-5, 5, size=3)
        q_a, dq_a, f_a = impact.impact_map(q, scale * dq, OTHER)
        q_1, dq_1, f_1 = impact.impact_map(q, dq, OTHER)
        np.testing.assert_allclose(q_a, q_1, atol=0)
        np.testing.assert_allclose(dq_a, scale * dq_1, rtol=TOL_EXACT, atol=TOL_EXACT * 10)
        np.testing.assert_allclose(f_a, scale * f_1, rtol=TOL_EXACT, atol=TOL_EXACT * 100)


@pytest.mark.parametrize("params", ALL_PARAMS, ids=PARAM_IDS)
def test_velocity_jacobian_matches_finite_differences(params):
    rng = np.random.default_rng(6)
    for _ in range(10):
        q = rng.uniform(-3, 3, size=3)
        dq = rng.uniform(-5, 5, size=3)
        delta_dq, delta_f, _ = impact.impact_matrices(q, params)
        fd_dq = np.zeros((3, 3))
        fd_f = np.zeros((2, 3))
        for k in range(3):
            e = np.zeros(3)
            e[k] = FD_STEP
            _, vp, fp = impact.impact_map(q, dq + e, params)
            _, vm, fm = impact.impact_map(q, dq - e, params)
            fd_dq[:, k] = (vp - vm) / (2 * FD_STEP)
            fd_f[:, k] = (fp - fm) / (2 * FD_STEP)
        np.testing.assert_allclose(delta_dq, fd_dq, atol=TOL_FD_LINEAR)
        np.testing.assert_allclose(delta_f, fd_f, atol=TOL_FD_LINEAR * 100)  # impulses are O(100) N s


def _fd_dq_plus_wrt_q(q, dq, params, h):
    out = np.zeros((3, 3))
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        out[:, k] = (impact.impact_map(q + e, dq, params)[1] - impact.impact_map(q - e, dq, params)[1]) / (2 * h)
    return out


@pytest.mark.parametrize("params", ALL_PARAMS, ids=PARAM_IDS)
def test_configuration_jacobian_finite_differences_converge(params):
    rng = np.random.default_rng(7)
    states = [(GAIT_Q, GAIT_DQ)] + [(rng.uniform(-0.5, 0.5, 3) + GAIT_Q, rng.uniform(-2, 2, 3)) for _ in range(5)]
    for q, dq in states:
        h1, h2 = FD_STEPS_Q
        j1 = _fd_dq_plus_wrt_q(q, dq, params, h1)
        j2 = _fd_dq_plus_wrt_q(q, dq, params, h2)
        richardson = (4.0 * j2 - j1) / 3.0
        np.testing.assert_allclose(j1, j2, atol=TOL_FD_Q)
        np.testing.assert_allclose(j2, richardson, atol=TOL_FD_Q)
        assert np.abs(j2).max() > 1e-3  # dq+ genuinely depends on q-


def test_impact_matrices_broadcast():
    rng = np.random.default_rng(8)
    q = rng.uniform(-3, 3, size=(4, 3))
    dq = rng.uniform(-5, 5, size=(4, 3))
    b_dq, b_f, b_e = impact.impact_matrices(q, OTHER)
    assert b_dq.shape == (4, 3, 3) and b_f.shape == (4, 2, 3) and b_e.shape == (4, 5, 3)
    m_q, m_dq, m_f = impact.impact_map(q, dq, OTHER)
    for i in range(4):
        s_dq, s_f, s_e = impact.impact_matrices(q[i], OTHER)
        np.testing.assert_allclose(b_dq[i], s_dq, rtol=TOL_EXACT, atol=TOL_EXACT)
        np.testing.assert_allclose(b_f[i], s_f, rtol=TOL_EXACT, atol=TOL_EXACT * 100)
        np.testing.assert_allclose(b_e[i], s_e, rtol=TOL_EXACT, atol=TOL_EXACT)
        s_q, s_v, s_imp = impact.impact_map(q[i], dq[i], OTHER)
        np.testing.assert_allclose(m_q[i], s_q, atol=TOL_EXACT)
        np.testing.assert_allclose(m_dq[i], s_v, rtol=TOL_EXACT, atol=TOL_EXACT)
        np.testing.assert_allclose(m_f[i], s_imp, rtol=TOL_EXACT, atol=TOL_EXACT * 100)


@pytest.mark.parametrize("params", ALL_PARAMS, ids=PARAM_IDS)
def test_gait_like_impact(params):
    q, dq = GAIT_Q, GAIT_DQ
    pre, foot, v_foot = bodies(q, dq, params)
    assert foot[1] == pytest.approx(0.0, abs=TOL_EXACT)  # swing foot on the ground
    assert foot[0] > 0.0 and v_foot[1] < 0.0  # ahead of the stance foot and moving down
    det = impact.impact_details(q, dq, params)
    q_plus, dq_plus, impulse = impact.impact_map(q, dq, params)
    assert impulse[1] > 0.0
    assert np.all(np.isfinite(det.old_stance_foot_velocity))
    assert det.old_stance_foot_velocity.shape == (2,)
    np.testing.assert_allclose(det.q_plus, q_plus, atol=TOL_EXACT)
    np.testing.assert_allclose(det.dq_plus, dq_plus, atol=TOL_EXACT)
    np.testing.assert_allclose(det.impulse, impulse, atol=TOL_EXACT * 100)
    # the old stance foot is the new swing foot: its velocity from the post-impact state
    _, _, v_new_swing = bodies(q_plus, dq_plus, params)
    np.testing.assert_allclose(det.old_stance_foot_velocity, v_new_swing, atol=1e-10)
    assert det.energy_loss > 0.0


@HYP
@given(angle, angle, angle, rate, rate, rate, rate, rate)
def test_impact_of_a_creeping_old_foot_keeps_momentum(a, b, c, w1, w2, w3, vx, vz):
    """The rigid impact of the unpinned state (the old stance foot moving at v, as a soft
    contact's foot creeps): angular momentum about the impact point and linear momentum less the
    impulse are kept, the new stance foot is at rest, no energy is gained, and the old foot
    leaves with the relabeled state's swing-foot velocity (the test's own kinematics). With
    v = 0 it is the seed's map, bit for bit."""
    q, dq = np.array([a, b, c]), np.array([w1, w2, w3])
    v = 0.01 * np.array([vx, vz])  # creep speeds: up to 6 cm/s
    for params in ALL_PARAMS:
        plain = impact.impact_details(q, dq, params)
        zero = impact.impact_details(q, dq, params, foot_velocity=np.zeros(2))
        assert np.array_equal(plain.dq_plus, zero.dq_plus) and np.array_equal(plain.impulse, zero.impulse)
        det = impact.impact_details(q, dq, params, foot_velocity=v)
        pre, sw, _ = bodies(q, dq, params)
        post, _, v_sw_post = bodies(det.q_plus, det.dq_plus, params)  # the new stance foot at the origin, at rest
        h_minus, scale = angular_momentum(pre, sw, v)
        h_plus, _ = angular_momentum(post, np.zeros(2))
        assert h_plus == pytest.approx(h_minus, abs=TOL_MOMENTUM_REL * 10 * (1.0 + scale))
        p_minus, p_plus = linear_momentum(pre, v), linear_momentum(post)
        np.testing.assert_allclose(p_plus - p_minus, det.impulse, atol=TOL_MOMENTUM_REL * 10 * (1.0 + np.abs(p_minus).max()))
        assert det.kinetic_energy_minus == pytest.approx(kinetic(pre, v), rel=TOL_EXACT, abs=TOL_EXACT)
        assert det.energy_loss >= -TOL_ENERGY_REL * (1.0 + det.kinetic_energy_minus)
        np.testing.assert_allclose(det.old_stance_foot_velocity, v_sw_post, atol=1e-10 * (1.0 + np.abs(v_sw_post).max()))
