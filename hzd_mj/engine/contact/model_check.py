"""The MuJoCo model against the analytic one: mass matrix, bias forces and foot Jacobian in
the seed's extended coordinates (checked in every run, ``mujoco.model_consistency``)."""

from __future__ import annotations

import math

import mujoco
import numpy as np

from ...model import dynamics
from ...model.params import BipedParams
from ..mujoco.coordinates import coordinate_jacobian, mujoco_state
from ..mujoco.mjcf import Indices

__all__ = ["dynamics_consistency", "model_consistency"]


def model_consistency(model: mujoco.MjModel, params: BipedParams, samples: int = 20, seed: int = 0) -> dict:
    """MuJoCo's mass matrix, bias forces and foot Jacobian, mapped to the seed's extended
    coordinates, against the analytic De, Ce dqe + Ge and E2 over random states.

    Returns the max relative errors ``{"mass_matrix", "bias", "foot_jacobian"}`` (each
    max |A - B| / max |B| over the samples) and the number of samples.
    """
    rng = np.random.default_rng(seed)
    idx = Indices.of(model)
    data = mujoco.MjData(model)
    saved = (model.geom_contype.copy(), model.geom_conaffinity.copy())
    model.geom_contype[:] = 0  # bias forces without contacts
    model.geom_conaffinity[:] = 0
    err = {"mass_matrix": 0.0, "bias": 0.0, "foot_jacobian": 0.0}
    m_full = np.zeros((model.nv, model.nv))
    jacp = np.zeros((3, model.nv))
    try:
        for i in range(samples):
            stance = i % 2
            q = np.array([rng.uniform(-0.5, 0.5), rng.uniform(-1.0, 1.0), math.pi + rng.uniform(-0.8, 0.8)])
            dq = rng.normal(size=3)
            foot, vfoot = rng.normal(size=2), rng.normal(size=2)
            data.qpos[:], data.qvel[:] = mujoco_state(q, dq, stance, foot, idx, params, vfoot, model.nq)
            mujoco.mj_forward(model, data)
            mujoco.mj_fullM(model, data, m_full)
            jac, jd = coordinate_jacobian(q, dq, idx, stance, params)
            jinv = np.linalg.inv(jac)
            de_mj = jinv.T @ m_full @ jinv
            h_mj = jinv.T @ data.qfrc_bias - de_mj @ jd
            mujoco.mj_jacSite(model, data, jacp, None, idx.foot_site[1 - stance])
            e_mj = jacp[[0, 2]] @ jinv
            de = dynamics.extended_mass_matrix(q, params)
            he = dynamics.extended_bias(q, dq, params)
            e2 = dynamics.extended_foot_jacobian(q, params, "swing_foot")
            err["mass_matrix"] = max(err["mass_matrix"], float(np.max(np.abs(de_mj - de)) / np.max(np.abs(de))))
            err["bias"] = max(err["bias"], float(np.max(np.abs(h_mj - he)) / np.max(np.abs(he))))
            err["foot_jacobian"] = max(err["foot_jacobian"], float(np.max(np.abs(e_mj - e2)) / np.max(np.abs(e2))))
    finally:
        model.geom_contype[:], model.geom_conaffinity[:] = saved
    err["samples"] = samples
    return err


def dynamics_consistency(dynamics_of, params: BipedParams, samples: int = 20, seed: int = 0) -> dict:
    """Any engine's mass matrix and bias forces against the analytic De and Ce dqe + Ge, over the
    same random states as ``model_consistency``: the check every engine's build passes.

    Args:
      dynamics_of: ``(qpos (5,), qvel (5,)) -> (M (5, 5), bias (5,))`` in MuJoCo's coordinates
        (``ContactSim.dynamics``: root_x, root_z, root_pitch, hip_a, hip_b; bias = C dq + G).
      params: the biped; samples: how many random states; seed: their generator's seed.
    Returns:
      ``{"mass_matrix", "bias"}`` max relative errors (max |A - B| / max |B|) and ``samples``.
    """
    from .contact_sim import canonical_indices

    rng = np.random.default_rng(seed)
    idx = canonical_indices(params)
    err = {"mass_matrix": 0.0, "bias": 0.0}
    for i in range(samples):
        stance = i % 2
        q = np.array([rng.uniform(-0.5, 0.5), rng.uniform(-1.0, 1.0), math.pi + rng.uniform(-0.8, 0.8)])
        dq = rng.normal(size=3)
        foot, vfoot = rng.normal(size=2), rng.normal(size=2)
        qpos, qvel = mujoco_state(q, dq, stance, foot, idx, params, vfoot, 5)
        m_full, bias = dynamics_of(np.asarray(qpos, dtype=float), np.asarray(qvel, dtype=float))
        jac, jd = coordinate_jacobian(q, dq, idx, stance, params)
        jinv = np.linalg.inv(jac)
        de_e = jinv.T @ m_full @ jinv
        h_e = jinv.T @ bias - de_e @ jd
        de = dynamics.extended_mass_matrix(q, params)
        he = dynamics.extended_bias(q, dq, params)
        err["mass_matrix"] = max(err["mass_matrix"], float(np.max(np.abs(de_e - de)) / np.max(np.abs(de))))
        err["bias"] = max(err["bias"], float(np.max(np.abs(h_e - he)) / np.max(np.abs(he))))
    err["samples"] = samples
    return err
