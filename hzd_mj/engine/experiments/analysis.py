"""MuJoCo-specific measurements of a walk a study asks for: what a setting costs to step,
the ground's work in each stance, and the two accelerations that set a rolling foot's
penetration. They read MuJoCo's own quantities (energies, constraint forces), so they live in
the engine layer; ``engine.api`` offers them to the studies."""

from __future__ import annotations

import copy
import time

import mujoco
import numpy as np

from ...model import impact
from ...model.params import BipedParams
from ..mujoco import contact_theory
from ..mujoco.coordinates import seed_state, start_state
from ..mujoco.mjcf import Indices
from ..walk.walker import Start

__all__ = [
    "COST_MIN_STEPS", "COST_REPEATS", "COST_WINDOW_S", "contact_work", "forget_costs", "stance_contact_terms",
    "step_cost",
]

COST_WINDOW_S = 0.02
"""Simulated time [s] over which each setting's bare mj_step cost is timed (at least
COST_MIN_STEPS steps, best of COST_REPEATS: a shared machine's load only ever adds time)."""
COST_MIN_STEPS = 2000
COST_REPEATS = 3
_COSTS: dict[str, float] = {}  # settings -> cost, measured once per process


def step_cost(model, start: Start | None = None, params=None) -> float:
    """Wall seconds of bare mj_step per simulated second on one thread: the best of
    COST_REPEATS timings of COST_WINDOW_S (at least COST_MIN_STEPS steps) from the first start state
    seen with these settings (standing on both feet from qpos = 0 without one), under zero
    torque; measured once per setting in a process. A measure of what the settings cost,
    apart from the batch and the controller (which cost the same for every setting).

    Args:
      model: a compiled model (copied: it is not changed).
      start: the start state (its q, dq (3,) [rad, rad/s]), or None (qpos = 0).
      params: the biped (needed with ``start``).
    Returns:
      The cost [s wall per s simulated].
    """
    key = repr((model.opt.timestep, model.opt.integrator, model.opt.cone, model.geom_solref.tolist(), model.geom_solimp.tolist(),
                model.geom_friction.tolist(), model.geom_size.tolist()))
    if key in _COSTS:
        return _COSTS[key]
    m = copy.copy(model)
    d = mujoco.MjData(m)
    n = max(COST_MIN_STEPS, int(round(COST_WINDOW_S / m.opt.timestep)))
    best = float("inf")
    for _ in range(COST_REPEATS):
        mujoco.mj_resetData(m, d)
        if start is not None:
            idx = Indices.of(m)
            qpos, qvel = start_state(np.asarray(start.q), np.asarray(start.dq), idx, params, float(m.geom_size[idx.foot_geom[0], 0]), m.nq)
            d.qpos[:], d.qvel[:] = qpos, qvel
        t0 = time.perf_counter()
        mujoco.mj_step(m, d, n)
        best = min(best, time.perf_counter() - t0)
    _COSTS[key] = best / (n * m.opt.timestep)
    return _COSTS[key]


def contact_work(model, result, params: BipedParams, q_minus, dq_minus) -> dict:
    """Energy budget of each MuJoCo stance phase, from the end of one footstrike's transient to
    the last tick before the next: the ground's work = change of mechanical energy (MuJoCo's
    own, mj_forward) - motor work. The motor work is exact under zero-order hold: each tick's
    torque times the hip angle travelled until the next tick. A pinned foot does no work, so in
    the analytic model this is zero; ``contact_work_fraction`` compares the median with the
    energy the rigid impact map dissipates per step at the analytic fixed point.

    Args:
      model: the model the walk ran on; result: the walk (its tick log and footstrikes).
      params: the biped; q_minus, dq_minus: (3,) the fixed point's pre-impact seed state [rad, rad/s].
    Returns:
      ``{"contact_work_per_step_J": median ground work per stance [J] (None: no full stance),
      "contact_work_fraction": that / the rigid impact's energy loss (dimensionless)}``.
    """
    idx = Indices.of(model)
    log, t = result.log, result.log["t"]
    data = mujoco.MjData(model)
    hip_q = log["qpos"][:, [idx.qpos[3], idx.qpos[4]]]

    def energy(k):
        data.qpos[:], data.qvel[:] = log["qpos"][k], log["qvel"][k]
        mujoco.mj_forward(model, data)
        return float(data.energy.sum())

    done = [s for s in result.strikes if s.done]
    works = []
    for a, b in zip(done[:-1], done[1:]):
        k0 = int(np.searchsorted(t, a.t_transient_end))
        k1 = int(np.searchsorted(t, b.t_pre)) - 1
        if k1 <= k0:
            continue
        motor = float(np.sum(log["ctrl"][k0:k1] * np.diff(hip_q[k0 : k1 + 1], axis=0)))
        works.append(energy(k1) - energy(k0) - motor)
    loss = impact.impact_details(q_minus, dq_minus, params).energy_loss
    w = float(np.median(works)) if works else None
    return {"contact_work_per_step_J": w, "contact_work_fraction": None if w is None else w / loss}


def stance_contact_terms(model, log, gait, params: BipedParams, rho: float, every: int = 10) -> dict:
    """Medians over mid-stance (phase 0.25-0.75) ticks of the two accelerations that set a
    rolling stance foot's penetration in MuJoCo (contact_theory.pivot_acceleration):
    ``stance_regularization_mps2`` = R f of the stance contact's normal row, which the static
    formula balances against the stiffness, and ``stance_pivot_mps2``, the J'v term MuJoCo
    omits for contacts. Where the second exceeds the first the static formula cannot hold.

    Args:
      model: the model the walk ran on; log: the walk's tick log (``WalkResult.log``).
      gait, params: the gait and the biped; rho: the foot sphere's radius [m].
      every: use every ``every``-th mid-stance tick.
    Returns:
      ``{"stance_regularization_mps2", "stance_pivot_mps2"}`` [m/s^2] (None without a stance contact).
    """
    idx = Indices.of(model)
    data = mujoco.MjData(model)
    q, _ = seed_state(log["qpos"], log["qvel"], idx, log["stance"])
    s = gait.phase(q[:, 0])
    ticks = np.flatnonzero((s >= 0.25) & (s <= 0.75))[::every]
    reg, piv = [], []
    for k in ticks:
        leg = int(log["stance"][k])
        data.qpos[:], data.qvel[:], data.ctrl[:] = log["qpos"][k], log["qvel"][k], log["ctrl"][k]
        mujoco.mj_forward(model, data)
        for i in range(data.ncon):
            c = data.contact[i]
            if idx.foot_geom[leg] in (c.geom1, c.geom2):
                adr = c.efc_address
                reg.append(float(data.efc_R[adr] * data.efc_force[adr]))
                w = log["qvel"][k][idx.dof[2]] + log["qvel"][k][idx.dof[3 + leg]]
                a = log["qpos"][k][idx.qpos[2]] + log["qpos"][k][idx.qpos[3 + leg]]
                piv.append(contact_theory.pivot_acceleration(w, a, params.r, rho))
                break
    return {
        "stance_regularization_mps2": float(np.median(reg)) if reg else None,
        "stance_pivot_mps2": float(np.median(piv)) if piv else None,
    }


def forget_costs() -> None:
    """Measure every setting's step cost again (benchmarks time each run afresh)."""
    _COSTS.clear()
