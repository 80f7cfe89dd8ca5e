"""A described robot's walk on MuJoCo under the HZD control law, every footstrike against the
rigid impact map.

The model is ``robot_mjcf.robot_xml``'s (the validation preset's contact and timestep); the law
(``hzd.robot_walk.torque``) is evaluated every ``control_dt`` on MuJoCo's state in the robot's
coordinates (``robot_mjcf.robot_state``, the current stance side) and its torques held between
ticks (zero-order hold), each role's torque sent to the physical joint that has the role. The
walk starts at the zero dynamics' periodic orbit just after an impact, the stance foot's site on
the floor.

The feet's contacts are switched as ``engine.walk.feet`` switches the three-link biped's: the old
stance foot keeps its contact after a footstrike until it lifts, then the swing foot's contact
is off until it is past the stance foot, above the floor and past mid-step (the analytic model
ignores a straight-legged mid-stance scuff; each dip of the disabled foot is counted as a
graze). A footstrike begins at the swing foot's first contact after that; the stance side
switches there. Its pre-impact state is the last physics state before that contact (in the
old stance side's coordinates); its transient ends as ``engine.walk.footstrike.advance_transient``
decides for the three-link biped (the first minimum of the new foot's speed after
``TRANSIENT_MIN_S``, a speed below ``TRANSIENT_SPEED_FRACTION`` of the approach speed, or
``TRANSIENT_MAX_TIMECONSTS`` solref time constants), with the foot site's speed for the contact
point's. The ideal is the rigid impact map at the pre-impact state, carried through the same
interval by the pinned analytic model under the torques MuJoCo applied, so that gravity and the
motors cancel and only the contact model remains; the error is the kinetic-energy metric
``sqrt(dv' De dv / v' De v)`` in the unpinned coordinates (MuJoCo's new stance foot's velocity
included in dv), which is coordinate-free and so the three-link biped's ``velocity_error``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from ...hzd.robot_walk import Gains, fixed_point_state, torque
from ...hzd import robot_zero_dynamics as rz
from ...hzd.robot_zero_dynamics import RobotZeroDynamics
from ...model.planar import PlanarModel
from ..contact.robot_sims import MujocoRobotSim, RobotSim
from ..mujoco import robot_mjcf as rm
from ..settings import MujocoSettings
from .footstrike import TRANSIENT_MAX_TIMECONSTS, TRANSIENT_MIN_S, TRANSIENT_SPEED_FRACTION

__all__ = ["RobotFootstrike", "RobotMujocoWalk", "walk_on_mujoco", "walk_robot"]

GUARD_PHASE = 0.5
"""The swing foot's contact comes back on past this phase."""
FINE_WINDOW_S = (0.03, 0.07)
"""``fine_strike``'s physics steps are kept this long before and after its first contact [s]
(a slow-motion video's window)."""
HIP_MIN_FRACTION = 0.4
"""A fall: the hip below this fraction of its standing height."""


@dataclass(frozen=True)
class RobotFootstrike:
    """One footstrike of the walk against the impact map."""

    index: int
    t_pre: float
    """[s] the last physics step before the new foot's contact."""
    t_end: float
    """[s] the end of the transient."""
    velocity_error: float
    """The kinetic-energy metric of MuJoCo's state against the ideal carried to ``t_end``."""
    approach_speed: float
    """[m/s] the new foot's speed at the pre-impact state."""
    peak_penetration_m: float
    transient_capped: bool
    old_foot_contact_steps: int = 0
    """Physics steps of the transient in which the old stance foot still touched the floor."""
    e_pre: float = math.nan
    """The zero dynamics' energy E (``robot_zero_dynamics.energy``) of the engine's pre-impact
    state, sigma about the old stance foot with its own velocity counted [kg^2 m^4/s^2]."""
    e_plus_rigid: float = math.nan
    """E just after the rigid impact map of that state."""
    e_end_ideal: float = math.nan
    """E of that rigid impact's state carried by the analytic closed loop to ``t_end`` under the
    walk's own torques (the state ``velocity_error`` compares with)."""
    e_end: float = math.nan
    """E of the engine's state at ``t_end``, sigma about the new stance foot with its own velocity
    counted."""
    s_end: float = math.nan
    """The phase s of the engine's state at ``t_end``."""
    s_end_ideal: float = math.nan
    """The phase s of the ideal's state at ``t_end`` (the engine's is ahead when larger)."""


