"""Rigid, instantaneous, perfectly plastic impact of the swing foot (seed section 3.2).

At impact the swing foot hits the ground and sticks (no slip, no rebound), the old stance
foot leaves the ground without interaction, and the legs swap roles. With the unpinned model
``De`` and ``E2 = d p2 / d qe`` (seed eq. 23), the post-impact velocity and the impulse
``F2`` [N s] on the new stance foot solve

    [ De   -E2' ] [ dqe+ ]   [ De dqe- ]
    [ E2    0   ] [ F2   ] = [ 0       ],     dqe- = (dq-, 0, 0),

then the relabeling ``R`` swaps the legs: ``q+ = R q-``, ``dq+ = R dqe+[:3]``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import dynamics
from .params import BipedParams

R = np.array([[1.0, 1.0, 0.0], [0.0, -1.0, 0.0], [0.0, -1.0, 1.0]])
"""Relabeling of the coordinates when the legs swap roles (seed eq. 23)."""


def relabel(q: np.ndarray) -> np.ndarray:
    """q+ = R q- : the old swing leg becomes the stance leg, ``(..., 3)``."""
    return np.einsum("ij,...j->...i", R, np.asarray(q, dtype=float))


def impact_matrices(q_minus: np.ndarray, params: BipedParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Linear maps of the impact at configuration q-.

    Returns ``(Delta_dq, Delta_F, Delta_e)``: ``dq+ = Delta_dq @ dq-`` ``(3, 3)`` (relabeled),
    ``F2 = Delta_F @ dq-`` ``(2, 3)`` [N s per rad/s] the impulse on the new stance foot, and
    ``dqe+ = Delta_e @ dq-`` ``(5, 3)`` the extended velocity before relabeling.
    """
    q_minus = np.asarray(q_minus, dtype=float)
    de = dynamics.extended_mass_matrix(q_minus, params)
    e2 = dynamics.extended_foot_jacobian(q_minus, params, "swing_foot")
    kkt = np.zeros(q_minus.shape[:-1] + (7, 7))
    kkt[..., :5, :5] = de
    kkt[..., :5, 5:] = -np.swapaxes(e2, -1, -2)
    kkt[..., 5:, :5] = e2
    rhs = np.zeros(q_minus.shape[:-1] + (7, 3))
    rhs[..., :5, :] = de[..., :, :3]  # De @ [I3; 0]
    sol = np.linalg.solve(kkt, rhs)
    delta_e = sol[..., :5, :]
    delta_f = sol[..., 5:, :]
    delta_dq = np.einsum("ij,...jk->...ik", R, delta_e[..., :3, :])
    return delta_dq, delta_f, delta_e


def impact_map(
    q_minus: np.ndarray, dq_minus: np.ndarray, params: BipedParams
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Impact map x+ = Delta(x-) (seed eq. 23-24).

    Args:
      q_minus: (3,) [rad] pre-impact configuration (seed coordinates, old stance leg).
      dq_minus: (3,) [rad/s] pre-impact velocity.
    Returns:
      ``(q_plus, dq_plus, impulse)``: relabeled post-impact configuration (3,) [rad] and
      velocity (3,) [rad/s], and the (horizontal, vertical) impulse of the ground on the new
      stance foot (2,) [N s].
    """
    dq_minus = np.asarray(dq_minus, dtype=float)
    delta_dq, delta_f, _ = impact_matrices(q_minus, params)
    dq_plus = np.einsum("...ij,...j->...i", delta_dq, dq_minus)
    impulse = np.einsum("...ij,...j->...i", delta_f, dq_minus)
    return relabel(q_minus), dq_plus, impulse


@dataclass(frozen=True)
class ImpactDetails:
    """Everything the impact map knows about one footstrike (SI units)."""

    q_plus: np.ndarray  # (3,) [rad] relabeled
    dq_plus: np.ndarray  # (3,) [rad/s] relabeled
    impulse: np.ndarray  # (2,) [N s] on the new stance foot (horizontal, vertical)
    old_stance_foot_velocity: np.ndarray  # (2,) [m/s] just after impact; y > 0 means it lifts off
    kinetic_energy_minus: float  # [J]
    kinetic_energy_plus: float  # [J]

    @property
    def energy_loss(self) -> float:
        """Kinetic energy lost in the impact [J] (non-negative for a plastic impact)."""
        return self.kinetic_energy_minus - self.kinetic_energy_plus


def impact_details(q_minus: np.ndarray, dq_minus: np.ndarray, params: BipedParams) -> ImpactDetails:
    """The impact map with its by-products, for one pre-impact state (3,), (3,)."""
    q_minus = np.asarray(q_minus, dtype=float)
    dq_minus = np.asarray(dq_minus, dtype=float)
    delta_dq, delta_f, delta_e = impact_matrices(q_minus, params)
    dqe_plus = delta_e @ dq_minus
    q_plus = relabel(q_minus)
    dq_plus = delta_dq @ dq_minus
    return ImpactDetails(
        q_plus=q_plus,
        dq_plus=dq_plus,
        impulse=delta_f @ dq_minus,
        old_stance_foot_velocity=dqe_plus[3:5],
        kinetic_energy_minus=float(dynamics.kinetic_energy(q_minus, dq_minus, params)),
        kinetic_energy_plus=float(dynamics.kinetic_energy(q_plus, dq_plus, params)),
    )
