"""The ladder of control experiments: where the difference between MuJoCo's walk and the HZD
orbit enters, one ingredient at a time, each against the analytic zero dynamics.

1. ``pinned``: a MuJoCo chain pinned to the world at its stance foot (no contact at all,
   ``mjcf.build_pinned_model``), the same control law at the same zero-order hold, one stance
   from the orbit's post-impact state: MuJoCo's integration and the hold alone;
2. ``contact_stance``: one stance of the walking model on its real contact, from the same
   ideal post-impact state with the foot resting on the ground: the foot;
3. ``footstrike``: an isolated footstrike from the orbit, against the rigid impact of the
   same pre-contact state (``budget.footstrike_terms``): the soft impact;
4. ``walk``: the converged walk (``budget.gait_budget``; ``{"available": False, "reason": ...}``
   when the walk has no budget: it has not converged, or bounces or falls off the orbit).

Each rung reports its step (or stance) time against the analytic one, as a relative gap, and
its gain in the zero dynamics' energy E (``budget``).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from ..hzd import zero_dynamics
from ..hzd.controller import ControlLaw, ControllerParams
from ..model import dynamics, kinematics
from . import budget
from .comparison import compare_strike
from .coordinates import seed_state
from .mjcf import PINNED_JOINTS, Indices, build_pinned_model
from .settings import MujocoSettings
from .walker import Start, run_fleet, walk

__all__ = ["contact_stance", "isolated_footstrike", "ladder", "pinned_stance"]


def pinned_stance(zd: zero_dynamics.ZeroDynamics, gains: ControllerParams, settings: MujocoSettings) -> dict:
    """Rung 1: one stance of the pinned MuJoCo chain from the orbit's post-impact state, the
    control law evaluated every control_dt and held, to the instant the swing foot reaches the
    ground (interpolated within the tick)."""
    params, gait = zd.params, zd.gait
    model = build_pinned_model(params, settings)
    data = mujoco.MjData(model)
    qadr = [model.joint(j).qposadr[0] for j in PINNED_JOINTS]
    vadr = [model.joint(j).dofadr[0] for j in PINNED_JOINTS]
    orb = zero_dynamics.orbit_at(zd, np.array([0.0]))
    data.qpos[qadr], data.qvel[vadr] = orb.q[0], orb.dq[0]
    law = ControlLaw(gait, gains, params)
    n_sub = settings.substeps
    prev = None
    while data.time < 3.0 * zd.period_s:
        q, dq = data.qpos[qadr].copy(), data.qvel[vadr].copy()
        foot = kinematics.swing_foot(q, params)
        if prev is not None and foot[0] > 0 and foot[1] <= 0 < prev[2][1]:
            lam = prev[2][1] / (prev[2][1] - foot[1])
            t = prev[0] + lam * (data.time - prev[0])
            qe, dqe = prev[1][0] + lam * (q - prev[1][0]), prev[1][1] + lam * (dq - prev[1][1])
            sigma = dynamics.angular_momentum_about_stance_foot(qe, dqe, params)
            e = float(budget.orbit_energy(zd, qe[0], sigma))
            return {"stance_time_s": t, "stance_time_gap": t / zd.period_s - 1.0, "zeta_gain": e - zd.zeta_plus}
        out = law.evaluate(*q, *dq)
        data.ctrl[:] = out[0], out[1]
        prev = (data.time, (q, dq), foot)
        mujoco.mj_step(model, data, n_sub)
    return {"stance_time_s": math.nan, "stance_time_gap": math.nan, "zeta_gain": math.nan}


def contact_stance(zd: zero_dynamics.ZeroDynamics, gains: ControllerParams, settings: MujocoSettings, model) -> dict:
    """Rung 2: one stance of the walking model on its real contact from the orbit's post-impact
    state, the stance foot resting on the ground, to the next footstrike's first contact."""
    params = zd.params
    orb = zero_dynamics.orbit_at(zd, np.array([0.0]))
    result = walk(model, zd.gait, gains, params, settings, orb.q[0], orb.dq[0], 1, zd.period_s)
    strikes = [s for s in result.strikes if s.done] or result.strikes
    if not strikes:
        return {"stance_time_s": math.nan, "stance_time_gap": math.nan, "zeta_gain": math.nan, "fell": result.fall_reason}
    s = strikes[0]
    idx = Indices.of(model)
    old = 1 - s.new_leg
    q, _ = seed_state(s.qpos_pre, s.qvel_pre, idx, old)
    sigma = budget.contact_point_momentum(s.qpos_pre, s.qvel_pre, idx, params, settings.foot_radius, old)
    e = float(budget.orbit_energy(zd, q[0], sigma))
    return {"stance_time_s": s.t_contact, "stance_time_gap": s.t_contact / zd.period_s - 1.0, "zeta_gain": e - zd.zeta_plus}


def isolated_footstrike(zd: zero_dynamics.ZeroDynamics, gains: ControllerParams, settings: MujocoSettings, model,
                        lead_s: float = 0.1) -> dict:
    """Rung 3: one footstrike from the orbit ``lead_s`` before the impact (the swing foot's
    contact on), scored against the rigid impact of MuJoCo's own pre-contact state."""
    params = zd.params
    s_a = float(zd.phase_at_time(np.array([zd.period_s - lead_s]))[0])
    orb = zero_dynamics.orbit_at(zd, np.array([s_a]))
    start = Start(tuple(orb.q[0]), tuple(orb.dq[0]), 1, swing_enabled=True)
    (result,) = run_fleet([model], [settings], [start], zd.gait, gains, params, zd.period_s, "serial", 1)
    strikes = [s for s in result.strikes if s.done]
    if not strikes:
        return {"fell": result.fall_reason}
    imp = compare_strike(strikes[0], zd.gait, gains, params, settings, Indices.of(model), model.opt.timestep, zd)
    keys = ("velocity_error", "theta_offset_rad", "momentum_ratio", "zeta_gain", "zeta_gain_transient", "zeta_gain_ratio",
            "head_start_s", "impact_duration_s", "peak_penetration_m")
    return {k: imp[k] for k in keys}


def ladder(zd: zero_dynamics.ZeroDynamics, gains: ControllerParams, settings: MujocoSettings, model,
           gait_budget: dict | None) -> dict:
    """All four rungs (the walk's from its budget)."""
    rungs = {
        "pinned": pinned_stance(zd, gains, settings),
        "contact_stance": contact_stance(zd, gains, settings, model),
        "footstrike": isolated_footstrike(zd, gains, settings, model),
    }
    if gait_budget is not None and gait_budget.get("available", True):
        rungs["walk"] = {"period_gap": gait_budget["period_gap_measured"], "period_gap_predicted": gait_budget["period_gap_predicted"],
                         "zeta_gain_per_step": sum(gait_budget["per_step_zeta_gain"].values())}
    elif gait_budget is not None:  # no converged limit cycle (budget.unavailable_reason): the rung says why
        rungs["walk"] = {"available": False, "reason": gait_budget.get("reason")}
    return rungs
