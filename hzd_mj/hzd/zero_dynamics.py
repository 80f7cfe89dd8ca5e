"""Zero dynamics, its closed-form restricted Poincaré map and the periodic orbit (seed 3.1).

On the manifold ``q = Phi(theta)`` the biped has one degree of freedom. In the coordinates
``(theta, sigma)``, sigma the angular momentum about the stance foot (Westervelt, Grizzle and
Koditschek 2003, eq. 43-45):

    d theta / dt = sigma / I(theta),    I(theta) = D[0, :](Phi) Phi'(theta)
    d sigma / dt = -G1(Phi(theta))

so ``zeta = sigma^2 / 2`` obeys ``d zeta / d theta = -I G1`` and
``zeta(theta) = zeta+ - V_zero(theta)`` with ``V_zero(theta) = int_{theta+}^{theta} I G1``.
The impact maps ``sigma+ = delta_zero sigma-`` and the restricted Poincaré map is
``rho(zeta-) = delta_zero^2 zeta- - V_zero(theta-)``: a fixed point
``zeta* = -V_zero(theta-) / (1 - delta_zero^2)`` exists when it is positive and
``delta_zero^2 zeta* > K = max V_zero``; it is exponentially stable when ``delta_zero^2 < 1``.

Integrals over s are done with Chebyshev interpolants of degree ``CHEB_DEGREE``, which for
these analytic integrands converge to round-off.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.polynomial import Chebyshev

from ..model import dynamics, impact, kinematics
from ..model.params import BipedParams
from .gait import BezierGait, pre_impact_configuration

__all__ = [
    "CHEB_DEGREE", "DTHETA_FLOOR", "ZETA_MARGIN", "analyze", "delta_zero", "gauss_nodes", "inertia",
    "manifold_terms", "ManifoldTerms", "orbit_at", "orbit_cost", "orbit_from_terms", "OrbitSamples", "rhs",
    "sample_orbit", "step_cost", "theta_acceleration", "v_series", "ZeroDynamics",
]

CHEB_DEGREE = 48
"""Degree of the Chebyshev interpolants in s; the integrands are entire functions of s and
their coefficients fall below 1e-15 well before degree 48 for any walking gait."""

DTHETA_FLOOR = 1e-3
"""Smallest |dtheta/dt| [rad/s] used in dt/ds = |dtheta_step| / |dtheta/dt| when integrating a
cost along a trial orbit that stops (far from feasible during optimization)."""

ZETA_MARGIN = 1e-9
"""Smallest zeta = sigma^2/2 [kg^2 m^4 / s^2] along the orbit accepted as 'still moving'."""


def _seed_row_terms(gait: BezierGait, theta: np.ndarray, params: BipedParams):
    """Phi, Phi', Phi'', D, C-bracket pieces used by every zero-dynamics formula."""
    q = gait.configuration(theta)
    dphi = gait.configuration_derivative(theta, 1)
    ddphi = gait.configuration_derivative(theta, 2)
    d = dynamics.mass_matrix(q, params)
    return q, dphi, ddphi, d


def inertia(gait: BezierGait, theta: np.ndarray, params: BipedParams) -> np.ndarray:
    """I(theta) = D[0,:](Phi(theta)) Phi'(theta) [kg m^2], so that sigma = I dtheta/dt.

    Args:
      gait: the gait (its manifold Phi).
      theta: (...) [rad] stance-leg angle q1.
      params: the biped.
    Returns:
      (...) [kg m^2]; a numpy float for a 0-d theta.
    """
    q, dphi, _, d = _seed_row_terms(gait, theta, params)
    return np.einsum("...j,...j->...", d[..., 0, :], dphi)


def theta_acceleration(gait: BezierGait, theta: np.ndarray, dtheta: np.ndarray, params: BipedParams) -> np.ndarray:
    """ddtheta on the manifold from the unactuated row of seed eq. 14 (corrected seed eq. 20).

    With ``ddq_b = beta1 + beta2 ddq_n``, ``beta1 = h'' dtheta^2``, ``beta2 = h'``:
    ``(D11 + D12 beta2) ddtheta + D12 beta1 + H1 = 0`` with H1 the FIRST row of C dq + G.

    Args:
      gait: the gait.
      theta: (...) [rad].
      dtheta: (...) [rad/s].
      params: the biped.
    Returns:
      (...) [rad/s^2].
    """
    q, dphi, ddphi, d = _seed_row_terms(gait, theta, params)
    dtheta = np.asarray(dtheta, dtype=float)
    dq = dphi * dtheta[..., None]
    h1 = dynamics.bias(q, dq, params)[..., 0]
    row = d[..., 0, :]
    return -(np.einsum("...j,...j->...", row, ddphi) * dtheta**2 + h1) / np.einsum("...j,...j->...", row, dphi)


