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

__all__ = [
    "LCP_TOL", "MODES", "R", "impact_details", "impact_map", "impact_matrices", "impact_two_contacts",
    "ImpactDetails", "relabel", "TwoContactImpact",
]

R = np.array([[1.0, 1.0, 0.0], [0.0, -1.0, 0.0], [0.0, -1.0, 1.0]])
"""Relabeling of the coordinates when the legs swap roles (seed eq. 23)."""


def relabel(q: np.ndarray) -> np.ndarray:
    """q+ = R q- : the old swing leg becomes the stance leg, ``(..., 3)``.

    ``q``: (..., 3) [rad] pre-impact configuration; returns q+ (..., 3) [rad]. (R is linear, so
    it relabels velocities [rad/s] alike.)
    """
    return np.einsum("ij,...j->...i", R, np.asarray(q, dtype=float))


def impact_matrices(q_minus: np.ndarray, params: BipedParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Linear maps of the impact at configuration q-.

    Args:
      q_minus: (..., 3) [rad] pre-impact configuration.
      params: the biped.
    Returns:
      ``(Delta_dq, Delta_F, Delta_e)``: ``dq+ = Delta_dq @ dq-`` ``(..., 3, 3)`` (relabeled,
      dimensionless), ``F2 = Delta_F @ dq-`` ``(..., 2, 3)`` [N s per rad/s] the impulse on the
      new stance foot, and ``dqe+ = Delta_e @ dq-`` ``(..., 5, 3)`` the extended velocity
      ``(dq1, dq2, dq3 [rad/s], dx_e, dy_e [m/s])`` before relabeling (per rad/s of dq-).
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
      q_minus: (3,) [rad] pre-impact configuration (seed coordinates, old stance leg); leading
        axes (..., 3) broadcast.
      dq_minus: (3,) [rad/s] pre-impact velocity.
      params: the biped.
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
    """Everything the impact map knows about one footstrike (SI units; shapes by field below)."""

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


def impact_details(q_minus: np.ndarray, dq_minus: np.ndarray, params: BipedParams, foot_velocity=None) -> ImpactDetails:
    """The impact map with its by-products, for one pre-impact state (3,), (3,).

    ``foot_velocity`` (2,) [m/s], if given: the old stance foot's velocity before the impact (a
    soft contact's creep). The impact is then that of the unpinned state dqe- = (dq-, v): De
    (dqe+ - dqe-) = E2' F with E2 dqe+ = 0, so every generalized momentum but the swing foot's
    is kept, the angular momentum about the new stance foot among them. With v = 0 it is the
    seed's map (the same arithmetic, bit for bit).

    Args:
      q_minus: (3,) [rad] pre-impact configuration.
      dq_minus: (3,) [rad/s] pre-impact velocity.
      params: the biped.
      foot_velocity: None, or (2,) [m/s] (x, y) velocity of the old stance foot before impact.
    Returns:
      ``ImpactDetails``; ``kinetic_energy_minus`` includes the foot's motion when it is given.
    """
    q_minus = np.asarray(q_minus, dtype=float)
    dq_minus = np.asarray(dq_minus, dtype=float)
    q_plus = relabel(q_minus)
    ke_minus = float(dynamics.kinetic_energy(q_minus, dq_minus, params))
    if foot_velocity is None or not np.any(np.asarray(foot_velocity, dtype=float)):
        delta_dq, delta_f, delta_e = impact_matrices(q_minus, params)
        dqe_plus = delta_e @ dq_minus
        dq_plus = delta_dq @ dq_minus
        impulse = delta_f @ dq_minus
    else:
        dqe_minus = np.concatenate([dq_minus, np.asarray(foot_velocity, dtype=float)])
        de = dynamics.extended_mass_matrix(q_minus, params)
        e2 = dynamics.extended_foot_jacobian(q_minus, params, "swing_foot")
        kkt = np.zeros((7, 7))
        kkt[:5, :5], kkt[:5, 5:], kkt[5:, :5] = de, -e2.T, e2
        sol = np.linalg.solve(kkt, np.concatenate([de @ dqe_minus, np.zeros(2)]))
        dqe_plus, impulse = sol[:5], sol[5:]
        dq_plus = R @ dqe_plus[:3]
        ke_minus = float(0.5 * dqe_minus @ de @ dqe_minus)
    return ImpactDetails(
        q_plus=q_plus,
        dq_plus=dq_plus,
        impulse=impulse,
        old_stance_foot_velocity=dqe_plus[3:5],
        kinetic_energy_minus=ke_minus,
        kinetic_energy_plus=float(dynamics.kinetic_energy(q_plus, dq_plus, params)),
    )


# ---------------------------------------------------------------------------------------
# A second ideal reference: both feet as unilateral Coulomb contacts

MODES = ("free", "stick", "slide+", "slide-")
"""Contact modes of one foot through a rigid impact: no impulse and separating (free), no
velocity (stick), or sliding forward/backward with the impulse on the friction cone's edge."""

LCP_TOL = 1e-10
"""Slack [m/s, N s] allowed in the complementarity inequalities (round-off of a 9x9 solve)."""


@dataclass(frozen=True)
class TwoContactImpact:
    """Rigid impact with the old stance foot and the swing foot both unilateral Coulomb contacts."""

    dq_plus: np.ndarray  # (3,) [rad/s] relabeled (new stance coordinates)
    impulse_new: np.ndarray  # (2,) [N s] on the new stance foot (tangential, normal)
    impulse_old: np.ndarray  # (2,) [N s] on the old stance foot
    mode_new: str  # one of MODES
    mode_old: str
    velocity_new: np.ndarray  # (2,) [m/s] after impact
    velocity_old: np.ndarray  # (2,) [m/s] after impact
    solutions: int  # how many mode combinations are consistent (1: unique)


def impact_two_contacts(
    q_minus: np.ndarray, dq_minus: np.ndarray, params: BipedParams, mu: float, mu_old: float | None = None
) -> TwoContactImpact:
    """Solve the rigid impact as a linear complementarity problem by enumerating contact modes.

    Unknowns: dqe+ (5) and the impulses on both feet (2 + 2). Momentum
    ``De (dqe+ - dqe-) = E1' L1 + E2' L2`` with ``dqe- = (dq-, 0, 0)``; each foot is free
    (L = 0, v_n >= 0), sticking (v = 0, |L_t| <= mu L_n) or sliding (v_n = 0,
    L_t = -/+ mu L_n against v_t). The plastic impact map is the mode (new foot sticks, old foot
    free); when the map's old-foot velocity points up it is a solution of this problem too.
    ``mu_old`` (default ``mu``) is the old stance foot's friction. Raises
    ``InfeasibleImpactError`` if no mode combination is consistent.

    Args:
      q_minus: (3,) [rad] pre-impact configuration (one state).
      dq_minus: (3,) [rad/s] pre-impact velocity.
      params: the biped.
      mu: friction coefficient of the new stance foot (dimensionless).
      mu_old: friction coefficient of the old stance foot, or None for ``mu``.
    Returns:
      ``TwoContactImpact`` of the first consistent mode combination, trying (new foot sticks,
      old foot free) first; ``solutions`` counts all consistent ones.
    """
    from ..errors import InfeasibleImpactError

    mu_of = {"new": mu, "old": mu if mu_old is None else mu_old}
    q_minus = np.asarray(q_minus, dtype=float)
    dqe_minus = np.concatenate([np.asarray(dq_minus, dtype=float), [0.0, 0.0]])
    de = dynamics.extended_mass_matrix(q_minus, params)
    jac = {
        "old": dynamics.extended_foot_jacobian(q_minus, params, "stance_foot"),
        "new": dynamics.extended_foot_jacobian(q_minus, params, "swing_foot"),
    }
    found = []
    order = [("stick", "free")] + [(a, b) for a in MODES for b in MODES if (a, b) != ("stick", "free")]
    for mode_new, mode_old in order:
        a = np.zeros((9, 9))
        b = np.zeros(9)
        a[:5, :5] = de
        a[:5, 5:7] = -jac["old"].T
        a[:5, 7:9] = -jac["new"].T
        b[:5] = de @ dqe_minus
        row = 5
        for foot, mode, col in (("old", mode_old, 5), ("new", mode_new, 7)):
            e = jac[foot]
            if mode == "free":
                a[row, col], a[row + 1, col + 1] = 1.0, 1.0
            elif mode == "stick":
                a[row : row + 2, :5] = e
            else:  # sliding: normal velocity zero, tangential impulse on the cone edge
                a[row, :5] = e[1]
                a[row + 1, col] = 1.0
                a[row + 1, col + 1] = mu_of[foot] if mode == "slide+" else -mu_of[foot]
            row += 2
        try:
            x = np.linalg.solve(a, b)
        except np.linalg.LinAlgError:
            continue
        dqe, l_old, l_new = x[:5], x[5:7], x[7:9]
        ok = True
        for foot, mode, lam in (("old", mode_old, l_old), ("new", mode_new, l_new)):
            v = jac[foot] @ dqe
            if mode == "free":
                ok &= v[1] >= -LCP_TOL
            elif mode == "stick":
                ok &= lam[1] >= -LCP_TOL and abs(lam[0]) <= mu_of[foot] * lam[1] + LCP_TOL
            else:
                sign = 1.0 if mode == "slide+" else -1.0
                ok &= lam[1] >= -LCP_TOL and sign * v[0] >= -LCP_TOL
        if ok:
            found.append((mode_new, mode_old, dqe, l_new, l_old))
    if not found:
        raise InfeasibleImpactError("the two-contact rigid impact has no consistent contact mode")
    mode_new, mode_old, dqe, l_new, l_old = found[0]
    return TwoContactImpact(
        dq_plus=R @ dqe[:3],
        impulse_new=l_new,
        impulse_old=l_old,
        mode_new=mode_new,
        mode_old=mode_old,
        velocity_new=jac["new"] @ dqe,
        velocity_old=jac["old"] @ dqe,
        solutions=len(found),
    )
