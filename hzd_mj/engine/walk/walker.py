"""The MuJoCo walk: the biped with real ground contact, walked by the same controller, one
simulation or a fleet of them at once. This is the walk's one implementation.

The control law is ``hzd.controller.ControlLaw``, the same object the analytic simulation
integrates. It is evaluated every ``control_dt`` on the seed state of the current stance leg
(``coordinates``), and its output goes to the two hip motors through
``model.dynamics.MOTOR_FROM_U``. A fleet is a list of simulations, each with its own compiled
model (any contact or integration setting), start state and optional push on the torso. All
of them advance together, one control tick per round (``_drive``):

1. each simulation's state is checked (``Sim.bookkeeping``: contacts, grazes, falls) and it
   is put in fine mode when a footstrike is under way or the swing foot is coming down;
2. the control law runs for each (``ControlLaw.evaluate``), or above ``SCALAR_LAW_MAX`` for all
   at once (``evaluate_many``, elementwise, so each entry is the scalar law's value);
3. cruising simulations step one physics step (so that the contact forces logged for the
   tick, from the ``grf_*`` contact sensors, belong to the tick's state), then the rest of
   the tick in one call;
4. fine-mode simulations step one physics step per call, every step logged for the
   footstrike comparison, and may start a footstrike at any of them.

Fine mode runs from when the swing foot comes within ``APPROACH_HEIGHT`` of the ground (or
``LOOKAHEAD_S`` of reaching it) until the footstrike's transient is over and the old stance
foot has left the ground. With multi-rate stepping (``MujocoSettings.coarse_timestep``) the
physics timestep is the fine one (``timestep``) in fine mode and the coarse one while
cruising: the footstrike, its transient and the head start the gait budget measures at its end
are stepped exactly as with a fixed step, the stance between footstrikes with fewer, longer
steps (``Sim.rate``). Stance switches when the enabled swing foot's sphere is below the
ground: the condition under which MuJoCo generates the contact (tests/test_fleet.py checks it
against mjData.contact). There is no mjData.contact in a batch, so contact is decided
geometrically before the step. The swing foot's contact is off (``Feet``) until it has
passed the stance foot and is above the ground: the analytic model ignores the straight-legged
mid-stance scuff, and each dip of the disabled foot below the ground is counted as a graze.

``executor="serial"`` runs the same fleet one simulation at a time with one ``MjData`` each
(``steppers``): bit-identical to the batch (tested). ``executor="warp"`` runs it as the worlds
of one MuJoCo Warp model (``warp_stepper``; float32, so within the tolerances of
tests/test_warp.py). Each result is a ``WalkResult``, which ``comparison.compare`` scores.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

import mujoco
import numpy as np

from ...hzd.controller import ControlLaw, ControllerParams, LawOutput
from ...hzd.gait import BezierGait
from ...hzd.simulate import HIP_MIN_HEIGHT_FRACTION, TORSO_TILT_MAX
from ...model import dynamics
from ...model.params import BipedParams
from . import footstrike
from ..contact.contact_sim import ContactSim
from ..mujoco.coordinates import foot_kinematics, mujoco_state, seed_tuple, start_state
from .engine_stepper import EngineStepper
from .feet import Feet
from .footstrike import TRANSIENT_MAX_TIMECONSTS, FootStrike, Recorder
from ..mujoco.mjcf import Indices
from ..settings import MujocoSettings
from ..mujoco.steppers import WARNING_NAMES, layout, open_stepper
from ..mujoco.warp_stepper import settings_problem as warp_settings_problem

__all__ = [
    "APPROACH_HEIGHT", "EXECUTORS", "FLIGHT_MAX_S", "LOOKAHEAD_S", "OLD_FOOT_TIMEOUT_S",
    "REBOUND_HEIGHT", "SCALAR_LAW_MAX", "STEP_TIME_FACTOR", "TICK_KEYS", "coming_down", "fall_reason",
    "ground_forces", "max_ticks", "rate", "record_tick", "run_fleet", "Sim", "Start", "state3", "TickRow", "tick_snapshot",
    "transient_cap", "walk", "WalkResult",
]

APPROACH_HEIGHT = 5e-4
"""Swing-foot sphere height [m] below which every physics step is logged (fine mode)."""
LOOKAHEAD_S = 0.003
"""... or when the swing foot would reach the ground within this time at its descent speed [s]
(three control periods, so the last state before contact is always in the fine log)."""
REBOUND_HEIGHT = 1e-4
"""A stance foot whose sphere rises more than this [m] above the ground has rebounded (the
micrometre flicker of a resting soft contact is not a rebound)."""
OLD_FOOT_TIMEOUT_S = 0.05
"""The old stance foot must leave the ground within this time after the strike [s]."""
FLIGHT_MAX_S = 0.05
"""No foot in contact for this long [s] is a fall (loss of contact)."""
STEP_TIME_FACTOR = 3.0
"""A step longer than this many analytic periods is a fall (time limit)."""
EXECUTORS = ("batch", "serial", "warp")  # steppers.open_stepper
SCALAR_LAW_MAX = 24  # the control law on floats per simulation up to this many (numpy: 86 us for 8 states, floats 29)


class TickRow(NamedTuple):
    """One row of the tick log (one per control update); ``WalkResult.log`` holds each field as
    an array over the ticks, under the field's name (``TICK_KEYS``). Legs a and b, not stance
    and swing. ``tick_snapshot`` fills all but the forces, which ``record_tick`` adds once the
    tick's first physics step has been taken.

    Fields:
        t: simulation time of the tick [s].
        qpos, qvel: MuJoCo's qpos (nq,) [m, rad] and qvel (nv,) [m/s, rad/s], lists of floats.
        ctrl: the two hip motors' torques (leg a, leg b) [N m] applied from this tick.
        stance: the stance leg (0: a, 1: b).
        y: the law's outputs (y2, y3) [rad]; dy: their rates (dy2, dy3) [rad/s].
        force_a, force_b: each foot's ground force (x, z) [N] after the tick's first physics
            step, from its ``grf_*`` contact sensor ((0, 0) without contact); None in a snapshot.
        pen_a, pen_b: each foot sphere's penetration depth into the ground [m] at the tick (0
            without contact).
        contact_a, contact_b: each foot touches the ground (its contact is enabled and its
            sphere is below the ground).
    """

    t: float
    qpos: list
    qvel: list
    ctrl: tuple[float, float]
    stance: int
    y: tuple[float, float]
    dy: tuple[float, float]
    force_a: tuple[float, float] | None
    force_b: tuple[float, float] | None
    pen_a: float
    pen_b: float
    contact_a: bool
    contact_b: bool


TICK_KEYS = TickRow._fields
"""The tick log's arrays (one row per control update): ``TickRow``'s fields in order."""


@dataclass(frozen=True)
class Start:
    """How one simulation starts: seed state (q, dq) [rad, rad/s] with leg a in stance and
    its foot resting on the ground at x = 0, the footstrikes to walk, and an optional push:
    ``(t_start [s], duration [s], force_x [N])`` on the torso's point mass."""

    q: tuple[float, float, float]
    dq: tuple[float, float, float]
    steps: int
    push: tuple[float, float, float] | None = None
    swing_enabled: bool = False  # start with the swing foot's contact on (an isolated footstrike)
    foot: tuple[float, float] | None = None  # the stance leg end's height [m] and velocity (vx, vz) [m/s]...
    foot_velocity: tuple[float, float] = (0.0, 0.0)  # ...instead of resting on the ground (a walk's own section)
    tick_log: bool = True  # keep the tick log (False: footstrikes only, for walks scored by their periods alone)


