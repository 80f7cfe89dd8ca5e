"""Forward kinematics of the pinned biped in seed coordinates (seed section 1.1).

Coordinates ``q = (q1, q2, q3)`` [rad]:

* ``q1``: absolute angle of the stance leg, anticlockwise positive; the hip is at
  ``r (-sin q1, cos q1)`` from the stance foot (seed ``P_mH``).
* ``q2``: swing leg relative to the stance leg; the swing foot is at
  ``hip + r (sin(q1+q2), -cos(q1+q2))``.
* ``q3``: torso relative to the stance leg; the torso mass is at
  ``hip + l (sin(q1+q3), -cos(q1+q3))``; the torso is upright when ``q1 + q3 = pi``.

The plane is (x forward, y up); positions are relative to the stance foot. Every function
accepts ``q`` of shape ``(..., 3)`` and broadcasts over the leading axes; points have shape
``(..., 2)`` [m] and Jacobians ``(..., 2, 3)`` [m/rad].
"""

from __future__ import annotations

from typing import cast

import numpy as np

from .params import BipedParams

__all__ = [
    "POINTS", "center_of_mass", "jacobian_dot_qdot", "jacobians", "point_masses", "points", "swing_foot",
    "swing_foot_ground_configuration",
]

POINTS = ("stance_foot", "stance_leg_mass", "hip", "torso", "swing_leg_mass", "swing_foot")
"""Names of the points of the model, in a fixed order."""

STANCE, SWING, TORSO = 0, 1, 2
"""Indices of q: stance-leg absolute angle, swing leg relative, torso relative."""


def _unit(angle: np.ndarray) -> np.ndarray:
    """Direction (sin a, -cos a): a link hanging down from the hip at absolute angle a."""
    return np.stack([np.sin(angle), -np.cos(angle)], axis=-1)


def _dunit(angle: np.ndarray) -> np.ndarray:
    """d/da of ``_unit``: (cos a, sin a)."""
    return np.stack([np.cos(angle), np.sin(angle)], axis=-1)


def points(q: np.ndarray, params: BipedParams) -> dict[str, np.ndarray]:
    """Positions of every named point relative to the stance foot, ``(..., 2)`` [m].

    Args:
      q: (..., 3) [rad] configuration (q1, q2, q3).
      params: the biped.
    Returns:
      Each name of ``POINTS`` -> its position (..., 2) [m] (x forward, y up).
    """
    q = np.asarray(q, dtype=float)
    q1, q2, q3 = q[..., 0], q[..., 1], q[..., 2]
    stance_dir = -_unit(q1)  # foot -> hip
    hip = params.r * stance_dir
    swing_dir = _unit(q1 + q2)
    torso_dir = _unit(q1 + q3)
    return {
        "stance_foot": np.zeros_like(hip),
        "stance_leg_mass": 0.5 * hip,
        "hip": hip,
        "torso": hip + params.l * torso_dir,
        "swing_leg_mass": hip + 0.5 * params.r * swing_dir,
        "swing_foot": hip + params.r * swing_dir,
    }


def jacobians(q: np.ndarray, params: BipedParams) -> dict[str, np.ndarray]:
    """d point / d q for every named point, ``(..., 2, 3)`` [m/rad].

    Args:
      q: (..., 3) [rad] configuration (q1, q2, q3).
      params: the biped.
    Returns:
      Each name of ``POINTS`` -> its Jacobian (..., 2, 3) [m/rad] (rows x, y; columns q1, q2, q3).
    """
    q = np.asarray(q, dtype=float)
    q1, q2, q3 = q[..., 0], q[..., 1], q[..., 2]
    zero = np.zeros(q.shape[:-1] + (2,))
    j_hip = np.stack([-params.r * _dunit(q1), zero, zero], axis=-1)
    d_swing = _dunit(q1 + q2)
    d_torso = _dunit(q1 + q3)
    j_swing_dir = np.stack([d_swing, d_swing, zero], axis=-1)
    j_torso_dir = np.stack([d_torso, zero, d_torso], axis=-1)
    return {
        "stance_foot": np.zeros(q.shape[:-1] + (2, 3)),
        "stance_leg_mass": 0.5 * j_hip,
        "hip": j_hip,
        "torso": j_hip + params.l * j_torso_dir,
        "swing_leg_mass": j_hip + 0.5 * params.r * j_swing_dir,
        "swing_foot": j_hip + params.r * j_swing_dir,
    }


