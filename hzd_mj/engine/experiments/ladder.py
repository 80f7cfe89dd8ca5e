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
its gain in the zero dynamics' energy E (``budget``). On another engine (``engine_stepper``)
rungs 2 and 3 are that engine's walks; rung 1 has no contact and stays MuJoCo's pinned chain,
at the walk's timestep.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable, Iterator, Mapping
from typing import Any

import mujoco
import numpy as np

from ...hzd import zero_dynamics
from ...hzd.budget_model import orbit_energy
from ...hzd.controller import ControlLaw, ControllerParams
from ...model import dynamics, kinematics
from . import budget
from .comparison import compare_strike
from ..contact.contact_sim import ContactSim
from ..mujoco.coordinates import seed_state
from ..mujoco.mjcf import PINNED_JOINTS, Indices, build_pinned_model
from ..settings import MujocoSettings
from ..mujoco.steppers import WARNING_NAMES
from ..walk.walker import Start, run_fleet, walk

__all__ = [
    "PINNED_MAX_PERIODS", "captured_warnings", "contact_stance", "isolated_footstrike", "ladder", "pinned_stance", "step_failure",
]

PINNED_MAX_PERIODS = 3.0
"""The pinned stance gives up after this many analytic periods without a footstrike."""


def pinned_stance(zd: zero_dynamics.ZeroDynamics, gains: ControllerParams, settings: MujocoSettings) -> dict:
    """Rung 1: one stance of the pinned MuJoCo chain from the orbit's post-impact state, the
    control law evaluated every control_dt and held, to the instant the swing foot reaches the
    ground (interpolated within the tick).

    At most ``PINNED_MAX_PERIODS`` analytic periods are simulated, counted in control ticks
    (not in ``data.time``, which MuJoCo's automatic reset on an unstable state sets back to 0).
    A MuJoCo warning (e.g. ``mjWARN_BADQACC``: the reset) or time going backwards ends the rung
    with NaNs and a ``reason``; MuJoCo's message goes into the reason, not to MUJOCO_LOG.TXT."""
    params, gait = zd.params, zd.gait
    model = build_pinned_model(params, settings)
    data = mujoco.MjData(model)
    qadr = [model.joint(j).qposadr[0] for j in PINNED_JOINTS]
    vadr = [model.joint(j).dofadr[0] for j in PINNED_JOINTS]
    orb = zero_dynamics.orbit_at(zd, np.array([0.0]))
    data.qpos[qadr], data.qvel[vadr] = orb.q[0], orb.dq[0]
    law = ControlLaw(gait, gains, params)
    n_sub = settings.substeps
    t_end = PINNED_MAX_PERIODS * zd.period_s
    max_ticks = math.ceil(t_end / settings.control_dt) + 1  # the loop's bound, whatever data.time does
    prev = None
    with captured_warnings() as messages:
        for _ in range(max_ticks):
            if data.time >= t_end:
                break
            q, dq = data.qpos[qadr].copy(), data.qvel[vadr].copy()
            foot = kinematics.swing_foot(q, params)
            if prev is not None and foot[0] > 0 and foot[1] <= 0 < prev[2][1]:
                lam = prev[2][1] / (prev[2][1] - foot[1])
                t = prev[0] + lam * (data.time - prev[0])
                qe, dqe = prev[1][0] + lam * (q - prev[1][0]), prev[1][1] + lam * (dq - prev[1][1])
                sigma = dynamics.angular_momentum_about_stance_foot(qe, dqe, params)
                e = float(orbit_energy(zd, qe[0], sigma))
                return {"stance_time_s": t, "stance_time_gap": t / zd.period_s - 1.0, "zeta_gain": e - zd.zeta_plus}
            out = law.evaluate(*q, *dq)
            data.ctrl[:] = out.u2, out.u3
            t_before = data.time
            prev = (t_before, (q, dq), foot)
            mujoco.mj_step(model, data, n_sub)
            reason = step_failure(data, t_before, messages)
            if reason is not None:
                return {"stance_time_s": math.nan, "stance_time_gap": math.nan, "zeta_gain": math.nan, "reason": reason}
    return {"stance_time_s": math.nan, "stance_time_gap": math.nan, "zeta_gain": math.nan,
            "reason": f"no footstrike within {PINNED_MAX_PERIODS:g} analytic periods"}


@contextlib.contextmanager
def captured_warnings() -> Iterator[list[str]]:
    """MuJoCo's warning messages collected into the yielded list meanwhile, instead of going to
    stderr and MUJOCO_LOG.TXT in the current directory (MuJoCo's default handler)."""
    messages: list[str] = []
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(messages.append)
    try:
        yield messages
    finally:
        mujoco.set_mju_user_warning(previous)