def rhs(gait: BezierGait, theta: float, sigma: float, params: BipedParams) -> tuple[float, float]:
    """(dtheta/dt, dsigma/dt) of the zero dynamics at (theta [rad], sigma [kg m^2/s]).

    Args:
      gait: the gait.
      theta: q1 [rad].
      sigma: angular momentum about the stance foot [kg m^2/s].
      params: the biped.
    Returns:
      ``(dtheta/dt [rad/s], dsigma/dt [N m])`` as floats.
    """
    q = gait.configuration(np.asarray(theta))
    return float(sigma / inertia(gait, np.asarray(theta), params)), float(-dynamics.gravity_vector(q, params)[0])


def delta_zero(gait: BezierGait, params: BipedParams) -> float:
    """sigma+ / sigma- through the impact, for motion on the manifold (dimensionless).

    Args:
      gait: the gait (its impact at q- = Phi(theta_minus)).
      params: the biped.
    Returns:
      delta_zero (float).
    """
    q_minus = pre_impact_configuration(gait)
    delta_dq, _, _ = impact.impact_matrices(q_minus, params)
    dq_plus = delta_dq @ gait.configuration_derivative(np.asarray(gait.theta_minus))
    q_plus = impact.relabel(q_minus)
    sigma_plus = dynamics.mass_matrix(q_plus, params)[0] @ dq_plus
    return float(sigma_plus / inertia(gait, np.asarray(gait.theta_minus), params))


