"""Gait optimization (seed section 3.3): minimize J = int ||u||^2 dt over one step of the
periodic orbit, over the free Bézier coefficients and the step configuration.

Decision vector, as the seed's f (section 4.1) less the two coefficients the ground fixes:
``x = (theta-, dtheta-, a_2 .. a_{M-1}, g_2 .. g_M)``. By construction the swing foot is on
the ground at s = 1 (``a_M = q2- = -2 theta-``) and the gait is impact invariant (``a_0, a_1,
g_0, g_1`` follow from the impact map, ``gait.complete_impact_invariant``). The pre-impact
velocity dtheta- is a decision variable with the periodicity of the zero dynamics as an
equality constraint, so every quantity stays smooth even far from a fixed point (direct
collocation of the one-dimensional zero dynamics instead of shooting).

Constraints, at Gauss-Legendre nodes in s plus both ends. The physical ones along s (contact,
friction, swing foot above the ground, torque limit) must also hold on a dense grid: once SLSQP
has converged they are evaluated at ``DENSE_NODES`` phases, the phases where one is violated
(local minima of the violation) join the constraint points, and SLSQP resolves from there, until
the dense grid is clean (``REFINE_ROUNDS`` at most). The design targets (momentum margin,
clearance profile) hold at the constraint points only: enforcing the clearance profile's s² rise
on a continuum chases the mid-stance touch point (each round adds a phase closer to s = 1/2) and
costs 20 % more effort on the shipped gait, for a requirement that is a choice, not physics.
  periodic:      (1 - delta_zero^2) zeta- + V_zero(theta-) = 0
  stable:        delta_zero^2 <= 1 - STABILITY_MARGIN
  moving:        |sigma(s)| >= min_momentum_ratio |sigma-|: the stance leg keeps a margin of
                 speed over mid-stance (without it the cheapest gait all but stalls there
                 and the smallest push makes it fall back)
  contact:       Fn >= NORMAL_FORCE_MARGIN * M g and |Ft| <= mu Fn through the stance
  impact:        impulse inside the friction cone, pushing
  lift-off:      the trailing foot leaves the ground after impact (vertical speed >= LIFT_MIN)
  no scuff:      legs aligned when the stance leg is vertical (h2 = 0 at theta = 0), so the
                 straight-legged swing foot only touches the ground at mid-stance (a touch
                 that no choice of coefficients can avoid), and clearance after it
  options:       hip torque limit, target speed.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from numpy.polynomial import Chebyshev
from scipy.optimize import minimize

from .. import limits
from ..errors import OptimizationError, ParameterError
from ..model import dynamics, kinematics
from ..model.params import BipedParams
from . import zero_dynamics
from .gait import BezierGait, complete_with_impact

__all__ = [
    "DENSE_NODES", "DENSE_TOL", "LIFT_MIN", "NORMAL_FORCE_MARGIN", "REFINE_ROUNDS", "OPT_CHEB_DEGREE", "STABILITY_MARGIN", "bounds", "gait_from_vector",
    "OptimizationResult", "optimize_gait", "OptimizeSpec", "vector_from_gait",
]

STABILITY_MARGIN = 0.05
"""Required margin of delta_zero^2 below 1, so the optimum is robustly stable."""
NORMAL_FORCE_MARGIN = 0.05
"""Normal force must stay above this fraction of the weight M g."""
LIFT_MIN = 0.05
"""Minimum vertical speed [m/s] of the trailing foot just after impact."""
OPT_CHEB_DEGREE = 24
"""Chebyshev degree of V_zero during the search (validated at ``zero_dynamics.CHEB_DEGREE``)."""
DENSE_NODES = 801
"""Phases s of the dense grid on which the optimum must meet its constraints (the run's
physical checks use the same grid, product/metrics.DENSE_GRID)."""
REFINE_ROUNDS = 6
"""Most rounds of adding violated dense-grid phases to the constraint points and resolving."""
DENSE_TOL = 1e-9
"""A normalized constraint value below -DENSE_TOL on the dense grid is a violation to refine."""


@dataclass(frozen=True)
class OptimizeSpec:
    """Options of the gait optimization (gait file ``gait.optimize``).

    Raises ``ParameterError`` (a ``SpecError``) naming the field (``"mu"``) for a value of the
    wrong type, sign or range (``limits.BOUNDS``).
    """

    mu: float = 0.6  # friction coefficient of the contact constraints (dimensionless)
    clearance_m: float = 0.02  # swing-foot height required at s = 3/4 [m], profile sin^2(2 pi s)
    torque_limit_Nm: float | None = None  # |hip motor torque| bound [N m]
    target_speed_mps: float | None = None  # walking speed [m/s]
    min_momentum_ratio: float = 0.5  # |sigma(s)| >= this * |sigma-| all along the step
    nodes: int = 24  # Gauss-Legendre nodes in s
    max_iter: int = 200  # SLSQP iterations per solve

    def __post_init__(self) -> None:
        if not (isinstance(self.min_momentum_ratio, (int, float)) and 0.0 <= self.min_momentum_ratio < 1.0):
            raise ParameterError("min_momentum_ratio", f"must be in [0, 1), got {self.min_momentum_ratio!r}")
        for name in ("mu", "clearance_m", "torque_limit_Nm", "target_speed_mps"):
            value = getattr(self, name)
            if value is None and name in ("torque_limit_Nm", "target_speed_mps"):
                continue
            if not (isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)):
                raise ParameterError(name, f"must be a finite number, got {value!r}")
            if value < 0 or (value == 0 and name != "clearance_m"):
                raise ParameterError(name, f"must be positive, got {value!r}")
            limits.check(value, f"gait.optimize.{name}", name)
        for name, low in (("nodes", 6), ("max_iter", 1)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise ParameterError(name, f"must be an integer >= {low}, got {value!r}")
            limits.check(value, f"gait.optimize.{name}", name)


@dataclass(frozen=True)
class OptimizationResult:
    """The optimized gait and how the optimization went. Costs J = int ||u||^2 dt [N^2 m^2 s];
    constraint violations are of the normalized constraints (dimensionless)."""

    gait: BezierGait
    dtheta_minus: float  # pre-impact stance-leg rate on the orbit [rad/s]
    cost_u2: float  # J at the optimum [N^2 m^2 s]
    start_cost_u2: float  # J at the start point (after the speed scan), feasible or not
    start_violation: float  # max constraint violation there (0: the start was feasible)
    iterations: int  # SLSQP iterations of the last solve
    evaluations: int  # evaluations of cost and constraints at a new x (the problem's, dense-grid checks aside)
    wall_time_s: float  # [s]
    message: str  # SLSQP's message
    max_violation: float  # on the constraint points and on the dense grid
    constraint_points: int = 0  # phases the last solve constrained (nodes, ends, added dense phases)


def gait_from_vector(x: np.ndarray, degree: int, params: BipedParams) -> BezierGait:
    """The impact-invariant, foot-on-ground gait of decision vector x (see module doc).

    Args:
      x: (2 M - 1,) decision vector ``(theta- [rad], dtheta- [rad/s], a_2 .. a_{M-1}, g_2 .. g_M [rad])``.
      degree: M.
      params: the biped.
    Returns:
      The ``BezierGait`` of degree M (dtheta- does not enter it).
    """
    return _gait_and_impact(x, degree, params)[0]


def _gait_and_impact(x: np.ndarray, degree: int, params: BipedParams):
    theta_minus = float(x[0])
    n_a = degree - 2  # a_2 .. a_{M-1}
    a_tail = np.concatenate([x[2 : 2 + n_a], [kinematics.swing_foot_ground_configuration(theta_minus)]])
    g_tail = np.asarray(x[2 + n_a :], dtype=float)
    return complete_with_impact(theta_minus, a_tail, g_tail, params)


def vector_from_gait(gait: BezierGait, dtheta_minus: float) -> np.ndarray:
    """Decision vector of a gait (its q2 end coefficient is replaced by the ground condition).

    Args:
      gait: a gait of degree M.
      dtheta_minus: pre-impact stance-leg rate [rad/s].
    Returns:
      x (2 M - 1,), as ``gait_from_vector`` takes it.
    """
    return np.concatenate([[gait.theta_minus, dtheta_minus], gait.alpha[0, 2:-1], gait.alpha[1, 2:]])


class _Problem:
    """Cost and constraints of the optimization, cached on the last x (SLSQP asks separately)."""

    _x: np.ndarray | None  # the x of the cached evaluation
    _val: dict | None  # its cost and constraints (``evaluate``)

    def __init__(self, degree: int, params: BipedParams, spec: OptimizeSpec, extra=()):
        self.degree, self.params, self.spec = degree, params, spec
        self.s, self.w = zero_dynamics.gauss_nodes(spec.nodes)
        self.gauss = slice(1, 1 + len(self.s))  # the cost's quadrature nodes
        k = np.arange(OPT_CHEB_DEGREE + 1)
        self._s_cheb = 0.5 * (1.0 - np.cos(np.pi * (k + 0.5) / (OPT_CHEB_DEGREE + 1)))  # Chebyshev points
        self.evaluations = 0
        self.constrain_at(extra)

    def constrain_at(self, extra) -> None:
        """Constrain at these phases too (constraint-only points, outside the cost's quadrature)."""
        self.extra = np.unique(np.asarray(extra, dtype=float))
        self.s_all = np.concatenate([[0.0], self.s, self.extra, [1.0]])
        self._x = None
        self._val = None

    def evaluate(self, x: np.ndarray) -> dict:
        """Cost and constraints at x, in one batched pass over all sample phases."""
        if self._x is not None and self._val is not None and np.array_equal(x, self._x):
            return self._val
        self.evaluations += 1
        p, spec = self.params, self.spec
        mg = p.total_mass * p.g
        gait, (delta_dq, delta_f, delta_e) = _gait_and_impact(x, self.degree, p)
        n_cheb = OPT_CHEB_DEGREE + 1
        terms = zero_dynamics.manifold_terms(gait, p, np.concatenate([self._s_cheb, self.s_all]))
        cheb, at = terms.take(slice(None, n_cheb)), terms.take(slice(n_cheb, None))
        g1 = dynamics.gravity_vector(cheb.q, p)[:, 0]
        v = Chebyshev.fit(self._s_cheb, cheb.inertia * g1 * gait.delta_theta, OPT_CHEB_DEGREE, domain=[0, 1])
        v = v.integ(lbnd=0.0)
        # the impact at q- with dq- = Phi'(theta-) dtheta-, from the matrices of the completion
        q_minus = at.q[-1]
        dq_minus = at.dphi[-1] * x[1]
        sigma_minus = at.inertia[-1] * x[1]
        dz = float(at.d[0, 0] @ (delta_dq @ dq_minus)) / sigma_minus
        zeta_minus = 0.5 * sigma_minus**2
        zeta_plus = dz**2 * zeta_minus
        zeta = zeta_plus - v(self.s_all)
        orb = zero_dynamics.orbit_from_terms(at, p, np.sign(gait.delta_theta), zeta)
        u, grf, motor = orb.u, orb.ground_force, orb.motor_torque
        gauss = self.gauss
        dt_ds = abs(gait.delta_theta) / np.maximum(np.abs(orb.dq[gauss, 0]), zero_dynamics.DTHETA_FLOOR)
        cost = float(np.sum(self.w * dt_ds * np.sum(u[gauss] ** 2, axis=-1)))
        period = float(np.sum(self.w * dt_ds))
        fn, ft = grf[:, 1], grf[:, 0]
        impulse = delta_f @ dq_minus
        lift = (delta_e @ dq_minus)[4]
        height = orb.swing_foot[:, 1] / p.r
        profile = np.where(self.s_all >= 0.5, spec.clearance_m * np.sin(2.0 * np.pi * self.s_all) ** 2, 0.0)
        inner = slice(1, -1)  # the feet are on the ground at both ends by construction
        ineq = [
            [1.0 - STABILITY_MARGIN - dz**2],
            zeta / max(zeta_minus, 1e-9) - spec.min_momentum_ratio**2,  # design target
            at.inertia / at.inertia[-1] - 0.1,  # design target: I keeps its sign along the step
            fn / mg - NORMAL_FORCE_MARGIN,
            (spec.mu * fn - ft) / mg,
            (spec.mu * fn + ft) / mg,
            np.array([impulse[1], spec.mu * impulse[1] - impulse[0], spec.mu * impulse[1] + impulse[0]])
            / (p.total_mass * abs(x[1]) * p.r),
            [lift - LIFT_MIN],
            (orb.swing_foot[inner, 1] - profile[inner]) / p.r,  # design target: clearance profile (>= 0: above the ground)
        ]
        physical = [fn / mg - NORMAL_FORCE_MARGIN, (spec.mu * fn - ft) / mg, (spec.mu * fn + ft) / mg,
                    np.concatenate([[np.inf], height[inner], [np.inf]])]  # met on the dense grid too
        if spec.torque_limit_Nm is not None:
            ineq.append(1.0 - np.abs(motor).ravel() / spec.torque_limit_Nm)
            physical += list((1.0 - np.abs(motor) / spec.torque_limit_Nm).T)
        along = np.column_stack(physical)
        eq = [
            [((1.0 - dz**2) * zeta_minus + float(v(1.0))) / max(abs(float(v(1.0))), 1.0)],
            # legs aligned when the stance leg is vertical: no penetration on either side
            [float(gait.desired(np.asarray(0.0))[0])],
        ]
        if spec.target_speed_mps is not None:
            step = float(kinematics.swing_foot(q_minus, p)[0])
            eq.append([step / period / spec.target_speed_mps - 1.0])
        self._x = np.array(x, copy=True)
        self._val = {
            "gait": gait,
            "cost": cost,
            "along": along,
            "ineq": np.concatenate([np.atleast_1d(np.asarray(c, dtype=float)) for c in ineq]),
            "eq": np.concatenate([np.atleast_1d(np.asarray(c, dtype=float)) for c in eq]),
        }
        return self._val


def _max_violation(val: dict) -> float:
    return float(max(0.0, -np.min(val["ineq"]), np.max(np.abs(val["eq"]))))


def _violation(val: dict) -> float:
    return float(np.sum(np.minimum(val["ineq"], 0.0) ** 2) + np.sum(val["eq"] ** 2))


def _dense_violations(problem: _Problem, x: np.ndarray) -> np.ndarray:
    """Phases of the dense grid where a constraint along s is violated: the local minima of the
    worst normalized constraint value below -DENSE_TOL."""
    grid = np.linspace(0.0, 1.0, DENSE_NODES)
    dense = _Problem(problem.degree, problem.params, problem.spec, extra=grid)
    rows = slice(1 + len(dense.s), 1 + len(dense.s) + len(grid))  # the grid's rows of s_all
    worst = np.min(dense.evaluate(x)["along"][rows], axis=1)
    bad = worst < -DENSE_TOL
    left = np.concatenate([[np.inf], worst[:-1]])
    right = np.concatenate([worst[1:], [np.inf]])
    return grid[bad & (worst <= left) & (worst <= right)]


def _refine(problem: _Problem, res, lo, hi, spec: OptimizeSpec, cost0: float):
    """Resolve with the violated dense-grid phases added to the constraint points, until none is
    violated. Returns the solution and the last solver result; ``problem`` is updated in place."""
    x = res.x
    for _ in range(REFINE_ROUNDS):
        if not res.success:
            break
        added = _dense_violations(problem, x)
        if added.size == 0:
            break
        problem.constrain_at(np.concatenate([problem.extra, added]))
        res = _slsqp(problem, x, lo, hi, spec, scale=1.0 / max(cost0, 1e-9))
        x = res.x
    return x, res


def _slsqp(problem: _Problem, x0, lo, hi, spec: OptimizeSpec, scale: float):
    return minimize(
        lambda x: problem.evaluate(x)["cost"] * scale,
        x0,
        method="SLSQP",
        bounds=list(zip(lo, hi)),
        constraints=[
            {"type": "ineq", "fun": lambda x: problem.evaluate(x)["ineq"]},
            {"type": "eq", "fun": lambda x: problem.evaluate(x)["eq"]},
        ],
        options={"maxiter": spec.max_iter, "ftol": 1e-10},
    )


def _scan_speed(problem: _Problem, x0: np.ndarray) -> np.ndarray:
    """Replace the pre-impact speed of x0 by the one of 16 trial speeds that violates least.

    The speed is the least certain entry of a hand-made start (the seed's dq1- = -3.08 rad/s
    is fast enough to make the stance foot pull on the ground).
    """
    if _violation(problem.evaluate(x0)) == 0.0:
        return x0
    trial = [x0] + [np.concatenate([[x0[0], v], x0[2:]]) for v in -np.geomspace(0.3, 4.0, 16)]
    return min(trial, key=lambda x: _violation(problem.evaluate(x)))


def _restore_feasibility(problem: _Problem, x0: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Move x0 to a feasible point by least squares on the constraint violations.

    SLSQP cannot leave a start where its linearized constraints are incompatible; this slow
    fallback (L-BFGS-B, finite differences) runs only when SLSQP has failed once.
    """
    if _violation(problem.evaluate(x0)) == 0.0:
        return x0
    res = minimize(
        lambda x: _violation(problem.evaluate(x)),
        x0,
        method="L-BFGS-B",
        bounds=list(zip(lo, hi)),
        options={"maxiter": 500, "ftol": 1e-16, "gtol": 1e-12},
    )
    return res.x


def bounds(degree: int) -> list[tuple[float, float]]:
    """Box bounds of the decision vector: a step of 2 to 60 degrees between the legs, forward.

    ``degree``: M; returns 2 M - 1 pairs (low, high) [rad, rad/s, rad ...] in x's order.
    """
    n_a, n_g = degree - 2, degree - 1
    return [(-0.6, -0.02), (-8.0, -0.05)] + [(-1.5, 1.5)] * n_a + [(math.pi - 2.0, math.pi + 2.0)] * n_g


def optimize_gait(
    start: BezierGait, dtheta_minus: float, params: BipedParams, spec: OptimizeSpec = OptimizeSpec()
) -> OptimizationResult:
    """Minimize int ||u||^2 dt from a starting gait (its q2 end point is moved onto the ground).

    Args:
      start: the starting gait; its degree is the result's.
      dtheta_minus: starting pre-impact stance-leg rate [rad/s].
      params: the biped.
      spec: the options.
    Returns:
      ``OptimizationResult``. Raises ``OptimizationError`` when SLSQP fails or a constraint is
      violated by more than 1e-6 (normalized) at the end.
    """
    degree = start.degree
    problem = _Problem(degree, params, spec)
    x0 = vector_from_gait(start, dtheta_minus)
    lo, hi = np.array(bounds(degree)).T
    x0 = np.clip(x0, lo, hi)
    t0 = time.perf_counter()
    x0 = _scan_speed(problem, x0)
    start_val = problem.evaluate(x0)
    start_cost, start_violation = start_val["cost"], _max_violation(start_val)
    cost0 = start_cost
    res = _slsqp(problem, x0, lo, hi, spec, scale=1.0 / max(cost0, 1e-9))
    if not res.success:  # an infeasible start SLSQP cannot leave: restore feasibility, retry
        x0 = _restore_feasibility(problem, x0, lo, hi)
        cost0 = problem.evaluate(x0)["cost"]
        res = _slsqp(problem, x0, lo, hi, spec, scale=1.0 / max(cost0, 1e-9))
    x, res = _refine(problem, res, lo, hi, spec, cost0)
    wall = time.perf_counter() - t0
    val = problem.evaluate(x)
    dense = _Problem(degree, params, spec, extra=np.linspace(0.0, 1.0, DENSE_NODES)).evaluate(x)
    violation = max(_max_violation(val), float(max(0.0, -np.min(dense["along"]))))
    if not res.success or violation > 1e-6:
        raise OptimizationError(
            f"gait optimization failed after {res.nit} iterations: {res.message} (max constraint violation {violation:.2e})"
        )
    return OptimizationResult(
        gait=val["gait"],
        dtheta_minus=float(x[1]),
        cost_u2=val["cost"],
        start_cost_u2=start_cost,
        start_violation=start_violation,
        iterations=int(res.nit),
        constraint_points=len(problem.s_all),
        evaluations=problem.evaluations,
        wall_time_s=wall,
        message=str(res.message),
        max_violation=violation,
    )
