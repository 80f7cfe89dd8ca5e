"""MuJoCo against the HZD ideal, footstrike by footstrike (the reason this project exists).

For each footstrike in the twin:

* pre-impact state: the last physics state before the new foot's first contact, in seed
  coordinates of the old stance leg;
* ideal: the rigid plastic impact map at that state (``impact.impact_details``), and a second
  reference in which both feet are unilateral Coulomb contacts
  (``impact.impact_two_contacts``);
* the transient: from first contact to the first physics step at which the new foot's contact
  point moves slower than ``footstrike.TRANSIENT_SPEED_FRACTION`` of its approach speed (capped at
  ``footstrike.TRANSIENT_MAX_TIMECONSTS`` solref time constants; ``transient_capped`` says so);
* the ideal post-impact state is carried through the same interval by the pinned analytic
  model under the motor torques MuJoCo applied (``simulate.propagate_zoh`` with the recorded
  inputs). MuJoCo's state at the end of the transient is then compared with it, so gravity
  and the motors cancel out and only the contact model remains (``velocity_error``). A second
  figure, ``velocity_error_closed_loop``, carries the ideal state with the control law itself.
  It includes how the controller reacts to a smeared impact instead of an instantaneous one;
* velocity error: ``sqrt(dv' M dv / v' M v)``, the kinetic-energy metric, with M MuJoCo's
  mass matrix (equal to the analytic one to 1e-9) and v the ideal velocity in MuJoCo's
  coordinates with the new stance foot at rest.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any, cast, ClassVar

import numpy as np

from ...errors import InfeasibleImpactError
from ...hzd import controller, zero_dynamics
from ...hzd.controller import ControlLaw
from ...hzd.gait import BezierGait
from ...hzd.budget_model import control_sampling_gain, orbit_energy
from ...hzd.simulate import propagate_zoh
from ...model import dynamics, impact
from ...model.params import BipedParams
from . import budget
from .budget import BudgetStep, BudgetUnavailable, FootstrikeTerms, GaitBudget
from ..mujoco.coordinates import coordinate_jacobian, mujoco_state, seed_state, stopped_state, tip_state
from ..walk.footstrike import FootStrike
from ..mujoco.mjcf import Indices
from ..settings import MujocoSettings
from ..walk.walker import WalkResult

__all__ = ["StrikeComparison", "WalkComparison", "WalkSummary", "compare", "compare_strike"]


@dataclass(frozen=True, eq=False)
class StrikeComparison:
    """One MuJoCo footstrike against the rigid impact map (``compare_strike``; docs/metrics.md,
    ``mujoco.impacts``). Seed-coordinate states are (3,) arrays [rad] or [rad/s]; impulses (2,)
    arrays (x, z) [N s]. ``as_dict()`` gives the metrics' record: every field under its own
    name, in this order, then ``terms``' record (its ``zeta_*`` keys) when there is one."""

    index: int  # the footstrike's number in the walk (1 for the first)
    new_stance_leg: str  # "a" or "b"
    t_pre_s: float  # [s] time of the last state before the new foot's first contact
    q_minus: np.ndarray  # (3,) [rad] the pre-impact seed configuration (old stance leg)
    dq_minus: np.ndarray  # (3,) [rad/s] its rates
    old_foot_speed_pre_mps: float  # [m/s] the old stance foot's contact-point speed then
    dq_plus_ideal: np.ndarray  # (3,) [rad/s] the rigid impact map's post-impact rates
    dq_plus_two_contact: np.ndarray | None  # (3,) [rad/s] the two-contact (LCP) impact's; None without a consistent mode
    two_contact_modes: dict[str, Any] | None  # that impact's contact modes: {"new", "old", "solutions"}
    dq_end_mujoco: np.ndarray  # (3,) [rad/s] MuJoCo's seed rates at the end of the transient
    dq_end_ideal: np.ndarray  # (3,) [rad/s] the ideal's, carried to the same instant under MuJoCo's torques
    velocity_error: float  # kinetic-energy-metric error of MuJoCo's velocity against the ideal's (dimensionless)
    velocity_error_two_contact: float | None  # the same against the two-contact impact
    velocity_error_closed_loop: float | None  # the same against the ideal carried by the control law (None: it diverged)
    velocity_error_seed_norm: float  # |dq_mj - dq_id| / |dq_id| in seed coordinates (dimensionless)
    energy_loss_impact_ideal_J: float  # [J] kinetic energy the rigid impact dissipates
    energy_loss_ideal_J: float  # [J] kinetic energy the ideal loses over the transient
    energy_loss_mujoco_J: float  # [J] kinetic energy MuJoCo loses over it
    energy_loss_ratio: float | None  # MuJoCo's loss / the ideal's (None: the ideal loses none)
    contact_dissipation_J: float  # [J] mechanical energy the contact dissipated (motor work added back)
    impulse_ideal_Ns: np.ndarray  # (2,) [N s] the rigid impact's impulse
    impulse_new_foot_Ns: np.ndarray  # (2,) [N s] MuJoCo's impulse on the new foot over the transient
    impulse_old_foot_Ns: np.ndarray  # (2,) [N s] and on the old foot
    impulse_smooth_ideal_Ns: np.ndarray  # (2,) [N s] the ideal's ground force integrated over the transient
    impulse_total_error: float  # |total MuJoCo impulse - total ideal| / |rigid impulse| (dimensionless)
    impact_duration_s: float  # [s] first contact to the end of the transient
    transient_capped: bool  # the transient ended at its cap, not at rest
    approach_speed_mps: float  # [m/s] the new foot's contact-point speed just before contact
    restitution: float | None  # separating speed / approach speed (None: no approach)
    slip_transient_m: float  # [m] the new foot's contact-point slip over the transient
    old_foot_liftoff_after_s: float | None  # [s] first contact to the old foot's lift-off (None: it did not lift)
    old_foot_liftoff_velocity_mps: float | None  # [m/s] the old foot tip's vertical velocity then
    old_foot_liftoff_velocity_ideal_mps: float  # [m/s] the rigid impact's old-foot vertical velocity
    old_foot_velocity_at_transient_end_mps: float  # [m/s] the old foot's vertical contact-point velocity at the transient's end
    peak_penetration_m: float  # [m] the new foot's deepest penetration after first contact
    output_error_rad: float  # [rad] |y| of the virtual constraints at the end of the transient
    output_rate_error_radps: float  # [rad/s] |dy| there
    terms: FootstrikeTerms | None = None  # the footstrike in zero-dynamics coordinates (with the gait's zero dynamics)

    def as_dict(self) -> dict[str, Any]:
        """The metrics' ``mujoco.impacts`` record."""
        out = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "terms"}
        if self.terms is not None:
            out.update(self.terms.as_dict())
        return out


