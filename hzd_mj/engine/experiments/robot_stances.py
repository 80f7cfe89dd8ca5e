"""A described robot's walk, stance by stance, against the HZD orbit: how deep the stance foot
sinks, how the floor's force on it compares with the orbit's ground reaction at the same phase,
and how far its contact point slips (the three-link run's ``mujoco.stances``,
``engine.experiments.comparison``), from the walk's log at every control tick, on any engine.

A stance runs from the end of a footstrike's transient (the walk's start for the first) to the
next footstrike's pre-impact state (the walk's end for the last); one of fewer than five control
ticks has no entry. At every tick of it:

* penetration: the stance foot's deepest contact penetration as the engine reports it [m] (0
  where the engine has dropped the contact at that tick);
* force error: the engine's floor force on the stance foot less the orbit's ground reaction
  (``hzd.robot_zero_dynamics.orbit``: the pinned model on the orbit) at the tick's phase s,
  over M g; RMS over the ticks with s in [0, 1];
* slip: the velocity of the foot's material contact point, integrated over the ticks at which
  the floor pushes on the foot. The foot point (the model's pivot) is the sphere's point on the
  link's axis, so its centre is c = p + radius e (e the unit vector from the foot point toward
  the link's proximal point), and the material point touching the floor is c - (0, radius):
  its x velocity is v_p,x + radius omega (e_z - 1), omega the link's rate about +y. A foot
  that rolls without slipping has none: the rolling moves the contact's place, not the
  material point;
* contact drops: the ticks inside the stance at which the engine has no contact on the stance
  foot at all (its force 0).

The foot's centre velocity and angular rate come from the analytic model at the logged state
(``robot_mjcf.mujoco_state``'s map from the robot's coordinates to MuJoCo's), so that the same
numbers are computed the same way for MuJoCo, Drake and DART.
"""

from __future__ import annotations

import numpy as np

from ...hzd.robot_zero_dynamics import RobotZeroDynamics, orbit
from ...model.planar import PlanarModel
from ..mujoco import robot_mjcf as rm

__all__ = ["MIN_TICKS", "stances"]

MIN_TICKS = 5
"""A stance of fewer control ticks has no entry."""


def _contact_point_velocity(model: PlanarModel, index: rm.RobotIndex, q: np.ndarray, qvel: np.ndarray, side: int,
                            radius: float) -> float:
    """The x velocity [m/s] of the stance foot's material contact point at one tick: q and the
    engine's velocities ``qvel`` (``RobotIndex``'s order) with side ``side`` in stance, a foot
    sphere of ``radius`` [m]."""
    _, _, T = rm.mujoco_state(model, index, q, np.zeros(model.n), side)
    v = np.linalg.solve(T, qvel)
    dq, v_foot = v[:model.n], v[model.n:]
    link = model.robot.stance_foot.link
    d = model.point(q, f"{link}_proximal")  # from the stance foot's point (the model's origin)
    u = model.jacobian(q, f"{link}_proximal") @ dq
    omega = (u[0] * d[1] - u[1] * d[0]) / float(d @ d)  # the link's rate about +y: u = omega x d in the x-z plane
    e_z = float(d[1]) / float(np.sqrt(d @ d))
    return float(v_foot[0] + radius * omega * (e_z - 1.0))


def stances(model: PlanarModel, zd: RobotZeroDynamics, log: dict, footstrikes, foot_radius: float) -> list[dict]:
    """Each stance's entry (module docstring).

    Args:
      model, zd: the robot and its gait's zero dynamics (with an orbit).
      log: the walk's log (``RobotMujocoWalk.log``: t, stance, q, v, theta, force, depth).
      footstrikes: the walk's ``RobotFootstrike`` records, in order.
      foot_radius: the foot spheres' radius [m] the engine walked with.
    Returns:
      One dict a stance: ``step`` (1 for the walk's first), ``stance_side`` (0: the description's
      stance foot), ``steady_penetration_m`` (median for s in [0.25, 0.75], None without such a
      tick), ``max_penetration_m``, ``end_penetration_m``, ``normal_force_rms_error`` and
      ``tangential_force_rms_error`` (over M g), ``slip_m``, ``contact_drops``.
    """
    t = np.asarray(log["t"], dtype=float)
    if len(t) == 0:
        return []
    side = np.asarray(log["stance"]).astype(int)
    index = rm.RobotIndex.of(model.robot)
    gait = zd.gait
    mg = model.robot.total_mass * model.robot.gravity
    starts = [0.0] + [f.t_end for f in footstrikes]
    ends = [f.t_pre for f in footstrikes] + [float(t[-1])]
    dt = np.diff(t, prepend=t[0])
    out = []
    for k, (a, b) in enumerate(zip(starts, ends)):
        sel = np.flatnonzero((t >= a) & (t <= b))
        if len(sel) < MIN_TICKS:
            continue
        s = gait.phase(np.asarray(log["theta"], dtype=float)[sel])
        pen = np.asarray(log["depth"], dtype=float)[sel]
        force = np.asarray(log["force"], dtype=float)[sel]
        mid = (s >= 0.25) & (s <= 0.75)
        entry: dict = {"step": k + 1, "stance_side": int(side[sel[0]]),
                       "steady_penetration_m": float(np.median(pen[mid])) if np.any(mid) else None,
                       "max_penetration_m": float(np.max(pen)), "end_penetration_m": float(pen[-1]),
                       "normal_force_rms_error": None, "tangential_force_rms_error": None}
        inside = (s >= 0.0) & (s <= 1.0)
        if np.any(inside):
            diff = (force[inside] - orbit(zd, s[inside]).ground_force) / mg
            entry["normal_force_rms_error"] = float(np.sqrt(np.mean(diff[:, 1] ** 2)))
            entry["tangential_force_rms_error"] = float(np.sqrt(np.mean(diff[:, 0] ** 2)))
        pushed = force[:, 1] > 0.0
        entry["contact_drops"] = int(np.sum(~pushed))
        v = [_contact_point_velocity(model, index, np.asarray(log["q"][i], dtype=float), np.asarray(log["v"][i], dtype=float),
                                     int(side[i]), foot_radius) if on else 0.0 for i, on in zip(sel, pushed)]
        entry["slip_m"] = float(np.sum(np.array(v) * dt[sel]))
        out.append(entry)
    return out
