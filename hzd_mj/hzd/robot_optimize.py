"""Gait design for any planar biped: minimize the integral of ||tau||^2 per metre walked over the
impact-invariant Bézier gaits, on the zero dynamics' periodic orbit.

The decision variables are ``theta-`` and the coefficients ``alpha_2 .. alpha_M`` of every
output (``alpha_0``, ``alpha_1`` follow by impact invariance: ``hzd.robot_gait``). Each trial
gait's orbit is the zero dynamics' (``hzd.robot_zero_dynamics``), sampled at ``samples`` phases,
and the gait must be physical there (Westervelt et al. 2003, section VI; Chevallereau et al.
2003 for RABBIT):

* the swing foot on the ground at s = 1 (equality), and the target speed and, optionally, the
  target step length (equalities);
* a periodic orbit with margin: ``delta^2 zeta* - K >= margin`` (the robot gets over the top of
  every step) and ``delta^2 <= DELTA2_MAX``;
* every motor within its torque limit (the description's ``torque_limit``);
* the stance foot's normal force at least ``min_normal_force`` and the force within the friction
  cone of ``mu``, along the step and for the impulse at the footstrike;
* the swing foot above a clearance profile ``clearance * 4 s (1 - s)`` and rising after the
  footstrike (the old stance foot lifts off);
* every joint with a range (a knee not hyperextended) inside it by ``joint_margin``.

SLSQP (scipy) with finite-difference gradients. A start with no periodic orbit is first moved
to one by maximizing the orbit margin alone.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize

from ..model.planar import PlanarModel
from .robot_gait import Outputs, RobotGait, complete_impact_invariant
from .robot_zero_dynamics import OrbitSamples, RobotZeroDynamics, analyze, orbit

__all__ = ["DELTA2_MAX", "DesignResult", "DesignTarget", "design", "initial_gait", "joint_angles", "pose_on_ground"]

DELTA2_MAX = 0.95
"""The restricted Poincaré map's eigenvalue delta^2 at most this: a stable orbit with margin."""
COST_SCALE = 1e-4
"""The cost [N^2 m^2 s / m] is scaled by this for the solver (it is ~1e2-1e3 for RABBIT)."""


@dataclass(frozen=True)
class DesignTarget:
    """What the design asks of the gait (SI units)."""

    speed: float
    """[m/s]"""
    step_length: float | None = None
    """[m], or None to leave it to the optimizer."""
    mu: float = 0.7
    min_normal_force: float = 50.0
    """[N]"""
    clearance: float = 0.03
    """[m] the swing foot's clearance at mid-step (a parabola in s)."""
    joint_margin: float = 0.05
    """[rad] inside each joint's range."""
    orbit_margin: float = 10.0
    """[kg^2 m^4/s^2] delta^2 zeta* - K at least this."""
    samples: int = 41
    maxiter: int = 300


@dataclass(frozen=True, eq=False)
class DesignResult:
    """The designed gait, its zero dynamics and orbit, and how the solver ended."""

    gait: RobotGait
    zero_dynamics: RobotZeroDynamics
    orbit: OrbitSamples
    cost_per_m: float
    """int ||tau||^2 dt / step length [N^2 m^2 s / m]."""
    success: bool
    message: str
    iterations: int
    wall_time_s: float
    worst_constraint: float
    """The least slack of the inequalities (>= 0 when all hold) in their solver units."""
    constraints: dict[str, float] = field(default_factory=dict)
    """Each inequality family's least slack."""


def joint_angles(model: PlanarModel, q: np.ndarray) -> dict[str, np.ndarray]:
    """Each joint's angle ``theta_link - theta_parent`` [rad] at q (..., n)."""
    q = np.asarray(q, dtype=float)
    return {name: (q - model.o) @ row for name, row in model.joint_rows.items()}


