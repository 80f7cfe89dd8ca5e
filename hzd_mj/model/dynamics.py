"""Lagrangian dynamics of the pinned and the unpinned biped (seed sections 2.1 to 2.3).

Pinned (stance foot fixed): ``D(q) ddq + C(q, dq) dq + G(q) = B u`` (seed eq. 5), with
``u = (u_q2, u_q3)`` [N m] the generalized torques on the relative coordinates q2 and q3.
The closed forms below are derived by hand from the kinetic energy ``K = 1/2 dq' D dq`` and
the potential energy of the point masses; the seed's printed D11 and G1 are wrong (see
docs/seed_errata.md). The test suite re-derives all of it with sympy.

Unpinned (seed section 2.3): ``qe = (q1, q2, q3, x_e, y_e)`` with ``(x_e, y_e)`` the stance
foot position. ``De = sum_i m_i (d p_i / d qe)' (d p_i / d qe)`` (seed eq. 13).

All functions broadcast over leading axes of ``q`` and ``dq``.
"""

from __future__ import annotations

import numpy as np

from . import kinematics
from .params import BipedParams

__all__ = [
    "B", "MOTOR_FROM_U", "U_FROM_MOTOR", "angular_momentum_about_stance_foot", "bias", "bias_entries",
    "coriolis_matrix", "extended_bias", "extended_foot_jacobian", "extended_mass_matrix", "forward_dynamics",
    "gravity_vector", "ground_reaction_force", "kinetic_energy", "mass_matrix", "mass_matrix_entries",
    "potential_energy",
]

B = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
"""Input matrix of the pinned model (seed eq. 9): inputs act on q2 and q3."""

MOTOR_FROM_U = np.array([[-1.0, -1.0], [1.0, 0.0]])
"""Hip motor torques (stance hip, swing hip) = MOTOR_FROM_U @ (u_q2, u_q3).

Each hip motor acts between the torso and one leg; its torque is positive when it turns the
leg anticlockwise relative to the torso. The stance hip angle is ``-q3`` and the swing hip
angle is ``q2 - q3``; equal virtual work ``tau_st d(-q3) + tau_sw d(q2 - q3) = u2 dq2 + u3 dq3``
gives ``tau_sw = u2`` and ``tau_st = -u2 - u3``.
"""

U_FROM_MOTOR = np.linalg.inv(MOTOR_FROM_U)
"""Inverse of ``MOTOR_FROM_U``: (u_q2, u_q3) from (stance hip, swing hip) torques."""


def mass_matrix_entries(c2, c3, params: BipedParams):
    """The five distinct entries ``(D11, D12, D13, D22, D33)`` of D from ``cos q2``, ``cos q3``.

    Arithmetic only, so it serves floats (the fast scalar path) and arrays alike. ``D23 = 0``.

    Args:
      c2, c3: ``cos q2``, ``cos q3`` (dimensionless), floats or arrays of one shape.
      params: the biped.
    Returns:
      ``(D11, D12, D13, D22, D33)`` [kg m^2]: D11 to D13 of the shape of ``c2``/``c3``; D22 and
      D33 are constants (floats).
    """
    r, l, m, Mh, Mt = params.r, params.l, params.m, params.Mh, params.Mt
    d11 = m * r**2 * (1.5 - c2) + Mh * r**2 + Mt * (r**2 + l**2 - 2.0 * r * l * c3)
    d12 = m * r**2 * (0.25 - 0.5 * c2)
    d13 = Mt * (l**2 - r * l * c3)
    return d11, d12, d13, 0.25 * m * r**2, Mt * l**2