@dataclass(frozen=True, eq=False)
class RobotMujocoWalk:
    """A described robot's MuJoCo walk: its footstrikes, how it ended, its steps' periods."""

    footstrikes: tuple[RobotFootstrike, ...]
    fell: bool
    fall_reason: str | None
    simulated_s: float
    periods_s: tuple[float, ...]
    """Each complete step's duration, footstrike to footstrike [s]."""
    grazes: int
    """Dips of the disabled swing foot's site below the floor (the straight-legged mid-stance scuff)."""
    max_graze_depth_m: float
    engine_version: str
    """The version of the engine that walked (``engine``)."""
    frames: tuple[tuple[float, np.ndarray], ...] = ()
    """(time, MuJoCo qpos) every ``frame_dt`` of the walk, when asked (for rendering)."""
    log: dict[str, np.ndarray] | None = None
    """At every control update: ``t`` [s], ``stance`` (0: the description's stance foot, 1: the
    other), ``q``, ``dq`` in the stance side's coordinates (the analytic model's), ``tau`` [N m]
    the law's torques in the stance side's roles, ``theta`` the phase variable, ``qpos``,
    ``qvel`` MuJoCo's full state vectors of the robot's MJCF (for replay, whatever the engine),
    ``force`` the floor's force on the stance foot (x, z) in the world [N] (``force_other``: on
    the other foot), ``depth`` its deepest penetration as the engine reports it [m] (0 off the
    floor), and ``v`` the engine's velocities in ``robot_mjcf.RobotIndex``'s order (root x, z,
    pitch, the joints)."""
    engine: str = "mujoco"
    """The engine that walked: "mujoco", "drake" or "dart"."""
    fine: dict | None = None
    """With ``fine_strike``: that footstrike's physics steps from ``FINE_WINDOW_S[0]`` before its
    first contact to ``FINE_WINDOW_S[1]`` after it (or the walk's end): ``t`` [s], ``qpos``
    (MuJoCo's full qpos), ``force`` (steps, 2, 2): the floor's force on each side's foot (x, z)
    [N], ``stance`` (the side in stance at each step), and the footstrike's ``index``,
    ``t_contact`` and ``t_end`` [s]; None when not asked or the walk did not reach it."""


@dataclass
class _Open:
    """A footstrike whose transient has not ended."""

    t_pre: float
    q_pre: np.ndarray
    dq_pre: np.ndarray
    approach: float
    t_contact: float
    peak: float = 0.0
    old_steps: int = 0
    v_pre: np.ndarray | None = None
    """The pre-impact velocities (dq, the old stance foot's velocity), unpinned."""
    last: tuple[float, float] | None = None
    """(time, the new foot's speed) at the previous physics step."""


def _carry(model: PlanarModel, q: np.ndarray, dq: np.ndarray, ticks: list[tuple[float, np.ndarray]], t0: float, t1: float):
    """The pinned analytic model from (q, dq) at t0 to t1 under the held torques ``ticks``
    ((time, torque) in order, each held to the next)."""
    n = model.n
    x = np.concatenate([q, dq])
    times = [t for t, _ in ticks]
    k = max(0, int(np.searchsorted(times, t0, side="right")) - 1)
    t = t0
    while t < t1 - 1e-15:
        nxt = times[k + 1] if k + 1 < len(times) and times[k + 1] < t1 else t1
        if nxt > t:
            sol = solve_ivp(lambda _t, z, tau=ticks[k][1]: np.concatenate([z[n:], model.forward_dynamics(z[:n], z[n:], tau)]),
                            (t, nxt), x, method="DOP853", rtol=1e-11, atol=1e-12)
            x = sol.y[:, -1]
        t = nxt
        k += 1
    return x[:n], x[n:]