def step_failure(data: mujoco.MjData, t_before: float, messages: list[str]) -> str | None:
    """Why the simulation in ``data`` failed during the last step (a MuJoCo warning, such as
    the automatic reset of mjWARN_BADQACC, or time not advancing), or None."""
    counts = data.warning.number
    if counts.any():
        names = ", ".join(f"{name} x{int(c)}" for name, c in zip(WARNING_NAMES, counts.tolist()) if c)
        detail = f" ({messages[0].strip()})" if messages else ""
        return f"MuJoCo instability warning: {names}{detail}"
    if not data.time > t_before:
        return f"MuJoCo time went from {t_before:g} s to {data.time:g} s (the simulation was reset)"
    return None


def contact_stance(zd: zero_dynamics.ZeroDynamics, gains: ControllerParams, settings: MujocoSettings, model,
                   engine: Callable[[], ContactSim] | None = None) -> dict:
    """Rung 2: one stance of the walking model on its real contact from the orbit's post-impact
    state, the stance foot resting on the ground, to the next footstrike's first contact
    (``engine()``: a fresh engine whose physics walks it, ``model`` its bookkeeping)."""
    params = zd.params
    orb = zero_dynamics.orbit_at(zd, np.array([0.0]))
    result = walk(model, zd.gait, gains, params, settings, orb.q[0], orb.dq[0], 1, zd.period_s,
                  engine=None if engine is None else engine())
    strikes = [s for s in result.strikes if s.done] or result.strikes
    if not strikes:
        return {"stance_time_s": math.nan, "stance_time_gap": math.nan, "zeta_gain": math.nan, "fell": result.fall_reason}
    s = strikes[0]
    idx = Indices.of(model)
    old = 1 - s.new_leg
    q, _ = seed_state(s.qpos_pre, s.qvel_pre, idx, old)
    sigma = budget.contact_point_momentum(s.qpos_pre, s.qvel_pre, idx, params, settings.foot_radius, old)
    e = float(orbit_energy(zd, q[0], sigma))
    return {"stance_time_s": s.t_contact, "stance_time_gap": s.t_contact / zd.period_s - 1.0, "zeta_gain": e - zd.zeta_plus}


def isolated_footstrike(zd: zero_dynamics.ZeroDynamics, gains: ControllerParams, settings: MujocoSettings, model,
                        lead_s: float = 0.1, engine: Callable[[], ContactSim] | None = None) -> dict:
    """Rung 3: one footstrike from the orbit ``lead_s`` before the impact (the swing foot's
    contact on), scored against the rigid impact of the walk's own pre-contact state
    (``engine()``: a fresh engine whose physics walks it)."""
    params = zd.params
    s_a = float(zd.phase_at_time(np.array([zd.period_s - lead_s]))[0])
    orb = zero_dynamics.orbit_at(zd, np.array([s_a]))
    start = Start(tuple(orb.q[0]), tuple(orb.dq[0]), 1, swing_enabled=True)
    (result,) = run_fleet([model], [settings], [start], zd.gait, gains, params, zd.period_s, "serial", 1,
                          engines=None if engine is None else [engine()])
    strikes = [s for s in result.strikes if s.done]
    if not strikes:
        return {"fell": result.fall_reason}
    imp = compare_strike(strikes[0], zd.gait, gains, params, settings, Indices.of(model), settings.timestep, zd).as_dict()
    keys = ("velocity_error", "theta_offset_rad", "momentum_ratio", "zeta_gain", "zeta_gain_transient", "zeta_gain_ratio",
            "head_start_s", "impact_duration_s", "peak_penetration_m")
    return {k: imp[k] for k in keys}


def ladder(zd: zero_dynamics.ZeroDynamics, gains: ControllerParams, settings: MujocoSettings, model: mujoco.MjModel,
           gait_budget: Mapping[str, Any] | None, engine: Callable[[], ContactSim] | None = None) -> dict[str, dict]:
    """All four rungs; the walk's from its budget as metrics.json holds it (``GaitBudget.as_dict()``
    or a ``BudgetUnavailable``'s; None: no walk rung): its measured and predicted period gaps
    (fractions) and its summed per-step E gain [kg^2 m^4/s^2]. ``engine``: makes a fresh
    engine for each contact rung (None: MuJoCo); the pinned chain has no contact and is
    MuJoCo's either way."""
    rungs = {
        "pinned": pinned_stance(zd, gains, settings),
        "contact_stance": contact_stance(zd, gains, settings, model, engine=engine),
        "footstrike": isolated_footstrike(zd, gains, settings, model, engine=engine),
    }
    if gait_budget is not None and gait_budget.get("available", True):
        rungs["walk"] = {"period_gap": gait_budget["period_gap_measured"], "period_gap_predicted": gait_budget["period_gap_predicted"],
                         "zeta_gain_per_step": sum(gait_budget["per_step_zeta_gain"].values())}
    elif gait_budget is not None:  # no converged limit cycle (hzd.budget_model.unavailable_reason): the rung says why
        rungs["walk"] = {"available": False, "reason": gait_budget.get("reason")}
    return rungs
