"""MuJoCo's generalized coordinates and the seed's, both ways, and the feet's kinematics.

MuJoCo's coordinates are ``p = (root_x, root_z, root_pitch, hip_a, hip_b)``. The hip is at
``hip_offset + (root_x, root_z)``. root_pitch is the torso angle from upright, and hip_* is
each leg's angle relative to the torso; every hinge turns about -y, so angles are
anticlockwise as seen by the camera. With leg ``k`` in stance, the seed coordinates are

    q1 = pitch + hip_k,  q2 = hip_other - hip_k,  q3 = pi - hip_k

and the stance foot (leg end, at distance r) is at ``hip + r (sin q1, -cos q1)``. Pure
functions of arrays and the model's ``Indices``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from ...model import dynamics
from ...model.params import BipedParams
from .mjcf import Indices

__all__ = [
    "coordinate_jacobian", "foot_kinematics", "mujoco_state", "seed_state", "seed_tuple", "start_state", "stopped_state",
    "tip_state",
]


def seed_state(qpos: np.ndarray, qvel: np.ndarray, idx: Indices, stance) -> tuple[np.ndarray, np.ndarray]:
    """Seed coordinates (q, dq) of MuJoCo's state with leg ``stance`` (0 = a, 1 = b) in stance.

    Broadcasts: qpos, qvel of shape (..., nq) with stance a scalar or of shape (...).
    """
    qpos, qvel = np.asarray(qpos), np.asarray(qvel)
    b = np.asarray(stance) == 1
    pitch, dpitch = qpos[..., idx.qpos[2]], qvel[..., idx.dof[2]]
    ha, hb = qpos[..., idx.qpos[3]], qpos[..., idx.qpos[4]]
    dha, dhb = qvel[..., idx.dof[3]], qvel[..., idx.dof[4]]
    hs, hw = np.where(b, hb, ha), np.where(b, ha, hb)
    dhs, dhw = np.where(b, dhb, dha), np.where(b, dha, dhb)
    q = np.stack([pitch + hs, hw - hs, math.pi - hs], axis=-1)
    dq = np.stack([dpitch + dhs, dhw - dhs, -dhs], axis=-1)
    return q, dq


def stopped_state(qpos: np.ndarray, qvel: np.ndarray, idx: Indices, params: BipedParams, stance: int) -> tuple[np.ndarray, np.ndarray]:
    """The pinned model's state (q, dq) for MuJoCo's state with leg ``stance`` in stance: the
    stance foot's velocity (its creep, its rise out of the ground) removed by an impulse at the
    foot, as if the foot were stopped dead.

    ``seed_state`` keeps the joint rates and drops the foot's velocity, which changes the
    angular momentum about the foot: a foot creeping at 1 mm/s under a 35 kg robot is about
    0.03 kg m^2/s of it, an E error of about 1 (docs/validation.md, section 1). An impulse
    at the foot does no work on the angles' generalized momenta, so this state keeps
    ``De(q) dqe`` in the three angle rows: dq = dq_seed + D(q)^-1 W(q)^T v_foot. In particular
    sigma about the leg's end is MuJoCo's exactly. For a foot at rest it is ``seed_state``.
    """
    q, dq = seed_state(qpos, qvel, idx, stance)
    _, v_foot = tip_state(qpos, qvel, idx, params, stance)
    de = dynamics.extended_mass_matrix(q, params)
    return q, dq + np.linalg.solve(de[:3, :3], de[:3, 3:] @ np.asarray(v_foot))


def mujoco_state(
    q: np.ndarray,
    dq: np.ndarray,
    stance: int,
    foot: np.ndarray,
    idx: Indices,
    params: BipedParams,
    foot_velocity=(0.0, 0.0),
    nq: int = 5,
) -> tuple[np.ndarray, np.ndarray]:
    """MuJoCo (qpos, qvel), each (nq,) [m, rad] and [m/s, rad/s], of seed state (q, dq) (3,)
    [rad, rad/s] with leg ``stance`` (0: a, 1: b) in stance, its leg end at world ``foot``
    (x, z) [m] moving at ``foot_velocity`` (vx, vz) [m/s]."""
    r = params.r
    hs, dhs = math.pi - q[2], -dq[2]
    pitch, dpitch = q[0] - hs, dq[0] - dhs
    hw, dhw = q[1] + hs, dq[1] + dhs
    hip = np.array([foot[0] - r * math.sin(q[0]), foot[1] + r * math.cos(q[0])])
    vhip = np.array(foot_velocity) + r * np.array([-math.cos(q[0]), -math.sin(q[0])]) * dq[0]
    qpos, qvel = np.zeros(nq), np.zeros(nq)
    qpos[idx.qpos[0]], qpos[idx.qpos[1]] = hip[0] - idx.hip_offset[0], hip[1] - idx.hip_offset[1]
    qpos[idx.qpos[2]], qpos[idx.qpos[3 + stance]], qpos[idx.qpos[4 - stance]] = pitch, hs, hw
    qvel[idx.dof[0]], qvel[idx.dof[1]] = vhip
    qvel[idx.dof[2]], qvel[idx.dof[3 + stance]], qvel[idx.dof[4 - stance]] = dpitch, dhs, dhw
    return qpos, qvel


def start_state(q, dq, idx: Indices, params: BipedParams, rho: float, nq: int = 5):
    """MuJoCo (qpos, qvel) of seed state (q, dq), leg a in stance, its sphere resting on the
    ground at x = 0 (sphere bottom = tip_z + rho cos q1 - rho = 0)."""
    tip_z = rho * (1.0 - math.cos(q[0]))
    return mujoco_state(q, dq, 0, np.array([0.0, tip_z]), idx, params, (0.0, 0.0), nq)


def tip_state(qpos, qvel, idx: Indices, params: BipedParams, leg: int) -> tuple[tuple[float, float], tuple[float, float]]:
    """World (x, z) [m] and velocity (vx, vz) [m/s] of leg ``leg``'s end (distance r from the
    hip): where ``mujoco_state`` puts the stance foot, and how fast it creeps or sinks."""
    hx, hz = qpos[idx.qpos[0]] + idx.hip_offset[0], qpos[idx.qpos[1]] + idx.hip_offset[1]
    a = qpos[idx.qpos[2]] + qpos[idx.qpos[3 + leg]]
    da = qvel[idx.dof[2]] + qvel[idx.dof[3 + leg]]
    pos = (float(hx + params.r * math.sin(a)), float(hz - params.r * math.cos(a)))
    vel = (float(qvel[idx.dof[0]] + params.r * math.cos(a) * da), float(qvel[idx.dof[1]] + params.r * math.sin(a) * da))
    return pos, vel


def coordinate_jacobian(q: np.ndarray, dq: np.ndarray, idx: Indices, stance: int, params: BipedParams):
    """``J = d qe / d p`` (5, 5) and ``dJ/dt dp`` (5,): analytic extended coordinates
    ``qe = (q1, q2, q3, x_e, y_e)`` from MuJoCo's p (columns in MuJoCo's dof order)."""
    r = params.r
    c1, s1 = math.cos(q[0]), math.sin(q[0])
    x, z, pitch, hs, hw = idx.dof[0], idx.dof[1], idx.dof[2], idx.dof[3 + stance], idx.dof[4 - stance]
    jac = np.zeros((5, 5))
    jac[0, [pitch, hs]] = 1.0
    jac[1, hw], jac[1, hs] = 1.0, -1.0
    jac[2, hs] = -1.0
    jac[3, x], jac[3, pitch], jac[3, hs] = 1.0, r * c1, r * c1  # x_e = x_hip + r sin q1
    jac[4, z], jac[4, pitch], jac[4, hs] = 1.0, r * s1, r * s1  # y_e = z_hip - r cos q1
    jd = np.array([0.0, 0.0, 0.0, -r * s1 * dq[0] ** 2, r * c1 * dq[0] ** 2])
    return jac, jd



def foot_kinematics(qpos, qvel, idx: Indices, params: BipedParams, rho: float):
    """Per leg: sphere-bottom height [m], leg-end x [m], and the contact point's material
    velocity (vx, vz) [m/s] (sphere of radius rho centred r - rho from the hip).

    Works on one state (floats) or on arrays of states (qpos, qvel of shape (n, nq)).
    """
    r = params.r
    cos: Callable[[Any], Any]  # math's on floats, numpy's on arrays
    sin: Callable[[Any], Any]
    if isinstance(qpos, list):  # one state as lists of floats (the walk loop's fast path)
        cos, sin = math.cos, math.sin
        p = [qpos[i] for i in idx.qpos]
        v = [qvel[i] for i in idx.dof]
    elif isinstance(qpos, tuple) or np.ndim(qpos) == 1:  # one state: Python floats
        cos, sin = math.cos, math.sin
        p = [float(qpos[i]) for i in idx.qpos]
        v = [float(qvel[i]) for i in idx.dof]
    else:
        cos, sin = np.cos, np.sin
        p = [qpos[..., i] for i in idx.qpos]
        v = [qvel[..., i] for i in idx.dof]
    hx, hz = p[0] + idx.hip_offset[0], p[1] + idx.hip_offset[1]
    vx, vz = v[0], v[1]
    out = []
    for leg in (0, 1):
        a = p[2] + p[3 + leg]
        da = v[2] + v[3 + leg]
        sa, ca = sin(a), cos(a)
        bottom = hz - (r - rho) * ca - rho
        tip_x = hx + r * sa
        cvx = vx + (r - rho) * ca * da + rho * da
        cvz = vz + (r - rho) * sa * da
        out.append((bottom, tip_x, cvx, cvz))
    return out


def seed_tuple(qpos, qvel, idx: Indices, stance: int) -> tuple:
    """``seed_state`` of one state given as lists of floats, as a flat (q1, q2, q3, dq1, dq2,
    dq3) tuple of floats: the control law's fast path (bit-identical to ``seed_state``)."""
    ip, jp = idx.qpos, idx.dof
    hs, hw, dhs, dhw = qpos[ip[3 + stance]], qpos[ip[4 - stance]], qvel[jp[3 + stance]], qvel[jp[4 - stance]]
    return qpos[ip[2]] + hs, hw - hs, math.pi - hs, qvel[jp[2]] + dhs, dhw - dhs, -dhs