def state3(v) -> tuple[float, float, float]:
    """A seed vector (3,) (q [rad] or dq [rad/s]) as three Python floats, as ``Start`` holds it."""
    a, b, c = (float(x) for x in v)
    return a, b, c


@dataclass
class WalkResult:
    """A MuJoCo walk: tick log (every control update), footstrikes and how it ended."""

    log: dict[str, np.ndarray]  # the tick log: one array per TICK_KEYS field, a row per tick (TickRow's units); empty if not kept
    strikes: list[FootStrike]  # every footstrike begun, in order (``done`` once its transient is over and the old foot released)
    fell: bool  # the walk ended before its footstrikes (fall_reason says why)
    fall_reason: str | None  # "step k: why", None if it walked them all
    grazes: list[dict]  # each: step, t_start [s], depth_m [m] (the disabled swing foot below the ground)
    warnings: dict[str, int]  # MuJoCo's warnings that occurred, by name, with their counts
    wall_time_s: float  # [s] its share of the fleet's wall time (by physics steps)
    simulated_s: float  # [s] simulated time
    physics_steps: int  # physics steps taken

    @property
    def steps_completed(self) -> int:
        """The footstrikes walked to their end (transient over, old foot released)."""
        return sum(1 for s in self.strikes if s.done)


def fall_reason(t: float, qpos, qvel, idx: Indices, r: float, warnings: int, since_contact: float, since_step: float,
                period_s: float) -> str | None:
    """Why the walk is over at this state (a fall), or None: qpos, qvel MuJoCo's [m, rad],
    [m/s, rad/s]; ``r`` the leg length [m]; ``warnings`` MuJoCo's warning count;
    ``since_contact``, ``since_step`` the time [s] without a foot on the ground and since the
    last footstrike; ``period_s`` the analytic period [s]."""
    hip_z = qpos[idx.qpos[1]] + idx.hip_offset[1]
    pitch = qpos[idx.qpos[2]]
    if not (math.isfinite(hip_z) and math.isfinite(pitch) and math.isfinite(qvel[idx.dof[2]])):
        return "MuJoCo state is not finite"
    if warnings:
        return "MuJoCo instability warning"
    if hip_z < HIP_MIN_HEIGHT_FRACTION * r:  # the analytic walk's fall criteria, one home
        return "hip too low"
    if abs(pitch) > TORSO_TILT_MAX:
        return "torso fell over"
    if since_contact > FLIGHT_MAX_S:
        return "loss of contact (no foot on the ground)"
    if since_step > STEP_TIME_FACTOR * period_s:
        return f"time limit: no footstrike within {STEP_TIME_FACTOR:g} analytic periods"
    return None