def walk_on_mujoco(model: PlanarModel, zd: RobotZeroDynamics, gains: Gains, steps: int, control_dt: float = 1e-3,
                   max_step_time: float = 3.0, *, timestep: float = rm.VALIDATION_TIMESTEP,
                   solref: tuple[float, float] = rm.VALIDATION_SOLREF, foot_radius: float | None = None,
                   frame_dt: float | None = None, old_foot_frictionless: bool = False,
                   settings: MujocoSettings | None = None, progress: Callable[[int, int], None] | None = None,
                   fine_strike: int | None = None, start_dq_scale: float = 1.0) -> RobotMujocoWalk:
    """``steps`` footstrikes of the gait ``zd.gait`` on MuJoCo (module docstring), on the
    validation preset's contact or the ``timestep`` [s], ``solref`` and ``foot_radius`` [m] given
    (the control period a whole number of timesteps); with ``frame_dt`` [s], MuJoCo's qpos every
    ``frame_dt`` too (``RobotMujocoWalk.frames``). ``old_foot_frictionless``: the counterfactual
    in which the old stance foot's contact is normal-only (condim 1) from the new foot's first
    contact until it lifts, as the three-link walker's ``mujoco.old_foot_frictionless``. With
    ``settings`` (a gait file's ``mujoco`` section: ``engine.settings.MujocoSettings``), the model
    is written from it (``robot_mjcf.robot_xml``), and its control period,
    ``old_foot_frictionless`` and ``hold_torque_through_footstrike`` are the walk's (the other
    arguments' values are then not used).
    ``progress(k, steps)`` is called after each footstrike; ``fine_strike`` and ``start_dq_scale``
    as ``walk_robot``'s."""
    robot = model.robot
    hold = False
    if settings is not None:
        control_dt, old_foot_frictionless = settings.control_dt, settings.old_foot_frictionless
        hold = settings.hold_torque_through_footstrike
        sim = MujocoRobotSim(robot, settings)
    else:
        xml_robot = robot if foot_radius is None else rm.with_foot_radius(robot, foot_radius)
        sim = MujocoRobotSim(robot, xml=rm.robot_xml(xml_robot, timestep, solref))
    return walk_robot(model, zd, gains, steps, sim, control_dt, TRANSIENT_MAX_TIMECONSTS * sim.solref_timeconst, max_step_time,
                      frame_dt=frame_dt, old_foot_frictionless=old_foot_frictionless, hold_through_footstrike=hold,
                      progress=progress, fine_strike=fine_strike, start_dq_scale=start_dq_scale)


