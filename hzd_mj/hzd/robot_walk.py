"""The full-order closed loop of any planar biped's gait: the feedback-linearizing PD law, the
hybrid walk (swing phases integrated, impacts by the rigid map) and its Poincaré map.

The law (Westervelt et al. 2003, eq. 49; the seed's section 3.4 for three links) makes the
outputs ``y = H0 q - h_d(theta)`` obey ``ddy = -Kp y - Kd dy``:

    tau = (J_y D^-1 B)^-1 (J_y D^-1 (C dq + G) + h_d'' dtheta^2 - Kp y - Kd dy)

A step ends when the swing foot's height crosses zero going down in the second half of the
step (``s > 1/2``); the impact map then gives the next step's start. On the zero dynamics'
periodic orbit the closed loop is periodic too (y = 0 is invariant and the gait impact
invariant), and the full-order Poincaré map's Jacobian there has the restricted map's
``delta^2`` among its eigenvalues, the others set by the gains (they vanish as the gains grow).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from ..model.planar import PlanarModel
from .robot_gait import RobotGait
from .robot_zero_dynamics import RobotZeroDynamics

__all__ = ["RTOL", "ATOL", "Gains", "RobotStep", "RobotWalk", "fixed_point_state", "poincare_jacobian", "step", "torque", "walk"]

RTOL = 1e-10
"""The swing phase's integrator (DOP853) relative tolerance."""
ATOL = 1e-11
"""Its absolute tolerance [rad, rad/s]."""
GUARD_PHASE = 0.5
"""The step-ending guard is armed past this phase (the swing foot is then ahead)."""
HIP_MIN_FRACTION = 0.4
"""A fall: the root's proximal point (the hip) below this fraction of its standing height."""


@dataclass(frozen=True, eq=False)
class Gains:
    """PD gains per output: ``ddy = -kp y - kd dy`` [1/s^2, 1/s]."""

    kp: np.ndarray
    kd: np.ndarray

    @staticmethod
    def critically_damped(outputs: int, epsilon: float) -> Gains:
        """``kp = 1/eps^2``, ``kd = 2/eps``: every output a double pole at -1/eps [1/s]."""
        return Gains(np.full(outputs, 1.0 / epsilon**2), np.full(outputs, 2.0 / epsilon))