def coming_down(fk, swing: int, enabled: bool, lookahead: float = LOOKAHEAD_S) -> bool:
    """The enabled swing foot is coming down onto the ground (within ``lookahead`` seconds at its
    descent speed): log every physics step. A foot that is rising (just enabled after
    mid-stance, micrometres above the floor) is not."""
    height, descent = fk[swing][0], -fk[swing][3]
    return enabled and descent > 0.0 and height < max(APPROACH_HEIGHT, lookahead * descent)


def transient_cap(settings: MujocoSettings, timestep: float) -> float:
    """Latest end of a footstrike transient after first contact [s]: TRANSIENT_MAX_TIMECONSTS
    solref time constants (2 / damping for the direct form), at least 20 timesteps."""
    tau_c = settings.solref[0] if settings.solref[0] > 0 else 2.0 / max(-settings.solref[1], 1e-9)
    return max(TRANSIENT_MAX_TIMECONSTS * tau_c, 20 * timestep)


def ground_forces(sensordata, adrs) -> tuple:
    """Each foot's ground force (x, z) [N] from its contact sensor at ``adrs`` (0 without contact)."""
    a, b = adrs
    return ((float(sensordata[a + 1]), float(sensordata[a + 3])) if sensordata[a] > 0 else (0.0, 0.0),
            (float(sensordata[b + 1]), float(sensordata[b + 3])) if sensordata[b] > 0 else (0.0, 0.0))