def initial_gait(model: PlanarModel, outputs: Outputs, q_minus: np.ndarray, degree: int = 5,
                 bump: dict[int, float] | None = None) -> RobotGait:
    """A start: the outputs moving straight from the relabelled q- to q- over the step, with
    ``bump`` (output row -> [rad]) added at mid-step (a swing knee bent for clearance), then
    completed by impact invariance."""
    q_minus = np.asarray(q_minus, dtype=float)
    a0, am = outputs.H0 @ model.relabel(q_minus), outputs.H0 @ q_minus
    s = np.linspace(0.0, 1.0, degree + 1)
    alpha = a0[:, None] * (1.0 - s) + am[:, None] * s
    for row, size in (bump or {}).items():
        alpha[row, 1:degree] += size * np.sin(np.pi * s[1:degree])
    return complete_impact_invariant(model, outputs, float(outputs.c @ q_minus), alpha[:, 2:])


class _Problem:
    """The design's cost and constraints, each trial gait analysed once."""

    def __init__(self, model: PlanarModel, outputs: Outputs, target: DesignTarget, degree: int):
        self.model, self.outputs, self.target, self.degree = model, outputs, target, degree
        self.s = np.linspace(0.0, 1.0, target.samples)
        self.limits = np.array([j.torque_limit if j.torque_limit is not None else np.inf for j in model.robot.actuated])
        self.ranges = {j.name: j.range for j in model.robot.joints if j.range is not None}
        self.size = 0
        """How many inequalities a gait with an orbit has (set once one is found)."""
        self._key: bytes | None = None
        self._value: tuple | None = None

    def gait(self, x: np.ndarray) -> RobotGait:
        return complete_impact_invariant(self.model, self.outputs, float(x[0]), x[1:].reshape(self.model.n - 1, self.degree - 1))

    def analysed(self, x: np.ndarray):
        key = np.asarray(x, dtype=float).tobytes()
        if key != self._key:
            g = self.gait(x)
            zd = analyze(self.model, g)
            self._key, self._value = key, (g, zd, orbit(zd, self.s) if zd.fixed_point_exists else None)
        assert self._value is not None
        return self._value

    def margin(self, zd: RobotZeroDynamics) -> float:
        """delta^2 zeta* - K by the formula (defined with or without an orbit), scaled."""
        if abs(1.0 - zd.delta_zero**2) < 1e-9 or not zd.inertia_sign_constant:
            return -1.0
        zeta = -zd.V_zero_minus / (1.0 - zd.delta_zero**2)
        return (zd.delta_zero**2 * zeta - zd.K - self.target.orbit_margin) / 100.0

    def cost(self, x: np.ndarray) -> float:
        g, zd, o = self.analysed(x)
        if o is None:
            return 1e3 - self.margin(zd)  # no orbit: pushed toward one
        return float(np.trapezoid(np.sum(o.torque**2, axis=1), o.t) / zd.step_length_m) * COST_SCALE

    def families(self, x: np.ndarray) -> dict[str, np.ndarray]:
        g, zd, o = self.analysed(x)
        t = self.target
        out = {"orbit": np.array([self.margin(zd), (DELTA2_MAX - zd.delta_zero**2)])}
        if o is None:
            return out
        f = o.ground_force
        inner = self.s[1:-1]
        out["torque"] = ((self.limits - np.abs(o.torque)) / 10.0).ravel()
        out["normal force"] = (f[:, 1] - t.min_normal_force) / 100.0
        out["friction"] = (t.mu * f[:, 1] - np.abs(f[:, 0])) / 100.0
        out["clearance"] = (o.swing_foot[1:-1, 1] - t.clearance * 4.0 * inner * (1.0 - inner)) * 10.0
        angles = joint_angles(self.model, o.q)
        for name, (lo, hi) in self.ranges.items():
            out[f"range {name}"] = np.concatenate([angles[name] - lo - t.joint_margin, hi - t.joint_margin - angles[name]])
        q_minus = o.q[-1]
        imp = self.model.impact(q_minus, o.dq[-1])
        lift = self.model.jacobian(imp.q_plus, "swing_foot") @ imp.dq_plus
        out["impact"] = np.array([imp.impulse[1], t.mu * imp.impulse[1] - abs(imp.impulse[0]), lift[1]])
        return out

    def inequalities(self, x: np.ndarray) -> np.ndarray:
        fam = self.families(x)
        if len(fam) == 1:  # no orbit: every other constraint as the orbit's margin, so the solver sees where to go
            return np.concatenate([fam["orbit"], np.full(self.size - 2, min(fam["orbit"]))])
        return np.concatenate(list(fam.values()))

    def equalities(self, x: np.ndarray) -> np.ndarray:
        g, zd, o = self.analysed(x)
        foot = self.model.point(g.configuration(np.asarray(g.theta_minus)), "swing_foot")
        speed = zd.speed_mps if o is not None else 0.0
        out = [foot[1] * 10.0, speed - self.target.speed]
        if self.target.step_length is not None:
            out.append((foot[0] - self.target.step_length) * 10.0)
        return np.array(out)


