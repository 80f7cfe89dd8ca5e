"""Many MuJoCo walks at once, batched with ``mujoco.batch``: the walk's one implementation.

A fleet is a list of simulations of the biped, each with its own compiled model (any contact
or integration setting: ``mujoco.batch.Batch.set_models``), its own start state and an
optional push on the torso. All of them advance together, one control tick per round:

* the control law is evaluated for every simulation at once, in numpy
  (``ControlLaw.evaluate_many``, elementwise, so each entry is the scalar law's value);
* cruising simulations step one physics step (to read the contact forces of the tick's
  state from the ``grf_*`` contact sensors) and then the rest of the tick, in two batch calls;
* simulations near a footstrike step one physics step per call (fine mode), with every step
  logged for the footstrike comparison.

The walk (``twin`` describes it): stance switches when the enabled swing foot touches the
ground, the swing foot's contact is off until it has passed the stance foot, the transient
ends at the first minimum of the new foot's contact-point speed (``twin._advance_strike``)
and the old foot is released when it lifts off. There is no ``mjData.contact`` in a batch, so
a foot is in contact when its sphere is below the ground (sphere-plane contact with margin 0:
the condition under which MuJoCo generates it, checked against mjData.contact in
tests/test_fleet.py). That is decided before the physics step, so ``old_foot_frictionless``
needs no contact rebuild; the ground forces come from the contact sensors. Each result is a
``twin.TwinResult``, which ``comparison.compare`` scores; ``twin.walk`` is one simulation of a
fleet.

``executor="serial"`` runs the same fleet with one ``MjData`` per simulation and ``mj_step``,
one simulation at a time with the control law on one state: the results are bit-identical
to the batch (tested), as ``mujoco.batch`` promises and the elementwise control law keeps.
Each footstrike also records the state interpolated to the instant the new foot reaches the
ground (``FootStrike.qpos_guard``): the Poincaré section of the MuJoCo walk.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import mujoco
import numpy as np

from . import dynamics
from .controller import ControllerParams, ControlLaw
from .gait import BezierGait
from .mjcf import Indices
from .mujoco_settings import MujocoSettings
from .params import BipedParams
from .twin import (
    APPROACH_HEIGHT,
    FLIGHT_MAX_S,
    HIP_MIN_FRACTION,
    LOOKAHEAD_S,
    OLD_FOOT_TIMEOUT_S,
    REBOUND_HEIGHT,
    STEP_TIME_FACTOR,
    TORSO_TILT_MAX,
    TRANSIENT_MAX_TIMECONSTS,
    FootStrike,
    Recorder,
    TwinResult,
    _advance_strike,
    foot_kinematics,
    start_state,
)

_WARNING_NAMES = [name for name, w in mujoco.mjtWarning.__members__.items() if name != "mjNWARNING"]
EXECUTORS = ("batch", "serial")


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


class _BatchStepper:
    def __init__(self, models: list[mujoco.MjModel], nthread: int):
        from mujoco import batch as mjbatch

        self.b = mjbatch.Batch(models[0], len(models), nthread)
        self.b.set_models(models)
        self.b.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
        for name in ("qpos", "qvel", "time", "ctrl", "xfrc_applied", "sensordata", "energy"):
            setattr(self, name, self.b.bind(name))
        self.warning = self.b.warning

    def warnings(self, i: int) -> np.ndarray:
        return self.warning[i, :, 1]  # mjWarningStat rows (lastinfo, number)

    def warned(self) -> list[int]:
        return self.warning[:, :, 1].sum(axis=1).tolist()

    def step(self, ids: np.ndarray, nstep: int) -> None:
        if len(ids):
            self.b.step(ids, nstep)

    def close(self) -> None:
        """Release the batch and its thread pool now (not whenever it is collected)."""
        self.time, self.warning = np.array(self.time), np.array(self.warning)  # copies stay readable
        self.state = None
        self.b = self.qpos = self.qvel = self.ctrl = self.xfrc_applied = self.sensordata = self.energy = None


class _SerialStepper:
    """The serial reference: one MjData per simulation, mj_step."""

    def __init__(self, models: list[mujoco.MjModel]):
        self.models = models
        self.datas = [mujoco.MjData(m) for m in models]
        n, d0 = len(models), self.datas[0]
        for name in ("qpos", "qvel", "ctrl", "xfrc_applied", "sensordata", "energy"):
            setattr(self, name, np.zeros((n, *getattr(d0, name).shape)))
        self.time = np.zeros(n)
        self._loaded = [False] * n
        self._numbers = [d.warning.number for d in self.datas]  # live views

    def warnings(self, i: int) -> np.ndarray:
        return self._numbers[i].copy()

    def warned(self) -> list[int]:
        return [int(w.sum()) for w in self._numbers]

    def step(self, ids: np.ndarray, nstep: int) -> None:
        for i in ids:
            m, d = self.models[i], self.datas[i]
            if not self._loaded[i]:  # the start state, written by the driver before the first step
                d.qpos[:], d.qvel[:], d.time = self.qpos[i], self.qvel[i], self.time[i]
                self._loaded[i] = True
            d.ctrl[:] = self.ctrl[i]
            d.xfrc_applied[:] = self.xfrc_applied[i]
            mujoco.mj_step(m, d, nstep)
            self.qpos[i], self.qvel[i], self.time[i] = d.qpos, d.qvel, d.time
            self.sensordata[i], self.energy[i] = d.sensordata, d.energy

    def close(self) -> None:
        pass


class _Sim:
    """One simulation's walk state and its per-state logic."""

    def __init__(self, i, model, settings: MujocoSettings, start: Start, params: BipedParams, period_s: float):
        self.i, self.model, self.settings, self.start = i, model, settings, start
        self.idx = Indices.of(model)
        self.params, self.period_s = params, period_s
        self.rho = settings.foot_radius
        self.n_sub = settings.substeps
        self.h = model.opt.timestep
        tau_c = settings.solref[0] if settings.solref[0] > 0 else 2.0 / max(-settings.solref[1], 1e-9)
        self.transient_max = max(TRANSIENT_MAX_TIMECONSTS * tau_c, 20 * self.h)
        self.contype0 = model.geom_contype.copy()
        self.conaff0 = model.geom_conaffinity.copy()
        self.condim0 = model.geom_condim.copy()
        self.torso = model.body("torso").id
        self.sens = [model.sensor(f"grf_{leg}").adr[0] for leg in "ab"]
        self.stance, self.swing = 0, 1
        self.enabled = [True, bool(start.swing_enabled)]
        self._enable(0, True)
        self._enable(1, self.enabled[1])
        self.releasing: int | None = None
        self.strikes: list[FootStrike] = []
        self.strike: FootStrike | None = None
        self.grazes: list[dict] = []
        self.graze_open: dict | None = None
        self.ticks: list[tuple] = []  # tick log rows (TICK_KEYS), arrays at the end
        self.fine_rows: dict[int, list[dict]] = {}  # strike index -> fine samples
        self.k_phys = 0
        self.last_contact_t = 0.0
        self.step_start_t = 0.0
        self.fell, self.reason = False, None
        self.finished = False
        self.prev_fine: dict | None = None
        self.stance_contact_seen = True
        self.ctrl = (0.0, 0.0)
        self.out = None  # control output of the current tick
        self.fk = None
        self.on_strike = None  # called with (footstrikes done, footstrikes asked) after each one

    def _enable(self, leg: int, on: bool) -> None:
        g = self.idx.foot_geom[leg]
        self.model.geom_contype[g] = self.contype0[g] if on else 0
        self.model.geom_conaffinity[g] = self.conaff0[g] if on else 0

    def restore(self) -> None:
        self.model.geom_contype[:], self.model.geom_conaffinity[:] = self.contype0, self.conaff0
        self.model.geom_condim[:] = self.condim0

    def contact(self, leg: int) -> bool:
        return self.enabled[leg] and self.fk[leg][0] < 0.0

    def bookkeeping(self, t: float, qpos, qvel, warning_count: int) -> bool:
        """The twin's per-state checks; False when the walk is over (fall or all steps done)."""
        idx, params = self.idx, self.params
        fk = self.fk = foot_kinematics(qpos, qvel, idx, params, self.rho)  # floats: qpos, qvel are lists
        stance, swing = self.stance, self.swing
        c_stance = self.contact(stance)
        if c_stance or self.contact(swing):
            self.last_contact_t = t
        if c_stance:
            self.stance_contact_seen = True
        elif (
            self.stance_contact_seen
            and self.strike is None
            and self.releasing is None
            and t - self.step_start_t > 0.01
            and fk[stance][0] > REBOUND_HEIGHT
        ):
            self.stance_contact_seen = False
            if self.strikes:
                self.strikes[-1].rebounds += 1
        if not self.enabled[swing] and self.releasing is None:
            below = fk[swing][0] < 0.0
            if below:
                depth = -fk[swing][0]
                if self.graze_open is None:
                    self.graze_open = {"step": len(self.strikes) + 1, "t_start": t, "depth_m": depth}
                    self.grazes.append(self.graze_open)
                self.graze_open["depth_m"] = max(self.graze_open["depth_m"], depth)
            else:
                self.graze_open = None
            if fk[swing][1] > fk[stance][1] and not below:
                self._enable(swing, True)
                self.enabled[swing] = True
        hip_z = qpos[idx.qpos[1]] + idx.hip_offset[1]
        pitch = qpos[idx.qpos[2]]
        reason = None
        if not (math.isfinite(hip_z) and math.isfinite(pitch) and math.isfinite(qvel[idx.dof[2]])):
            reason = "MuJoCo state is not finite"
        elif warning_count:
            reason = "MuJoCo instability warning"
        elif hip_z < HIP_MIN_FRACTION * params.r:
            reason = "hip too low"
        elif abs(pitch) > TORSO_TILT_MAX:
            reason = "torso fell over"
        elif t - self.last_contact_t > FLIGHT_MAX_S:
            reason = "loss of contact (no foot on the ground)"
        elif t - self.step_start_t > STEP_TIME_FACTOR * self.period_s:
            reason = f"time limit: no footstrike within {STEP_TIME_FACTOR:g} analytic periods"
            if not self.enabled[swing] and fk[swing][0] < 0:
                reason += " (the swing foot stayed below the ground after passing the stance foot)"
        if reason is not None:
            self.fell, self.reason = True, f"step {len(self.strikes) + 1}: {reason}"
            return False
        if len(self.strikes) >= self.start.steps and self.strike is None:
            return False
        return True

    def near(self) -> bool:
        """The swing foot is coming down onto the ground: log every physics step. A foot that is
        rising (just enabled after mid-stance, micrometres above the floor) is not."""
        height, descent = self.fk[self.swing][0], -self.fk[self.swing][3]
        return (self.enabled[self.swing] and self.releasing is None and descent > 0.0
                and height < max(APPROACH_HEIGHT, LOOKAHEAD_S * descent))

    def sample(self, tick: bool, t: float, qpos, qvel) -> dict:
        fk = self.fk
        return dict(
            tick=tick,
            t=t,
            qpos=qpos,  # lists of floats: arrays when the walk is over
            qvel=qvel,
            ctrl=self.ctrl,
            contact=(self.contact(0), self.contact(1)),
            dist=tuple(fk[leg][0] if self.contact(leg) else math.inf for leg in (0, 1)),
            cvel=((fk[0][2], fk[0][3]), (fk[1][2], fk[1][3])),
        )

    def check_strike(self, sample: dict) -> bool:
        """Start a footstrike if the enabled swing foot is on the ground (before the step)."""
        swing = self.swing
        if self.strike is not None or not sample["contact"][swing]:
            return False
        pre = self.prev_fine if self.prev_fine is not None else sample
        strike = FootStrike(
            index=len(self.strikes) + 1,
            new_leg=swing,
            t_pre=pre["t"],
            qpos_pre=np.array(pre["qpos"]),
            qvel_pre=np.array(pre["qvel"]),
            ctrl_pre=np.array(pre["ctrl"]),
            t_contact=sample["t"],
            approach_speed=math.hypot(*pre["cvel"][swing]),
        )
        b0, b1 = pre["dist_swing"], self.fk[swing][0]
        lam = b0 / (b0 - b1) if pre is not sample and b0 > 0 else 1.0
        q0, q1, v0, v1 = strike.qpos_pre, np.array(sample["qpos"]), strike.qvel_pre, np.array(sample["qvel"])
        strike.qpos_guard = q0 + lam * (q1 - q0)
        strike.qvel_guard = v0 + lam * (v1 - v0)
        rows = self.fine_rows[strike.index] = []
        if self.prev_fine is not None:
            rows.append(_fine_fields(self.prev_fine))
        self.strikes.append(strike)
        self.strike = strike
        self.releasing = self.stance
        self.stance, self.swing = swing, self.stance
        self.step_start_t = sample["t"]
        self.stance_contact_seen = True
        if self.settings.old_foot_frictionless:
            self.model.geom_condim[self.idx.foot_geom[self.releasing]] = 1
        return True

    def seed(self, qpos, qvel):
        ip, jp, st = self.idx.qpos, self.idx.dof, self.stance
        hs, hw, dhs, dhw = qpos[ip[3 + st]], qpos[ip[4 - st]], qvel[jp[3 + st]], qvel[jp[4 - st]]
        return qpos[ip[2]] + hs, hw - hs, math.pi - hs, qvel[jp[2]] + dhs, dhw - dhs, -dhs

    def forces(self, sensordata) -> tuple:
        out = []
        for adr in self.sens:
            if sensordata[adr] > 0:
                out.append((float(sensordata[adr + 1]), float(sensordata[adr + 3])))
            else:
                out.append((0.0, 0.0))
        return tuple(out)

    def after_fine_step(self, sample: dict, sensordata, energy, t_now: float) -> None:
        sample["force"] = self.forces(sensordata)
        sample["energy"] = (float(energy[0]), float(energy[1]))
        strike = self.strike
        if strike is not None:
            self.fine_rows[strike.index].append(_fine_fields(sample))
            _advance_strike(strike, sample, self.releasing, self.transient_max, self.settings)
            rel = self.releasing
            if strike.t_old_liftoff is None and rel is not None and not sample["contact"][rel]:
                strike.t_old_liftoff = sample["t"]
                strike.old_liftoff_velocity = float(sample["cvel"][rel][1])
            if rel is not None and (strike.t_old_liftoff is not None or t_now - strike.t_contact > OLD_FOOT_TIMEOUT_S):
                self._enable(rel, False)
                self.enabled[rel] = False
                self.model.geom_condim[self.idx.foot_geom[rel]] = self.condim0[self.idx.foot_geom[rel]]
                self.releasing = None
            if strike.t_transient_end is not None and self.releasing is None:
                strike.done = True
                self.strike = None
                if self.on_strike is not None:
                    self.on_strike(len(self.strikes), self.start.steps)
        self.prev_fine = sample

    def record_tick(self, snap: tuple, sensordata) -> None:
        fa, fb = self.forces(sensordata)
        t, qpos, qvel, ctrl, stance, y, dy, ca, cb, da, db = snap
        self.ticks.append((t, qpos, qvel, ctrl, stance, y, dy, fa, fb, max(0.0, -da) if ca else 0.0, max(0.0, -db) if cb else 0.0, ca, cb))

    def tick_snapshot(self, t, qpos, qvel) -> tuple:
        out, fk = self.out, self.fk
        return (t, qpos, qvel, self.ctrl, self.stance, (out[5], out[6]), (out[7], out[8]),
                self.contact(0), self.contact(1), fk[0][0], fk[1][0])

    def finish(self) -> dict[str, np.ndarray]:
        """The tick log as arrays (twin.walk's keys), and each footstrike's fine log."""
        for strike in self.strikes:
            strike.fine = Recorder.from_rows(self.fine_rows.get(strike.index, []))
        cols = list(zip(*self.ticks)) if self.ticks else [[] for _ in TICK_KEYS]
        return {k: np.asarray(c) for k, c in zip(TICK_KEYS, cols)}