class Sim:
    """One simulation's walk: its feet, stance, footstrikes and logs, and its per-state logic."""

    def __init__(self, i, model, settings: MujocoSettings, start: Start, params: BipedParams, period_s: float):
        self.i, self.model, self.settings, self.start = i, model, settings, start
        self.idx = Indices.of(model)
        self.params, self.period_s, self.rho, self.n_sub = params, period_s, settings.foot_radius, settings.substeps
        if abs(model.opt.timestep - settings.timestep) > 1e-12 * settings.timestep:  # one truth: the settings
            raise ValueError(f"walk: simulation {i}'s model steps at {model.opt.timestep:g} s, its settings at {settings.timestep:g} s;"
                             " build the model from the settings it walks with")
        self.h_fine = self.h_now = settings.timestep
        self.h_coarse = settings.coarse_timestep or self.h_fine
        self.n_sub_coarse = settings.coarse_substeps
        multirate = settings.coarse_timestep is not None
        self.lookahead = max(LOOKAHEAD_S, settings.fine_before_s) if multirate else LOOKAHEAD_S
        self.fine_after = settings.fine_after_s if multirate else 0.0
        self.fine_until = -math.inf  # multi-rate: fine steps until then after a footstrike
        self.transient_max = transient_cap(settings, settings.timestep)
        self.torso = model.body("torso").id
        self.sens = [model.sensor(f"grf_{leg}").adr[0] for leg in "ab"]
        self.feet = Feet(model, self.idx, start.swing_enabled)
        self.stance, self.swing = 0, 1
        self.releasing: int | None = None  # the old stance leg until its foot is released after a footstrike
        self.strikes: list[FootStrike] = []
        self.strike: FootStrike | None = None
        self.ticks: list[TickRow] = []  # tick log rows, arrays at the end
        self.fine_rows: dict[int, list[dict]] = {}  # strike index -> fine samples
        self.k_phys, self.last_contact_t, self.step_start_t = 0, 0.0, 0.0
        self.fell, self.finished = False, False
        self.reason: str | None = None  # why the walk fell ("step k: why")
        self.prev_fine: dict | None = None  # the last fine sample
        self.stance_contact_seen = True  # stance contact since the strike
        self.ctrl: tuple[float, float] = (0.0, 0.0)  # the motors' torques (legs a, b) [N m]
        self.fk: list[tuple[Any, Any, Any, Any]] = []  # foot_kinematics at the current state (empty before the first)
        self.out: LawOutput | None = None  # the control law at this tick
        self.tick: tuple[float, list, list] = (-math.inf, [], [])  # this tick's (t, qpos, qvel); t = -inf before the first
        self.current: dict = {}  # this tick's fine sample (empty before the first)
        self.snap: TickRow | None = None  # this tick's log row, without its contact forces yet
        self.on_strike: Callable[[int, int], None] | None = None  # called with (footstrikes done, footstrikes asked) after each one

    def holding(self) -> bool:
        """``hold_torque_through_footstrike``: a footstrike is under way and its transient has not
        ended, so the control law's output is not applied."""
        return self.settings.hold_torque_through_footstrike and self.strike is not None and self.strike.t_transient_end is None

    def contact(self, leg: int) -> bool:
        """Leg ``leg``'s foot touches the ground at the current state (``Feet.touching``)."""
        return self.feet.touching(self.fk, leg)

    def bookkeeping(self, t: float, qpos, qvel, warning_count: int) -> bool:
        """The walk's per-state checks; False when the walk is over (fall or all steps done)."""
        fk = self.fk = foot_kinematics(qpos, qvel, self.idx, self.params, self.rho)  # floats: qpos, qvel are lists
        stance, swing = self.stance, self.swing
        c_stance = self.contact(stance)
        if c_stance or self.contact(swing):
            self.last_contact_t = t
        if c_stance:
            self.stance_contact_seen = True
        elif (self.stance_contact_seen and self.strike is None and self.releasing is None
              and t - self.step_start_t > 0.01 and fk[stance][0] > REBOUND_HEIGHT):
            self.stance_contact_seen = False
            if self.strikes:
                self.strikes[-1].rebounds += 1
        if not self.feet.enabled[swing] and self.releasing is None:
            self.feet.watch_swing(fk, stance, swing, t, len(self.strikes) + 1)
        reason = fall_reason(t, qpos, qvel, self.idx, self.params.r, warning_count, t - self.last_contact_t,
                             t - self.step_start_t, self.period_s)
        if reason is not None and reason.startswith("time limit") and not self.feet.enabled[swing] and fk[swing][0] < 0:
            reason += " (the swing foot stayed below the ground after passing the stance foot)"
        if reason is not None:
            self.fell, self.reason = True, f"step {len(self.strikes) + 1}: {reason}"
            return False
        return not (len(self.strikes) >= self.start.steps and self.strike is None)

    def near(self, t: float) -> bool:
        """Fine mode at time ``t`` [s]: within ``fine_after_s`` of the last footstrike (multi-rate)
        or the swing foot coming down, and no old foot being released."""
        return self.releasing is None and (t < self.fine_until or coming_down(self.fk, self.swing, self.feet.enabled[self.swing], self.lookahead))

    def sample(self, tick: bool, t: float, qpos, qvel) -> dict:
        """A fine-log sample of the current state (qpos, qvel: lists [m, rad], [m/s, rad/s]) at
        time ``t`` [s]: controls [N m], contacts, each foot's depth [m] and contact-point
        velocity [m/s]; ``tick``: the state is a control tick's."""
        fk = self.fk
        return dict(tick=tick, t=t, qpos=qpos, qvel=qvel, ctrl=self.ctrl,  # lists of floats: arrays at the end
                    contact=(self.contact(0), self.contact(1)),
                    dist=tuple(fk[leg][0] if self.contact(leg) else math.inf for leg in (0, 1)),
                    cvel=((fk[0][2], fk[0][3]), (fk[1][2], fk[1][3])), dist_swing=fk[self.swing][0])

    def check_strike(self, sample: dict) -> bool:
        """Start a footstrike if the enabled swing foot is on the ground (before the step)."""
        swing = self.swing
        if self.strike is not None or not sample["contact"][swing]:
            return False
        pre = self.prev_fine if self.prev_fine is not None else sample
        strike = footstrike.begin(len(self.strikes) + 1, swing, pre, sample, self.fk[swing][0])
        rows = self.fine_rows[strike.index] = []
        if self.prev_fine is not None:
            rows.append(footstrike.fine_fields(self.prev_fine))
        self.strikes.append(strike)
        self.strike = strike
        self.releasing = self.stance
        self.stance, self.swing = swing, self.stance
        self.step_start_t = sample["t"]
        self.stance_contact_seen = True
        if self.settings.old_foot_frictionless:
            self.feet.frictionless(self.releasing, True)
        if self.settings.old_foot_released:  # the counterfactual: no ground force on the old foot from the footstrike on
            self.feet.enable(self.releasing, False)
        return True

    def after_fine_step(self, sample: dict, sensordata, energy, t_now: float) -> None:
        """Complete ``sample`` after its physics step (ground forces [N] from ``sensordata``,
        energies (potential, kinetic) [J]) and advance the footstrike under way: its transient,
        the old foot's lift-off and release; ``t_now`` [s] the time after the step."""
        sample["force"] = ground_forces(sensordata, self.sens)
        sample["energy"] = (float(energy[0]), float(energy[1]))
        strike = self.strike
        if strike is not None:
            self.fine_rows[strike.index].append(footstrike.fine_fields(sample))
            footstrike.advance_transient(strike, sample, self.transient_max)
            rel = self.releasing
            if strike.t_old_liftoff is None and rel is not None and not sample["contact"][rel]:
                strike.t_old_liftoff = sample["t"]
                strike.old_liftoff_velocity = float(sample["cvel"][rel][1])
            if rel is not None and (strike.t_old_liftoff is not None or t_now - strike.t_contact > OLD_FOOT_TIMEOUT_S):
                self.feet.enable(rel, False)
                self.feet.frictionless(rel, False)
                self.releasing = None
            if strike.t_transient_end is not None and self.releasing is None:
                strike.done = True
                self.strike = None
                self.fine_until = t_now + self.fine_after
                if self.on_strike is not None:
                    self.on_strike(len(self.strikes), self.start.steps)
        self.prev_fine = sample

    def finish(self) -> dict[str, np.ndarray]:
        """The tick log as arrays (TICK_KEYS), and each footstrike's fine log."""
        for strike in self.strikes:
            strike.fine = Recorder.from_rows(self.fine_rows.get(strike.index, []))
        cols = list(zip(*self.ticks)) if self.ticks else [[] for _ in TICK_KEYS]
        return {k: np.asarray(c) for k, c in zip(TICK_KEYS, cols)}