def torque(model: PlanarModel, gait: RobotGait, gains: Gains, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """The law's motor torques (m,) [N m] at (q, dq)."""
    y, dy, jac, vel = gait.output(q, dq)
    d = model.mass_matrix(q)
    h = model.bias(q, dq)
    jd = jac @ np.linalg.solve(d, np.column_stack([model.B, h]))
    return np.linalg.solve(jd[:, :-1], jd[:, -1] + vel - gains.kp * y - gains.kd * dy)


@dataclass(frozen=True, eq=False)
class RobotStep:
    """One swing phase: its samples, and the state at its end (before the impact)."""

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    torque: np.ndarray
    q_minus: np.ndarray
    dq_minus: np.ndarray
    ended: str
    """"guard" (the swing foot struck the ground), or a fall's reason."""


@dataclass(frozen=True, eq=False)
class RobotWalk:
    """A closed-loop walk of several steps, and whether (and why) it fell."""

    steps: tuple[RobotStep, ...]
    fell: bool
    fall_reason: str | None


def step(model: PlanarModel, gait: RobotGait, gains: Gains, q0: np.ndarray, dq0: np.ndarray, max_time: float = 3.0,
         sample_dt: float = 0.005) -> RobotStep:
    """One swing phase from (q0, dq0) (just after an impact) to the guard, or to a fall."""
    n = model.n
    hip0 = float(model.point(gait.configuration(np.asarray(gait.theta_plus)), f"{model.robot.link_names[0]}_proximal")[1])

    def rhs(_t, x):
        q, dq = x[:n], x[n:]
        tau = torque(model, gait, gains, q, dq)
        return np.concatenate([dq, model.forward_dynamics(q, dq, tau)])

    def strike(_t, x):
        q = x[:n]
        if gait.phase(gait.theta_of(q)) < GUARD_PHASE:
            return 1.0
        return float(model.point(q, "swing_foot")[1])

    strike.terminal, strike.direction = True, -1.0  # type: ignore[attr-defined]

    def fall(_t, x):
        return float(model.point(x[:n], f"{model.robot.link_names[0]}_proximal")[1]) - HIP_MIN_FRACTION * hip0

    fall.terminal, fall.direction = True, -1.0  # type: ignore[attr-defined]
    sol = solve_ivp(rhs, (0.0, max_time), np.concatenate([q0, dq0]), method="DOP853", rtol=RTOL, atol=ATOL, events=(strike, fall),
                    dense_output=True)
    t_end = float(sol.t[-1])
    ended = "guard" if sol.t_events[0].size else "fall: the hip dropped" if sol.t_events[1].size else f"time limit ({max_time} s)"
    ts = np.append(np.arange(0.0, t_end, sample_dt), t_end)
    xs = sol.sol(ts).T
    xs[-1] = sol.y[:, -1]
    taus = np.array([torque(model, gait, gains, x[:n], x[n:]) for x in xs])
    return RobotStep(ts, xs[:, :n], xs[:, n:], taus, sol.y[:n, -1].copy(), sol.y[n:, -1].copy(), ended)


def walk(model: PlanarModel, gait: RobotGait, gains: Gains, q_minus: np.ndarray, dq_minus: np.ndarray, steps: int,
         max_time: float = 3.0) -> RobotWalk:
    """``steps`` steps, each started by the impact at the previous step's end (the first at (q-, dq-))."""
    out = []
    q, dq = np.asarray(q_minus, dtype=float), np.asarray(dq_minus, dtype=float)
    for _ in range(steps):
        res = model.impact(q, dq)
        s = step(model, gait, gains, res.q_plus, res.dq_plus, max_time)
        out.append(s)
        if s.ended != "guard":
            return RobotWalk(tuple(out), True, s.ended)
        q, dq = s.q_minus, s.dq_minus
    return RobotWalk(tuple(out), False, None)


def fixed_point_state(zd: RobotZeroDynamics) -> tuple[np.ndarray, np.ndarray]:
    """The periodic orbit's pre-impact state (q-, dq-) = (Phi(theta-), Phi'(theta-) dtheta-*)."""
    if not zd.fixed_point_exists:
        raise ValueError("fixed_point_state: the gait has no periodic orbit")
    theta = np.asarray(zd.gait.theta_minus)
    return zd.gait.configuration(theta), zd.gait.configuration_derivative(theta) * zd.dtheta_minus


def poincare_jacobian(model: PlanarModel, gait: RobotGait, gains: Gains, q_minus: np.ndarray, dq_minus: np.ndarray,
                      eps: float = 1e-6) -> np.ndarray:
    """The Jacobian (2n, 2n) of the map from one pre-impact state to the next, by central
    differences of ``eps`` in each coordinate (the guard's normal direction maps to 0: one
    eigenvalue of the 2n is 0 to the differences' accuracy)."""
    n = model.n
    x0 = np.concatenate([q_minus, dq_minus])
    cols = []
    for i in range(2 * n):
        ends = []
        for sign in (1.0, -1.0):
            x = x0.copy()
            x[i] += sign * eps
            res = model.impact(x[:n], x[n:])
            s = step(model, gait, gains, res.q_plus, res.dq_plus)
            if s.ended != "guard":
                raise RuntimeError(f"poincare_jacobian: a perturbed step ended with {s.ended}")
            ends.append(np.concatenate([s.q_minus, s.dq_minus]))
        cols.append((ends[0] - ends[1]) / (2.0 * eps))
    return np.column_stack(cols)


def dominant(eigenvalues: np.ndarray) -> float:
    """The largest eigenvalue magnitude."""
    return float(np.max(np.abs(eigenvalues))) if len(eigenvalues) else math.nan
