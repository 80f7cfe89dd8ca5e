"""The zero dynamics of any planar biped's gait, its restricted Poincaré map and periodic orbit.

On ``q = Phi(theta)`` (``hzd.robot_gait``) the robot has one degree of freedom. With ``N`` the
undriven coordinate (an absolute angle, so the kinetic energy does not depend on it) and
``sigma = D[N, :] dq`` its generalized momentum (the angular momentum about the stance foot,
plus the rotors'), Westervelt, Grizzle & Koditschek 2003, eq. 43-45:

    d theta / dt = sigma / I(theta),    I(theta) = D[N, :](Phi) Phi'(theta)
    d sigma / dt = -G_N(Phi(theta))

so ``zeta = sigma^2 / 2`` is ``zeta+ - V_zero(theta)`` with ``V_zero(theta) = int_{theta+}^theta I
G_N``; the impact maps ``sigma+ = delta sigma-`` and the restricted Poincaré map is
``rho(zeta-) = delta^2 zeta- - V_zero(theta-)``, whose fixed point ``zeta* = -V_zero(theta-) /
(1 - delta^2)`` exists when it is positive and ``delta^2 zeta* > K = max V_zero``, and is
exponentially stable when ``delta^2 < 1``. This is ``hzd.zero_dynamics`` for any robot (for the
seed's biped the two agree to round-off: tests/test_robot_hzd.py).

On the orbit the torques that keep ``y = 0`` are the feedback-linearizing law's with ``y = dy
= 0``: ``tau = (J_y D^-1 B)^-1 (J_y D^-1 (C dq + G) + h_d'' dtheta^2)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.polynomial import Chebyshev

from ..model.planar import PlanarModel
from .robot_gait import RobotGait

__all__ = ["CHEB_DEGREE", "OrbitSamples", "RobotZeroDynamics", "analyze", "delta_zero", "energy", "flow_time", "momentum", "orbit",
           "theta_acceleration"]

CHEB_DEGREE = 48
"""Chebyshev interpolants in s of this degree integrate the (entire) integrands to round-off."""

ZETA_MARGIN = 1e-9
"""Smallest zeta = sigma^2/2 [kg^2 m^4/s^2] along the orbit accepted as 'still moving'."""


def _terms(model: PlanarModel, gait: RobotGait, theta: np.ndarray):
    q = gait.configuration(theta)
    dphi = gait.configuration_derivative(theta, 1)
    return q, dphi, model.mass_matrix(q)


def inertia(model: PlanarModel, gait: RobotGait, theta: np.ndarray) -> np.ndarray:
    """I(theta) = D[N, :](Phi) Phi' [kg m^2], so that sigma = I dtheta/dt."""
    q, dphi, d = _terms(model, gait, theta)
    return np.einsum("...j,...j->...", d[..., gait.outputs.unactuated, :], dphi)


def theta_acceleration(model: PlanarModel, gait: RobotGait, theta: np.ndarray, dtheta: np.ndarray) -> np.ndarray:
    """ddtheta on the manifold from the undriven row: ``D_N (Phi' ddtheta + Phi'' dtheta^2) + h_N = 0``."""
    theta, dtheta = np.asarray(theta, dtype=float), np.asarray(dtheta, dtype=float)
    q, dphi, d = _terms(model, gait, theta)
    ddphi = gait.configuration_derivative(theta, 2)
    row = d[..., gait.outputs.unactuated, :]
    h = model.bias(q, dphi * dtheta[..., None])[..., gait.outputs.unactuated]
    return -(np.einsum("...j,...j->...", row, ddphi) * dtheta**2 + h) / np.einsum("...j,...j->...", row, dphi)


def delta_zero(model: PlanarModel, gait: RobotGait) -> float:
    """sigma+ / sigma- through the impact, for motion on the manifold."""
    q_minus = gait.configuration(np.asarray(gait.theta_minus))
    dq_plus = model.impact_matrices(q_minus)[0] @ gait.configuration_derivative(np.asarray(gait.theta_minus))
    sigma_plus = model.mass_matrix(model.relabel(q_minus))[gait.outputs.unactuated] @ dq_plus
    return float(sigma_plus / inertia(model, gait, np.asarray(gait.theta_minus)))