@dataclass(frozen=True, eq=False)
class WalkSummary:
    """The summary of a MuJoCo walk's comparison (``compare``; docs/metrics.md,
    ``mujoco.summary``). ``as_dict()``: every field under its own name, in this order; the
    ``pre_impact_state_*`` three only when set (a gait with an orbit and a footstrike)."""

    median_velocity_error: float | None  # median of the footstrikes' velocity_error (dimensionless; None: none)
    worst_velocity_error: float | None  # their largest
    median_velocity_error_two_contact: float | None  # median velocity_error_two_contact
    energy_loss_ratio: float | None  # median energy_loss_ratio
    max_penetration_m: float  # [m] deepest penetration of any footstrike or stance
    steady_penetration_m: float | None  # [m] median mid-stance penetration
    hip_drift_per_step_m: float | None  # [m] slope of the pre-impact hip height over the footstrikes
    end_penetration_m: float | None  # [m] median stance-foot penetration at the end of the stances
    end_penetration_growth_per_step_m: float | None  # [m] its slope per step
    period_s: float  # [s] median time between first contacts (nan: fewer than two)
    speed_mps: float | None  # [m/s] median step length / period
    step_length_m: float  # [m] median step length (nan: fewer than two footstrikes)
    analytic_period_s: float  # [s] the zero dynamics' period
    analytic_speed_mps: float  # [m/s] and speed
    analytic_step_length_m: float  # [m] and step length
    median_restitution: float | None  # median restitution (dimensionless)
    median_impact_duration_s: float | None  # [s] median impact_duration_s
    rebounds: int  # times a stance foot left the ground again during its stance
    grazes: int  # dips of a disabled swing foot below the ground
    max_graze_depth_m: float  # [m] the deepest of them
    pre_impact_state_mujoco: np.ndarray | None = None  # (6,) [rad, rad/s] median seed pre-impact state of the later half
    pre_impact_state_analytic: np.ndarray | None = None  # (6,) [rad, rad/s] the orbit's pre-impact state
    pre_impact_state_error: float | None = None  # max |mujoco - analytic| of the two (mixed units: rad and rad/s)

    OPTIONAL: ClassVar[tuple[str, ...]] = ("pre_impact_state_mujoco", "pre_impact_state_analytic", "pre_impact_state_error")
    """The fields ``as_dict()`` leaves out when None."""

    def as_dict(self) -> dict[str, Any]:
        """The metrics' ``mujoco.summary``."""
        return {f.name: getattr(self, f.name) for f in fields(self)
                if not (f.name in self.OPTIONAL and getattr(self, f.name) is None)}