def bias_entries(s1, s12, s13, s2, s3, w1, w2, w3, params: BipedParams):
    """``C dq + G`` (3 entries) from sines of q1, q1+q2, q1+q3, q2, q3 and the rates w = dq.

    Arithmetic only (floats or arrays). Matches ``coriolis_matrix @ dq + gravity_vector``.

    Args:
      s1, s12, s13, s2, s3: ``sin q1``, ``sin(q1 + q2)``, ``sin(q1 + q3)``, ``sin q2``, ``sin q3``
        (dimensionless).
      w1, w2, w3: ``dq1``, ``dq2``, ``dq3`` [rad/s].
      params: the biped.
    Returns:
      The three entries of ``C dq + G`` [N m], each a float or the broadcast shape of the inputs
      it uses (``bias`` broadcasts them to one shape).
    """
    r, l, m, Mh, Mt, g = params.r, params.l, params.m, params.Mh, params.Mt, params.g
    a = 0.5 * m * r**2 * s2
    b = Mt * r * l * s3
    g2 = g * 0.5 * m * r * s12
    g3 = g * Mt * l * s13
    g1 = g * (-(1.5 * m + Mh + Mt) * r * s1) + g2 + g3
    c1 = (a * w2 + b * w3) * w1 + a * (w1 + w2) * w2 + b * (w1 + w3) * w3
    return c1 + g1, g2 - a * w1 * w1, g3 - b * w1 * w1


def mass_matrix(q: np.ndarray, params: BipedParams) -> np.ndarray:
    """Inertia matrix D(q) of the pinned model, ``(..., 3, 3)`` [kg m^2] (seed eq. 6, corrected).

    Args:
      q: (..., 3) [rad] configuration (q1, q2, q3).
      params: the biped.
    Returns:
      (..., 3, 3) [kg m^2], symmetric, with D23 = 0.
    """
    q = np.asarray(q, dtype=float)
    d11, d12, d13, d22, d33 = mass_matrix_entries(np.cos(q[..., 1]), np.cos(q[..., 2]), params)
    d22 = np.full_like(d11, d22)
    d33 = np.full_like(d11, d33)
    zero = np.zeros_like(d11)
    return np.stack(
        [
            np.stack([d11, d12, d13], axis=-1),
            np.stack([d12, d22, zero], axis=-1),
            np.stack([d13, zero, d33], axis=-1),
        ],
        axis=-2,
    )


def coriolis_matrix(q: np.ndarray, dq: np.ndarray, params: BipedParams) -> np.ndarray:
    """Coriolis matrix C(q, dq) from Christoffel symbols, ``(..., 3, 3)`` [kg m^2/s] (seed eq. 7).

    With this choice ``dD/dt - 2 C`` is skew-symmetric.

    Args:
      q: (..., 3) [rad] configuration.
      dq: (..., 3) [rad/s] velocity.
      params: the biped.
    Returns:
      (..., 3, 3) [kg m^2/s].
    """
    q = np.asarray(q, dtype=float)
    dq = np.asarray(dq, dtype=float)
    r, l, m, Mt = params.r, params.l, params.m, params.Mt
    a = 0.5 * m * r**2 * np.sin(q[..., 1])  # 1/2 dD11/dq2 = dD12/dq2
    b = Mt * r * l * np.sin(q[..., 2])  # 1/2 dD11/dq3 = dD13/dq3
    w1, w2, w3 = dq[..., 0], dq[..., 1], dq[..., 2]
    zero = np.zeros_like(a * w1)
    return np.stack(
        [
            np.stack([a * w2 + b * w3, a * (w1 + w2), b * (w1 + w3)], axis=-1),
            np.stack([-a * w1, zero, zero], axis=-1),
            np.stack([-b * w1, zero, zero], axis=-1),
        ],
        axis=-2,
    )


def gravity_vector(q: np.ndarray, params: BipedParams) -> np.ndarray:
    """Gravity torques G(q) = dV/dq, ``(..., 3)`` [N m] (seed eq. 8, corrected).

    Args:
      q: (..., 3) [rad] configuration.
      params: the biped.
    Returns:
      (..., 3) [N m].
    """
    q = np.asarray(q, dtype=float)
    zero = np.zeros_like(q[..., 0])
    s1, s12, s13 = np.sin(q[..., 0]), np.sin(q[..., 0] + q[..., 1]), np.sin(q[..., 0] + q[..., 2])
    return np.stack(bias_entries(s1, s12, s13, zero, zero, zero, zero, zero, params), axis=-1)