@dataclass(frozen=True, eq=False)
class RobotZeroDynamics:
    """One gait's zero dynamics and, when it exists, its periodic orbit (SI units; zeta,
    V_zero and K in [kg^2 m^4/s^2])."""

    model: PlanarModel
    gait: RobotGait
    delta_zero: float
    V_zero_minus: float
    K: float
    inertia_sign_constant: bool
    fixed_point_exists: bool
    stable: bool
    zeta_minus: float
    dtheta_minus: float
    dtheta_plus: float
    period_s: float
    step_length_m: float
    V_series: Chebyshev
    time_series: Chebyshev | None
    """t(s) on the orbit [s] (None without one)."""

    @property
    def poincare_eigenvalue(self) -> float:
        """d rho / d zeta- = delta^2."""
        return self.delta_zero**2

    @property
    def zeta_plus(self) -> float:
        return self.delta_zero**2 * self.zeta_minus

    @property
    def speed_mps(self) -> float:
        return self.step_length_m / self.period_s if self.fixed_point_exists else math.nan

    def dtheta(self, s: np.ndarray) -> np.ndarray:
        """dtheta/dt on the orbit at phase s [rad/s] (its sign: theta runs from theta+ to theta-)."""
        s = np.asarray(s, dtype=float)
        zeta = np.maximum(self.zeta_plus - self.V_series(s), 0.0)
        i = inertia(self.model, self.gait, self.gait.theta(s))
        return np.sign(self.gait.delta_theta) * np.sqrt(2.0 * zeta) / np.abs(i)


def analyze(model: PlanarModel, gait: RobotGait, degree: int = CHEB_DEGREE) -> RobotZeroDynamics:
    """The zero dynamics of ``gait`` on ``model``: delta, V_zero, K, the fixed point of rho,
    its stability, and the orbit's rates at the impact, period and step length."""
    N = gait.outputs.unactuated

    def integrand(s):
        theta = gait.theta(s)
        q, dphi, d = _terms(model, gait, theta)
        return gait.delta_theta * np.einsum("...j,...j->...", d[..., N, :], dphi) * model.gravity_vector(q)[..., N]

    v = Chebyshev.interpolate(integrand, degree, domain=[0.0, 1.0]).integ(lbnd=0.0)
    grid = np.linspace(0.0, 1.0, 401)
    i_grid = inertia(model, gait, gait.theta(grid))
    sign_constant = bool(np.all(i_grid > 0) or np.all(i_grid < 0))
    delta = delta_zero(model, gait)
    v_minus = float(v(1.0))
    roots: np.ndarray = v.deriv().roots()  # float or complex; numpy's stubs say an object array
    crit = [r.real for r in roots if abs(r.imag) < 1e-9 and 0.0 <= r.real <= 1.0]
    K = float(max(np.max(v(np.array([0.0, 1.0, *crit]))), np.max(v(grid))))
    zeta = -v_minus / (1.0 - delta**2) if abs(1.0 - delta**2) > 1e-12 else math.nan
    exists = bool(sign_constant and math.isfinite(zeta) and zeta > 0 and delta**2 * zeta - K > ZETA_MARGIN)
    step = float(model.point(gait.configuration(np.asarray(gait.theta_minus)), "swing_foot")[0])
    if not exists:
        return RobotZeroDynamics(model, gait, delta, v_minus, K, sign_constant, False, False, math.nan, math.nan, math.nan,
                                 math.nan, step, v, None)
    i_minus = float(inertia(model, gait, np.asarray(gait.theta_minus)))
    i_plus = float(inertia(model, gait, np.asarray(gait.theta_plus)))
    sign = np.sign(gait.delta_theta)
    dtheta_minus = float(sign * math.sqrt(2.0 * zeta) / abs(i_minus))
    dtheta_plus = float(sign * math.sqrt(2.0 * delta**2 * zeta) / abs(i_plus))
    zeta_plus = delta**2 * zeta

    def dt_ds(s):
        return abs(gait.delta_theta) * np.abs(inertia(model, gait, gait.theta(s))) / np.sqrt(2.0 * (zeta_plus - v(s)))

    time = Chebyshev.interpolate(dt_ds, degree, domain=[0.0, 1.0]).integ(lbnd=0.0)
    return RobotZeroDynamics(model, gait, delta, v_minus, K, sign_constant, True, bool(delta**2 < 1.0), zeta, dtheta_minus,
                             dtheta_plus, float(time(1.0)), step, v, time)