@dataclass(frozen=True, eq=False)
class WalkComparison:
    """A MuJoCo walk against the HZD ideal (``compare``): every footstrike, every stance, the
    summary and, for a gait with an orbit and at least four footstrikes, the gait budget.
    ``as_dict()``: ``{"impacts", "stances", "summary"}`` and ``"gait_budget"`` when there is one,
    each as the metrics write it."""

    impacts: list[StrikeComparison]  # the done footstrikes, in order
    stances: list[dict[str, Any]]  # per stance of at least five ticks: step, stance_leg, penetrations [m], force errors, slip_m [m]
    summary: WalkSummary
    gait_budget: GaitBudget | BudgetUnavailable | None = None  # None: no orbit, or fewer than four footstrikes

    def as_dict(self) -> dict[str, Any]:
        """The comparison as metrics.json's ``mujoco`` section holds it."""
        out: dict[str, Any] = {"impacts": [i.as_dict() for i in self.impacts], "stances": [dict(s) for s in self.stances],
                               "summary": self.summary.as_dict()}
        if self.gait_budget is not None:
            out["gait_budget"] = self.gait_budget.as_dict()
        return out

def _mass_matrix_p(q, dq, idx: Indices, stance: int, params: BipedParams) -> np.ndarray:
    """MuJoCo-coordinate mass matrix from the analytic De: M_p = J' De J."""
    jac, _ = coordinate_jacobian(q, dq, idx, stance, params)
    return jac.T @ dynamics.extended_mass_matrix(q, params) @ jac


def _ke_error(v_mj, v_id, m):
    dv = v_mj - v_id
    return float(math.sqrt(max(dv @ m @ dv, 0.0) / max(v_id @ m @ v_id, 1e-300)))


def _tip(qpos, idx: Indices, leg: int, params: BipedParams) -> np.ndarray:
    hx = qpos[idx.qpos[0]] + idx.hip_offset[0]
    hz = qpos[idx.qpos[1]] + idx.hip_offset[1]
    a = qpos[idx.qpos[2]] + qpos[idx.qpos[3 + leg]]
    return np.array([hx + params.r * math.sin(a), hz - params.r * math.cos(a)])