def rate(s: Sim, coarse: bool) -> int:
    """Set simulation s's physics timestep for the coming tick (multi-rate); its physics steps per tick."""
    h = s.h_coarse if coarse else s.h_fine
    if s.h_now != h:
        s.model.opt.timestep = s.h_now = h
    return s.n_sub_coarse if coarse else s.n_sub


def tick_snapshot(s: Sim, t, qpos, qvel) -> TickRow:
    """The tick's state, outputs and contacts, a ``TickRow`` without its contact forces
    (``record_tick`` adds them once they are known)."""
    out, fk = s.out, s.fk
    if out is None:
        raise ValueError("tick_snapshot: the control law has not run at this tick")
    ca, cb = s.contact(0), s.contact(1)
    return TickRow(t=t, qpos=qpos, qvel=qvel, ctrl=s.ctrl, stance=s.stance, y=(out.y2, out.y3), dy=(out.dy2, out.dy3),
                   force_a=None, force_b=None, pen_a=max(0.0, -fk[0][0]) if ca else 0.0,
                   pen_b=max(0.0, -fk[1][0]) if cb else 0.0, contact_a=ca, contact_b=cb)


def record_tick(s: Sim, snap: TickRow, sensordata) -> None:
    """Append the tick's snapshot ``snap`` with the contact forces in ``sensordata`` to the tick
    log of simulation s, unless its start keeps no tick log."""
    if not s.start.tick_log:
        return
    force_a, force_b = ground_forces(sensordata, s.sens)
    s.ticks.append(snap._replace(force_a=force_a, force_b=force_b))