def kinetic_energy(q: np.ndarray, dq: np.ndarray, params: BipedParams) -> np.ndarray | float:
    """K = 1/2 dq' D(q) dq [J].

    Args:
      q: (..., 3) [rad] configuration.
      dq: (..., 3) [rad/s] velocity.
      params: the biped.
    Returns:
      (...) [J]; a numpy float for a single state.
    """
    dq = np.asarray(dq, dtype=float)
    return 0.5 * np.einsum("...i,...ij,...j->...", dq, mass_matrix(q, params), dq)


def potential_energy(q: np.ndarray, params: BipedParams) -> np.ndarray | float:
    """V(q) [J], zero at the stance foot's height (seed section 2.1).

    Args:
      q: (..., 3) [rad] configuration.
      params: the biped.
    Returns:
      (...) [J]; a numpy float for a single state.
    """
    pts = kinematics.points(q, params)
    return params.g * sum(mass * pts[name][..., 1] for name, mass in kinematics.point_masses(params).items())


def angular_momentum_about_stance_foot(q: np.ndarray, dq: np.ndarray, params: BipedParams) -> np.ndarray | float:
    """sigma = dK/d(dq1) = D[0, :] dq [kg m^2/s], the momentum conjugate to the absolute angle q1.

    Because q1 is absolute and q2, q3 are relative, this is the angular momentum of the whole
    biped about the stance foot (anticlockwise positive).

    Args:
      q: (..., 3) [rad] configuration.
      dq: (..., 3) [rad/s] velocity.
      params: the biped.
    Returns:
      (...) [kg m^2/s]; a numpy float for a single state.
    """
    return np.einsum("...j,...j->...", mass_matrix(q, params)[..., 0, :], np.asarray(dq, dtype=float))


def forward_dynamics(q: np.ndarray, dq: np.ndarray, u: np.ndarray, params: BipedParams) -> np.ndarray:
    """ddq of the pinned model for input u ``(..., 2)``, ``(..., 3)`` [rad/s^2] (seed eq. 10-12).

    Args:
      q: (..., 3) [rad] configuration.
      dq: (..., 3) [rad/s] velocity.
      u: (..., 2) [N m] generalized torques on (q2, q3).
      params: the biped.
    Returns:
      ddq (..., 3) [rad/s^2], solving ``D ddq = B u - C dq - G``.
    """
    rhs = (B @ np.asarray(u, dtype=float)[..., None])[..., 0] - bias(q, dq, params)
    return np.linalg.solve(mass_matrix(q, params), rhs[..., None])[..., 0]


def bias(q: np.ndarray, dq: np.ndarray, params: BipedParams) -> np.ndarray:
    """C(q, dq) dq + G(q), ``(..., 3)`` [N m].

    Args:
      q: (..., 3) [rad] configuration.
      dq: (..., 3) [rad/s] velocity.
      params: the biped.
    Returns:
      (..., 3) [N m].
    """
    q = np.asarray(q, dtype=float)
    dq = np.asarray(dq, dtype=float)
    q1, q2, q3 = q[..., 0], q[..., 1], q[..., 2]
    entries = bias_entries(
        np.sin(q1), np.sin(q1 + q2), np.sin(q1 + q3), np.sin(q2), np.sin(q3),
        dq[..., 0], dq[..., 1], dq[..., 2], params,
    )
    return np.stack(np.broadcast_arrays(*entries), axis=-1)


# ---------------------------------------------------------------------------------------
# Unpinned (extended) model, seed section 2.3