def compare_strike(
    strike: FootStrike,
    gait: BezierGait,
    gains: controller.ControllerParams,
    params: BipedParams,
    settings: MujocoSettings,
    idx: Indices,
    h: float,
    zd: zero_dynamics.ZeroDynamics | None = None,
) -> StrikeComparison:
    """All per-footstrike comparison metrics (see docs/metrics.md, ``mujoco.impacts``); with
    the gait's zero dynamics ``zd`` also the footstrike in its coordinates (``terms``:
    ``budget.footstrike_terms``).

    ``strike``: a done footstrike (its transient over) of a walk on a model with indices
    ``idx`` and physics timestep ``h`` [s]; ``gait``, ``gains``, ``params``: the walk's gait,
    PD gains and biped; ``settings``: its MuJoCo settings (friction, foot radius). Raises
    ``ValueError`` for a footstrike whose transient has not ended."""
    new, old = strike.new_leg, 1 - strike.new_leg
    if strike.t_transient_end is None:
        raise ValueError(f"compare_strike: footstrike {strike.index} has not ended its transient")
    fine = strike.fine.arrays()
    q_pre, dq_pre = seed_state(strike.qpos_pre, strike.qvel_pre, idx, old)
    det = impact.impact_details(q_pre, dq_pre, params)
    mu_old = 0.0 if settings.old_foot_frictionless else settings.friction
    try:
        lcp = impact.impact_two_contacts(q_pre, dq_pre, params, settings.friction, mu_old)
    except InfeasibleImpactError:  # no consistent contact mode: reported as null
        lcp = None
    t_end = strike.t_transient_end
    i_end = int(np.searchsorted(fine["t"], t_end - 0.5 * h))
    i_end = min(i_end, len(fine["t"]) - 1)
    q_mj, dq_mj = seed_state(fine["qpos"][i_end], fine["qvel"][i_end], idx, new)
    law = ControlLaw(gait, gains, params)
    is_tick = fine["tick"].astype(bool)
    ticks = fine["t"][is_tick]
    u_ticks = (dynamics.U_FROM_MOTOR @ fine["ctrl"][is_tick][:, [new, old]].T).T  # MuJoCo's torques
    ctrl = strike.ctrl_pre
    u0 = dynamics.U_FROM_MOTOR @ np.array([ctrl[new], ctrl[old]])

    def carried(dq_plus, closed_loop=False):  # may raise FloatingPointError if the model diverges
        inputs = None if closed_loop else u_ticks
        return propagate_zoh(law, det.q_plus, dq_plus, strike.t_pre, t_end, ticks, u0, inputs)

    ideal = carried(det.dq_plus)
    foot_end = _tip(fine["qpos"][i_end], idx, new, params)
    m_p = _mass_matrix_p(q_mj, dq_mj, idx, new, params)
    v_mj = fine["qvel"][i_end]

    def error_against(prop) -> tuple[float, float]:
        _, v_id = mujoco_state(prop.q[-1], prop.dq[-1], new, foot_end, idx, params)
        ke = _ke_error(v_mj, v_id, m_p)
        rel = float(np.linalg.norm(dq_mj - prop.dq[-1]) / np.linalg.norm(prop.dq[-1]))
        return ke, rel

    ke_err, rel_err = error_against(ideal)
    try:
        closed_err = error_against(carried(det.dq_plus, closed_loop=True))[0]
    except FloatingPointError:  # the control law on the ideal state diverged: no closed-loop figure
        closed_err = None
    lcp_err = None
    if lcp is not None:
        lcp_err = error_against(carried(lcp.dq_plus))[0]
    # kinetic energy lost over [t_pre, t_end]: MuJoCo against the ideal carried under the same torques
    ke_mj = fine["energy"][:, 1]
    ke_pre = float(ke_mj[0])
    ke_id_end = float(dynamics.kinetic_energy(ideal.q[-1], ideal.dq[-1], params))
    loss_mj = ke_pre - float(ke_mj[i_end])
    loss_ideal = ke_pre - ke_id_end
    # mechanical energy the contact dissipated (motor work added back; includes the sinking)
    hips = [idx.dof[3], idx.dof[4]]
    dt = np.diff(fine["t"][: i_end + 1])
    work = float(np.sum(np.sum(fine["ctrl"][:i_end] * fine["qvel"][:i_end][:, hips], axis=1) * dt))
    energy = fine["energy"].sum(axis=1)
    dissipated = float(energy[0] - energy[i_end] + work)
    # impulses over the transient
    in_window = (fine["t"] >= strike.t_contact - 0.5 * h) & (fine["t"] <= t_end + 0.5 * h)
    force = fine["force"]  # (n, 2 legs, 2)
    imp_new = np.sum(force[in_window, new, :], axis=0) * h
    imp_old = np.sum(force[in_window, old, :], axis=0) * h
    grf = dynamics.ground_reaction_force(
        ideal.q, ideal.dq, dynamics.forward_dynamics(ideal.q, ideal.dq, ideal.u, params), params
    )
    smooth = np.trapezoid(grf, ideal.t, axis=0) if len(ideal.t) > 1 else np.zeros(2)
    total_ideal = det.impulse + smooth
    total_mj = imp_new + imp_old
    # contact-point motion of the new foot after the first contact
    after = fine["t"] >= strike.t_contact - 0.5 * h
    cv = fine["cvel"][:, new, :]
    approach_vz = -float(fine["cvel"][0, new, 1])
    separating = float(np.max(cv[after, 1], initial=0.0))
    pen = -np.where(fine["contact"][:, new], fine["dist"][:, new], 0.0)
    slip_transient = float(np.sum(cv[in_window, 0]) * h)
    y, dy = controller.outputs(gait, q_mj, dq_mj)
    terms = None
    if zd is not None:  # the footstrike in zero-dynamics coordinates (engine.experiments.budget), no velocity dropped
        _, v_old = tip_state(strike.qpos_pre, strike.qvel_pre, idx, params, old)
        det_u = impact.impact_details(q_pre, dq_pre, params, foot_velocity=v_old)
        ideal_u = propagate_zoh(law, det_u.q_plus, det_u.dq_plus, strike.t_pre, t_end, ticks, u0, u_ticks)
        q_end_s, dq_end_s = stopped_state(fine["qpos"][i_end], fine["qvel"][i_end], idx, params, new)
        sigma_end = float(budget.contact_point_momentum(fine["qpos"][i_end], fine["qvel"][i_end], idx, params,
                                                        settings.foot_radius, new))
        sigma_pre = float(budget.contact_point_momentum(strike.qpos_pre, strike.qvel_pre, idx, params, 0.0, old))
        # the old foot's ground force over the steps from the pre-contact state to the end (the
        # force logged with a state acts over the step that follows it)
        i_pre = int(np.searchsorted(fine["t"], strike.t_pre - 0.5 * h))
        steps = slice(i_pre, i_end)
        sigma_old = budget.old_foot_moment(fine["qpos"][steps], force[steps, old, :], np.diff(fine["t"][i_pre : i_end + 1]), idx,
                                           params, settings.foot_radius, new)
        terms = budget.footstrike_terms(zd, gains, det_u, sigma_pre=sigma_pre, q_id=ideal_u.q[-1], dq_id=ideal_u.dq[-1],
                                        q_end=q_end_s, dq_end=dq_end_s, sigma_end=sigma_end,
                                        elapsed=float(fine["t"][i_end] - strike.t_pre), sigma_old_foot=sigma_old)
    return StrikeComparison(
        index=strike.index,
        new_stance_leg="ab"[new],
        t_pre_s=strike.t_pre,
        q_minus=q_pre,
        dq_minus=dq_pre,
        old_foot_speed_pre_mps=float(np.hypot(*fine["cvel"][0, old])),
        dq_plus_ideal=det.dq_plus,
        dq_plus_two_contact=None if lcp is None else lcp.dq_plus,
        two_contact_modes=None if lcp is None else {"new": lcp.mode_new, "old": lcp.mode_old, "solutions": lcp.solutions},
        dq_end_mujoco=dq_mj,
        dq_end_ideal=ideal.dq[-1],
        velocity_error=ke_err,
        velocity_error_two_contact=lcp_err,
        velocity_error_closed_loop=closed_err,
        velocity_error_seed_norm=rel_err,
        energy_loss_impact_ideal_J=det.energy_loss,
        energy_loss_ideal_J=loss_ideal,
        energy_loss_mujoco_J=loss_mj,
        energy_loss_ratio=loss_mj / loss_ideal if loss_ideal > 0 else None,
        contact_dissipation_J=dissipated,
        impulse_ideal_Ns=det.impulse,
        impulse_new_foot_Ns=imp_new,
        impulse_old_foot_Ns=imp_old,
        impulse_smooth_ideal_Ns=smooth,
        impulse_total_error=float(np.linalg.norm(total_mj - total_ideal) / np.linalg.norm(det.impulse)),
        impact_duration_s=float(t_end - strike.t_contact),
        transient_capped=strike.transient_capped,
        approach_speed_mps=strike.approach_speed,
        restitution=separating / approach_vz if approach_vz > 0 else None,
        slip_transient_m=slip_transient,
        old_foot_liftoff_after_s=None if strike.t_old_liftoff is None else float(strike.t_old_liftoff - strike.t_contact),
        old_foot_liftoff_velocity_mps=strike.old_liftoff_velocity,
        old_foot_liftoff_velocity_ideal_mps=float(det.old_stance_foot_velocity[1]),
        old_foot_velocity_at_transient_end_mps=float(fine["cvel"][i_end, old, 1]),
        peak_penetration_m=float(np.max(pen[after], initial=0.0)),
        output_error_rad=float(np.linalg.norm(y)),
        output_rate_error_radps=float(np.linalg.norm(dy)),
        terms=terms,
    )