def design(model: PlanarModel, outputs: Outputs, start: RobotGait, target: DesignTarget) -> DesignResult:
    """The minimum-effort gait near ``start`` that meets ``target`` (module docstring)."""
    t0 = time.perf_counter()
    degree = start.degree
    prob = _Problem(model, outputs, target, degree)
    x = np.concatenate([[start.theta_minus], start.alpha[:, 2:].ravel()])
    g, zd, o = prob.analysed(x)
    if o is None:  # first to a periodic orbit: maximize its margin, the foot on the ground
        res = minimize(lambda v: -prob.margin(prob.analysed(v)[1]), x, method="SLSQP",
                       constraints=[{"type": "eq", "fun": lambda v: prob.equalities(v)[:1]}], options={"maxiter": 100})
        x = res.x
        if prob.analysed(x)[2] is None:
            raise ValueError("design: no gait with a periodic orbit was found near the start; start from another pre-impact pose")
    prob.size = len(prob.inequalities(x))
    res = minimize(prob.cost, x, method="SLSQP", constraints=[{"type": "ineq", "fun": prob.inequalities},
                                                               {"type": "eq", "fun": prob.equalities}],
                   options={"maxiter": target.maxiter, "ftol": 1e-10})
    g, zd, o = prob.analysed(res.x)
    if o is None:
        raise ValueError(f"design: the solver ended on a gait without a periodic orbit ({res.message})")
    fam = prob.families(res.x)
    eq = prob.equalities(res.x)
    worst = float(min(np.min(v) for v in fam.values()))
    ok = bool(res.success and worst >= -1e-6 and np.max(np.abs(eq)) < 1e-6)
    return DesignResult(g, zd, o, prob.cost(res.x) / COST_SCALE, ok, str(res.message), int(res.nit), time.perf_counter() - t0, worst,
                        {k: float(np.min(v)) for k, v in fam.items()})


def pose_on_ground(model: PlanarModel, q_guess: np.ndarray, step_length: float, free: tuple[int, int]) -> np.ndarray:
    """q- with the swing foot on the ground ``step_length`` ahead: the two coordinates ``free``
    solved from ``q_guess`` (Newton on the foot's position; ValueError if it does not converge)."""
    q = np.asarray(q_guess, dtype=float).copy()
    idx = list(free)
    for _ in range(50):
        r = model.point(q, "swing_foot") - np.array([step_length, 0.0])
        if np.max(np.abs(r)) < 1e-13:
            return q
        q[idx] -= np.linalg.solve(model.jacobian(q, "swing_foot")[:, idx], r)
    if not np.all(np.isfinite(q)) or np.max(np.abs(model.point(q, "swing_foot") - [step_length, 0.0])) > 1e-10:
        raise ValueError(f"pose_on_ground: no pose puts the swing foot {step_length:g} m ahead from this guess")
    return q