_FINE_KEYS = ("tick", "t", "qpos", "qvel", "ctrl", "contact", "dist", "cvel", "energy", "force")
TICK_KEYS = ("t", "qpos", "qvel", "ctrl", "stance", "y", "dy", "force_a", "force_b", "pen_a", "pen_b", "contact_a", "contact_b")


def _fine_fields(sample: dict) -> dict:
    return {k: sample[k] for k in _FINE_KEYS}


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
    progress=None,
) -> list[TwinResult]:
    """Walk every simulation of the fleet to its end; one ``TwinResult`` each.

    ``models[i]`` is simulation i's model (``mjcf.build_model`` of ``settings[i]``) and is
    edited during the walk (contact switches), then restored. ``progress(i, done, steps)`` is
    called whenever simulation i completes a footstrike.
    """
    if executor not in EXECUTORS:
        raise ValueError(f"executor must be one of {EXECUTORS}, got {executor!r}")
    n = len(models)
    if not (len(settings) == len(starts) == n) or n == 0:
        raise ValueError("run_fleet: one model, settings and start per simulation")
    layouts = [_layout(m) for m in models]
    if executor == "batch" and len(set(layouts)) > 1:  # one batch per MjData layout
        results: list[TwinResult | None] = [None] * n
        for layout in dict.fromkeys(layouts):
            ids = [i for i in range(n) if layouts[i] == layout]
            sub_progress = None if progress is None else (lambda j, done, steps, ids=ids: progress(ids[j], done, steps))
            sub = run_fleet([models[i] for i in ids], [settings[i] for i in ids], [starts[i] for i in ids], gait, gains,
                            params, period_s, executor, nthread, sub_progress)
            for i, r in zip(ids, sub):
                results[i] = r
        return results
    sims = [_Sim(i, models[i], settings[i], starts[i], params, period_s) for i in range(n)]
    if progress is not None:
        for s in sims:
            s.on_strike = lambda done, steps, i=s.i: progress(i, done, steps)
    law = ControlLaw(gait, gains, params)
    wall0 = time.perf_counter()
    if executor == "batch":
        stepper = _BatchStepper(models, nthread)
        try:
            _drive(stepper, sims, law, list(range(n)))
        finally:
            stepper.close()
    else:  # one simulation at a time, from start to end
        stepper = _SerialStepper(models)
        for i in range(n):
            _drive(stepper, sims, law, [i])
    wall = time.perf_counter() - wall0
    total_steps = sum(s.k_phys for s in sims) or 1
    results = []
    for s in sims:
        s.restore()
        counts = stepper.warnings(s.i)
        warnings = {name: int(c) for name, c in zip(_WARNING_NAMES, counts) if c > 0}
        results.append(
            TwinResult(
                log=s.finish(),
                strikes=s.strikes,
                fell=s.fell,
                fall_reason=s.reason,
                grazes=s.grazes,
                warnings=warnings,
                wall_time_s=wall * s.k_phys / total_steps,  # the fleet's wall time, shared by physics steps
                simulated_s=float(stepper.time[s.i]),
                physics_steps=s.k_phys,
            )
        )
    return results


