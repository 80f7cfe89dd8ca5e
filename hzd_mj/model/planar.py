"""The exact analytic model of any planar biped described by a ``model.robot.Robot``.

Derived from the description alone, never from an engine (the comparison with an engine would
otherwise be circular). Every link angle is linear in the coordinates, ``theta = A (q - o)``
(``A = C^-1`` of the description's ``q = C theta + o``), and every point of the tree is a sum of
link directions, ``p = sum_k w_k u(theta_k)`` with ``u(a) = (sin a, -cos a)`` and constant
weights ``w`` (the lengths along the tree from the stance foot). So, exactly and without any
symbolic step:

* ``J_p = sum_k w_k u'(theta_k) A_k`` (``u' = (cos, sin)``), ``dJ_p dq = -sum_k w_k u(theta_k)
  (A_k dq)^2`` (``u'' = -u``);
* ``D = sum_b m_b J_b' J_b + sum_k I_k A_k' A_k + sum_j armature_j a_j' a_j`` over the masses
  ``b`` (each link's centre of mass, each point mass), the links ``k`` and the actuated joints
  ``j`` (``a_j = A_child - A_parent``: the joint angle's row);
* ``C dq = sum_b m_b J_b' dJ_b dq`` (a link's angular velocity ``A_k dq`` has a constant
  Jacobian, so rotation and armature add nothing to it), ``G = g sum_b m_b J_b[y]'``;
* ``B = [a_j']`` over the actuated joints: ``D ddq + C dq + G = B tau`` with ``tau`` the motor
  torques (seed eq. 5; for the seed's biped ``B @ MOTOR_FROM_U`` is the seed's B).

The unpinned model adds the stance foot's position ``(x_e, y_e)`` to every point (seed eq. 13),
and the rigid impact is the seed's eq. 23 with the relabelling that the description's symmetry
gives: ``theta+ = P theta-`` (the paired links swap), ``q+ = C P A (q- - o) + o``.

All functions take ``q``, ``dq`` of shape ``(..., n)`` and broadcast over the leading axes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .robot import Robot

__all__ = ["ImpactResult", "PlanarModel", "model_of"]


@dataclass(frozen=True, eq=False)
class ImpactResult:
    """One rigid plastic impact of the swing foot (seed eq. 23)."""

    q_plus: np.ndarray
    """(n,) [rad] relabelled post-impact configuration."""
    dq_plus: np.ndarray
    """(n,) [rad/s] relabelled post-impact velocity."""
    impulse: np.ndarray
    """(2,) [N s] on the new stance foot (x, y)."""
    dqe_plus: np.ndarray
    """(n + 2,) the unpinned post-impact velocity before relabelling (dq [rad/s], foot [m/s])."""


class PlanarModel:
    """The analytic model of one robot (immutable after construction; build it once per robot).

    Attributes:
      robot: the description.
      n: number of coordinates (= links).
      A: (n, n) link angles per coordinate, ``theta = A (q - o)``.
      o: (n,) [rad] the coordinates' offsets.
      C: (n, n) the description's coordinate matrix, ``q = C theta + o``.
      B: (n, m) motor torques -> generalized forces, over ``robot.actuated``.
      relabel_matrix: (n, n) ``dq+ = relabel_matrix dq-``.
      point_names: the named points (``points``): every link's proximal point and tip, its
        centre of mass (``<link>_com``), the point masses and the feet.
    """

    def __init__(self, robot: Robot):
        self.robot = robot
        names = robot.link_names
        n = self.n = len(names)
        self.C, self.o = robot.angle_matrix()
        self.A = np.linalg.inv(self.C)
        index = {k: i for i, k in enumerate(names)}
        # tree weights from the base (the root's proximal point): w(proximal of k), then points on k
        proximal: dict[str, np.ndarray] = {}
        for k in robot.links:
            w = np.zeros(n)
            if k.parent is not None:
                w = proximal[k.parent].copy()
                w[index[k.parent]] += k.attach
            proximal[k.name] = w

        def on(link: str, at: float) -> np.ndarray:
            w = proximal[link].copy()
            w[index[link]] += at
            return w

        base = on(robot.stance_foot.link, robot.stance_foot.at)  # the pinned model's origin
        pts: dict[str, np.ndarray] = {}
        masses: list[tuple[float, np.ndarray]] = []
        for k in robot.links:
            pts[f"{k.name}_proximal"] = proximal[k.name] - base
            pts[f"{k.name}_tip"] = on(k.name, k.length) - base
            pts[f"{k.name}_com"] = on(k.name, k.com) - base
            if k.mass > 0:
                masses.append((k.mass, pts[f"{k.name}_com"]))
            for p in k.points:
                pts[p.name] = on(k.name, p.at) - base
                if p.mass > 0:
                    masses.append((p.mass, pts[p.name]))
        pts["stance_foot"] = np.zeros(n)
        pts["swing_foot"] = on(robot.swing_foot.link, robot.swing_foot.at) - base
        self.point_names = tuple(pts)
        self._W = np.array([pts[p] for p in self.point_names])  # (P, n)
        self._mass = np.array([m for m, _ in masses])
        self._Wm = np.array([w for _, w in masses])  # (M, n)
        self.total_mass = float(self._mass.sum())
        inertia = np.array([k.inertia for k in robot.links])
        rot = np.einsum("k,ki,kj->ij", inertia, self.A, self.A)
        rows = []
        for k in robot.links:
            if k.joint is not None:
                a = self.A[index[k.name]] - self.A[index[k.parent]]  # type: ignore[index]
                rows.append((k.joint, a))
                rot = rot + k.joint.armature * np.outer(a, a)
        self._rot = rot  # (n, n) the constant rotational part of D
        self.B = np.array([a for j, a in rows if j.actuated]).T.reshape(n, -1)
        self.joint_rows = {j.name: a for j, a in rows}
        """Each joint's angle as a row over dq: d(theta_link - theta_parent) = row @ dq."""
        perm = np.array([index[robot.swapped(k)] for k in names])
        P = np.eye(n)[perm]  # theta+ = P theta-
        self.relabel_matrix = self.C @ P @ self.A

    # ------------------------------------------------------------------ kinematics
    def angles(self, q: np.ndarray) -> np.ndarray:
        """(..., n) [rad] every link's absolute angle, in link order."""
        return np.einsum("ij,...j->...i", self.A, np.asarray(q, dtype=float) - self.o)

    def _units(self, q):
        th = self.angles(q)
        s, c = np.sin(th), np.cos(th)
        return np.stack([s, -c], axis=-1), np.stack([c, s], axis=-1)  # u, u' (..., n, 2)

    def points(self, q: np.ndarray) -> dict[str, np.ndarray]:
        """Every named point relative to the stance foot, ``(..., 2)`` [m] (x forward, y up)."""
        u, _ = self._units(q)
        xy = np.einsum("pk,...kc->...pc", self._W, u)
        return {name: xy[..., i, :] for i, name in enumerate(self.point_names)}

    def point(self, q: np.ndarray, name: str) -> np.ndarray:
        """One named point, ``(..., 2)`` [m]."""
        u, _ = self._units(q)
        return np.einsum("k,...kc->...c", self._W[self.point_names.index(name)], u)

    def jacobian(self, q: np.ndarray, name: str) -> np.ndarray:
        """d point / d q, ``(..., 2, n)`` [m/rad]."""
        _, du = self._units(q)
        return np.einsum("k,...kc,kn->...cn", self._W[self.point_names.index(name)], du, self.A)

    def jacobian_dot_qdot(self, q: np.ndarray, dq: np.ndarray, name: str) -> np.ndarray:
        """``dJ/dt dq`` of a named point, ``(..., 2)`` [m/s^2]."""
        u, _ = self._units(q)
        w = np.einsum("kn,...n->...k", self.A, np.asarray(dq, dtype=float))
        return -np.einsum("k,...kc,...k->...c", self._W[self.point_names.index(name)], u, w**2)

    def center_of_mass(self, q: np.ndarray) -> np.ndarray:
        """(..., 2) [m] relative to the stance foot."""
        u, _ = self._units(q)
        return np.einsum("b,bk,...kc->...c", self._mass, self._Wm, u) / self.total_mass

    # ------------------------------------------------------------------ dynamics
    def _mass_jacobians(self, q):
        u, du = self._units(q)
        jm = np.einsum("bk,...kc,kn->...bcn", self._Wm, du, self.A)  # (..., M, 2, n)
        return u, jm

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """D(q), ``(..., n, n)`` [kg m^2]."""
        _, jm = self._mass_jacobians(q)
        return np.einsum("b,...bci,...bcj->...ij", self._mass, jm, jm) + self._rot

    def gravity_vector(self, q: np.ndarray) -> np.ndarray:
        """G(q) = dV/dq, ``(..., n)`` [N m]."""
        _, jm = self._mass_jacobians(q)
        return self.robot.gravity * np.einsum("b,...bn->...n", self._mass, jm[..., 1, :])

    def coriolis_dq(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """C(q, dq) dq, ``(..., n)`` [N m]."""
        u, jm = self._mass_jacobians(q)
        w = np.einsum("kn,...n->...k", self.A, np.asarray(dq, dtype=float))
        acc = -np.einsum("bk,...kc,...k->...bc", self._Wm, u, w**2)  # dJ_b dq (..., M, 2)
        return np.einsum("b,...bcn,...bc->...n", self._mass, jm, acc)

    def bias(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """C(q, dq) dq + G(q), ``(..., n)`` [N m]."""
        return self.coriolis_dq(q, dq) + self.gravity_vector(q)

    def coriolis_matrix(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """C(q, dq) by Christoffel symbols of D, ``(..., n, n)`` [kg m^2/s] (``C @ dq`` is
        ``coriolis_dq``; ``dD/dt - 2 C`` is skew)."""
        u, jm = self._mass_jacobians(q)
        # dJ_b/dq_l = -sum_k w_bk u_k A_kl A_k  ->  (..., M, 2, n(l), n)
        djm = -np.einsum("bk,...kc,kl,kn->...bcln", self._Wm, u, self.A, self.A)
        dD = np.einsum("b,...bcli,...bcj->...lij", self._mass, djm, jm)
        dD = dD + np.swapaxes(dD, -1, -2)  # dD/dq_l (..., n(l), n, n)
        dq = np.asarray(dq, dtype=float)
        # C_kj = 1/2 sum_i (dD_kj/dq_i + dD_ki/dq_j - dD_ij/dq_k) dq_i
        return 0.5 * (np.einsum("...ikj,...i->...kj", dD, dq) + np.einsum("...jki,...i->...kj", dD, dq)
                      - np.einsum("...kij,...i->...kj", dD, dq))

    def forward_dynamics(self, q: np.ndarray, dq: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """ddq of the pinned model under motor torques ``tau`` (..., m) [N m]: (..., n) [rad/s^2]."""
        rhs = np.einsum("nm,...m->...n", self.B, np.asarray(tau, dtype=float)) - self.bias(q, dq)
        return np.linalg.solve(self.mass_matrix(q), rhs[..., None])[..., 0]

    def kinetic_energy(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """1/2 dq' D dq [J] (the armature's rotor energy included)."""
        dq = np.asarray(dq, dtype=float)
        return 0.5 * np.einsum("...i,...ij,...j->...", dq, self.mass_matrix(q), dq)

    def potential_energy(self, q: np.ndarray) -> np.ndarray:
        """g sum m y [J], the stance foot at height 0."""
        u, _ = self._units(q)
        return self.robot.gravity * np.einsum("b,bk,...k->...", self._mass, self._Wm, u[..., 1])

    def angular_momentum_about_stance_foot(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """[kg m^2/s], anticlockwise positive (the rotors' spin not counted: the armature
        approximation has no absolute rotor angle)."""
        u, jm = self._mass_jacobians(q)
        dq = np.asarray(dq, dtype=float)
        pos = np.einsum("bk,...kc->...bc", self._Wm, u)
        vel = np.einsum("...bcn,...n->...bc", jm, dq)
        orbital = np.einsum("b,...b->...", self._mass, pos[..., 0] * vel[..., 1] - pos[..., 1] * vel[..., 0])
        inertia = np.array([k.inertia for k in self.robot.links])
        return orbital + np.einsum("k,kn,...n->...", inertia, self.A, dq)

    # ------------------------------------------------------------------ unpinned model, impact
    def extended_mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """De(q) of ``qe = (q, x_e, y_e)``, ``(..., n + 2, n + 2)`` (seed eq. 13)."""
        q = np.asarray(q, dtype=float)
        _, jm = self._mass_jacobians(q)
        n = self.n
        de = np.zeros(q.shape[:-1] + (n + 2, n + 2))
        de[..., :n, :n] = self.mass_matrix(q)
        cross = np.einsum("b,...bcn->...nc", self._mass, jm)  # sum m J' (..., n, 2)
        de[..., :n, n:] = cross
        de[..., n:, :n] = np.swapaxes(cross, -1, -2)
        de[..., n:, n:] = self.total_mass * np.eye(2)
        return de

    def extended_foot_jacobian(self, q: np.ndarray, foot: str = "swing_foot") -> np.ndarray:
        """d foot / d qe, ``(..., 2, n + 2)``."""
        q = np.asarray(q, dtype=float)
        j = self.jacobian(q, foot)
        return np.concatenate([j, np.broadcast_to(np.eye(2), j.shape[:-1] + (2,))], axis=-1)

    def extended_bias(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """Ce dqe + Ge at ``dqe = (dq, 0, 0)``, ``(..., n + 2)`` [N m; N]."""
        u, jm = self._mass_jacobians(q)
        w = np.einsum("kn,...n->...k", self.A, np.asarray(dq, dtype=float))
        acc = -np.einsum("bk,...kc,...k->...bc", self._Wm, u, w**2)
        tail = np.einsum("b,...bc->...c", self._mass, acc)
        tail = tail + np.array([0.0, self.robot.gravity * self.total_mass])
        return np.concatenate([self.bias(q, dq), tail], axis=-1)

    def ground_reaction_force(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """The ground's force on the stance foot (x, y) [N] in the pinned motion (q, dq, ddq)."""
        de = self.extended_mass_matrix(q)
        ddq = np.asarray(ddq, dtype=float)
        return np.einsum("...ij,...j->...i", de[..., self.n:, :self.n], ddq) + self.extended_bias(q, dq)[..., self.n:]

    def relabel(self, q: np.ndarray) -> np.ndarray:
        """q+ from q- (the paired links swap roles), ``(..., n)`` [rad]; velocities relabel by
        ``relabel_matrix`` alone."""
        return np.einsum("ij,...j->...i", self.relabel_matrix, np.asarray(q, dtype=float) - self.o) + self.o

    def impact_matrices(self, q_minus: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(Delta_dq, Delta_F, Delta_e)`` at q-: ``dq+ = Delta_dq dq-`` (relabelled),
        ``F2 = Delta_F dq-`` [N s per rad/s], ``dqe+ = Delta_e dq-`` (before relabelling)."""
        q_minus = np.asarray(q_minus, dtype=float)
        n = self.n
        de = self.extended_mass_matrix(q_minus)
        e2 = self.extended_foot_jacobian(q_minus)
        kkt = np.zeros(q_minus.shape[:-1] + (n + 4, n + 4))
        kkt[..., :n + 2, :n + 2] = de
        kkt[..., :n + 2, n + 2:] = -np.swapaxes(e2, -1, -2)
        kkt[..., n + 2:, :n + 2] = e2
        rhs = np.zeros(q_minus.shape[:-1] + (n + 4, n))
        rhs[..., :n + 2, :] = de[..., :, :n]
        sol = np.linalg.solve(kkt, rhs)
        delta_e, delta_f = sol[..., :n + 2, :], sol[..., n + 2:, :]
        return np.einsum("ij,...jk->...ik", self.relabel_matrix, delta_e[..., :n, :]), delta_f, delta_e

    def impact(self, q_minus: np.ndarray, dq_minus: np.ndarray) -> ImpactResult:
        """The rigid plastic impact at (q-, dq-) (one state)."""
        d_dq, d_f, d_e = self.impact_matrices(q_minus)
        dq_minus = np.asarray(dq_minus, dtype=float)
        return ImpactResult(self.relabel(q_minus), d_dq @ dq_minus, d_f @ dq_minus, d_e @ dq_minus)


_MODELS: dict[Robot, PlanarModel] = {}


def model_of(robot: Robot) -> PlanarModel:
    """The robot's model, built once per description (a Robot is frozen and hashable)."""
    if robot not in _MODELS:
        _MODELS[robot] = PlanarModel(robot)
    return _MODELS[robot]
