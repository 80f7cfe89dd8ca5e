"""An oracle for the soft footstrike, independent of MuJoCo: the biped's unpinned Lagrangian
model (``model.dynamics.extended_*``, seed eq. 13) with MuJoCo's documented soft-constraint
law on the new stance foot, integrated in continuous time with scipy.

The law (MuJoCo's documentation, computation/index.rst "Parameters" and modeling.rst "solref"):
the contact's constraint force is the unconstrained minimiser ``f = (A + R)^-1 (a_ref - a_u)``
with ``A = J De^-1 J'``, ``R_ii = (1 - d)/d A_ii`` (the exact diagonal here, where MuJoCo uses a
diagonal approximation frozen at qpos0), ``a_u = J qdd_unconstrained`` (MuJoCo leaves out the
``J' v`` term of contacts), and the reference acceleration ``a_ref = -b (J v) - k r`` on the
normal row, ``-b (J v)`` on the tangential one, with ``b = 2 / (d_w timeconst)`` and
``k = d / (d_w^2 timeconst^2 dampratio^2)`` (solimp's impedance ``d = d0 = d_w`` constant). The
contact point is the foot sphere's lowest point; the old stance foot is free from the first
contact on (it lifts at once in the rigid map and, on the validation contact, within a
physics step or two in MuJoCo). The motor torques are given (MuJoCo's own, held between its
ticks), so the oracle and MuJoCo differ only in how the contact is integrated.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

from hzd_mj.model import dynamics, impact, kinematics
from hzd_mj.model.params import BipedParams

BE = np.vstack([dynamics.B, np.zeros((2, 2))])
"""Inputs of the unpinned model: (u_q2, u_q3) on q2 and q3, nothing on the foot."""


def contact_rows(qe: np.ndarray, rho: float) -> tuple[np.ndarray, float]:
    """(J, r): the sphere foot's contact Jacobian rows (normal, tangential) in the unpinned
    coordinates (q1, q2, q3, x_e, y_e), (x_e, y_e) the leg end, and the normal distance r
    (negative: penetration) of the sphere's lowest point."""
    q1 = qe[0]
    jn = np.array([-rho * math.sin(q1), 0.0, 0.0, 0.0, 1.0])
    jt = np.array([rho * (1.0 - math.cos(q1)), 0.0, 0.0, 1.0, 0.0])
    return np.vstack([jn, jt]), qe[4] + rho * (math.cos(q1) - 1.0)


def footstrike(q_pre, dq_pre, params: BipedParams, timeconst: float, dampratio: float, d: float, rho: float,
               u_of_t, t_end: float, foot_height: float = 0.0):
    """Integrate a footstrike from the pre-contact state (q_pre, dq_pre) in the old stance
    leg's seed coordinates, its foot at rest, until ``t_end`` [s]. ``u_of_t(t)`` gives
    (u_q2, u_q3) of the new stance leg. The new foot's sphere starts ``foot_height`` [m] above
    the ground. Returns ``{"t", "qe", "dqe", "penetration"}`` (qe in the new stance leg's
    unpinned coordinates)."""
    q_pre, dq_pre = np.asarray(q_pre, dtype=float), np.asarray(dq_pre, dtype=float)
    tip_old = np.zeros(2)
    swing = kinematics.swing_foot(q_pre, params)  # relative to the old stance foot
    v_swing = kinematics.jacobians(q_pre, params)["swing_foot"] @ dq_pre
    q0 = impact.relabel(q_pre)
    dq0 = impact.R @ dq_pre
    qe0 = np.concatenate([q0, tip_old + swing])
    qe0[4] = foot_height - rho * (math.cos(q0[0]) - 1.0)  # sphere bottom at foot_height
    dqe0 = np.concatenate([dq0, v_swing])
    b = 2.0 / (d * timeconst)
    k = d / (d * d * timeconst**2 * dampratio**2)

    def rhs(t, x):
        qe, dqe = x[:5], x[5:]
        de = dynamics.extended_mass_matrix(qe[:3], params)
        h = dynamics.extended_bias(qe[:3], dqe[:3], params)
        tau = BE @ np.asarray(u_of_t(t), dtype=float) - h
        acc_u = np.linalg.solve(de, tau)
        jac, r = contact_rows(qe, rho)
        if r < 0.0:  # in contact
            a = jac @ np.linalg.solve(de, jac.T)
            reg = np.diag((1.0 - d) / d * np.diag(a))
            v = jac @ dqe
            a_ref = np.array([-b * v[0] - k * r, -b * v[1]])
            f = np.linalg.solve(a + reg, a_ref - jac @ acc_u)
            if f[0] < 0.0:  # a contact only pushes
                f = np.zeros(2)
            acc = acc_u + np.linalg.solve(de, jac.T @ f)
        else:
            acc = acc_u
        return np.concatenate([dqe, acc])

    sol = solve_ivp(rhs, (0.0, t_end), np.concatenate([qe0, dqe0]), method="DOP853", rtol=1e-10, atol=1e-12,
                    max_step=timeconst / 50.0, dense_output=True)
    t = sol.t
    x = sol.y.T
    pen = np.array([-min(contact_rows(xi[:5], rho)[1], 0.0) for xi in x])
    return {"t": t, "qe": x[:, :5], "dqe": x[:, 5:], "penetration": pen, "sol": sol}