def extended_mass_matrix(q: np.ndarray, params: BipedParams) -> np.ndarray:
    """De(q) of the unpinned model, ``(..., 5, 5)`` (seed eq. 13).

    ``De = [[D, W'], [W, M I2]]`` with ``W = sum_i m_i J_i`` and ``M`` the total mass.

    Args:
      q: (..., 3) [rad] configuration (De does not depend on the foot position).
      params: the biped.
    Returns:
      (..., 5, 5) over ``qe = (q1, q2, q3, x_e, y_e)``: the D block [kg m^2], W [kg m], M I2 [kg].
    """
    q = np.asarray(q, dtype=float)
    jac = kinematics.jacobians(q, params)
    w = sum(mass * jac[name] for name, mass in kinematics.point_masses(params).items())  # (..., 2, 3)
    d = mass_matrix(q, params)
    mI = np.broadcast_to(params.total_mass * np.eye(2), q.shape[:-1] + (2, 2))
    top = np.concatenate([d, np.swapaxes(w, -1, -2)], axis=-1)
    bottom = np.concatenate([w, mI], axis=-1)
    return np.concatenate([top, bottom], axis=-2)


def extended_foot_jacobian(q: np.ndarray, params: BipedParams, foot: str = "swing_foot") -> np.ndarray:
    """E = d p_foot / d qe of the unpinned model, ``(..., 2, 5)``.

    ``foot="swing_foot"`` gives the seed's E2; ``foot="stance_foot"`` gives E1 = [0, I2].

    Args:
      q: (..., 3) [rad] configuration.
      params: the biped.
      foot: a name of ``kinematics.POINTS``.
    Returns:
      (..., 2, 5): [m/rad] in the q1, q2, q3 columns, the identity (dimensionless) in x_e, y_e.
    """
    q = np.asarray(q, dtype=float)
    j = kinematics.jacobians(q, params)[foot]
    eye = np.broadcast_to(np.eye(2), q.shape[:-1] + (2, 2))
    return np.concatenate([j, eye], axis=-1)


def extended_bias(q: np.ndarray, dq: np.ndarray, params: BipedParams) -> np.ndarray:
    """Ce(qe, dqe) dqe + Ge(qe) of the unpinned model at zero foot velocity, ``(..., 5)``.

    Rows 4-5 are ``sum_i m_i (dJ_i dq + g e_y)``: the force the ground must supply to the
    stance foot, less ``W ddq``, when the foot does not move.

    Args:
      q: (..., 3) [rad] configuration.
      dq: (..., 3) [rad/s] velocity (the foot's velocity is zero).
      params: the biped.
    Returns:
      (..., 5): ``C dq + G`` [N m] in rows 1-3, the force terms [N] in rows 4-5 (x, y).
    """
    q = np.asarray(q, dtype=float)
    dq = np.asarray(dq, dtype=float)
    jdq = kinematics.jacobian_dot_qdot(q, dq, params)
    lin = sum(mass * jdq[name] for name, mass in kinematics.point_masses(params).items())
    lin = lin + params.total_mass * params.g * np.array([0.0, 1.0])
    return np.concatenate([bias(q, dq, params), lin], axis=-1)


def ground_reaction_force(q: np.ndarray, dq: np.ndarray, ddq: np.ndarray, params: BipedParams) -> np.ndarray:
    """Force of the ground on the pinned stance foot, ``(..., 2)`` [N] (tangential, normal).

    From the last two rows of the unpinned model with the foot at rest:
    ``F = W ddq + sum_i m_i (dJ_i dq) + M g e_y``; equal to the total mass times the
    acceleration of the centre of mass plus its weight.

    Args:
      q: (..., 3) [rad] configuration.
      dq: (..., 3) [rad/s] velocity.
      ddq: (..., 3) [rad/s^2] acceleration.
      params: the biped.
    Returns:
      (..., 2) [N] (tangential x, normal y).
    """
    q = np.asarray(q, dtype=float)
    jac = kinematics.jacobians(q, params)
    w = sum(mass * jac[name] for name, mass in kinematics.point_masses(params).items())
    return np.einsum("...ij,...j->...i", w, np.asarray(ddq, dtype=float)) + extended_bias(q, dq, params)[..., 3:]