def compare(
    result: WalkResult,
    zd: zero_dynamics.ZeroDynamics,
    gains: controller.ControllerParams,
    settings: MujocoSettings,
    idx: Indices,
    h: float,
) -> WalkComparison:
    """Per-footstrike records, per-stance measures and the summary of a MuJoCo walk.

    ``result``: the walk, on a model with indices ``idx`` and physics timestep ``h`` [s];
    ``zd``: its gait's zero dynamics (with an orbit, each footstrike's ``terms`` and, from four
    footstrikes, the gait budget); ``gains``, ``settings``: its PD gains and MuJoCo settings."""
    gait, params = zd.gait, zd.params
    impacts = [compare_strike(s, gait, gains, params, settings, idx, h, zd if zd.fixed_point_exists else None)
               for s in result.strikes if s.done]
    log = result.log
    t = log["t"]
    stance = log["stance"]
    mg = params.total_mass * params.g
    stances: list[dict[str, Any]] = []
    bounds_t = [0.0] + [s.t_transient_end for s in result.strikes if s.done]
    ends = [s.t_pre for s in result.strikes if s.done] + [t[-1]]
    orbit_ok = zd.fixed_point_exists
    for k, (a, b) in enumerate(zip(bounds_t, ends)):
        sel = (t >= a) & (t <= b)
        if np.count_nonzero(sel) < 5:
            continue
        leg = int(stance[sel][0])
        qs = seed_state(log["qpos"][sel], log["qvel"][sel], idx, leg)[0]
        s_phase = gait.phase(qs[:, 0])
        pen = log["pen_a" if leg == 0 else "pen_b"][sel]
        force = log["force_a" if leg == 0 else "force_b"][sel]
        mid = (s_phase >= 0.25) & (s_phase <= 0.75)
        entry = {
            "step": k + 1,
            "stance_leg": "ab"[leg],
            "steady_penetration_m": float(np.median(pen[mid])) if np.any(mid) else None,
            "max_penetration_m": float(np.max(pen)),
            "end_penetration_m": float(pen[-1]),
        }
        if orbit_ok:
            inside = (s_phase >= 0.0) & (s_phase <= 1.0)
            if np.any(inside):
                orb = zero_dynamics.orbit_at(zd, s_phase[inside])
                diff = (force[inside] - orb.ground_force) / mg
                entry["normal_force_rms_error"] = float(np.sqrt(np.mean(diff[:, 1] ** 2)))
                entry["tangential_force_rms_error"] = float(np.sqrt(np.mean(diff[:, 0] ** 2)))
        stances.append(entry)
    # stance-foot slip over each step: integral of its contact point's tangential velocity while in contact
    from ..mujoco.coordinates import foot_kinematics

    rho = settings.foot_radius
    fk = foot_kinematics(log["qpos"], log["qvel"], idx, params, rho)
    in_contact = np.where(stance == 0, log["contact_a"], log["contact_b"])
    v_stance = np.where(stance == 0, fk[0][2], fk[1][2]) * in_contact
    dt = np.diff(t, prepend=t[0])
    for entry in stances:  # each entry's own stance (a stance of under five ticks has no entry)
        k = cast(int, entry["step"]) - 1
        a, b = bounds_t[k], ends[k]
        sel = (t >= a) & (t <= b)
        entry["slip_m"] = float(np.sum(v_stance[sel] * dt[sel]))
    done = [s for s in result.strikes if s.done]
    hip_pre = np.array([s.qpos_pre[idx.qpos[1]] + idx.hip_offset[1] for s in done])
    tips = np.array([_tip(s.qpos_pre, idx, s.new_leg, params) for s in done])
    t_contact = np.array([s.t_contact for s in done])
    period = float(np.median(np.diff(t_contact))) if len(done) >= 2 else math.nan
    step_len = float(np.median(np.diff(tips[:, 0]))) if len(done) >= 2 else math.nan
    vel_err = [i.velocity_error for i in impacts]
    ratios = [i.energy_loss_ratio for i in impacts if i.energy_loss_ratio is not None]
    steady = [s["steady_penetration_m"] for s in stances if s["steady_penetration_m"] is not None]
    rebounds = sum(s.rebounds for s in done)
    # the stance foot's penetration just before each footstrike, over the stances a footstrike ends
    end_pen = np.array([s["end_penetration_m"] for s in stances if s["step"] <= len(done)])
    pre_impact: dict[str, Any] = {}
    if zd.fixed_point_exists and done:
        orb = zero_dynamics.orbit_at(zd, np.array([1.0]))
        last = done[len(done) // 2 :]
        pre = np.array([np.concatenate(seed_state(s.qpos_pre, s.qvel_pre, idx, 1 - s.new_leg)) for s in last])
        state_mj, state_an = np.median(pre, axis=0), np.concatenate([orb.q[0], orb.dq[0]])
        pre_impact = {"pre_impact_state_mujoco": state_mj, "pre_impact_state_analytic": state_an,
                      "pre_impact_state_error": float(np.max(np.abs(state_mj - state_an)))}
    summary = WalkSummary(
        median_velocity_error=float(np.median(vel_err)) if vel_err else None,
        worst_velocity_error=float(np.max(vel_err)) if vel_err else None,
        median_velocity_error_two_contact=_median([i.velocity_error_two_contact for i in impacts]),
        energy_loss_ratio=float(np.median(ratios)) if ratios else None,
        max_penetration_m=float(max([i.peak_penetration_m for i in impacts] + [s["max_penetration_m"] for s in stances], default=0.0)),
        steady_penetration_m=float(np.median(steady)) if steady else None,
        hip_drift_per_step_m=float(np.polyfit(np.arange(len(hip_pre)), hip_pre, 1)[0]) if len(hip_pre) >= 2 else None,
        end_penetration_m=float(np.median(end_pen)) if len(end_pen) else None,
        end_penetration_growth_per_step_m=float(np.polyfit(np.arange(len(end_pen)), end_pen, 1)[0]) if len(end_pen) >= 2 else None,
        period_s=period,
        speed_mps=step_len / period if len(done) >= 2 else None,
        step_length_m=step_len,
        analytic_period_s=zd.period_s,
        analytic_speed_mps=zd.speed_mps,
        analytic_step_length_m=zd.step_length_m,
        median_restitution=_median([i.restitution for i in impacts]),
        median_impact_duration_s=_median([i.impact_duration_s for i in impacts]),
        rebounds=rebounds,
        grazes=len(result.grazes),
        max_graze_depth_m=float(max([g["depth_m"] for g in result.grazes], default=0.0)),
        **pre_impact,
    )
    gait_budget = _budget(zd, gains, settings, idx, done, impacts, tips) if zd.fixed_point_exists and len(done) >= 4 else None
    return WalkComparison(impacts=impacts, stances=stances, summary=summary, gait_budget=gait_budget)


_ZOH_GAINS: dict[tuple, float] = {}
"""control_sampling_gain per (gait, gains, params, control period): a sweep's points share it."""


def _budget(zd: zero_dynamics.ZeroDynamics, gains: controller.ControllerParams, settings: MujocoSettings, idx: Indices,
            done: list[FootStrike], impacts: list[StrikeComparison], tips: np.ndarray) -> GaitBudget | BudgetUnavailable:
    """``budget.gait_budget`` of a walk: its footstrikes in zero-dynamics coordinates, the E of
    each next pre-contact state, and the zero-order hold's own stance gain."""
    params, rho = zd.params, settings.foot_radius

    def energy_pre(strike: FootStrike) -> float:  # MuJoCo's E at a footstrike's pre-contact state (old stance foot)
        old = 1 - strike.new_leg
        q, _ = seed_state(strike.qpos_pre, strike.qvel_pre, idx, old)
        sigma = float(budget.contact_point_momentum(strike.qpos_pre, strike.qvel_pre, idx, params, rho, old))
        return float(orbit_energy(zd, q[0], sigma))

    steps = []
    for k, (strike, imp) in enumerate(zip(done, impacts)):
        if imp.terms is None:  # compare() scores every footstrike with the zero dynamics when there is an orbit
            raise ValueError(f"footstrike {imp.index} has no terms in zero-dynamics coordinates")
        nxt = done[k + 1] if k + 1 < len(done) else None
        steps.append(BudgetStep(terms=imp.terms, e_pre=energy_pre(strike), e_pre_next=energy_pre(nxt) if nxt is not None else None,
                                stance_time_s=_after_transient(nxt.t_pre, strike) if nxt is not None else None))
    key = (repr(zd.gait.to_json()), gains.kp, gains.kd, repr(params), settings.control_dt)
    if key not in _ZOH_GAINS:
        _ZOH_GAINS[key] = control_sampling_gain(zd, gains, settings.control_dt)
    t_contact = np.array([s.t_contact for s in done])
    pre = np.array([np.concatenate(seed_state(s.qpos_pre, s.qvel_pre, idx, 1 - s.new_leg)) for s in done])
    return budget.gait_budget(zd, steps, np.diff(t_contact), np.diff(tips[:, 0]), pre, _ZOH_GAINS[key])


def _after_transient(t: float, strike: FootStrike) -> float:
    """Time t [s] after the end of a done footstrike's transient."""
    if strike.t_transient_end is None:
        raise ValueError(f"footstrike {strike.index} has not ended its transient")
    return t - strike.t_transient_end


def _median(values: list[float | None]) -> float | None:
    """The median of the values that are not None (None if there are none)."""
    known = [v for v in values if v is not None]
    return float(np.median(known)) if known else None