def _layout(model: mujoco.MjModel) -> tuple:
    """What mujoco.batch.set_models needs equal across simulations: the sizes of MjData. No
    setting a sweep can vary changes them (they are all contact and integration parameters),
    so a sweep's fleet is one batch; models of other sizes would get one batch each."""
    names = ("nq", "nv", "nu", "na", "nbody", "njnt", "ngeom", "nsite", "nsensor", "nsensordata", "nmocap", "neq", "narena", "nbuffer")
    return tuple(int(getattr(model, k)) for k in names if hasattr(model, k))


def _drive(stepper, sims: list[_Sim], law: ControlLaw, ids: list[int]) -> None:
    """Advance simulations ``ids`` round by round (one control tick each) until all are over."""
    motor = dynamics.MOTOR_FROM_U
    for i in ids:
        s = sims[i]
        qpos0, qvel0 = start_state(np.asarray(s.start.q), np.asarray(s.start.dq), s.idx, s.params, s.rho, s.model.nq)
        stepper.qpos[i], stepper.qvel[i], stepper.time[i] = qpos0, qvel0, 0.0
    alive = list(ids)
    while alive:
        # 1. bookkeeping at the tick's state; fine-mode sims check for a footstrike before control
        active, fine, cruise = [], [], []
        warned = stepper.warned()
        qpos_all, qvel_all, time_all = stepper.qpos.tolist(), stepper.qvel.tolist(), stepper.time.tolist()
        for i in alive:
            s = sims[i]
            t = time_all[i]
            if not s.bookkeeping(t, qpos_all[i], qvel_all[i], warned[i]):
                s.finished = True
                continue
            active.append(i)
            if s.strike is not None or s.near():
                fine.append(i)
                s.current = s.sample(True, t, qpos_all[i], qvel_all[i])
                s.current["dist_swing"] = s.fk[s.swing][0]
                s.check_strike(s.current)
            else:
                cruise.append(i)
                s.prev_fine = None
        alive = active
        if not alive:
            break
        # 2. the control law for all of them at once
        if len(alive) == 1:  # the scalar law: bit-identical to evaluate_many (tested), 10x cheaper alone
            out = [[v] for v in law.evaluate(*sims[alive[0]].seed(qpos_all[alive[0]], qvel_all[alive[0]]))]
        else:
            arr = np.array([sims[i].seed(qpos_all[i], qvel_all[i]) for i in alive])
            out = [o.tolist() for o in law.evaluate_many(*arr.T)]
        for k, i in enumerate(alive):
            s = sims[i]
            u2, u3 = out[0][k], out[1][k]
            tau_st = motor[0, 0] * u2 + motor[0, 1] * u3
            tau_sw = motor[1, 0] * u2 + motor[1, 1] * u3
            stepper.ctrl[i][s.idx.motor[s.stance]] = tau_st
            stepper.ctrl[i][s.idx.motor[s.swing]] = tau_sw
            row = stepper.ctrl[i]
            s.ctrl = (float(row[s.idx.motor[0]]), float(row[s.idx.motor[1]]))
            s.out = tuple(o[k] for o in out)
            push = s.start.push
            t = time_all[i]
            stepper.xfrc_applied[i][s.torso, 0] = push[2] if push is not None and push[0] <= t < push[0] + push[1] else 0.0
        snaps = {i: sims[i].tick_snapshot(time_all[i], qpos_all[i], qvel_all[i]) for i in alive}
        for i in fine:
            sims[i].current["ctrl"] = sims[i].ctrl
        # 3. cruise: the tick's first physics step (its contact forces), then the rest
        ids_c = np.array(cruise, dtype=np.int32)
        stepper.step(ids_c, 1)
        for i in cruise:
            sims[i].record_tick(snaps[i], stepper.sensordata[i].tolist())
            sims[i].k_phys += 1
        by_sub: dict[int, list[int]] = {}
        for i in cruise:
            if sims[i].n_sub > 1:
                by_sub.setdefault(sims[i].n_sub - 1, []).append(i)
        for nstep, group in by_sub.items():
            stepper.step(np.array(group, dtype=np.int32), nstep)
            for i in group:
                sims[i].k_phys += nstep
        # 4. fine: one physics step per call
        r = 0
        live = list(fine)
        while live:
            stepper.step(np.array(live, dtype=np.int32), 1)
            nxt = []
            warned = stepper.warned()
            for i in live:
                s = sims[i]
                t = float(stepper.time[i])
                sd = stepper.sensordata[i].tolist()
                s.after_fine_step(s.current, sd, stepper.energy[i].tolist(), t)
                if r == 0:
                    s.record_tick(snaps[i], sd)
                s.k_phys += 1
                if r + 1 < s.n_sub:
                    qp, qv = stepper.qpos[i].tolist(), stepper.qvel[i].tolist()
                    if not s.bookkeeping(t, qp, qv, warned[i]):
                        # over mid-tick: the next round's bookkeeping ends it at this same state
                        continue
                    s.current = s.sample(False, t, qp, qv)
                    s.current["dist_swing"] = s.fk[s.swing][0]
                    s.check_strike(s.current)
                    nxt.append(i)
            live = nxt
            r += 1
        alive = [i for i in alive if not sims[i].finished]