def walk(
    model: mujoco.MjModel,
    gait: BezierGait,
    gains: ControllerParams,
    params: BipedParams,
    settings: MujocoSettings,
    q_plus: np.ndarray,
    dq_plus: np.ndarray,
    steps: int,
    period_s: float,
    progress=None,
    engine: ContactSim | None = None,
) -> WalkResult:
    """Walk ``steps`` footstrikes from the post-impact seed state (q+, dq+), leg a in stance.

    The stance foot's sphere starts resting on the ground at x = 0; the swing foot's contact
    is off until it passes the stance foot. This is one simulation of ``run_fleet`` on the
    serial path. MuJoCo's warning messages are captured into the fall reason instead of going
    to stderr or a log file.

    Args:
      model: the compiled model (``mjcf.build_model`` of ``settings``), edited during the walk
        (contact switches) and restored.
      gait, gains, params, settings: the gait, the PD gains, the biped and the MuJoCo settings.
      q_plus, dq_plus: (3,) the post-impact seed state [rad, rad/s].
      steps: footstrikes to walk.
      period_s: the analytic period [s] (a step longer than ``STEP_TIME_FACTOR`` of it is a fall).
      progress: ``progress(k, steps)`` after each footstrike k.
      engine: the ``ContactSim`` whose physics walks (``engine_stepper``; ``model`` at its
        timestep is then the walk's bookkeeping), or None: MuJoCo's own.
    Returns:
      The ``WalkResult``.
    """
    messages: list[str] = []
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(messages.append)
    try:
        start = Start(state3(q_plus), state3(dq_plus), steps)
        report = None if progress is None else (lambda _i, done, n: progress(done, n))
        (result,) = run_fleet([model], [settings], [start], gait, gains, params, period_s, "serial", 1, progress=report,
                              engines=None if engine is None else [engine])
    finally:
        mujoco.set_mju_user_warning(previous)
    if result.fall_reason and "MuJoCo instability warning" in result.fall_reason:
        detail = f" ({messages[0].strip()})" if messages else ""
        result.fall_reason = result.fall_reason.replace(
            "MuJoCo instability warning", f"MuJoCo instability warning: {', '.join(result.warnings)}{detail}"
        )
    return result


