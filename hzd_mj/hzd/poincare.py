"""Poincaré analysis of the full-order closed loop at the pre-impact section (seed 4.3.3).

The section is the set of pre-impact states: for the ``foot_height`` guard the swing foot is
on the ground ahead (``q1 = -q2 / 2``), for the ``phase`` guard ``q1 = theta_minus``. Both are
parameterized by ``z = (q2, q3, dq1, dq2, dq3)``. ``P(z)`` is one impact followed by one swing
phase. Its fixed point is found by Newton's method with a finite-difference Jacobian, and the
eigenvalues of that Jacobian decide local exponential stability (all inside the unit circle).
For an impact-invariant gait whose foot lands at s = 1, the fixed point is the HZD orbit and
one eigenvalue equals the zero dynamics' delta_zero^2 (Westervelt et al. 2003, Theorem 4).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import NoFixedPointError
from ..model import impact
from ..model.params import COORDINATES, BipedParams
from .controller import ControllerParams
from .gait import BezierGait
from .simulate import SimulationParams, swing_phase

__all__ = [
    "FD_STEP", "NEWTON_MAX_ITER", "NEWTON_TOL", "fixed_point", "jacobian", "lift", "perturbation_test",
    "PoincareResult", "project", "SECTION_NAMES", "step_map",
]

FD_STEP = 1e-6
"""Central-difference step in z [rad, rad/s]: the map is smooth and integrated to ~1e-10, so the
Jacobian error ~ tol/h + h^2 ~ 1e-4 relative at worst, 1e-6 typically."""
NEWTON_TOL = 1e-9
"""|P(z) - z| [rad, rad/s] accepted as a fixed point (integration tolerance is 1e-10)."""
NEWTON_MAX_ITER = 12


def lift(z: np.ndarray, gait: BezierGait, guard: str) -> tuple[np.ndarray, np.ndarray]:
    """Pre-impact state (q, dq) of section coordinates z.

    Args:
      z: (5,) section coordinates (q2, q3 [rad], dq1, dq2, dq3 [rad/s]).
      gait: the gait (its theta_minus, for the ``phase`` guard).
      guard: ``"foot_height"`` (q1 = -q2 / 2) or ``"phase"`` (q1 = theta_minus).
    Returns:
      ``(q (3,) [rad], dq (3,) [rad/s])``.
    """
    q1 = -0.5 * z[0] if guard == "foot_height" else gait.theta_minus
    return np.array([q1, z[0], z[1]]), np.array(z[2:5])


SECTION_NAMES = (*(name for name, _ in COORDINATES[1:]), *(f"d{name}" for name, _ in COORDINATES))
"""The Poincaré section's coordinates z, in ``project``'s order: (q2, q3, dq1, dq2, dq3)."""


def project(q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """Section coordinates z of a pre-impact state.

    Args:
      q: (3,) [rad] configuration.
      dq: (3,) [rad/s] velocity.
    Returns:
      z (5,) = (q2, q3 [rad], dq1, dq2, dq3 [rad/s]).
    """
    return np.array([q[1], q[2], dq[0], dq[1], dq[2]])


def step_map(
    gait: BezierGait, gains: ControllerParams, params: BipedParams, sim: SimulationParams, z: np.ndarray
) -> np.ndarray:
    """P(z): impact, then one swing phase to the guard. Raises NoFixedPointError on a fall.

    Args:
      gait: the gait.
      gains: the PD gains.
      params: the biped.
      sim: the simulation settings (its guard and max_step_time).
      z: (5,) section coordinates [rad, rad/s] of the pre-impact state.
    Returns:
      P(z) (5,) [rad, rad/s].
    """
    q, dq = lift(z, gait, sim.guard)
    q_plus, dq_plus, _ = impact.impact_map(q, dq, params)
    phase = swing_phase(gait, gains, params, sim, q_plus, dq_plus, sample_dt=10.0)
    if phase.end != "guard":
        raise NoFixedPointError(f"the step from this state does not end at the guard: {phase.reason}")
    x = phase.x[-1]
    return project(x[:3], x[3:])


def jacobian(gait, gains, params, sim, z: np.ndarray, h: float = FD_STEP) -> np.ndarray:
    """dP/dz (5, 5) by central differences.

    Args:
      gait, gains, params, sim: as ``step_map``.
      z: (5,) section coordinates [rad, rad/s].
      h: the difference step [rad, rad/s].
    Returns:
      (5, 5), column i = dP/dz_i (the unit of P's row over the unit of z_i).
    """
    cols = []
    for i in range(len(z)):
        e = np.zeros_like(z)
        e[i] = h
        cols.append((step_map(gait, gains, params, sim, z + e) - step_map(gait, gains, params, sim, z - e)) / (2 * h))
    return np.column_stack(cols)


@dataclass(frozen=True)
class PoincareResult:
    """Fixed point of the full-order map and its linearization."""

    z: np.ndarray  # (5,) section coordinates of the fixed point [rad, rad/s]
    q_minus: np.ndarray  # (3,) [rad]
    dq_minus: np.ndarray  # (3,) [rad/s]
    residual: float  # max |P(z) - z| [rad, rad/s]
    iterations: int  # Newton steps taken
    jacobian: np.ndarray  # (5, 5)
    eigenvalues: np.ndarray  # (5,) complex, by decreasing magnitude

    @property
    def magnitudes(self) -> np.ndarray:
        """|eigenvalues| (5,), by decreasing magnitude."""
        return np.abs(self.eigenvalues)

    @property
    def stable(self) -> bool:
        """Every eigenvalue inside the unit circle (locally exponentially stable)."""
        return bool(np.max(self.magnitudes) < 1.0)


def fixed_point(
    gait: BezierGait,
    gains: ControllerParams,
    params: BipedParams,
    sim: SimulationParams,
    q_minus: np.ndarray,
    dq_minus: np.ndarray,
) -> PoincareResult:
    """Newton's method on P(z) - z from the pre-impact state (q-, dq-).

    Args:
      gait, gains, params, sim: as ``step_map``.
      q_minus: (3,) [rad] starting pre-impact configuration.
      dq_minus: (3,) [rad/s] starting pre-impact velocity.
    Returns:
      ``PoincareResult`` at the fixed point. Raises ``NoFixedPointError`` when a step falls or
      Newton does not reach NEWTON_TOL in NEWTON_MAX_ITER steps.
    """
    z = project(np.asarray(q_minus, dtype=float), np.asarray(dq_minus, dtype=float))
    for it in range(NEWTON_MAX_ITER + 1):
        r = step_map(gait, gains, params, sim, z) - z
        res = float(np.max(np.abs(r)))
        jac = jacobian(gait, gains, params, sim, z)
        if res < NEWTON_TOL:
            break
        if it == NEWTON_MAX_ITER:
            raise NoFixedPointError(f"Newton on the full-order Poincaré map did not converge: |P(z) - z| = {res:.2e}")
        z = z - np.linalg.solve(jac - np.eye(len(z)), r)
    eig = np.linalg.eigvals(jac)
    eig = eig[np.argsort(-np.abs(eig))]
    q, dq = lift(z, gait, sim.guard)
    return PoincareResult(z=z, q_minus=q, dq_minus=dq, residual=res, iterations=it, jacobian=jac, eigenvalues=eig)


def perturbation_test(
    gait, gains, params, sim, fp: PoincareResult, delta: np.ndarray, steps: int = 10
) -> np.ndarray:
    """Distance |z_k - z*| (k = 0..steps) of a walk started at z* + delta (the seed's Figure 11).

    Stops early (the rest nan) if the perturbed walk falls.

    Args:
      gait, gains, params, sim: as ``step_map``.
      fp: the fixed point.
      delta: (5,) perturbation of z [rad, rad/s].
      steps: steps of the map.
    Returns:
      (steps + 1,) Euclidean norms of z_k - z* (mixed units [rad, rad/s]).
    """
    z = fp.z + np.asarray(delta, dtype=float)
    dist = np.full(steps + 1, np.nan)
    dist[0] = np.linalg.norm(z - fp.z)
    for k in range(steps):
        try:
            z = step_map(gait, gains, params, sim, z)
        except NoFixedPointError:
            break
        dist[k + 1] = np.linalg.norm(z - fp.z)
    return dist