def momentum(model: PlanarModel, gait: RobotGait, q: np.ndarray, v: np.ndarray) -> float:
    """sigma [kg m^2/s], the generalized momentum of the undriven coordinate: ``(D dq)[N]`` for a
    pinned state (``v = dq``, n values), or ``(D_e v_e)[N]`` for an unpinned one (``v = (dq,
    stance foot velocity)``, n + 2 values): the angular momentum about the stance foot's point
    with the foot's own velocity counted, so a slipping foot is measured as it moves."""
    v = np.asarray(v, dtype=float)
    d = model.mass_matrix(q) if v.shape[-1] == model.n else model.extended_mass_matrix(q)
    return float(d[gait.outputs.unactuated] @ v)


def energy(zd: RobotZeroDynamics, q: np.ndarray, sigma: float) -> float:
    """E = sigma^2 / 2 + V_zero(theta(q)) [kg^2 m^4/s^2], the zero dynamics' conserved energy,
    for any state (on the manifold it is constant through the stance and equals zeta+ on the
    orbit; off it, it moves with the outputs). V_zero is its interpolant in s, evaluated a little
    beyond [0, 1] where a state lies past theta+ or theta-."""
    return 0.5 * float(sigma) ** 2 + float(zd.V_series(float(zd.gait.phase(zd.gait.theta_of(np.asarray(q, dtype=float))))))


def flow_time(zd: RobotZeroDynamics, e_start: float, e_end: float | None = None, degree: int = CHEB_DEGREE) -> float:
    """The zero dynamics' time from theta+ to theta- [s] when E goes from ``e_start`` at theta+
    to ``e_end`` (default: the same) at theta-, linearly in s (the stance's energy gain spread
    over the step). ``flow_time(zd, zd.zeta_plus)`` is the orbit's period; ``inf`` when zeta =
    E - V_zero reaches 0 (the robot stops and falls back)."""
    e_end = e_start if e_end is None else e_end
    gait, model = zd.gait, zd.model
    grid = np.linspace(0.0, 1.0, 401)
    if np.min(e_start + (e_end - e_start) * grid - zd.V_series(grid)) <= ZETA_MARGIN:
        return math.inf

    def dt_ds(s):
        zeta = e_start + (e_end - e_start) * s - zd.V_series(s)
        return abs(gait.delta_theta) * np.abs(inertia(model, gait, gait.theta(s))) / np.sqrt(2.0 * zeta)

    return float(Chebyshev.interpolate(dt_ds, degree, domain=[0.0, 1.0]).integ(lbnd=0.0)(1.0))


@dataclass(frozen=True, eq=False)
class OrbitSamples:
    """The periodic orbit sampled at phases s: the state, the torques that hold it, the ground force."""

    s: np.ndarray
    t: np.ndarray
    """Time since the impact [s]."""
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    torque: np.ndarray
    """(len(s), m) motor torques [N m], in ``robot.actuated``'s order."""
    ground_force: np.ndarray
    """(len(s), 2) the ground's force on the stance foot [N] (x, y)."""
    swing_foot: np.ndarray
    """(len(s), 2) [m] relative to the stance foot."""


def orbit(zd: RobotZeroDynamics, s: np.ndarray) -> OrbitSamples:
    """The orbit at phases ``s`` (1-D); ValueError for a gait without one."""
    if zd.time_series is None:
        raise ValueError("orbit: the gait has no periodic orbit")
    model, gait = zd.model, zd.gait
    s = np.asarray(s, dtype=float)
    theta = gait.theta(s)
    dtheta = zd.dtheta(s)
    ddtheta = theta_acceleration(model, gait, theta, dtheta)
    q = gait.configuration(theta)
    dphi, ddphi = gait.configuration_derivative(theta, 1), gait.configuration_derivative(theta, 2)
    dq = dphi * dtheta[:, None]
    ddq = dphi * ddtheta[:, None] + ddphi * (dtheta**2)[:, None]
    d = model.mass_matrix(q)
    h = model.bias(q, dq)
    # the torques: B tau = D ddq + h in the driven rows (exact on the manifold, where the undriven row holds by ddtheta)
    rhs = np.einsum("...ij,...j->...i", d, ddq) + h
    torque = np.linalg.lstsq(model.B, rhs.T, rcond=None)[0].T
    return OrbitSamples(s, zd.time_series(s), q, dq, ddq, torque, model.ground_reaction_force(q, dq, ddq),
                        model.point(q, "swing_foot"))
