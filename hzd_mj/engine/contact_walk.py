"""A walk of the gait in any engine (``contact_sim.ContactSim``): the same control law at the same
control rate as MuJoCo's walk, the same rules for the feet, and every footstrike against the
rigid impact map.

This is the engine-agnostic counterpart of ``walker`` (MuJoCo's own walk, with its fleets,
fine logging and multi-rate stepping), written against the one-step interface so that Drake and
DART walk exactly as MuJoCo does through it:

* every ``control_dt`` the law (``hzd.controller.ControlLaw``) is evaluated on the seed state
  of the current stance leg and held (zero-order hold) on the two hip motors through
  ``model.dynamics.MOTOR_FROM_U``;
* the swing foot's contact is off until its leg end has passed the stance foot's and its sphere
  is above the floor (the analytic model ignores the straight-legged mid-stance scuff, as
  ``feet`` does for MuJoCo); the old stance foot is switched off once it has lifted
  ``REBOUND_HEIGHT`` after a footstrike;
* a footstrike begins in the first physics step in which the floor pushes on the enabled swing
  foot; the stance switches there and the law takes the new stance at its next tick;
* the walk falls by ``walker.fall_reason``'s rules (hip too low, torso over, loss of contact,
  time limit).

Each footstrike is compared with the rigid impact of its pre-impact state (the state at the
start of its first contact step; ``impact.impact_details`` with the old stance foot's
velocity), carried through the same control ticks by the pinned model
(``hzd.simulate.propagate_zoh``) to the first physics step at which the new foot has stopped
(speed below ``SETTLE_FRACTION`` of its touchdown speed): the kinetic-energy norm of the difference,
as in ``drop``. The ideal state is given the inputs the engine's walk held (open loop, as
``comparison`` does), so the difference is the contact's, not the law's reaction to it.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from ..hzd.controller import ControlLaw, ControllerParams
from ..hzd.gait import BezierGait
from ..hzd.simulate import propagate_zoh
from ..model import dynamics, impact
from ..model.params import BipedParams
from .contact_sim import ContactSim, canonical_indices, extended_state
from .coordinates import seed_state, start_state
from .walker import REBOUND_HEIGHT, fall_reason

__all__ = ["SETTLE_FRACTION", "ContactWalk", "EngineStrike", "walk_engine"]

SETTLE_FRACTION = 0.01
"""A footstrike is over at the first physics step at which the new stance foot's speed is below
this fraction of its touchdown speed."""


@dataclass(frozen=True)
class EngineStrike:
    """One footstrike of a ``walk_engine`` walk.

    Fields:
      t_contact: [s] the start of the first physics step in contact; new_leg: 0 (a) or 1 (b).
      qpos_pre, qvel_pre: (5,) the state then (MuJoCo's coordinates).
      t_end: [s] the physics step at which the new foot had stopped (the comparison instant).
      velocity_error: the kinetic-energy norm of the state then against the rigid impact
        carried there by the law (relative).
      impulse: (2,) [N s] the floor's impulse on the new foot from contact to ``t_end``.
      max_penetration_m: [m] the new foot's deepest, to ``t_end``.
    """

    t_contact: float
    new_leg: int
    qpos_pre: np.ndarray
    qvel_pre: np.ndarray
    t_end: float
    velocity_error: float
    impulse: np.ndarray
    max_penetration_m: float


@dataclass(frozen=True)
class ContactWalk:
    """A walk of ``walk_engine``: its footstrikes, how it ended, what it cost.

    Fields:
      engine, version: the engine; strikes: the completed footstrikes, in order.
      fell: it ended before ``steps`` footstrikes; reason: why (None if it did not fall).
      sim_time_s: [s] simulated; physics_steps; wall_s: [s] wall time of the walk.
    """

    engine: str
    version: str
    strikes: list[EngineStrike]
    fell: bool
    reason: str | None
    sim_time_s: float
    physics_steps: int
    wall_s: float

    def periods(self) -> np.ndarray:
        """(n - 1,) [s] the times between consecutive footstrikes."""
        return np.diff([s.t_contact for s in self.strikes])


def _tip(qpos, leg: int, params: BipedParams, rho: float) -> tuple[float, float]:
    """Leg ``leg``'s end x [m] and its sphere's bottom height [m]."""
    hx, hz = qpos[0], qpos[1] + params.r
    a = qpos[2] + qpos[3 + leg]
    return hx + params.r * math.sin(a), hz - (params.r - rho) * math.cos(a) - rho


def walk_engine(sim: ContactSim, gait: BezierGait, gains: ControllerParams, params: BipedParams, q0: np.ndarray, dq0: np.ndarray,
                steps: int, *, control_dt: float, period_s: float) -> ContactWalk:
    """Walk ``steps`` footstrikes in ``sim`` from the post-impact seed state (q0, dq0), leg a in
    stance with its sphere resting on the floor at x = 0.

    Args:
      sim: the biped in one engine; gait, gains, params: the gait, PD gains and biped.
      q0: (3,) [rad], dq0: (3,) [rad/s] the start (the zero dynamics' post-impact state).
      steps: footstrikes to walk; control_dt: [s] the law's period (a multiple of the engine's
        timestep); period_s: [s] the analytic period (for the time limit).
    Returns:
      ``ContactWalk``.
    """
    h = sim.timestep
    n_sub = int(round(control_dt / h))
    if n_sub < 1 or abs(n_sub * h - control_dt) > 1e-9 * control_dt:
        raise ValueError(f"control_dt {control_dt:g} s is not a multiple of the engine's timestep {h:g} s")
    idx = canonical_indices(params)
    rho = sim.foot_radius
    law = ControlLaw(gait, gains, params)
    (m00, m01), (m10, m11) = dynamics.MOTOR_FROM_U.tolist()
    qpos, qvel = start_state(np.asarray(q0, dtype=float), np.asarray(dq0, dtype=float), idx, params, rho)
    sim.set_state(np.asarray(qpos, dtype=float), np.asarray(qvel, dtype=float))
    sim.set_foot_enabled(0, True)
    sim.set_foot_enabled(1, False)
    stance, swing_on, old_on = 0, False, False
    t, n_steps, last_strike, last_contact = 0.0, 0, 0.0, 0.0
    strikes: list[EngineStrike] = []
    pending: dict | None = None
    reason: str | None = None
    t0 = time.perf_counter()
    while len(strikes) < steps:
        qpos, qvel = sim.state()
        q, dq = seed_state(qpos, qvel, idx, stance)
        out = law.evaluate(*q, *dq)
        u = (out.u2, out.u3)
        if not (math.isfinite(u[0]) and math.isfinite(u[1])):
            reason = "the control law is not finite at the engine's state"
            break
        tau = np.zeros(2)
        tau[stance], tau[1 - stance] = m00 * u[0] + m01 * u[1], m10 * u[0] + m11 * u[1]
        sim.set_torques(tau)
        if pending is not None:
            pending["ticks"].append(t)
            pending["inputs"].append(u)
        for _ in range(n_sub):
            pre = sim.state() if swing_on else None
            sim.step()
            n_steps += 1
            t += h
            contacts = sim.foot_contacts()
            if contacts[stance, 1] > 0 or (old_on and contacts[1 - stance, 1] > 0):
                last_contact = t
            if pending is not None:  # the footstrike under way: over when the new foot has stopped
                pending["impulse"] += contacts[pending["new"], :2] * h
                pending["pen"] = max(pending["pen"], float(contacts[pending["new"], 2]))
                qpos, qvel = sim.state()
                _, dqe = extended_state(qpos, qvel, params, pending["new"])
                if float(np.linalg.norm(dqe[3:5])) < SETTLE_FRACTION * max(pending["v0"], 1e-9):
                    strikes.append(_strike(pending, t, qpos, qvel, law, params))
                    pending = None
            if swing_on and contacts[1 - stance, 1] > 0 and pre is not None:
                new = 1 - stance
                _, dqe = extended_state(pre[0], pre[1], params, new)
                u0 = dynamics.U_FROM_MOTOR @ np.array([tau[new], tau[stance]])  # the held torques in the new stance's coordinates
                pending = {"t": t - h, "new": new, "pre": pre, "u0": (float(u0[0]), float(u0[1])), "ticks": [], "inputs": [],
                           "v0": float(np.linalg.norm(dqe[3:5])), "impulse": contacts[new, :2] * h, "pen": float(contacts[new, 2])}
                stance, swing_on, old_on = new, False, True
                last_contact = last_strike = t - h
        qpos, qvel = sim.state()
        if old_on and _tip(qpos, 1 - stance, params, rho)[1] > REBOUND_HEIGHT:
            sim.set_foot_enabled(1 - stance, False)
            old_on = False
        if not swing_on and not old_on:
            x_sw, z_sw = _tip(qpos, 1 - stance, params, rho)
            if x_sw > _tip(qpos, stance, params, rho)[0] and z_sw > 0:
                sim.set_foot_enabled(1 - stance, True)
                swing_on = True
        reason = fall_reason(t, qpos, qvel, idx, params.r, 0, t - last_contact, t - last_strike, period_s)
        if reason is not None:
            break
    return ContactWalk(engine=sim.engine, version=sim.version, strikes=strikes, fell=reason is not None, reason=reason, sim_time_s=t,
                       physics_steps=n_steps, wall_s=time.perf_counter() - t0)


def _strike(p: dict, t_end: float, qpos, qvel, law: ControlLaw, params: BipedParams) -> EngineStrike:
    """The footstrike ``p`` (recorded by the walk) against the rigid impact carried to ``t_end``."""
    old, new = 1 - p["new"], p["new"]
    q_minus, dqe_minus = extended_state(p["pre"][0], p["pre"][1], params, old)
    det = impact.impact_details(q_minus, dqe_minus[:3], params, foot_velocity=dqe_minus[3:5])
    ref = propagate_zoh(law, det.q_plus, det.dq_plus, p["t"], t_end, np.asarray(p["ticks"], dtype=float), p["u0"],
                        np.asarray(p["inputs"], dtype=float).reshape(-1, 2))
    _, dqe = extended_state(qpos, qvel, params, new)
    target = np.concatenate([ref.dq[-1], [0.0, 0.0]])
    de = dynamics.extended_mass_matrix(ref.q[-1], params)
    d = dqe - target
    err = float(math.sqrt(max(d @ de @ d, 0.0) / (target @ de @ target)))
    return EngineStrike(t_contact=p["t"], new_leg=new, qpos_pre=np.asarray(p["pre"][0]), qvel_pre=np.asarray(p["pre"][1]), t_end=t_end,
                        velocity_error=err, impulse=np.asarray(p["impulse"]), max_penetration_m=p["pen"])