def jacobian_dot_qdot(q: np.ndarray, dq: np.ndarray, params: BipedParams) -> dict[str, np.ndarray]:
    """The velocity-product acceleration ``dJ/dt dq`` of every point, ``(..., 2)`` [m/s^2].

    A point's acceleration is ``J(q) ddq + jacobian_dot_qdot(q, dq)``.

    Args:
      q: (..., 3) [rad] configuration.
      dq: (..., 3) [rad/s] velocity.
      params: the biped.
    Returns:
      Each name of ``POINTS`` -> (..., 2) [m/s^2] (x, y).
    """
    q = np.asarray(q, dtype=float)
    dq = np.asarray(dq, dtype=float)
    q1, q2, q3 = q[..., 0], q[..., 1], q[..., 2]
    w1 = dq[..., 0]
    w12 = dq[..., 0] + dq[..., 1]
    w13 = dq[..., 0] + dq[..., 2]
    # d/dt of r*(-sin q1, cos q1) is -r*(cos q1, sin q1)*w1; again: r*(sin q1, -cos q1)*w1^2
    a_hip = params.r * _unit(q1) * (w1**2)[..., None]
    # d^2/dt^2 of (sin a, -cos a) at constant d^2a = 0: (-sin a, cos a) * da^2 = -unit(a) da^2
    a_swing = -_unit(q1 + q2) * (w12**2)[..., None]
    a_torso = -_unit(q1 + q3) * (w13**2)[..., None]
    return {
        "stance_foot": np.zeros_like(a_hip),
        "stance_leg_mass": 0.5 * a_hip,
        "hip": a_hip,
        "torso": a_hip + params.l * a_torso,
        "swing_leg_mass": a_hip + 0.5 * params.r * a_swing,
        "swing_foot": a_hip + params.r * a_swing,
    }


def point_masses(params: BipedParams) -> dict[str, float]:
    """Mass carried by each point [kg] (massless points omitted).

    Returns ``{"stance_leg_mass": m, "hip": Mh, "torso": Mt, "swing_leg_mass": m}`` [kg].
    """
    return {
        "stance_leg_mass": params.m,
        "hip": params.Mh,
        "torso": params.Mt,
        "swing_leg_mass": params.m,
    }


def swing_foot(q: np.ndarray, params: BipedParams) -> np.ndarray:
    """Swing-foot position relative to the stance foot, ``(..., 2)`` [m] (x forward, y up).

    Args:
      q: (..., 3) [rad] configuration.
      params: the biped.
    Returns:
      (..., 2) [m]; the same as ``points(q, params)["swing_foot"]``.
    """
    q = np.asarray(q, dtype=float)
    q1, q12 = q[..., 0], q[..., 0] + q[..., 1]
    return params.r * np.stack([np.sin(q12) - np.sin(q1), np.cos(q1) - np.cos(q12)], axis=-1)


def center_of_mass(q: np.ndarray, params: BipedParams) -> np.ndarray:
    """Centre of mass relative to the stance foot, ``(..., 2)`` [m].

    Args:
      q: (..., 3) [rad] configuration.
      params: the biped.
    Returns:
      (..., 2) [m] (x forward, y up).
    """
    pts = points(q, params)
    masses = point_masses(params)
    # typeshed types sum() as "... | Literal[0]" (its start value); a sum of (..., 2) arrays is an array
    return cast(np.ndarray, sum(mass * pts[name] for name, mass in masses.items()) / params.total_mass)


def swing_foot_ground_configuration(q1: float) -> float:
    """The q2 that puts the swing foot on the ground ahead of the stance foot: ``q2 = -2 q1``.

    The other root, ``q2 = 0``, is the straight-legged mid-stance scuff (legs aligned).
    ``q1`` [rad] is the stance-leg angle; returns q2 [rad].
    """
    return -2.0 * q1
