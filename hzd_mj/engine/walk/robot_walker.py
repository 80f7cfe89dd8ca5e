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

import mujoco
import numpy as np
from scipy.integrate import solve_ivp

from ...hzd.robot_walk import Gains, fixed_point_state, torque
from ...hzd.robot_zero_dynamics import RobotZeroDynamics
from ...model.planar import PlanarModel
from ..mujoco import robot_mjcf as rm
from ..settings import MujocoSettings
from .footstrike import TRANSIENT_MAX_TIMECONSTS, TRANSIENT_MIN_S, TRANSIENT_SPEED_FRACTION

__all__ = ["RobotFootstrike", "RobotMujocoWalk", "walk_on_mujoco"]

GUARD_PHASE = 0.5
"""The swing foot's contact comes back on past this phase."""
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
    mujoco_version: str
    frames: tuple[tuple[float, np.ndarray], ...] = ()
    """(time, MuJoCo qpos) every ``frame_dt`` of the walk, when asked (for rendering)."""
    log: dict[str, np.ndarray] | None = None
    """At every control update: ``t`` [s], ``stance`` (0: the description's stance foot, 1: the
    other), ``q``, ``dq`` in the stance side's coordinates (the analytic model's), ``tau`` [N m]
    the law's torques in the stance side's roles, and ``theta`` the phase variable."""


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
                   settings: MujocoSettings | None = None, progress: Callable[[int, int], None] | None = None) -> RobotMujocoWalk:
    """``steps`` footstrikes of the gait ``zd.gait`` on MuJoCo (module docstring), on the
    validation preset's contact or the ``timestep`` [s], ``solref`` and ``foot_radius`` [m] given
    (the control period a whole number of timesteps); with ``frame_dt`` [s], MuJoCo's qpos every
    ``frame_dt`` too (``RobotMujocoWalk.frames``). ``old_foot_frictionless``: the counterfactual
    in which the old stance foot's contact is normal-only (condim 1) from the new foot's first
    contact until it lifts, as the three-link walker's ``mujoco.old_foot_frictionless``. With
    ``settings`` (a gait file's ``mujoco`` section: ``engine.settings.MujocoSettings``), the model
    is written from it (``robot_mjcf.robot_xml``), and its control period and
    ``old_foot_frictionless`` are the walk's (the other arguments' values are then not used).
    ``progress(k, steps)`` is called after each footstrike."""
    robot, gait = model.robot, zd.gait
    if settings is not None:
        control_dt, old_foot_frictionless = settings.control_dt, settings.old_foot_frictionless
        mj = mujoco.MjModel.from_xml_string(rm.robot_xml(robot, settings=settings))
    else:
        xml_robot = robot if foot_radius is None else rm.with_foot_radius(robot, foot_radius)
        mj = mujoco.MjModel.from_xml_string(rm.robot_xml(xml_robot, timestep, solref))
    data = mujoco.MjData(mj)
    index = rm.RobotIndex.of(robot)
    addr = index.addresses(mj)
    h = float(mj.opt.timestep)
    per_tick = max(1, int(round(control_dt / h)))
    if abs(per_tick * h - control_dt) > 1e-9 * control_dt:
        raise ValueError(f"walk_on_mujoco: the control period {control_dt:g} s is not a whole number of timesteps {h:g} s")
    tau_c = float(mj.geom_solref[mj.geom(robot.feet[0].name).id][0])
    # start: just after the impact of the periodic orbit, foot a (the description's stance side) on the floor
    q_minus, dq_minus = fixed_point_state(zd)
    imp = model.impact(q_minus, dq_minus)
    stance = 0
    qpos, qvel, _ = rm.mujoco_state(model, index, imp.q_plus, imp.dq_plus, stance)
    data.qpos[addr], data.qvel[addr] = qpos, qvel
    mujoco.mj_forward(mj, data)
    feet = [robot.feet[0].name, robot.feet[1].name] if robot.feet[0].name == robot.stance else [robot.feet[1].name, robot.feet[0].name]
    foot_geom = [mj.geom(f).id for f in feet]
    foot_site = [mj.site(f"{f}_tip").id for f in feet]
    floor = mj.geom("floor").id
    # each role's actuator on each stance side: the role's link, or its swapped link
    role_links = [k.name for k in robot.links if k.joint is not None and k.joint.actuated]
    motor = [[mj.actuator(f"{robot.link(name if side == 0 else robot.swapped(name)).joint.name}_motor").id  # type: ignore[union-attr]
              for name in role_links] for side in (0, 1)]
    hip0 = index.root_height
    vel6 = np.zeros(6)

    def state(side: int):
        return rm.robot_state(model, index, data.qpos[addr], data.qvel[addr], side)

    def foot_contact(side_foot: int) -> tuple[bool, float]:
        deepest = 0.0
        found = False
        for i in range(data.ncon):
            c = data.contact[i]
            if {c.geom1, c.geom2} == {foot_geom[side_foot], floor}:
                found, deepest = True, max(deepest, -float(c.dist))
        return found, deepest

    def site_speed(side_foot: int) -> float:
        mujoco.mj_objectVelocity(mj, data, mujoco.mjtObj.mjOBJ_SITE, foot_site[side_foot], vel6, 0)
        return float(math.hypot(vel6[3], vel6[5]))

    strikes: list[RobotFootstrike] = []
    ticks: list[tuple[float, np.ndarray]] = []
    pending: _Open | None = None
    strike_times: list[float] = []
    step_start = 0.0
    tau = np.zeros(len(role_links))
    contype0, conaff0, condim0 = mj.geom_contype.copy(), mj.geom_conaffinity.copy(), mj.geom_condim.copy()
    enabled = [True, True]
    armed = False  # the swing foot's contact is back on, past the stance foot: its next contact is a footstrike
    grazes, graze_depth, was_below = 0, 0.0, False

    def enable(side_foot: int, on: bool) -> None:
        g = foot_geom[side_foot]
        mj.geom_contype[g], mj.geom_conaffinity[g] = (contype0[g], conaff0[g]) if on else (0, 0)
        mj.geom_condim[g] = condim0[g]  # an old foot made frictionless gets its friction back once it lifts
        enabled[side_foot] = on

    k = 0
    frames: list[tuple[float, np.ndarray]] = []
    log: dict[str, list] = {"t": [], "stance": [], "q": [], "dq": [], "tau": [], "theta": []}
    fell, reason = False, None
    while len(strikes) < steps:
        if k % per_tick == 0:
            q, dq = state(stance)
            tau = torque(model, gait, gains, q, dq)
            for key, v in (("t", float(data.time)), ("stance", stance), ("q", q), ("dq", dq), ("tau", tau),
                           ("theta", float(gait.theta_of(q)))):
                log[key].append(v)
            data.ctrl[:] = 0.0
            data.ctrl[motor[stance]] = tau
            ticks.append((float(data.time), data.ctrl.copy()))  # the physical motors' torques
        q_before, dq_before = state(stance)
        pre = (float(data.time), q_before, dq_before, data.qpos.copy(), data.qvel.copy())
        mujoco.mj_step(mj, data)
        k += 1
        if frame_dt is not None and float(data.time) >= len(frames) * frame_dt:
            frames.append((float(data.time), data.qpos.copy()))
        swing = 1 - stance
        if pending is None:
            if enabled[swing]:
                touching, _ = foot_contact(swing)
                if not touching and not armed:  # the old stance foot has let go: off until it is past the stance foot
                    enable(swing, False)
            else:
                site, base = data.site_xpos[foot_site[swing]], data.site_xpos[foot_site[stance]]
                below = bool(site[2] < 0.0)
                if below:
                    graze_depth = max(graze_depth, -float(site[2]))
                grazes += int(below and not was_below)
                was_below = below
                if gait.phase(gait.theta_of(state(stance)[0])) >= GUARD_PHASE and site[2] > 0.0 and site[0] > base[0]:
                    enable(swing, True)
                    armed = True
                touching = False
            if enabled[swing] and armed and touching:
                # the pre-impact state: the physics state before this step, in the old stance side's coordinates
                t_pre, q_pre, dq_pre, qpos_pre, qvel_pre = pre
                d_save = data.qpos.copy(), data.qvel.copy(), float(data.time)
                data.qpos[:], data.qvel[:] = qpos_pre, qvel_pre
                mujoco.mj_forward(mj, data)
                approach = site_speed(swing)
                data.qpos[:], data.qvel[:], data.time = d_save
                mujoco.mj_forward(mj, data)
                strike_times.append(t_pre)
                pending = _Open(t_pre, q_pre, dq_pre, approach, float(data.time))
                if old_foot_frictionless:
                    mj.geom_condim[foot_geom[stance]] = 1  # the old stance foot: normal-only until it lifts
                stance = swing  # the law now walks on the new foot; the old one keeps its contact until it lifts
                armed = False
        else:
            _, depth = foot_contact(stance)
            pending.peak = max(pending.peak, depth)
            pending.old_steps += int(foot_contact(1 - stance)[0])
            elapsed = float(data.time) - pending.t_contact
            speed = site_speed(stance)
            prev = pending.last
            pending.last = (float(data.time), speed)
            end, capped = None, False
            if elapsed >= TRANSIENT_MIN_S:
                if prev is not None and speed > prev[1]:
                    end = prev[0]
                elif speed <= TRANSIENT_SPEED_FRACTION * max(pending.approach, 1e-6):
                    end = float(data.time)
                elif elapsed >= TRANSIENT_MAX_TIMECONSTS * tau_c:
                    end, capped = float(data.time), True
            if end is not None:
                ideal = model.impact(pending.q_pre, pending.dq_pre)
                roles = [(t, ctrl[motor[stance]]) for t, ctrl in ticks]  # each tick's torques in the new stance side's roles
                q_id, dq_id = _carry(model, ideal.q_plus, ideal.dq_plus, roles, pending.t_pre, float(data.time))
                q_mj, _dq = state(stance)
                _, _qv, T = rm.mujoco_state(model, index, q_mj, np.zeros(model.n), stance)
                v_mj = np.linalg.solve(T, data.qvel[addr])  # (dq, stance foot velocity)
                v_id = np.concatenate([dq_id, [0.0, 0.0]])
                de = model.extended_mass_matrix(q_mj)
                dv = v_mj - v_id
                err = math.sqrt(max(float(dv @ de @ dv), 0.0) / float(v_id @ de @ v_id))
                strikes.append(RobotFootstrike(len(strikes) + 1, pending.t_pre, float(data.time), err, pending.approach, pending.peak,
                                               capped, pending.old_steps))
                pending = None
                step_start = float(data.time)
                if progress is not None:
                    progress(len(strikes), steps)
        root_z = float(data.qpos[addr[1]]) + hip0
        if root_z < HIP_MIN_FRACTION * hip0:
            fell, reason = True, f"after {len(strikes)} footstrikes: the hip dropped below {HIP_MIN_FRACTION:g} of its standing height"
            break
        if float(data.time) - step_start > max_step_time and pending is None:
            fell, reason = True, f"after {len(strikes)} footstrikes: a step longer than {max_step_time:g} s"
            break
    periods = tuple(float(b - a) for a, b in zip(strike_times, strike_times[1:]))
    return RobotMujocoWalk(tuple(strikes), fell, reason, float(data.time), periods, grazes, graze_depth, mujoco.__version__,
                           tuple(frames), {key: np.array(v, dtype=float) for key, v in log.items()})