def walk_robot(model: PlanarModel, zd: RobotZeroDynamics, gains: Gains, steps: int, sim: RobotSim, control_dt: float,
               transient_max_s: float, max_step_time: float = 3.0, *, frame_dt: float | None = None,
               old_foot_frictionless: bool = False, hold_through_footstrike: bool = False,
               progress: Callable[[int, int], None] | None = None, fine_strike: int | None = None,
               start_dq_scale: float = 1.0) -> RobotMujocoWalk:
    """``steps`` footstrikes of the gait ``zd.gait`` on any engine's ``sim``
    (``engine.contact.robot_sims``; module docstring): the law every ``control_dt`` [s] (a whole
    number of the sim's timesteps), a footstrike's transient at most ``transient_max_s`` [s]
    after the first contact, a step longer than ``max_step_time`` [s] a fall; ``frame_dt``,
    ``old_foot_frictionless`` and ``progress`` as ``walk_on_mujoco``'s. With
    ``hold_through_footstrike`` (the ablation ``law_through_footstrike``), every motor keeps its
    last pre-contact torque from the new foot's first contact until the footstrike's transient
    ends: the law's reaction to the soft impact taken out (the three-link walker's
    ``mujoco.hold_torque_through_footstrike``). With ``fine_strike`` (a footstrike's number,
    1 for the first), that footstrike's physics steps are kept (``RobotMujocoWalk.fine``).
    ``start_dq_scale`` scales the starting post-impact velocities (the round-off ensemble's
    perturbation; 1: the orbit's own)."""
    robot, gait = model.robot, zd.gait
    index = rm.RobotIndex.of(robot)
    h = float(sim.timestep)
    per_tick = max(1, int(round(control_dt / h)))
    if abs(per_tick * h - control_dt) > 1e-9 * control_dt:
        raise ValueError(f"walk_on_mujoco: the control period {control_dt:g} s is not a whole number of timesteps {h:g} s")
    # start: just after the impact of the periodic orbit, foot a (the description's stance side) on the floor
    q_minus, dq_minus = fixed_point_state(zd)
    imp = model.impact(q_minus, dq_minus)
    stance = 0
    qpos, qvel, _ = rm.mujoco_state(model, index, imp.q_plus, imp.dq_plus * start_dq_scale, stance)
    sim.set_state(qpos, qvel)
    # each role's motor on each stance side (its index among robot.actuated): the role's link, or its swapped link
    role_links = [k.name for k in robot.links if k.joint is not None and k.joint.actuated]
    joints = [j.name for j in robot.actuated]
    motor = [[joints.index(robot.link(name if side == 0 else robot.swapped(name)).joint.name)  # type: ignore[union-attr]
              for name in role_links] for side in (0, 1)]
    hip0 = index.root_height

    now_state = list(sim.state())  # the engine's (qpos, qvel) now, read once after each physics step
    mapped: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # ... and in each stance side's coordinates, as asked

    def state(side: int):
        if side not in mapped:
            mapped[side] = rm.robot_state(model, index, now_state[0], now_state[1], side)
        return mapped[side]

    strikes: list[RobotFootstrike] = []
    ticks: list[tuple[float, np.ndarray]] = []
    pending: _Open | None = None
    strike_times: list[float] = []
    step_start = 0.0
    tau = np.zeros(len(role_links))
    physical = np.zeros(len(joints))
    enabled = [True, True]
    armed = False  # the swing foot's contact is back on, past the stance foot: its next contact is a footstrike
    grazes, graze_depth, was_below = 0, 0.0, False

    def enable(side_foot: int, on: bool) -> None:
        sim.set_foot_enabled(side_foot, on)
        enabled[side_foot] = on

    k = 0
    frames: list[tuple[float, np.ndarray]] = []
    fine: dict[str, list] | None = None  # fine_strike's physics steps, from its swing foot's contact coming back on
    fine_done: dict | None = None
    log: dict[str, list] = {"t": [], "stance": [], "q": [], "dq": [], "tau": [], "theta": [], "qpos": [], "qvel": [], "force": [],
                            "force_other": [], "depth": [], "v": []}
    fell, reason = False, None
    while len(strikes) < steps:
        if k % per_tick == 0:
            q, dq = state(stance)
            held = hold_through_footstrike and pending is not None
            if held:  # the motors keep their pre-contact torques, in the new stance side's roles
                tau = physical[motor[stance]]
            else:
                tau = torque(model, gait, gains, q, dq)
                physical = np.zeros(len(joints))
                physical[motor[stance]] = tau
                sim.set_torques(physical)
            for key, v in (("t", sim.time), ("stance", stance), ("q", q), ("dq", dq), ("tau", tau),
                           ("theta", float(gait.theta_of(q))), ("qpos", sim.frame()), ("qvel", sim.frame_velocity()),
                           ("force", sim.foot_force(stance)), ("force_other", sim.foot_force(1 - stance)),
                           ("depth", sim.foot_contact(stance)[1]), ("v", now_state[1])):
                log[key].append(v)
            ticks.append((sim.time, physical))  # the physical motors' torques
        pre = (sim.time, stance, now_state[0], now_state[1], sim.snapshot())  # mapped only if a footstrike follows
        sim.step()
        k += 1
        now_state[:] = sim.state()
        mapped.clear()
        now = sim.time
        if frame_dt is not None and now >= len(frames) * frame_dt:
            frames.append((now, sim.frame()))
        if fine is not None:
            fine["t"].append(now)
            fine["qpos"].append(sim.frame())
            fine["force"].append(np.array([sim.foot_force(0), sim.foot_force(1)]))
            fine["stance"].append(stance)
            if "t_contact" in fine and now > fine["t_contact"][0] + FINE_WINDOW_S[1]:
                fine_done, fine = _fine_record(fine), None
        swing = 1 - stance
        if pending is None:
            if enabled[swing]:
                touching, _ = sim.foot_contact(swing)
                if not touching and not armed:  # the old stance foot has let go: off until it is past the stance foot
                    enable(swing, False)
            else:
                tips = sim.tips()
                site, base = tips[swing], tips[stance]
                below = bool(site[1] < 0.0)
                if below:
                    graze_depth = max(graze_depth, -float(site[1]))
                grazes += int(below and not was_below)
                was_below = below
                if site[1] > 0.0 and site[0] > base[0] and gait.phase(gait.theta_of(state(stance)[0])) >= GUARD_PHASE:
                    enable(swing, True)
                    armed = True
                    if fine_strike is not None and len(strikes) + 1 == fine_strike and fine_done is None:
                        fine = {"t": [], "qpos": [], "force": [], "stance": []}
                touching = False
            if enabled[swing] and armed and touching:
                # the pre-impact state: the physics state before this step, in the old stance side's coordinates
                t_pre, side_pre, qpos_pre, qvel_pre, snap = pre
                q_pre, dq_pre = rm.robot_state(model, index, qpos_pre, qvel_pre, side_pre)
                _, _qv, T_pre = rm.mujoco_state(model, index, q_pre, np.zeros(model.n), side_pre)
                approach = sim.tip_speed_at(snap, swing)
                strike_times.append(t_pre)
                pending = _Open(t_pre, q_pre, dq_pre, approach, now, v_pre=np.linalg.solve(T_pre, qvel_pre))
                if old_foot_frictionless:
                    sim.set_foot_frictionless(stance)  # the old stance foot: normal-only until it lifts
                stance = swing  # the law now walks on the new foot; the old one keeps its contact until it lifts
                armed = False
                if fine is not None:
                    fine["t_contact"] = [now]
                    fine["index"] = [len(strikes) + 1]
        else:
            _, depth = sim.foot_contact(stance)
            pending.peak = max(pending.peak, depth)
            pending.old_steps += int(sim.foot_contact(1 - stance)[0])
            elapsed = now - pending.t_contact
            speed = sim.tip_speed(stance)
            prev = pending.last
            pending.last = (now, speed)
            end, capped = None, False
            if elapsed >= TRANSIENT_MIN_S:
                if prev is not None and speed > prev[1]:
                    end = prev[0]
                elif speed <= TRANSIENT_SPEED_FRACTION * max(pending.approach, 1e-6):
                    end = now
                elif elapsed >= transient_max_s:
                    end, capped = now, True
            if end is not None:
                ideal = model.impact(pending.q_pre, pending.dq_pre)
                roles = [(t, ctrl[motor[stance]]) for t, ctrl in ticks]  # each tick's torques in the new stance side's roles
                q_id, dq_id = _carry(model, ideal.q_plus, ideal.dq_plus, roles, pending.t_pre, now)
                q_mj, _dq = state(stance)
                _, _qv, T = rm.mujoco_state(model, index, q_mj, np.zeros(model.n), stance)
                v_mj = np.linalg.solve(T, now_state[1])  # (dq, stance foot velocity)
                v_id = np.concatenate([dq_id, [0.0, 0.0]])
                de = model.extended_mass_matrix(q_mj)
                dv = v_mj - v_id
                err = math.sqrt(max(float(dv @ de @ dv), 0.0) / float(v_id @ de @ v_id))
                assert pending.v_pre is not None
                energies = {
                    "e_pre": rz.energy(zd, pending.q_pre, rz.momentum(model, gait, pending.q_pre, pending.v_pre)),
                    "e_plus_rigid": rz.energy(zd, ideal.q_plus, rz.momentum(model, gait, ideal.q_plus, ideal.dq_plus)),
                    "e_end_ideal": rz.energy(zd, q_id, rz.momentum(model, gait, q_id, dq_id)),
                    "e_end": rz.energy(zd, q_mj, rz.momentum(model, gait, q_mj, v_mj)),
                    "s_end": float(gait.phase(gait.theta_of(q_mj))), "s_end_ideal": float(gait.phase(gait.theta_of(q_id))),
                }
                strikes.append(RobotFootstrike(len(strikes) + 1, pending.t_pre, now, err, pending.approach, pending.peak,
                                               capped, pending.old_steps, **energies))
                if fine is not None:
                    fine["t_end"] = [now]
                pending = None
                step_start = now
                if progress is not None:
                    progress(len(strikes), steps)
        qp, qv = now_state
        if k % per_tick == 0 and not math.isfinite(float(np.sum(qp)) + float(np.sum(qv))):  # at each control update
            fell, reason = True, f"after {len(strikes)} footstrikes: the engine's state is not finite"
            break
        root_z = float(qp[1]) + hip0
        if root_z < HIP_MIN_FRACTION * hip0:
            fell, reason = True, f"after {len(strikes)} footstrikes: the hip dropped below {HIP_MIN_FRACTION:g} of its standing height"
            break
        if now - step_start > max_step_time and pending is None:
            fell, reason = True, f"after {len(strikes)} footstrikes: a step longer than {max_step_time:g} s"
            break
    periods = tuple(float(b - a) for a, b in zip(strike_times, strike_times[1:]))
    if fine is not None and "t_contact" in fine:  # the walk ended inside the window
        fine_done = _fine_record(fine)
    return RobotMujocoWalk(tuple(strikes), fell, reason, sim.time, periods, grazes, graze_depth, sim.version.split(" ")[-1],
                           tuple(frames), {key: np.array(v, dtype=float) for key, v in log.items()}, sim.engine, fine_done)


def _fine_record(fine: dict[str, list]) -> dict:
    """``RobotMujocoWalk.fine`` from the steps kept since the swing foot's contact came back on:
    the window ``FINE_WINDOW_S`` around the first contact."""
    t = np.array(fine["t"])
    t_contact = float(fine["t_contact"][0])
    keep = t >= t_contact - FINE_WINDOW_S[0]
    return {"t": t[keep], "qpos": np.array(fine["qpos"])[keep], "force": np.array(fine["force"])[keep],
            "stance": np.array(fine["stance"])[keep], "index": int(fine["index"][0]), "t_contact": t_contact,
            "t_end": float(fine["t_end"][0]) if "t_end" in fine else float(t[-1])}
