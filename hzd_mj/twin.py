"""The MuJoCo twin: the same biped with real ground contact, walked by the same controller.

MuJoCo's generalized coordinates are ``p = (root_x, root_z, root_pitch, hip_a, hip_b)``.
The hip is at ``hip_offset + (root_x, root_z)``. root_pitch is the torso angle from upright,
and hip_* is each leg's angle relative to the torso; every hinge turns about -y, so angles are
anticlockwise as seen by the camera. With leg ``k`` in stance, the seed coordinates are

    q1 = pitch + hip_k,  q2 = hip_other - hip_k,  q3 = pi - hip_k

and the stance foot (leg end, at distance r) is at ``hip + r (sin q1, -cos q1)``. The
control law is ``controller.ControlLaw``, the same object the analytic simulation
integrates. It is evaluated every ``control_dt`` on the seed state of the current stance leg,
and its output goes to the two hip motors through ``dynamics.MOTOR_FROM_U``.

The walk itself is ``fleet.run_fleet`` (``walk`` here is one simulation of it). Stepping
alternates between two modes:
* cruise: at each control tick one physics step, so that the logged contact forces belong to
  the logged state, then the rest of the tick in one call;
* fine: every physics step is logged. Fine mode runs from when the swing foot comes within
  ``APPROACH_HEIGHT`` of the ground (or ``LOOKAHEAD_S`` of reaching it) until the footstrike's
  transient is over and the old stance foot has left the ground.

Stance switches when the enabled swing foot's sphere is below the ground: the condition under
which MuJoCo generates the contact (tests/test_fleet.py checks it against mjData.contact). The
swing foot's contact is switched off (contype = conaffinity = 0) until it has passed the
stance foot and is above the ground. This is how the analytic model ignores the
straight-legged mid-stance scuff; every time that disabled foot dips below the ground is
counted as a graze. This module keeps the coordinates, the footstrike records and the
constants of the walk.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from . import dynamics
from .controller import ControllerParams
from .gait import BezierGait
from .mjcf import Indices
from .mujoco_settings import MujocoSettings
from .params import BipedParams

APPROACH_HEIGHT = 5e-4
"""Swing-foot sphere height [m] below which every physics step is logged (fine mode)."""
LOOKAHEAD_S = 0.003
"""... or when the swing foot would reach the ground within this time at its descent speed [s]
(three control periods, so the last state before contact is always in the fine log)."""
REBOUND_HEIGHT = 1e-4
"""A stance foot whose sphere rises more than this [m] above the ground has rebounded (the
micrometre flicker of a resting soft contact is not a rebound)."""
TRANSIENT_SPEED_FRACTION = 0.001
"""A footstrike transient is over at the latest when the new foot's contact point moves slower
than this fraction of its approach speed (see ``_advance_strike`` and docs/metrics.md)."""
TRANSIENT_MIN_S = 2e-4
"""Earliest end of a transient after first contact [s] (a few physics steps)."""
TRANSIENT_MAX_TIMECONSTS = 25.0
"""Latest end of a transient, in solref time constants (then compared as it is, flagged)."""
OLD_FOOT_TIMEOUT_S = 0.05
"""The old stance foot must leave the ground within this time after the strike [s]."""
FLIGHT_MAX_S = 0.05
"""No foot in contact for this long [s] is a fall (loss of contact)."""
HIP_MIN_FRACTION = 0.5
"""Fall when the hip is below this fraction of r above the ground."""
TORSO_TILT_MAX = 0.5 * math.pi
"""Fall when the torso is further than this from upright [rad]."""
STEP_TIME_FACTOR = 3.0
"""A step longer than this many analytic periods is a fall (time limit)."""


# ---------------------------------------------------------------------------------------
# coordinates


def seed_state(qpos: np.ndarray, qvel: np.ndarray, idx: Indices, stance) -> tuple[np.ndarray, np.ndarray]:
    """Seed coordinates (q, dq) of MuJoCo's state with leg ``stance`` (0 = a, 1 = b) in stance.

    Broadcasts: qpos, qvel of shape (..., nq) with stance a scalar or of shape (...).
    """
    qpos, qvel = np.asarray(qpos), np.asarray(qvel)
    b = np.asarray(stance) == 1
    pitch, dpitch = qpos[..., idx.qpos[2]], qvel[..., idx.dof[2]]
    ha, hb = qpos[..., idx.qpos[3]], qpos[..., idx.qpos[4]]
    dha, dhb = qvel[..., idx.dof[3]], qvel[..., idx.dof[4]]
    hs, hw = np.where(b, hb, ha), np.where(b, ha, hb)
    dhs, dhw = np.where(b, dhb, dha), np.where(b, dha, dhb)
    q = np.stack([pitch + hs, hw - hs, math.pi - hs], axis=-1)
    dq = np.stack([dpitch + dhs, dhw - dhs, -dhs], axis=-1)
    return q, dq


def mujoco_state(
    q: np.ndarray,
    dq: np.ndarray,
    stance: int,
    foot: np.ndarray,
    idx: Indices,
    params: BipedParams,
    foot_velocity=(0.0, 0.0),
    nq: int = 5,
) -> tuple[np.ndarray, np.ndarray]:
    """MuJoCo (qpos, qvel) of seed state (q, dq) with the stance leg-end at world ``foot`` (x, z)."""
    r = params.r
    hs, dhs = math.pi - q[2], -dq[2]
    pitch, dpitch = q[0] - hs, dq[0] - dhs
    hw, dhw = q[1] + hs, dq[1] + dhs
    hip = np.array([foot[0] - r * math.sin(q[0]), foot[1] + r * math.cos(q[0])])
    vhip = np.array(foot_velocity) + r * np.array([-math.cos(q[0]), -math.sin(q[0])]) * dq[0]
    qpos, qvel = np.zeros(nq), np.zeros(nq)
    qpos[idx.qpos[0]], qpos[idx.qpos[1]] = hip[0] - idx.hip_offset[0], hip[1] - idx.hip_offset[1]
    qpos[idx.qpos[2]], qpos[idx.qpos[3 + stance]], qpos[idx.qpos[4 - stance]] = pitch, hs, hw
    qvel[idx.dof[0]], qvel[idx.dof[1]] = vhip
    qvel[idx.dof[2]], qvel[idx.dof[3 + stance]], qvel[idx.dof[4 - stance]] = dpitch, dhs, dhw
    return qpos, qvel


def start_state(q, dq, idx: Indices, params: BipedParams, rho: float, nq: int = 5):
    """MuJoCo (qpos, qvel) of seed state (q, dq), leg a in stance, its sphere resting on the
    ground at x = 0 (sphere bottom = tip_z + rho cos q1 - rho = 0)."""
    tip_z = rho * (1.0 - math.cos(q[0]))
    return mujoco_state(q, dq, 0, np.array([0.0, tip_z]), idx, params, (0.0, 0.0), nq)


def coordinate_jacobian(q: np.ndarray, dq: np.ndarray, idx: Indices, stance: int, params: BipedParams):
    """``J = d qe / d p`` (5, 5) and ``dJ/dt dp`` (5,): analytic extended coordinates
    ``qe = (q1, q2, q3, x_e, y_e)`` from MuJoCo's p (columns in MuJoCo's dof order)."""
    r = params.r
    c1, s1 = math.cos(q[0]), math.sin(q[0])
    x, z, pitch, hs, hw = idx.dof[0], idx.dof[1], idx.dof[2], idx.dof[3 + stance], idx.dof[4 - stance]
    jac = np.zeros((5, 5))
    jac[0, [pitch, hs]] = 1.0
    jac[1, hw], jac[1, hs] = 1.0, -1.0
    jac[2, hs] = -1.0
    jac[3, x], jac[3, pitch], jac[3, hs] = 1.0, r * c1, r * c1  # x_e = x_hip + r sin q1
    jac[4, z], jac[4, pitch], jac[4, hs] = 1.0, r * s1, r * s1  # y_e = z_hip - r cos q1
    jd = np.array([0.0, 0.0, 0.0, -r * s1 * dq[0] ** 2, r * c1 * dq[0] ** 2])
    return jac, jd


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


# ---------------------------------------------------------------------------------------
# the walk


@dataclass
class Recorder:
    """Growable column store of per-sample logs (numpy arrays at the end)."""

    columns: dict[str, list] = field(default_factory=dict)

    def add(self, **values) -> None:
        for key, value in values.items():
            self.columns.setdefault(key, []).append(value)

    def arrays(self) -> dict[str, np.ndarray]:
        return {k: np.asarray(v) for k, v in self.columns.items()}

    @staticmethod
    def from_rows(rows: list[dict]) -> "Recorder":
        """A recorder holding ``rows`` (dicts with the same keys), added in order."""
        rec = Recorder()
        if rows:
            rec.columns = {k: [r[k] for r in rows] for k in rows[0]}
        return rec

    def __len__(self) -> int:
        return len(next(iter(self.columns.values()))) if self.columns else 0


@dataclass
class FootStrike:
    """One footstrike in MuJoCo, with the fine log around it (every physics step)."""

    index: int
    new_leg: int  # 0 = a, 1 = b
    t_pre: float  # last state before the new foot's first contact [s]
    qpos_pre: np.ndarray
    qvel_pre: np.ndarray
    ctrl_pre: np.ndarray
    t_contact: float  # first state with the contact
    fine: Recorder = field(default_factory=Recorder)
    t_transient_end: float | None = None
    transient_capped: bool = False
    t_old_liftoff: float | None = None
    old_liftoff_velocity: float | None = None  # [m/s] vertical velocity of the old foot's tip then
    approach_speed: float = 0.0  # [m/s] new foot contact-point speed just before contact
    rebounds: int = 0  # times the new stance foot left the ground again during its stance
    done: bool = False
    last_speed: tuple[float, float] | None = None  # (t, contact-point speed) of the previous fine sample
    qpos_guard: np.ndarray | None = None  # state interpolated to the instant the new foot reaches the
    qvel_guard: np.ndarray | None = None  # ground (hzd_mj.fleet only: the Poincaré section)


@dataclass
class TwinResult:
    """A MuJoCo walk: tick log (every control update), footstrikes and how it ended."""

    log: dict[str, np.ndarray]
    strikes: list[FootStrike]
    fell: bool
    fall_reason: str | None
    grazes: list[dict]  # each: step, t_start, depth_m
    warnings: dict[str, int]
    wall_time_s: float
    simulated_s: float
    physics_steps: int

    @property
    def steps_completed(self) -> int:
        return sum(1 for s in self.strikes if s.done)


def foot_kinematics(qpos, qvel, idx: Indices, params: BipedParams, rho: float):
    """Per leg: sphere-bottom height [m], leg-end x [m], and the contact point's material
    velocity (vx, vz) [m/s] (sphere of radius rho centred r - rho from the hip).

    Works on one state (floats) or on arrays of states (qpos, qvel of shape (n, nq)).
    """
    r = params.r
    if isinstance(qpos, (list, tuple)) or np.ndim(qpos) == 1:  # one state: Python floats
        cos, sin = math.cos, math.sin
        p = [float(qpos[i]) for i in idx.qpos]
        v = [float(qvel[i]) for i in idx.dof]
    else:
        cos, sin = np.cos, np.sin
        p = [qpos[..., i] for i in idx.qpos]
        v = [qvel[..., i] for i in idx.dof]
    hx, hz = p[0] + idx.hip_offset[0], p[1] + idx.hip_offset[1]
    vx, vz = v[0], v[1]
    out = []
    for leg in (0, 1):
        a = p[2] + p[3 + leg]
        da = v[2] + v[3 + leg]
        sa, ca = sin(a), cos(a)
        bottom = hz - (r - rho) * ca - rho
        tip_x = hx + r * sa
        cvx = vx + (r - rho) * ca * da + rho * da
        cvz = vz + (r - rho) * sa * da
        out.append((bottom, tip_x, cvx, cvz))
    return out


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
) -> TwinResult:
    """Walk ``steps`` footstrikes from the post-impact seed state (q+, dq+), leg a in stance.

    The stance foot's sphere starts resting on the ground at x = 0; the swing foot's contact
    is off until it passes the stance foot. This is one simulation of ``fleet.run_fleet`` on
    the serial path (the walk's one implementation); ``progress(k, steps)`` is called after
    each footstrike. MuJoCo's warning messages are captured into the fall reason instead of
    going to stderr or a log file.
    """
    from .fleet import Start, run_fleet

    messages: list[str] = []
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(messages.append)
    try:
        start = Start(tuple(float(v) for v in q_plus), tuple(float(v) for v in dq_plus), steps)
        report = None if progress is None else (lambda _i, done, n: progress(done, n))
        (result,) = run_fleet([model], [settings], [start], gait, gains, params, period_s, "serial", 1, report)
    finally:
        mujoco.set_mju_user_warning(previous)
    if result.fall_reason and "MuJoCo instability warning" in result.fall_reason:
        detail = f" ({messages[0].strip()})" if messages else ""
        result.fall_reason = result.fall_reason.replace(
            "MuJoCo instability warning", f"MuJoCo instability warning: {', '.join(result.warnings)}{detail}"
        )
    return result


def _advance_strike(strike: FootStrike, sample: dict, releasing, transient_max: float, settings) -> None:
    """Decide when the transient of a footstrike is over.

    It ends at the first local minimum of the new foot's contact-point speed after first
    contact, the instant the foot comes to rest. This is the moment a plastic impact idealizes.
    A soft contact comes back out of its penetration afterwards, slowly when overdamped and as
    a rebound when underdamped. The transient also ends if the speed falls below
    TRANSIENT_SPEED_FRACTION of the approach speed, or at the cap ``transient_max``.
    """
    if strike.t_transient_end is not None:
        return
    leg = strike.new_leg
    elapsed = sample["t"] - strike.t_contact
    speed = math.hypot(*sample["cvel"][leg])
    prev = strike.last_speed
    strike.last_speed = (sample["t"], speed)
    if elapsed < TRANSIENT_MIN_S or not sample["contact"][leg]:
        return
    if prev is not None and speed > prev[1]:
        strike.t_transient_end = prev[0]
    elif speed <= TRANSIENT_SPEED_FRACTION * max(strike.approach_speed, 1e-6):
        strike.t_transient_end = sample["t"]
    elif elapsed >= transient_max:
        strike.t_transient_end = sample["t"]
        strike.transient_capped = True