@dataclass(frozen=True)
class ZeroDynamics:
    """The zero dynamics of one gait and, when it exists, its periodic orbit. SI units.

    ``V(s)`` and ``t(s)`` are available as Chebyshev series in s on [0, 1]. zeta = sigma^2 / 2,
    V_zero and K are in [kg^2 m^4/s^2].
    """

    gait: BezierGait
    params: BipedParams
    delta_zero: float  # sigma+ / sigma- (dimensionless)
    V_zero_minus: float  # V_zero(theta-) [kg^2 m^4/s^2]
    K: float  # max of V_zero over the step [kg^2 m^4/s^2]
    inertia_sign_constant: bool  # I(theta) keeps one sign (otherwise the zero dynamics are singular)
    fixed_point_exists: bool
    stable: bool
    zeta_minus: float  # fixed point of rho [kg^2 m^4/s^2], nan if none
    dtheta_minus: float  # [rad/s], nan if none
    dtheta_plus: float  # [rad/s], nan if none
    period_s: float  # [s], nan if none
    step_length_m: float  # swing-foot x at s = 1 [m]
    swing_foot_at_s1_m: tuple[float, float]  # swing foot (x, y) at s = 1 [m]
    V_series: Chebyshev  # V_zero(s) on [0, 1] [kg^2 m^4/s^2]
    time_series: Chebyshev | None  # t(s) on the orbit [s], None if no orbit

    @property
    def poincare_eigenvalue(self) -> float:
        """d rho / d zeta- = delta_zero^2 (dimensionless)."""
        return self.delta_zero**2

    @property
    def speed_mps(self) -> float:
        """Walking speed on the orbit, step length / period [m/s]; nan without an orbit."""
        return self.step_length_m / self.period_s if self.fixed_point_exists else math.nan

    @property
    def zeta_plus(self) -> float:
        """zeta just after the impact, delta_zero^2 zeta- [kg^2 m^4/s^2]; nan without an orbit."""
        return self.delta_zero**2 * self.zeta_minus

    def V(self, s: np.ndarray) -> np.ndarray:
        """V_zero at phase s: ``s`` (...) dimensionless -> (...) [kg^2 m^4/s^2]."""
        return self.V_series(np.asarray(s, dtype=float))

    def dtheta(self, s: np.ndarray) -> np.ndarray:
        """dtheta/dt on the periodic orbit at phase s [rad/s]: ``s`` (...) -> (...) [rad/s]."""
        s = np.asarray(s, dtype=float)
        zeta = self.zeta_plus - self.V(s)
        sigma = np.sign(self.gait.delta_theta) * np.sign(inertia(self.gait, self.gait.theta(s), self.params))
        sigma = sigma * np.sqrt(np.maximum(2.0 * zeta, 0.0))
        return sigma / inertia(self.gait, self.gait.theta(s), self.params)

    def _orbit_time(self) -> Chebyshev:
        """``time_series``, which exists only when the gait has a periodic orbit."""
        if self.time_series is None:
            raise ValueError("ZeroDynamics: the gait has no periodic orbit, so no time along it")
        return self.time_series

    def time(self, s: np.ndarray) -> np.ndarray:
        """Time since the impact at phase s on the orbit [s]: ``s`` (...) -> (...) [s].

        Raises ``ValueError`` when the gait has no periodic orbit.
        """
        return self._orbit_time()(np.asarray(s, dtype=float))

    def phase_at_time(self, t: np.ndarray) -> np.ndarray:
        """Inverse of ``time``: the phase s reached t seconds after the impact (t in [0, period]).

        ``t``: (...) [s]; returns s, dimensionless, of shape ``np.atleast_1d(t).shape``, clipped
        to [0, 1]. Raises ``ValueError`` when the gait has no periodic orbit.
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        s = np.clip(t / self.period_s, 0.0, 1.0)
        for _ in range(30):  # Newton on t(s) - t = 0, t'(s) > 0
            step = (self.time(s) - t) / self._orbit_time().deriv()(s)
            s = np.clip(s - step, 0.0, 1.0)
            if np.max(np.abs(step)) < 1e-14:
                break
        return s


def analyze(gait: BezierGait, params: BipedParams, degree: int = CHEB_DEGREE) -> ZeroDynamics:
    """Everything about the zero dynamics of ``gait``: impact, V_zero, K, fixed point, period.

    Args:
      gait: the gait.
      params: the biped.
      degree: degree of the Chebyshev interpolants in s.
    Returns:
      ``ZeroDynamics`` (orbit fields nan and ``time_series`` None when no fixed point exists).
    """
    d_theta = gait.delta_theta
    v_series_ = v_series(gait, params, degree)
    integrand = v_series_.deriv()
    grid = np.linspace(0.0, 1.0, 401)
    inertia_grid = inertia(gait, gait.theta(grid), params)
    sign_constant = bool(np.all(inertia_grid > 0) or np.all(inertia_grid < 0))
    roots: np.ndarray = integrand.roots()  # float or complex; numpy's stubs say an object array
    crit = [r.real for r in roots if abs(r.imag) < 1e-9 and 0.0 <= r.real <= 1.0]
    k_value = float(max(np.max(v_series_(np.array([0.0, 1.0, *crit]))), np.max(v_series_(grid))))
    v_minus = float(v_series_(1.0))
    dz = delta_zero(gait, params)
    q_minus = pre_impact_configuration(gait)
    foot = kinematics.swing_foot(q_minus, params)

    zeta_minus = math.nan
    exists = False
    if sign_constant and abs(1.0 - dz**2) > 1e-12:
        candidate = -v_minus / (1.0 - dz**2)
        if candidate > 0 and dz**2 * candidate - k_value > ZETA_MARGIN:
            zeta_minus, exists = candidate, True
    stable = exists and dz**2 < 1.0

    dtheta_minus = dtheta_plus = period = math.nan
    time_series = None
    if exists:
        zeta_plus = dz**2 * zeta_minus
        sgn = math.copysign(1.0, d_theta)
        i_minus = float(inertia(gait, np.asarray(gait.theta_minus), params))
        i_plus = float(inertia(gait, np.asarray(gait.theta_plus), params))
        dtheta_minus = sgn * math.sqrt(2.0 * zeta_minus) / abs(i_minus)
        dtheta_plus = sgn * math.sqrt(2.0 * zeta_plus) / abs(i_plus)

        def dt_ds(s):
            zeta = zeta_plus - v_series_(s)
            return abs(d_theta) * np.abs(inertia(gait, gait.theta(s), params)) / np.sqrt(2.0 * zeta)

        time_series = Chebyshev.interpolate(dt_ds, degree, domain=[0.0, 1.0]).integ(lbnd=0.0)
        period = float(time_series(1.0))
    return ZeroDynamics(
        gait=gait,
        params=params,
        delta_zero=dz,
        V_zero_minus=v_minus,
        K=k_value,
        inertia_sign_constant=sign_constant,
        fixed_point_exists=exists,
        stable=stable,
        zeta_minus=zeta_minus,
        dtheta_minus=dtheta_minus,
        dtheta_plus=dtheta_plus,
        period_s=period,
        step_length_m=float(foot[0]),
        swing_foot_at_s1_m=(float(foot[0]), float(foot[1])),
        V_series=v_series_,
        time_series=time_series,
    )


@dataclass(frozen=True)
class OrbitSamples:
    """The periodic orbit sampled at phases s (arrays with leading axis len(s)); SI units."""

    s: np.ndarray  # (n,) phases, dimensionless
    t: np.ndarray  # (n,) [s]
    q: np.ndarray  # (n, 3) [rad]
    dq: np.ndarray  # (n, 3) [rad/s]
    ddq: np.ndarray  # (n, 3) [rad/s^2]
    u: np.ndarray  # (n, 2) [N m] on (q2, q3)
    motor_torque: np.ndarray  # (n, 2) [N m] (stance hip, swing hip)
    ground_force: np.ndarray  # (n, 2) [N] (tangential, normal) on the stance foot
    swing_foot: np.ndarray  # (n, 2) [m]


def v_series(gait: BezierGait, params: BipedParams, degree: int = CHEB_DEGREE) -> Chebyshev:
    """V_zero as a Chebyshev series in s on [0, 1]: ``V(s) = int_{theta+}^{theta(s)} I G1 dtheta``.

    Args:
      gait: the gait.
      params: the biped.
      degree: degree of the interpolant of the integrand.
    Returns:
      V(s) [kg^2 m^4/s^2], with V(0) = 0.
    """
    d_theta = gait.delta_theta

    def ig1(s):
        theta = gait.theta(s)
        g1 = dynamics.gravity_vector(gait.configuration(theta), params)[..., 0]
        return inertia(gait, theta, params) * g1 * d_theta

    return Chebyshev.interpolate(ig1, degree, domain=[0.0, 1.0]).integ(lbnd=0.0)


@dataclass(frozen=True)
class ManifoldTerms:
    """Configuration-dependent terms on the manifold at phases s (leading axis len(s))."""

    s: np.ndarray  # (n,) phases, dimensionless
    q: np.ndarray  # Phi(theta(s)) (n, 3) [rad]
    dphi: np.ndarray  # Phi' (n, 3) [rad/rad]
    ddphi: np.ndarray  # Phi'' (n, 3) [rad/rad^2]
    d: np.ndarray  # D(q) (n, 3, 3) [kg m^2]
    inertia: np.ndarray  # I = D[0, :] Phi' (n,) [kg m^2]

    def take(self, index) -> "ManifoldTerms":
        """The terms at a subset of the phases (a slice or an index array)."""
        return ManifoldTerms(*(getattr(self, k)[index] for k in ("s", "q", "dphi", "ddphi", "d", "inertia")))


def manifold_terms(gait: BezierGait, params: BipedParams, s: np.ndarray) -> ManifoldTerms:
    """Evaluate Phi, its derivatives, D and I at phases s in one batched pass.

    Args:
      gait: the gait.
      params: the biped.
      s: (n,) phases, dimensionless.
    Returns:
      ``ManifoldTerms`` at those phases.
    """
    s = np.asarray(s, dtype=float)
    theta = gait.theta(s)
    q = gait.configuration(theta)
    dphi = gait.configuration_derivative(theta, 1)
    d = dynamics.mass_matrix(q, params)
    inert = np.einsum("...j,...j->...", d[..., 0, :], dphi)
    return ManifoldTerms(s, q, dphi, gait.configuration_derivative(theta, 2), d, inert)


def orbit_from_terms(
    terms: ManifoldTerms, params: BipedParams, direction: float, zeta: np.ndarray
) -> OrbitSamples:
    """State, inputs and ground force on the manifold where ``sigma^2 / 2 = zeta`` (negative
    zeta, off the solution's domain, is clipped to a standstill). ``direction``: sign of the
    motion of theta. ``t`` is nan (it needs the whole solution).

    Args:
      terms: the manifold at n phases.
      params: the biped.
      direction: +1 or -1, the sign of dtheta/dt.
      zeta: (n,) sigma^2 / 2 [kg^2 m^4/s^2] at those phases.
    Returns:
      ``OrbitSamples`` (n rows).
    """
    zeta = np.maximum(np.asarray(zeta, dtype=float), 0.0)
    dphi, ddphi, d, inert = terms.dphi, terms.ddphi, terms.d, terms.inertia
    dtheta = direction * np.sqrt(2.0 * zeta) / np.abs(inert)
    dq = dphi * dtheta[..., None]
    bias = dynamics.bias(terms.q, dq, params)
    ddtheta = -(np.einsum("...j,...j->...", d[..., 0, :], ddphi) * dtheta**2 + bias[..., 0]) / inert
    ddq = dphi * ddtheta[..., None] + ddphi * (dtheta**2)[..., None]
    u = (np.einsum("...ij,...j->...i", d, ddq) + bias)[..., 1:]
    return OrbitSamples(
        s=terms.s,
        t=np.full_like(terms.s, np.nan),
        q=terms.q,
        dq=dq,
        ddq=ddq,
        u=u,
        motor_torque=u @ dynamics.MOTOR_FROM_U.T,
        ground_force=dynamics.ground_reaction_force(terms.q, dq, ddq, params),
        swing_foot=kinematics.swing_foot(terms.q, params),
    )


def sample_orbit(
    gait: BezierGait, params: BipedParams, v: Chebyshev, zeta_plus: float, s: np.ndarray
) -> OrbitSamples:
    """State, inputs and ground force on the zero-dynamics solution with ``zeta(s) = zeta+ - V(s)``.

    Args:
      gait: the gait.
      params: the biped.
      v: V_zero(s) [kg^2 m^4/s^2] (``v_series``).
      zeta_plus: zeta at s = 0 [kg^2 m^4/s^2].
      s: (n,) phases.
    Returns:
      ``OrbitSamples`` (``t`` nan).
    """
    s = np.asarray(s, dtype=float)
    return orbit_from_terms(manifold_terms(gait, params, s), params, np.sign(gait.delta_theta), zeta_plus - v(s))


def orbit_at(zd: ZeroDynamics, s: np.ndarray) -> OrbitSamples:
    """Full state, inputs and ground force on the periodic orbit at phases s.

    Args:
      zd: zero dynamics with a periodic orbit (else ``ValueError``).
      s: (n,) phases, dimensionless.
    Returns:
      ``OrbitSamples`` (n rows), ``t`` the time since the impact [s].
    """
    if not zd.fixed_point_exists:
        raise ValueError("orbit_at: the gait has no periodic orbit")
    orb = sample_orbit(zd.gait, zd.params, zd.V_series, zd.zeta_plus, s)
    return OrbitSamples(**{**orb.__dict__, "t": zd.time(orb.s)})


def orbit_cost(orb: OrbitSamples, gait: BezierGait, params: BipedParams, weights: np.ndarray) -> dict[str, float]:
    """Step costs from orbit samples at quadrature nodes s with ``weights`` (summing to 1).

    ``u2_integral``: the seed's J = int ||u||^2 dt [N^2 m^2 s] (seed eq. 25);
    ``mechanical_cot``: int sum |tau_i omega_i| dt / (M g d), omega_i the hip joint rates
    (dimensionless; the "cost of mechanical transport" the seed's text names);
    ``period_s``: int dt;
    ``positive_work_J``: int sum |tau_i omega_i| dt [J].

    Args:
      orb: the orbit at the n quadrature nodes.
      gait: the gait (step length from its q-).
      params: the biped.
      weights: (n,) quadrature weights in s.
    Returns:
      The four costs as floats.
    """
    dt_ds = np.abs(gait.delta_theta) / np.maximum(np.abs(orb.dq[..., 0]), DTHETA_FLOOR)
    u2 = float(np.sum(weights * dt_ds * np.sum(orb.u**2, axis=-1)))
    omega = np.stack([-orb.dq[..., 2], orb.dq[..., 1] - orb.dq[..., 2]], axis=-1)  # stance, swing hip rates
    work = float(np.sum(weights * dt_ds * np.sum(np.abs(orb.motor_torque * omega), axis=-1)))
    step = abs(float(kinematics.swing_foot(gait.configuration(np.asarray(gait.theta_minus)), params)[0]))
    return {
        "u2_integral": u2,
        "mechanical_cot": work / (params.total_mass * params.g * step),
        "positive_work_J": work,
        "period_s": float(np.sum(weights * dt_ds)),
    }


def gauss_nodes(nodes: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes and weights on s in [0, 1]: ``(s, w)``, each (nodes,); w sums to 1."""
    x, w = np.polynomial.legendre.leggauss(nodes)
    return 0.5 * (x + 1.0), 0.5 * w


def step_cost(zd: ZeroDynamics, nodes: int = 256) -> dict[str, float]:
    """Costs of one step on the periodic orbit (see ``orbit_cost``).

    256 nodes: ``u2_integral`` is smooth and converges with a few dozen, but the |tau omega| of
    the cost of transport has kinks, where Gauss quadrature converges only algebraically.

    Args:
      zd: zero dynamics with a periodic orbit.
      nodes: Gauss-Legendre nodes in s.
    Returns:
      ``orbit_cost``'s dict.
    """
    s, w = gauss_nodes(nodes)
    return orbit_cost(orbit_at(zd, s), zd.gait, zd.params, w)