def run_fleet(
    models: list[mujoco.MjModel],
    settings: list[MujocoSettings],
    starts: list[Start],
    gait: BezierGait,
    gains: ControllerParams,
    params: BipedParams,
    period_s: float,
    executor: str = "batch",
    nthread: int = 2,
    *,
    progress=None,
    engines: list[ContactSim] | None = None,
) -> list[WalkResult]:
    """Walk every simulation of the fleet to its end; one ``WalkResult`` each.

    ``models[i]`` is simulation i's model (``mjcf.build_model`` of ``settings[i]``) and is
    edited during the walk (contact switches), then restored. ``executor`` is one of
    ``EXECUTORS`` and ``nthread`` the batch's threads. ``progress(i, done, steps)``
    (keyword-only) is called whenever simulation i completes a footstrike. ``engines``
    (keyword-only): one ``ContactSim`` per simulation whose physics it is, the models then the
    walk's bookkeeping only (``engine_stepper``; the simulations run one at a time).
    """
    if executor not in EXECUTORS:
        raise ValueError(f"executor must be one of {EXECUTORS}, got {executor!r}")
    n = len(models)
    if not (len(settings) == len(starts) == n) or n == 0:
        raise ValueError("run_fleet: one model, settings and start per simulation")
    if engines is not None:
        executor = "serial"  # one engine at a time (the executor's batch is MuJoCo's)
    layouts = [layout(m) for m in models]
    if executor == "warp" and (why := warp_settings_problem(settings)) is not None:
        raise ValueError(f"executor 'warp': {why}; use 'batch'")
    if executor in ("batch", "warp") and len(set(layouts)) > 1:  # one batch per MjData layout
        by_sim: dict[int, WalkResult] = {}
        for lay in dict.fromkeys(layouts):
            ids = [i for i in range(n) if layouts[i] == lay]
            sub_progress = None if progress is None else (lambda j, done, steps, ids=ids: progress(ids[j], done, steps))
            sub = run_fleet([models[i] for i in ids], [settings[i] for i in ids], [starts[i] for i in ids], gait, gains,
                            params, period_s, executor, nthread, progress=sub_progress)
            for i, r in zip(ids, sub):
                by_sim[i] = r
        return [by_sim[i] for i in range(n)]
    sims = [Sim(i, models[i], settings[i], starts[i], params, period_s) for i in range(n)]
    if progress is not None:
        for s in sims:
            s.on_strike = lambda done, steps, i=s.i: progress(i, done, steps)
    law = ControlLaw(gait, gains, params)
    wall0 = time.perf_counter()
    stepper = open_stepper(executor, models, nthread) if engines is None else EngineStepper(models, engines)
    previous = mujoco.get_mju_user_warning()
    if previous is None:  # MuJoCo's messages not to MUJOCO_LOG.TXT in the cwd: the warning counters end the walk
        mujoco.set_mju_user_warning(lambda _message: None)
    try:
        for ids in ([[i] for i in range(n)] if executor == "serial" else [list(range(n))]):  # serial: one at a time
            _drive(stepper, sims, law, ids)
    finally:
        stepper.close()
        if previous is None:
            mujoco.set_mju_user_warning(None)
    wall = time.perf_counter() - wall0
    total_steps = sum(s.k_phys for s in sims) or 1
    results = []
    for s in sims:
        s.feet.restore()
        s.model.opt.timestep = s.h_fine
        counts = stepper.warnings(s.i)
        results.append(WalkResult(
            log=s.finish(), strikes=s.strikes, fell=s.fell, fall_reason=s.reason, grazes=s.feet.grazes,
            warnings={name: int(c) for name, c in zip(WARNING_NAMES, counts) if c > 0},
            wall_time_s=wall * s.k_phys / total_steps,  # the fleet's wall time, shared by physics steps
            simulated_s=float(stepper.time[s.i]), physics_steps=s.k_phys,
        ))
    return results


def max_ticks(s: Sim) -> int:
    """Most control ticks simulation s can take: each step ends within STEP_TIME_FACTOR analytic
    periods of the last footstrike (``fall_reason``'s time limit), plus one step's slack."""
    return math.ceil((s.start.steps + 2) * STEP_TIME_FACTOR * s.period_s / s.settings.control_dt) + 2


