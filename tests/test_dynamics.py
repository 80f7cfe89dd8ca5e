"""Oracle tests of the pinned / unpinned biped dynamics and kinematics.

The oracles are independent of the package's formulas: a sympy Lagrangian derivation written
from the coordinate description (positions of the four point masses), finite differences,
energy conservation of the unactuated flow, and virtual work.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

from hzd_mj.errors import ParameterError, SpecError
from hzd_mj.model import dynamics, kinematics
from hzd_mj.model.params import BipedParams

# Closed forms vs lambdified sympy of O(100) magnitudes: only float rounding separates them.
RTOL_SYM = 1e-12
ATOL_SYM = 1e-12
# Central differences with h = 1e-6: truncation ~h^2 = 1e-12, rounding ~eps/h ~ 1e-10.
FD_STEP = 1e-6
TOL_FD = 1e-8
# DOP853 at rtol = atol = 1e-12 over 0.5 s keeps the energy drift far below this.
TOL_ENERGY_REL = 1e-9
# Skew-symmetry residual built from a central difference of D (h = 1e-6) times dq.
TOL_SKEW = 1e-7
# Residual of a 3x3 linear solve (cond(D) <= ~1e3 here) relative to the size of its terms.
TOL_SOLVE = 1e-11
# Virtual work / matrix identities of O(1) numbers: rounding only.
TOL_EXACT = 1e-12
# COM acceleration by a second central difference (h = 1e-4) of the COM along a path:
# truncation ~h^2 = 1e-8, rounding ~eps/h^2 = 1e-8, times masses O(40) and O(10) accelerations.
TOL_GRF_FD = 1e-4

N_STATES = 20
DEFAULT = BipedParams()
OTHER_PARAMS = [
    BipedParams(r=0.8, l=0.35, m=3.2, Mh=11.0, Mt=7.5, g=9.5),
    BipedParams(r=1.3, l=0.9, m=7.0, Mh=4.0, Mt=22.0, g=3.7),
]
ALL_PARAMS = [DEFAULT, *OTHER_PARAMS]
PARAM_IDS = ["default", "other1", "other2"]


def _pvals(p: BipedParams) -> tuple[float, ...]:
    return (p.r, p.l, p.m, p.Mh, p.Mt, p.g)


def _random_states(n: int = N_STATES, seed: int = 0):
    rng = np.random.default_rng(seed)
    q = rng.uniform(-math.pi, math.pi, size=(n, 3))
    dq = rng.uniform(-3.0, 3.0, size=(n, 3))
    ddq = rng.uniform(-10.0, 10.0, size=(n, 3))
    return q, dq, ddq


# ---------------------------------------------------------------------------------------
# sympy oracle


class SymModel:
    """Lagrangian derivation from the coordinate description, done once."""

    def __init__(self) -> None:
        q1, q2, q3 = sp.symbols("q1 q2 q3", real=True)
        w1, w2, w3 = sp.symbols("w1 w2 w3", real=True)
        a1, a2, a3 = sp.symbols("a1 a2 a3", real=True)
        xe, ye = sp.symbols("x_e y_e", real=True)
        r, l, m, Mh, Mt, g = sp.symbols("r l m M_h M_t g", positive=True)
        q = sp.Matrix([q1, q2, q3])
        dq = sp.Matrix([w1, w2, w3])
        ddq = sp.Matrix([a1, a2, a3])
        par = (r, l, m, Mh, Mt, g)

        # Positions relative to the stance foot, straight from the coordinate description.
        hip = sp.Matrix([-r * sp.sin(q1), r * sp.cos(q1)])
        swing_dir = sp.Matrix([sp.sin(q1 + q2), -sp.cos(q1 + q2)])
        torso_dir = sp.Matrix([sp.sin(q1 + q3), -sp.cos(q1 + q3)])
        pos = {
            "stance_foot": sp.zeros(2, 1),
            "stance_leg_mass": hip / 2,
            "hip": hip,
            "torso": hip + l * torso_dir,
            "swing_leg_mass": hip + r / 2 * swing_dir,
            "swing_foot": hip + r * swing_dir,
        }
        masses = {"stance_leg_mass": m, "hip": Mh, "torso": Mt, "swing_leg_mass": m}
        total = sum(masses.values())

        def vel(p):
            return p.jacobian(q) * dq

        K = sp.Rational(1, 2) * sum(mi * (vel(pos[n]).T * vel(pos[n]))[0, 0] for n, mi in masses.items())
        V = sum(mi * g * pos[n][1] for n, mi in masses.items())
        K = sp.expand(K)
        D = sp.hessian(K, dq)
        C = sp.zeros(3, 3)
        for k in range(3):
            for j in range(3):
                C[k, j] = sp.expand(
                    sum(
                        sp.Rational(1, 2)
                        * (sp.diff(D[k, j], q[i]) + sp.diff(D[k, i], q[j]) - sp.diff(D[i, j], q[k]))
                        * dq[i]
                        for i in range(3)
                    )
                )
        G = sp.Matrix([sp.diff(V, qi) for qi in q])

        # Euler-Lagrange residual d/dt dL/d(dq) - dL/dq via the chain rule on (q, dq).
        L = K - V
        dL_ddq = sp.Matrix([sp.diff(L, wi) for wi in dq])
        ddt = dL_ddq.jacobian(q) * dq + dL_ddq.jacobian(dq) * ddq
        EL = ddt - sp.Matrix([sp.diff(L, qi) for qi in q])

        # Unpinned model: every point shifted by the stance-foot position (x_e, y_e).
        qe = sp.Matrix([q1, q2, q3, xe, ye])
        De = sp.zeros(5, 5)
        for n, mi in masses.items():
            Je = (pos[n] + sp.Matrix([xe, ye])).jacobian(qe)
            De += mi * Je.T * Je
        De = sp.expand(De)

        # Centre of mass and its acceleration J ddq + dq' H dq.
        com = sum((mi * pos[n] for n, mi in masses.items()), sp.zeros(2, 1)) / total
        com_acc = com.jacobian(q) * ddq + sp.Matrix([(dq.T * sp.hessian(com[i], q) * dq)[0, 0] for i in range(2)])

        args_q = (q1, q2, q3, *par)
        args_qd = (q1, q2, q3, w1, w2, w3, *par)
        args_qdd = (q1, q2, q3, w1, w2, w3, a1, a2, a3, *par)
        self.D = sp.lambdify(args_q, D, "numpy")
        self.C = sp.lambdify(args_qd, C, "numpy")
        self.G = sp.lambdify(args_q, G, "numpy")
        self.K = sp.lambdify(args_qd, K, "numpy")
        self.V = sp.lambdify(args_q, V, "numpy")
        self.EL = sp.lambdify(args_qdd, EL, "numpy")
        self.De = sp.lambdify(args_q, De, "numpy")  # independent of (x_e, y_e)
        self.com = sp.lambdify(args_q, com, "numpy")
        self.com_acc = sp.lambdify(args_qdd, com_acc, "numpy")
        self.De_expr = De

    # numeric wrappers for one state
    def d(self, q, p):
        return np.array(self.D(*q, *_pvals(p)), dtype=float)

    def c(self, q, dq, p):
        return np.array(self.C(*q, *dq, *_pvals(p)), dtype=float)

    def g(self, q, p):
        return np.array(self.G(*q, *_pvals(p)), dtype=float).reshape(3)

    def k(self, q, dq, p):
        return float(self.K(*q, *dq, *_pvals(p)))

    def v(self, q, p):
        return float(self.V(*q, *_pvals(p)))

    def el(self, q, dq, ddq, p):
        return np.array(self.EL(*q, *dq, *ddq, *_pvals(p)), dtype=float).reshape(3)

    def de(self, q, p):
        return np.array(self.De(*q, *_pvals(p)), dtype=float)

    def com_pos(self, q, p):
        return np.array(self.com(*q, *_pvals(p)), dtype=float).reshape(2)

    def acc_com(self, q, dq, ddq, p):
        return np.array(self.com_acc(*q, *dq, *ddq, *_pvals(p)), dtype=float).reshape(2)


@pytest.fixture(scope="module")
def sym() -> SymModel:
    return SymModel()


# ---------------------------------------------------------------------------------------
# D, C, G, energies, equation of motion vs sympy


@pytest.mark.parametrize("params", ALL_PARAMS, ids=PARAM_IDS)
def test_mass_matrix_matches_sympy(sym, params):
    q, _, _ = _random_states()
    for qi in q:
        np.testing.assert_allclose(dynamics.mass_matrix(qi, params), sym.d(qi, params), rtol=RTOL_SYM, atol=ATOL_SYM)


@pytest.mark.parametrize("params", ALL_PARAMS, ids=PARAM_IDS)
def test_coriolis_matrix_matches_christoffel(sym, params):
    q, dq, _ = _random_states()
    for qi, dqi in zip(q, dq):
        np.testing.assert_allclose(
            dynamics.coriolis_matrix(qi, dqi, params), sym.c(qi, dqi, params), rtol=RTOL_SYM, atol=ATOL_SYM
        )


@pytest.mark.parametrize("params", ALL_PARAMS, ids=PARAM_IDS)
def test_gravity_vector_matches_sympy(sym, params):
    q, _, _ = _random_states()
    for qi in q:
        np.testing.assert_allclose(dynamics.gravity_vector(qi, params), sym.g(qi, params), rtol=RTOL_SYM, atol=ATOL_SYM)


@pytest.mark.parametrize("params", ALL_PARAMS, ids=PARAM_IDS)
def test_energies_match_sympy(sym, params):
    q, dq, _ = _random_states()
    for qi, dqi in zip(q, dq):
        assert float(dynamics.kinetic_energy(qi, dqi, params)) == pytest.approx(
            sym.k(qi, dqi, params), rel=RTOL_SYM, abs=ATOL_SYM
        )
        assert float(dynamics.potential_energy(qi, params)) == pytest.approx(
            sym.v(qi, params), rel=RTOL_SYM, abs=ATOL_SYM
        )


@pytest.mark.parametrize("params", ALL_PARAMS, ids=PARAM_IDS)
def test_euler_lagrange_residual(sym, params):
    """d/dt dL/d(dq) - dL/dq (sympy) equals D ddq + C dq + G (package) for arbitrary ddq."""
    q, dq, ddq = _random_states()
    for qi, dqi, ddqi in zip(q, dq, ddq):
        lhs = (
            dynamics.mass_matrix(qi, params) @ ddqi
            + dynamics.coriolis_matrix(qi, dqi, params) @ dqi
            + dynamics.gravity_vector(qi, params)
        )
        scale = 1.0 + np.abs(lhs).max()
        np.testing.assert_allclose(lhs, sym.el(qi, dqi, ddqi, params), rtol=RTOL_SYM, atol=ATOL_SYM * scale)
        np.testing.assert_allclose(
            dynamics.bias(qi, dqi, params),
            sym.el(qi, dqi, np.zeros(3), params),
            rtol=RTOL_SYM,
            atol=ATOL_SYM * scale,
        )


@pytest.mark.parametrize("params", ALL_PARAMS, ids=PARAM_IDS)
def test_forward_dynamics_solves_sympy_equation_of_motion(sym, params):
    rng = np.random.default_rng(1)
    q, dq, _ = _random_states()
    for qi, dqi in zip(q, dq):
        u = rng.uniform(-20.0, 20.0, size=2)
        ddq = dynamics.forward_dynamics(qi, dqi, u, params)
        residual = sym.el(qi, dqi, ddq, params) - np.array([0.0, u[0], u[1]])
        scale = 1.0 + np.abs(u).max() + np.abs(sym.d(qi, params)).max() * np.abs(ddq).max()
        np.testing.assert_allclose(residual, 0.0, atol=TOL_SOLVE * scale)


def test_mass_matrix_symmetric_positive_definite():
    q, _, _ = _random_states(200, seed=3)
    for params in ALL_PARAMS:
        d = dynamics.mass_matrix(q, params)
        np.testing.assert_allclose(d, np.swapaxes(d, -1, -2), rtol=0, atol=TOL_EXACT)
        assert np.all(np.linalg.eigvalsh(d) > 0.0)


def test_ddot_minus_2c_skew_symmetric():
    q, dq, _ = _random_states()
    for params in ALL_PARAMS:
        for qi, dqi in zip(q, dq):
            d_dot = (
                dynamics.mass_matrix(qi + FD_STEP * dqi, params) - dynamics.mass_matrix(qi - FD_STEP * dqi, params)
            ) / (2 * FD_STEP)
            n = d_dot - 2.0 * dynamics.coriolis_matrix(qi, dqi, params)
            np.testing.assert_allclose(n + n.T, 0.0, atol=TOL_SKEW)
            # not trivially zero: C is a genuine function of the state here
            assert np.abs(dynamics.coriolis_matrix(qi, dqi, params)).max() > 0.0


@pytest.mark.parametrize(
    "x0",
    [
        [-0.3, 0.6, math.pi + 0.3, -1.2, 0.4, 0.6],
        [0.2, -0.5, 2.8, 0.8, -1.5, 0.3],
        [1.0, 2.0, -1.0, 2.0, 1.0, -3.0],
    ],
)
@pytest.mark.parametrize("params", [DEFAULT, OTHER_PARAMS[0]], ids=["default", "other1"])
def test_unactuated_swing_conserves_energy(x0, params):
    def rhs(_t, x):
        return np.concatenate([x[3:], dynamics.forward_dynamics(x[:3], x[3:], np.zeros(2), params)])

    def energy(x):
        return float(dynamics.kinetic_energy(x[:3], x[3:], params) + dynamics.potential_energy(x[:3], params))

    sol = solve_ivp(rhs, (0.0, 0.5), np.asarray(x0, float), method="DOP853", rtol=1e-12, atol=1e-12, dense_output=True)
    assert sol.success
    xs = sol.sol(np.linspace(0.0, 0.5, 51)).T
    e = np.array([energy(x) for x in xs])
    ke = np.array([float(dynamics.kinetic_energy(x[:3], x[3:], params)) for x in xs])
    pe = np.array([float(dynamics.potential_energy(x[:3], params)) for x in xs])
    scale = np.abs(ke).max() + np.abs(pe).max()
    # the flow actually moves energy between K and V, so conservation is a real check
    assert np.ptp(ke) > 1e-3 * scale
    assert np.abs(e - e[0]).max() <= TOL_ENERGY_REL * scale


# ---------------------------------------------------------------------------------------
# kinematics


def test_points_match_coordinate_description():
    """Spot-check points() against the stated geometry at one hand-computed state."""
    p = OTHER_PARAMS[0]
    q = np.array([0.3, -0.7, 2.9])
    hip = p.r * np.array([-math.sin(q[0]), math.cos(q[0])])
    swing = hip + p.r * np.array([math.sin(q[0] + q[1]), -math.cos(q[0] + q[1])])
    torso = hip + p.l * np.array([math.sin(q[0] + q[2]), -math.cos(q[0] + q[2])])
    pts = kinematics.points(q, p)
    np.testing.assert_allclose(pts["stance_foot"], 0.0, atol=TOL_EXACT)
    np.testing.assert_allclose(pts["hip"], hip, atol=TOL_EXACT)
    np.testing.assert_allclose(pts["stance_leg_mass"], hip / 2, atol=TOL_EXACT)
    np.testing.assert_allclose(pts["swing_foot"], swing, atol=TOL_EXACT)
    np.testing.assert_allclose(pts["swing_leg_mass"], (hip + swing) / 2, atol=TOL_EXACT)
    np.testing.assert_allclose(pts["torso"], torso, atol=TOL_EXACT)
    assert set(kinematics.POINTS) == set(pts)


@pytest.mark.parametrize("params", ALL_PARAMS, ids=PARAM_IDS)
def test_jacobians_match_finite_differences(params):
    q, _, _ = _random_states(10, seed=5)
    for qi in q:
        jac = kinematics.jacobians(qi, params)
        assert set(jac) == set(kinematics.POINTS)
        for name in kinematics.POINTS:
            fd = np.zeros((2, 3))
            for k in range(3):
                e = np.zeros(3)
                e[k] = FD_STEP
                fd[:, k] = (kinematics.points(qi + e, params)[name] - kinematics.points(qi - e, params)[name]) / (
                    2 * FD_STEP
                )
            assert jac[name].shape == (2, 3)
            np.testing.assert_allclose(jac[name], fd, atol=TOL_FD, err_msg=name)


@pytest.mark.parametrize("params", ALL_PARAMS, ids=PARAM_IDS)
def test_jacobian_dot_qdot_matches_finite_differences(params):
    q, dq, _ = _random_states(10, seed=6)
    for qi, dqi in zip(q, dq):
        jdq = kinematics.jacobian_dot_qdot(qi, dqi, params)
        jp = kinematics.jacobians(qi + FD_STEP * dqi, params)
        jm = kinematics.jacobians(qi - FD_STEP * dqi, params)
        for name in kinematics.POINTS:
            fd = (jp[name] @ dqi - jm[name] @ dqi) / (2 * FD_STEP)
            np.testing.assert_allclose(jdq[name], fd, atol=TOL_FD * 10, err_msg=name)


def test_swing_foot_equals_points():
    q, _, _ = _random_states(50, seed=7)
    for params in ALL_PARAMS:
        np.testing.assert_allclose(
            kinematics.swing_foot(q, params), kinematics.points(q, params)["swing_foot"], atol=TOL_EXACT
        )


def test_swing_foot_ground_configuration_puts_foot_on_ground():
    for q1 in np.linspace(-0.6, 0.6, 13):
        q2 = kinematics.swing_foot_ground_configuration(q1)
        assert kinematics.swing_foot(np.array([q1, q2, 3.0]), DEFAULT)[1] == pytest.approx(0.0, abs=TOL_EXACT)


def test_center_of_mass_matches_sympy(sym):
    q, _, _ = _random_states()
    for params in ALL_PARAMS:
        for qi in q:
            np.testing.assert_allclose(
                kinematics.center_of_mass(qi, params), sym.com_pos(qi, params), rtol=RTOL_SYM, atol=ATOL_SYM
            )


def test_kinematics_broadcast_over_batch():
    rng = np.random.default_rng(8)
    q = rng.uniform(-3, 3, size=(5, 3))
    dq = rng.uniform(-3, 3, size=(5, 3))
    p = OTHER_PARAMS[1]
    batch_pts = kinematics.points(q, p)
    batch_jac = kinematics.jacobians(q, p)
    batch_jdq = kinematics.jacobian_dot_qdot(q, dq, p)
    batch_sw = kinematics.swing_foot(q, p)
    batch_com = kinematics.center_of_mass(q, p)
    for i in range(5):
        pts, jac, jdq = kinematics.points(q[i], p), kinematics.jacobians(q[i], p), kinematics.jacobian_dot_qdot(q[i], dq[i], p)
        for name in kinematics.POINTS:
            assert batch_pts[name].shape == (5, 2)
            assert batch_jac[name].shape == (5, 2, 3)
            assert batch_jdq[name].shape == (5, 2)
            np.testing.assert_allclose(batch_pts[name][i], pts[name], atol=TOL_EXACT)
            np.testing.assert_allclose(batch_jac[name][i], jac[name], atol=TOL_EXACT)
            np.testing.assert_allclose(batch_jdq[name][i], jdq[name], atol=TOL_EXACT)
        np.testing.assert_allclose(batch_sw[i], kinematics.swing_foot(q[i], p), atol=TOL_EXACT)
        np.testing.assert_allclose(batch_com[i], kinematics.center_of_mass(q[i], p), atol=TOL_EXACT)


def test_dynamics_broadcast_over_batch():
    rng = np.random.default_rng(9)
    q = rng.uniform(-3, 3, size=(5, 3))
    dq = rng.uniform(-3, 3, size=(5, 3))
    ddq = rng.uniform(-3, 3, size=(5, 3))
    u = rng.uniform(-3, 3, size=(5, 2))
    p = OTHER_PARAMS[0]
    batch = {
        "D": dynamics.mass_matrix(q, p),
        "C": dynamics.coriolis_matrix(q, dq, p),
        "G": dynamics.gravity_vector(q, p),
        "K": dynamics.kinetic_energy(q, dq, p),
        "V": dynamics.potential_energy(q, p),
        "fd": dynamics.forward_dynamics(q, dq, u, p),
        "De": dynamics.extended_mass_matrix(q, p),
        "grf": dynamics.ground_reaction_force(q, dq, ddq, p),
    }
    for i in range(5):
        single = {
            "D": dynamics.mass_matrix(q[i], p),
            "C": dynamics.coriolis_matrix(q[i], dq[i], p),
            "G": dynamics.gravity_vector(q[i], p),
            "K": dynamics.kinetic_energy(q[i], dq[i], p),
            "V": dynamics.potential_energy(q[i], p),
            "fd": dynamics.forward_dynamics(q[i], dq[i], u[i], p),
            "De": dynamics.extended_mass_matrix(q[i], p),
            "grf": dynamics.ground_reaction_force(q[i], dq[i], ddq[i], p),
        }
        for key, value in single.items():
            assert batch[key].shape[1:] == np.shape(value), key
            np.testing.assert_allclose(batch[key][i], value, rtol=TOL_EXACT, atol=TOL_EXACT, err_msg=key)


# ---------------------------------------------------------------------------------------
# unpinned model


@pytest.mark.parametrize("params", ALL_PARAMS, ids=PARAM_IDS)
def test_extended_mass_matrix(sym, params):
    q, _, _ = _random_states()
    for qi in q:
        de = dynamics.extended_mass_matrix(qi, params)
        assert de.shape == (5, 5)
        np.testing.assert_allclose(de, de.T, atol=TOL_EXACT)
        assert np.all(np.linalg.eigvalsh(de) > 0.0)
        np.testing.assert_allclose(de[:3, :3], dynamics.mass_matrix(qi, params), rtol=RTOL_SYM, atol=ATOL_SYM)
        np.testing.assert_allclose(de, sym.de(qi, params), rtol=RTOL_SYM, atol=ATOL_SYM)
    # the oracle De truly does not depend on the foot position (x_e, y_e)
    xe, ye = sp.symbols("x_e y_e", real=True)
    assert not (sym.De_expr.free_symbols & {xe, ye})


def test_extended_foot_jacobian_matches_finite_differences():
    """E = d(foot position in the world)/d qe with world position = (x_e, y_e) + points(q)."""
    q, _, _ = _random_states(10, seed=10)
    p = DEFAULT
    for foot in ("swing_foot", "stance_foot"):
        for qi in q:
            qe = np.concatenate([qi, [0.37, -0.21]])

            def world(x):
                return x[3:5] + kinematics.points(x[:3], p)[foot]

            fd = np.zeros((2, 5))
            for k in range(5):
                e = np.zeros(5)
                e[k] = FD_STEP
                fd[:, k] = (world(qe + e) - world(qe - e)) / (2 * FD_STEP)
            np.testing.assert_allclose(dynamics.extended_foot_jacobian(qi, p, foot), fd, atol=TOL_FD)
    np.testing.assert_allclose(
        dynamics.extended_foot_jacobian(q[0], p, "stance_foot"), np.hstack([np.zeros((2, 3)), np.eye(2)]), atol=0
    )


@pytest.mark.parametrize("params", ALL_PARAMS, ids=PARAM_IDS)
def test_ground_reaction_force_is_com_acceleration_plus_weight(sym, params):
    q, dq, ddq = _random_states()
    weight = params.total_mass * params.g * np.array([0.0, 1.0])
    for qi, dqi, ddqi in zip(q, dq, ddq):
        expected = params.total_mass * sym.acc_com(qi, dqi, ddqi, params) + weight
        grf = dynamics.ground_reaction_force(qi, dqi, ddqi, params)
        np.testing.assert_allclose(grf, expected, rtol=RTOL_SYM, atol=ATOL_SYM * (1.0 + np.abs(expected).max()))


def test_ground_reaction_force_along_a_trajectory(sym):
    """Same identity with the COM acceleration by a second central difference along a path."""
    h = 1e-4
    p = DEFAULT
    q, dq, ddq = _random_states(10, seed=11)
    for qi, dqi, ddqi in zip(q, dq, ddq):

        def path(t):
            return qi + dqi * t + 0.5 * ddqi * t * t

        a_com = (sym.com_pos(path(h), p) - 2 * sym.com_pos(path(0.0), p) + sym.com_pos(path(-h), p)) / h**2
        expected = p.total_mass * a_com + p.total_mass * p.g * np.array([0.0, 1.0])
        np.testing.assert_allclose(dynamics.ground_reaction_force(qi, dqi, ddqi, p), expected, atol=TOL_GRF_FD)


def test_ground_reaction_force_at_rest_is_weight():
    q = np.array([-0.2, 0.4, 3.0])
    for p in ALL_PARAMS:
        np.testing.assert_allclose(
            dynamics.ground_reaction_force(q, np.zeros(3), np.zeros(3), p),
            [0.0, p.total_mass * p.g],
            rtol=TOL_EXACT,
            atol=TOL_EXACT,
        )


# ---------------------------------------------------------------------------------------
# angular momentum about the stance foot


def test_angular_momentum_about_stance_foot_matches_point_masses():
    q, dq, _ = _random_states(seed=12)
    p = OTHER_PARAMS[0]
    for qi, dqi in zip(q, dq):
        q1, q2, q3 = qi
        hip = p.r * np.array([-np.sin(q1), np.cos(q1)])
        dhip = p.r * np.array([-np.cos(q1), -np.sin(q1)]) * dqi[0]
        sw = np.array([np.sin(q1 + q2), -np.cos(q1 + q2)])
        dsw = np.array([np.cos(q1 + q2), np.sin(q1 + q2)]) * (dqi[0] + dqi[1])
        to = np.array([np.sin(q1 + q3), -np.cos(q1 + q3)])
        dto = np.array([np.cos(q1 + q3), np.sin(q1 + q3)]) * (dqi[0] + dqi[2])
        bodies = [
            (p.m, hip / 2, dhip / 2),
            (p.Mh, hip, dhip),
            (p.Mt, hip + p.l * to, dhip + p.l * dto),
            (p.m, hip + p.r / 2 * sw, dhip + p.r / 2 * dsw),
        ]
        h = sum(mi * (x[0] * v[1] - x[1] * v[0]) for mi, x, v in bodies)
        assert float(dynamics.angular_momentum_about_stance_foot(qi, dqi, p)) == pytest.approx(h, rel=1e-12, abs=1e-12)


# ---------------------------------------------------------------------------------------
# parameters


def test_params_defaults():
    p = BipedParams()
    assert (p.r, p.l, p.m, p.Mh, p.Mt, p.g) == (1.0, 0.5, 5.0, 15.0, 10.0, 9.81)
    assert p.total_mass == pytest.approx(2 * 5.0 + 15.0 + 10.0)
    assert p.as_dict() == {"r": 1.0, "l": 0.5, "m": 5.0, "Mh": 15.0, "Mt": 10.0, "g": 9.81}


def test_params_frozen():
    p = BipedParams()
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.Mt = 3.0  # type: ignore[misc]
    assert p.Mt == 10.0


def test_params_int_coerced_to_float():
    p = BipedParams(r=2, Mt=3)
    assert isinstance(p.r, float) and p.r == 2.0
    assert isinstance(p.Mt, float) and p.Mt == 3.0


@pytest.mark.parametrize("field", ["r", "l", "m", "Mh", "Mt", "g"])
@pytest.mark.parametrize("bad", [-1.0, 0.0, 0, float("nan"), float("inf"), -float("inf"), "1.0", None, True])
def test_params_reject_invalid(field, bad):
    with pytest.raises(ParameterError) as info:  # a SpecError naming the field; "model." is the gait file's (test_spec_cli.py)
        BipedParams(**{field: bad})
    assert info.value.parameter == field and str(info.value).startswith(f"{field}: ") and "model." not in str(info.value)
    assert isinstance(info.value, SpecError) and isinstance(info.value, ValueError)


# ---------------------------------------------------------------------------------------
# hip motor mapping


def test_motor_mapping_virtual_work():
    rng = np.random.default_rng(13)
    for _ in range(50):
        u = rng.uniform(-50, 50, size=2)
        dq = rng.uniform(-5, 5, size=3)
        tau_stance, tau_swing = dynamics.MOTOR_FROM_U @ u
        d_stance_hip = -dq[2]  # (stance leg abs) - (torso abs) = q1 - (q1 + q3)
        d_swing_hip = dq[1] - dq[2]  # (q1 + q2) - (q1 + q3)
        power_motor = tau_stance * d_stance_hip + tau_swing * d_swing_hip
        assert power_motor == pytest.approx(u[0] * dq[1] + u[1] * dq[2], rel=TOL_EXACT, abs=1e-10)
        # and back: generalized forces from arbitrary motor torques do the same work
        tau = rng.uniform(-50, 50, size=2)
        u_back = dynamics.U_FROM_MOTOR @ tau
        assert tau[0] * d_stance_hip + tau[1] * d_swing_hip == pytest.approx(
            u_back[0] * dq[1] + u_back[1] * dq[2], rel=TOL_EXACT, abs=1e-10
        )
    np.testing.assert_allclose(dynamics.U_FROM_MOTOR @ dynamics.MOTOR_FROM_U, np.eye(2), atol=TOL_EXACT)


def test_input_matrix():
    np.testing.assert_array_equal(dynamics.B, [[0, 0], [1, 0], [0, 1]])