def _drive(stepper, sims: list[Sim], law: ControlLaw, ids: list[int]) -> None:
    """Advance simulations ``ids`` round by round (one control tick each) until all are over."""
    (m00, m01), (m10, m11) = dynamics.MOTOR_FROM_U.tolist()
    for i in ids:
        s = sims[i]
        if s.start.foot is None:
            qpos0, qvel0 = start_state(np.asarray(s.start.q), np.asarray(s.start.dq), s.idx, s.params, s.rho, s.model.nq)
        else:  # the leg end where and as a walk had it (penetration, creep), at x = 0
            qpos0, qvel0 = mujoco_state(np.asarray(s.start.q), np.asarray(s.start.dq), 0, np.array([0.0, s.start.foot[1]]),
                                        s.idx, s.params, s.start.foot_velocity, s.model.nq)
        stepper.qpos[i], stepper.qvel[i], stepper.time[i] = qpos0, qvel0, 0.0
    alive = list(ids)
    max_rounds = max(max_ticks(sims[i]) for i in ids)  # one control tick per round: the loop's bound
    rounds = 0
    while alive:
        rounds += 1
        # 1. bookkeeping at the tick's state; fine-mode sims check for a footstrike before control
        active, fine, cruise = [], [], []
        warned = stepper.warned(alive)
        qpos_all, qvel_all, time_all = stepper.gather(alive)  # lists of floats, one row per alive sim
        for k, i in enumerate(alive):
            s = sims[i]
            t, qp, qv = time_all[k], qpos_all[k], qvel_all[k]
            stuck = None if warned[k] else (  # a warning is the fall reason (bookkeeping), else MuJoCo's reset shows in time
                "MuJoCo time went backwards (the simulation was reset)" if t < s.tick[0]
                else f"round limit: {max_rounds} control ticks" if rounds > max_rounds else None)
            if stuck is not None:  # never reached while the time limit works (fall_reason); the loop's guarantee
                s.fell, s.reason, s.finished = True, f"step {len(s.strikes) + 1}: {stuck}", True
                continue
            if not s.bookkeeping(t, qp, qv, warned[k]):
                s.finished = True
                continue
            active.append(i)
            s.tick = (t, qp, qv)
            if s.strike is not None or s.near(t):
                fine.append(i)
                s.current = s.sample(True, t, qp, qv)
                s.check_strike(s.current)
            else:
                cruise.append(i)
                s.prev_fine = None
        alive = active
        if not alive:
            break
        # 2. the control law
        if len(alive) <= SCALAR_LAW_MAX:  # the scalar law, bit-identical to evaluate_many (tested)
            outs = [law.evaluate(*seed_tuple(s.tick[1], s.tick[2], s.idx, s.stance)) for s in (sims[i] for i in alive)]
        else:
            arr = np.array([seed_tuple(sims[i].tick[1], sims[i].tick[2], sims[i].idx, sims[i].stance) for i in alive])
            outs = [LawOutput._make(row) for row in zip(*[np.asarray(o).tolist() for o in law.evaluate_many(*arr.T)])]
        for i, out in zip(alive, outs):
            s = sims[i]
            s.out = out
            if not s.holding():  # holding (an ablation): the motors keep the last pre-contact torque
                u2, u3 = out.u2, out.u3
                c_stance, c_swing = m00 * u2 + m01 * u3, m10 * u2 + m11 * u3
                row = stepper.ctrl[i]
                row[s.idx.motor[s.stance]], row[s.idx.motor[s.swing]] = c_stance, c_swing
                s.ctrl = (c_stance, c_swing) if s.stance == 0 else (c_swing, c_stance)  # legs a, b
            push = s.start.push
            if push is not None:
                t = s.tick[0]
                stepper.xfrc_applied[i][s.torso, 0] = push[2] if push[0] <= t < push[0] + push[1] else 0.0
            s.snap = tick_snapshot(s, *s.tick)
        for i in fine:
            sims[i].current["ctrl"] = sims[i].ctrl
            rate(sims[i], coarse=False)
        # 3. cruise: the tick's first physics step (its contact forces), then the rest
        by_sub: dict[int, list[int]] = {}
        for i in cruise:
            n_sub = rate(sims[i], coarse=True)
            sims[i].k_phys += n_sub
            if n_sub > 1:
                by_sub.setdefault(n_sub - 1, []).append(i)
        stepper.step(cruise, 1)
        for i in cruise:
            snap = sims[i].snap
            assert snap is not None  # every alive simulation's snapshot is taken with its control law above
            record_tick(sims[i], snap, stepper.sensordata[i])
        for nstep, group in by_sub.items():
            stepper.step(group, nstep)
        # 4. fine: one physics step per call
        r = 0
        live = fine
        while live:
            stepper.step(live, 1)
            nxt = []
            warned = stepper.warned(live)
            for k, i in enumerate(live):
                s = sims[i]
                t = float(stepper.time[i])
                sd = stepper.sensordata[i]
                s.after_fine_step(s.current, sd, stepper.energy[i].tolist(), t)
                if r == 0:
                    assert s.snap is not None  # as for the cruising simulations
                    record_tick(s, s.snap, sd)
                s.k_phys += 1
                if r + 1 < s.n_sub:
                    qp, qv = stepper.qpos[i].tolist(), stepper.qvel[i].tolist()
                    if not s.bookkeeping(t, qp, qv, warned[k]):
                        continue  # over mid-tick: the next round's bookkeeping ends it at this same state
                    s.current = s.sample(False, t, qp, qv)
                    s.check_strike(s.current)
                    nxt.append(i)
            live = nxt
            r += 1
        alive = [i for i in alive if not sims[i].finished]
