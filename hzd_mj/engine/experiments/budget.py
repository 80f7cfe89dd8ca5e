"""The gait-level error budget: how far MuJoCo's limit cycle is from the HZD orbit, and why.

Everything is measured in the zero dynamics' own coordinates. For a state with leg k in
stance: ``theta`` is the stance leg's absolute angle (seed q1), ``sigma`` the angular momentum
of the whole biped about the stance foot's contact point [kg m^2/s], and

    E = sigma^2 / 2 + V_zero(theta)                                   [kg^2 m^4 / s^2]

the zero dynamics' conserved energy (``hzd.budget_model.orbit_energy``). MuJoCo's sigma is
computed from its full state (the point masses' world positions and velocities) about the
sphere's lowest point (``contact_point_momentum``), so a creeping or rolling foot is measured
as it is, not dropped as in seed coordinates.

This module measures; the model it feeds is engine-free and lives in ``hzd.budget_model``
(the flow time ``stance_time``, the analytic closed loop to the end of a stance
``stance_end_energy``, the zero-order hold's own gain ``control_sampling_gain``, the fixed
point of the restricted Poincaré map with per-step gains, and the Shapley shares).

Per step of a MuJoCo walk, every departure from the ideal is a gain in E:

* the footstrike (``footstrike_terms``, a ``FootstrikeTerms``): MuJoCo's state at the end of
  the footstrike transient against the rigid impact of the same pre-contact state, carried to
  the same instant under the same torques. ``theta_offset_rad`` (negative: further along) is
  the head start the soft impact's finite duration gives; ``e_gain_transient`` is what it is
  worth in E; ``e_gain_ratio`` is the momentum part (the robot leaves the footstrike with
  sigma_mj instead of sigma_id);
* the stance: E at the next pre-contact state minus E after the footstrike; the part the
  zero-order hold of the controller causes on its own (``control_sampling_gain``, from the
  analytic model with the same sampling, no contact) is told apart from the contact's;
* the map: the rigid impact of MuJoCo's own pre-contact states against the ideal's linear map
  (landing a little off the orbit).

The fixed point of ``E+ = delta^2 (E+ + g_footstrike + g_stance - V-) + g_map`` is shifted by
``(delta^2 (g_footstrike + g_stance) + g_map) / (1 - delta^2)``, and the period follows from
the zero dynamics' flow time at the shifted energy. ``gait_budget`` gives the measured,
converged period gap, the gap this predicts, and each contribution alone (a ``GaitBudget``, or
a ``BudgetUnavailable`` that says why there is none).

Names: the metrics (metrics.json, docs/metrics.md) call these gains ``zeta_gain_*`` and the
energies ``zeta_*``, though they are gains in and values of E (zeta = E - V_zero is another
quantity). The records here name them ``e_gain_*`` and ``e_*``; their ``as_dict()`` writes the
metrics' keys (each class lists the mapping).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, fields
from typing import Any, ClassVar

import numpy as np

from ...hzd import zero_dynamics
from ...hzd.budget_model import (
    energy_amplification, orbit_energy, period_gap, shapley_shares, stance_end_energy, stance_energy_time, stance_time,
    unavailable_reason,
)
from ...hzd.controller import ControllerParams
from ...hzd.convergence import converged
from ...model import dynamics, impact
from ...model.params import BipedParams
from ..mujoco.mjcf import Indices

__all__ = [
    "NOT_FINITE_CHECKED", "BudgetStep", "BudgetUnavailable", "Convergence", "FootstrikeTerms", "GaitBudget", "contact_point",
    "contact_point_momentum", "footstrike_terms", "gait_budget", "old_foot_moment",
]


@dataclass(frozen=True, eq=False)
class FootstrikeTerms:
    """One footstrike in zero-dynamics coordinates (``footstrike_terms``). E in
    [kg^2 m^4/s^2], sigma in [kg m^2/s].

    ``as_dict()`` gives the metrics' record (``mujoco.impacts``, docs/metrics.md): the fields in
    this order, under their own names but for ``METRIC_KEYS``: ``e_plus_rigid`` ->
    ``zeta_plus_rigid``, ``e_gain_immediate`` -> ``zeta_gain_immediate``, ``e_end_analytic`` ->
    ``zeta_end_analytic``, ``e_end_ideal`` -> ``zeta_end_ideal``, ``e_end_rigid`` ->
    ``zeta_end_rigid``, ``e_gain`` -> ``zeta_gain``, ``e_gain_theta`` -> ``zeta_gain_theta``,
    ``e_gain_transient`` -> ``zeta_gain_transient``, ``e_gain_ratio`` -> ``zeta_gain_ratio``,
    ``e_gain_sampling`` -> ``zeta_gain_sampling``, ``e_gain_momentum`` -> ``zeta_gain_momentum``,
    ``e_gain_old_foot`` -> ``zeta_gain_old_foot``.
    """

    theta_offset_rad: float  # [rad] MuJoCo's theta less the ideal's at the end of the transient (negative: further along)
    theta_rate_end_radps: float  # [rad/s] MuJoCo's dtheta there
    sigma_end: float  # [kg m^2/s] MuJoCo's sigma about its new contact point there
    sigma_ideal: float  # [kg m^2/s] the ideal's sigma there
    momentum_ratio: float  # sigma_end / sigma_ideal (dimensionless)
    momentum_ratio_rigid: float  # sigma+ / sigma- of the rigid impact (dimensionless)
    e_plus_rigid: float  # [kg^2 m^4/s^2] E just after the rigid impact
    e_gain_immediate: float  # [kg^2 m^4/s^2] E of MuJoCo's state at the end of the transient less e_plus_rigid
    e_end_analytic: float  # [kg^2 m^4/s^2] E at the end of the analytic stance from MuJoCo's state
    stance_time_analytic_s: float  # [s] that analytic stance's duration
    head_start_s: float  # [s] how much earlier that stance ends than the ideal's, at equal energy
    e_end_ideal: float  # [kg^2 m^4/s^2] E at the end of the analytic stance from the ideal's state
    e_end_rigid: float  # [kg^2 m^4/s^2] E at the end of the analytic stance from the rigid impact's own state
    e_gain: float  # [kg^2 m^4/s^2] e_end_analytic - e_end_ideal: the contact's gain
    e_gain_theta: float  # [kg^2 m^4/s^2] V(theta_mj) - V(theta_id): the offset in theta alone
    e_gain_transient: float  # [kg^2 m^4/s^2] the head start's part of e_gain
    e_gain_ratio: float  # [kg^2 m^4/s^2] the momentum's part of e_gain
    e_gain_sampling: float  # [kg^2 m^4/s^2] e_end_ideal - e_end_rigid: the held torques through the footstrike
    sampling_time_s: float  # [s] the head start of the ideal against the rigid impact's own state
    e_gain_momentum: float  # [kg^2 m^4/s^2] (sigma_end^2 - sigma_ideal^2) / 2
    sigma_old_foot: float  # [kg m^2/s] the old foot's angular impulse about the new contact point
    e_gain_old_foot: float  # [kg^2 m^4/s^2] the part of sigma_end^2 / 2 the old foot's impulse gives

    METRIC_KEYS: ClassVar[dict[str, str]] = {
        "e_plus_rigid": "zeta_plus_rigid", "e_gain_immediate": "zeta_gain_immediate", "e_end_analytic": "zeta_end_analytic",
        "e_end_ideal": "zeta_end_ideal", "e_end_rigid": "zeta_end_rigid", "e_gain": "zeta_gain", "e_gain_theta": "zeta_gain_theta",
        "e_gain_transient": "zeta_gain_transient", "e_gain_ratio": "zeta_gain_ratio", "e_gain_sampling": "zeta_gain_sampling",
        "e_gain_momentum": "zeta_gain_momentum", "e_gain_old_foot": "zeta_gain_old_foot",
    }
    """Field name -> metrics key, where they differ."""

    def as_dict(self) -> dict[str, float]:
        """The metrics' record: every field in order, under its metrics key."""
        return {self.METRIC_KEYS.get(f.name, f.name): getattr(self, f.name) for f in fields(self)}


@dataclass(frozen=True, eq=False)
class BudgetStep:
    """One footstrike as ``gait_budget`` reads it: its terms and MuJoCo's own E and stance time."""

    terms: FootstrikeTerms  # the footstrike in zero-dynamics coordinates
    e_pre: float  # [kg^2 m^4/s^2] MuJoCo's E at the footstrike's pre-contact state (about the old foot)
    e_pre_next: float | None  # [kg^2 m^4/s^2] the same at the next footstrike's; None for the last
    stance_time_s: float | None  # [s] MuJoCo's time from the end of this footstrike to the next pre-contact state; None for the last


NOT_FINITE_CHECKED = ("e_gain_transient", "e_gain_ratio", "e_gain_sampling", "e_end_analytic", "e_end_rigid", "head_start_s")
"""The ``FootstrikeTerms`` fields that must be finite over the converged half for a budget."""


@dataclass(frozen=True, eq=False)
class Convergence:
    """How a walk's step periods converge (``hzd.convergence.converged``), as the budget reports it."""

    converged: bool  # the periods have reached their limit within the band
    steps_to_converge: int | None  # footstrikes until then (None: not converged)
    convergence_rate: float | None  # the fitted rate per step (dimensionless; None when assumed)
    convergence_rate_uncertainty: float | None  # its uncertainty (dimensionless)
    convergence_rate_assumed: float | None  # the rate assumed when too few periods to fit one (dimensionless)
    footstrikes_needed: int | None  # how many footstrikes a walk needs to converge (None: no estimate)
    footstrikes: int  # footstrikes walked (periods + 1)
    period_gap_extrapolated: float  # the fitted limit period relative to the analytic one, minus 1 (dimensionless)
    period_gap_extrapolated_uncertainty: float  # its uncertainty (dimensionless)

    def as_dict(self) -> dict[str, Any]:
        """The metrics' keys (the field names), in order."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


@dataclass(frozen=True, eq=False)
class BudgetUnavailable:
    """No budget for this walk (``hzd.budget_model.unavailable_reason``): it has not converged,
    or bounces or falls off the orbit. ``as_dict()``: ``available`` (false), ``reason``, the
    convergence's keys, ``transient_median_period_gap``."""

    reason: str  # why, one line
    convergence: Convergence  # how far the walk got
    transient_median_period_gap: float | None  # median step period / analytic - 1 (dimensionless; None without periods)

    available: ClassVar[bool] = False

    def as_dict(self) -> dict[str, Any]:
        """The metrics' ``mujoco.gait_budget`` of a walk without a budget."""
        return {"available": False, "reason": self.reason, **self.convergence.as_dict(),
                "transient_median_period_gap": self.transient_median_period_gap}


@dataclass(frozen=True, eq=False)
class GaitBudget:
    """The gait-level budget of a converged MuJoCo walk (``gait_budget``; docs/metrics.md,
    ``mujoco.gait_budget``). Gaps are relative to the analytic period (dimensionless); E gains
    per step in [kg^2 m^4/s^2].

    ``as_dict()`` writes the metrics' keys in the metrics' order: the field names, but
    ``per_step_e_gain`` -> ``per_step_zeta_gain`` and ``period_gap_per_unit_e_gain`` ->
    ``period_gap_per_unit_zeta_gain``; ``convergence``'s keys come after
    ``speed_gap_measured``, followed by ``available`` (true).
    """

    period_gap_measured: float  # converged period / analytic - 1
    period_gap_measured_uncertainty: float  # its uncertainty
    period_gap_predicted: float  # the sum of the contributions but the residual
    closure: float  # measured - predicted
    contributions: dict[str, float]  # each effect's share of the gap (Shapley shares plus timing), and "residual"
    converged_period_s: float  # [s] the fitted limit of the step periods
    converged_period_uncertainty_s: float  # [s] its uncertainty
    converged_speed_mps: float  # [m/s] converged step length / period
    converged_speed_uncertainty_mps: float  # [m/s] its uncertainty
    converged_step_length_m: float  # [m] the fitted limit of the step lengths
    speed_gap_measured: float  # converged speed / analytic - 1
    convergence: Convergence  # how the periods converge
    step_jitter_s: float | None  # [s] the step-to-step jitter of the periods about the fit
    transient_median_period_s: float  # [s] the median step period of the whole walk (nan without periods)
    transient_median_period_gap: float  # that / analytic - 1
    converged_pre_impact_state: np.ndarray | None  # (6,) [rad, rad/s] mean seed pre-impact state of the converged half
    per_step_e_gain: dict[str, float]  # [kg^2 m^4/s^2] per-step E gain of each effect
    impact_ratio_split: dict[str, float]  # [kg^2 m^4/s^2] impact_ratio's gain: the old foot's part and the other
    theta_offset_rad: float  # [rad] mean head start in theta at the end of the footstrike
    head_start_s: float  # [s] mean head start in time, at equal energy
    stance_timing_s: float  # [s] mean stance time of MuJoCo less the analytic's from the same state, energy part removed
    sampling_time_s: float  # [s] mean head start of the ideal against the rigid impact's own state
    momentum_ratio: float  # mean sigma_end / sigma_ideal (dimensionless)
    control_sampling_alone: float  # the gap of the zero-order hold's stance gain alone
    footstrike_sampling_alone: float  # the gap of the held torques through the footstrike alone
    old_foot_alone: float  # the gap of the old foot's impulse alone
    amplification: float  # 1 / (1 - delta_zero^2) (dimensionless)
    period_gap_per_unit_e_gain: float  # the gap of a footstrike gain of 1 [per kg^2 m^4/s^2]
    zeta_plus_analytic: float  # [kg^2 m^4/s^2] the orbit's zeta+ (= E+, V_zero(theta+) = 0)
    steps_used: int  # footstrikes averaged (the converged half)

    available: ClassVar[bool] = True

    def as_dict(self) -> dict[str, Any]:
        """The metrics' ``mujoco.gait_budget`` (metrics keys, metrics order)."""
        return {
            "period_gap_measured": self.period_gap_measured,
            "period_gap_measured_uncertainty": self.period_gap_measured_uncertainty,
            "period_gap_predicted": self.period_gap_predicted,
            "closure": self.closure,
            "contributions": dict(self.contributions),
            "converged_period_s": self.converged_period_s,
            "converged_period_uncertainty_s": self.converged_period_uncertainty_s,
            "converged_speed_mps": self.converged_speed_mps,
            "converged_speed_uncertainty_mps": self.converged_speed_uncertainty_mps,
            "converged_step_length_m": self.converged_step_length_m,
            "speed_gap_measured": self.speed_gap_measured,
            **self.convergence.as_dict(),
            "available": True,
            "step_jitter_s": self.step_jitter_s,
            "transient_median_period_s": self.transient_median_period_s,
            "transient_median_period_gap": self.transient_median_period_gap,
            "converged_pre_impact_state": self.converged_pre_impact_state,
            "per_step_zeta_gain": dict(self.per_step_e_gain),
            "impact_ratio_split": dict(self.impact_ratio_split),
            "theta_offset_rad": self.theta_offset_rad,
            "head_start_s": self.head_start_s,
            "stance_timing_s": self.stance_timing_s,
            "sampling_time_s": self.sampling_time_s,
            "momentum_ratio": self.momentum_ratio,
            "control_sampling_alone": self.control_sampling_alone,
            "footstrike_sampling_alone": self.footstrike_sampling_alone,
            "old_foot_alone": self.old_foot_alone,
            "amplification": self.amplification,
            "period_gap_per_unit_zeta_gain": self.period_gap_per_unit_e_gain,
            "zeta_plus_analytic": self.zeta_plus_analytic,
            "steps_used": self.steps_used,
        }


def contact_point_momentum(qpos, qvel, idx: Indices, params: BipedParams, rho: float, leg) -> np.ndarray | float:
    """sigma [kg m^2/s]: the biped's angular momentum about the lowest point of leg ``leg``'s
    foot sphere, from MuJoCo's full state (anticlockwise positive, as the seed's sigma).

    Broadcasts over states (qpos, qvel of shape (..., nq): MuJoCo's [m, rad] and [m/s, rad/s]);
    ``leg`` (0: a, 1: b) a scalar or of shape (...); ``rho`` the foot sphere's radius [m]. Returns
    sigma of shape (...) (a numpy scalar for one state).
    For a foot at rest with rho = 0 this is ``model.dynamics.angular_momentum_about_stance_foot``.
    """
    qpos, qvel = np.asarray(qpos, dtype=float), np.asarray(qvel, dtype=float)
    b = np.asarray(leg) == 1
    hx, hz = qpos[..., idx.qpos[0]] + idx.hip_offset[0], qpos[..., idx.qpos[1]] + idx.hip_offset[1]
    vx, vz = qvel[..., idx.dof[0]], qvel[..., idx.dof[1]]
    pitch, dpitch = qpos[..., idx.qpos[2]], qvel[..., idx.dof[2]]
    ha, hb = qpos[..., idx.qpos[3]], qpos[..., idx.qpos[4]]
    dha, dhb = qvel[..., idx.dof[3]], qvel[..., idx.dof[4]]
    a_st, da_st = pitch + np.where(b, hb, ha), dpitch + np.where(b, dhb, dha)
    a_sw, da_sw = pitch + np.where(b, ha, hb), dpitch + np.where(b, dha, dhb)
    cx, cz = contact_point(qpos, idx, params, rho, leg)
    masses = [(params.Mh, hx, hz, vx, vz),
              (params.Mt, hx - params.l * np.sin(pitch), hz + params.l * np.cos(pitch),
               vx - params.l * np.cos(pitch) * dpitch, vz - params.l * np.sin(pitch) * dpitch)]
    for a, da in ((a_st, da_st), (a_sw, da_sw)):
        masses.append((params.m, hx + 0.5 * params.r * np.sin(a), hz - 0.5 * params.r * np.cos(a),
                       vx + 0.5 * params.r * np.cos(a) * da, vz + 0.5 * params.r * np.sin(a) * da))
    return sum(m * ((x - cx) * w - (z - cz) * u) for m, x, z, u, w in masses)


def contact_point(qpos, idx: Indices, params: BipedParams, rho: float, leg) -> tuple[np.ndarray, np.ndarray]:
    """World (x, z) [m] of the lowest point of leg ``leg``'s foot sphere (radius ``rho`` [m]):
    two arrays of shape (...) for qpos (..., nq) (broadcasts as ``contact_point_momentum``)."""
    qpos = np.asarray(qpos, dtype=float)
    b = np.asarray(leg) == 1
    hx, hz = qpos[..., idx.qpos[0]] + idx.hip_offset[0], qpos[..., idx.qpos[1]] + idx.hip_offset[1]
    a = qpos[..., idx.qpos[2]] + np.where(b, qpos[..., idx.qpos[4]], qpos[..., idx.qpos[3]])
    return hx + (params.r - rho) * np.sin(a), hz - (params.r - rho) * np.cos(a) - rho


def old_foot_moment(qpos, force_old, dt, idx: Indices, params: BipedParams, rho: float, new_leg: int) -> float:
    """The angular impulse [kg m^2/s] the old stance foot's ground force (x, z) [N] gives
    about the new foot's contact point over a footstrike: sum of r x F dt over the samples
    (qpos (n, nq), force_old (n, 2), dt (n,) [s]). The rigid impact map has none: its old foot
    is free."""
    force_old = np.asarray(force_old, dtype=float)
    if len(force_old) == 0:
        return 0.0
    ox, oz = contact_point(qpos, idx, params, rho, 1 - new_leg)
    nx, nz = contact_point(qpos, idx, params, rho, new_leg)
    return float(np.sum(((ox - nx) * force_old[:, 1] - (oz - nz) * force_old[:, 0]) * np.asarray(dt, dtype=float)))


def footstrike_terms(zd: zero_dynamics.ZeroDynamics, gains: ControllerParams, det: impact.ImpactDetails, *, sigma_pre: float,
                     q_id, dq_id, q_end, dq_end, sigma_end: float, elapsed: float, sigma_old_foot: float = 0.0) -> FootstrikeTerms:
    """A footstrike in zero-dynamics coordinates: MuJoCo's state at the end of the transient
    (q_end, dq_end, and sigma_end [kg m^2/s] about its contact point) against the ideal (q_id,
    dq_id): the rigid impact ``det`` of the pre-contact state (sigma_pre about the old foot)
    carried to the same instant under the same torques. Nothing of MuJoCo's state is dropped on
    the way: the rigid impact is that of the unpinned pre-contact state, the old foot's creep
    included (``impact.impact_details(..., foot_velocity)``), and the post-footstrike state
    enters the pinned model by ``coordinates.stopped_state``, which keeps sigma. (Plain seed
    coordinates drop the feet's velocities: on the optimized gait that moves E by about 1 at
    each hand-off, docs/validation.md, section 1.)
    ``sigma_old_foot``: the angular impulse the old foot's ground force gave about the new
    foot's contact point over the footstrike (``old_foot_moment``), part of sigma_end that the
    rigid map, whose old foot is free, does not have. Everything after ``det`` is keyword-only:
    ``q_id, dq_id, q_end, dq_end`` (3,) seed coordinates [rad, rad/s], ``sigma_*`` [kg m^2/s],
    ``elapsed`` [s].

    At that instant: ``theta_offset_rad`` (the head start; negative is further along),
    ``momentum_ratio`` (sigma_mj / sigma_id) and ``e_gain_immediate`` (E_mj - E+ of the rigid
    impact). At the common section, the end of the stance that the analytic closed loop would
    walk from each state (``stance_end_energy``): ``e_gain`` = E from MuJoCo's state - E
    from the ideal's, both from the end of the transient after the same torques, so what it
    measures is the contact alone. It splits in two by changing one thing at a time:
    ``e_gain_transient``, MuJoCo's configuration and joint rates with the ideal's momentum
    against the ideal (the head start: while the soft impulse builds, the robot keeps moving
    with its pre-impact rates, so it leaves the footstrike further along in theta and off the
    constraint surface), and ``e_gain_ratio``, MuJoCo's state against that one (the
    momentum the footstrike leaves). ``e_gain_theta`` = V(theta_mj) - V(theta_id) is what
    the offset in theta alone is worth on the zero dynamics. ``e_gain_sampling``: E from the ideal's state less E from the rigid
    impact's own post-impact state under continuous control, what the held torques do through
    the footstrike (a tick that falls just after the contact holds a torque computed mid-impact
    for a whole control period). ``head_start_s``: how much earlier the analytic closed loop
    from MuJoCo's state (``elapsed`` [s] after the pre-contact state) ends the step than from
    the ideal's, at equal energy (the energy's own effect on the step time removed);
    ``sampling_time_s`` the same for the ideal against the rigid impact's post-impact state.

    Returns a ``FootstrikeTerms`` (E in [kg^2 m^4/s^2]); its ``as_dict()`` names the ``e_*``
    fields ``zeta_*`` as the metrics do (``FootstrikeTerms.METRIC_KEYS``)."""
    params = zd.params
    sigma_plus = float(dynamics.angular_momentum_about_stance_foot(det.q_plus, det.dq_plus, params))
    e_plus = float(orbit_energy(zd, det.q_plus[0], sigma_plus))
    sigma_id = float(dynamics.angular_momentum_about_stance_foot(q_id, dq_id, params))
    q_mj, dq_mj, sigma_mj = np.asarray(q_end, dtype=float), np.asarray(dq_end, dtype=float), float(sigma_end)
    v_mj, v_id = float(zd.V(zd.gait.phase(q_mj[0]))), float(zd.V(zd.gait.phase(q_id[0])))
    end_mj, time_mj = stance_end_energy(zd, gains, q_mj, dq_mj)
    end_id, time_id = stance_end_energy(zd, gains, q_id, dq_id)
    # MuJoCo's configuration and joint rates with the ideal's momentum: sigma = (D dq)[0], so
    # only the stance leg's rate changes
    dq_sig = dq_mj.copy()
    dq_sig[0] += (sigma_id - float(dynamics.angular_momentum_about_stance_foot(q_mj, dq_mj, params))) / float(
        dynamics.mass_matrix(q_mj, params)[0, 0])
    end_sig, _ = stance_end_energy(zd, gains, q_mj, dq_sig)
    end_rigid, time_rigid = stance_end_energy(zd, gains, det.q_plus, det.dq_plus)
    gain = end_mj - end_id
    head_start = time_id - time_mj + (stance_time(zd, end_mj) - stance_time(zd, end_id))
    sampling_time = (elapsed + time_id) - time_rigid - (stance_time(zd, end_id) - stance_time(zd, end_rigid))
    return FootstrikeTerms(
        theta_offset_rad=float(q_mj[0] - q_id[0]),
        theta_rate_end_radps=float(dq_mj[0]),
        sigma_end=sigma_mj,
        sigma_ideal=sigma_id,
        momentum_ratio=sigma_mj / sigma_id,
        momentum_ratio_rigid=sigma_plus / float(sigma_pre),
        e_plus_rigid=e_plus,
        e_gain_immediate=0.5 * sigma_mj**2 + v_mj - e_plus,
        e_end_analytic=end_mj,
        stance_time_analytic_s=time_mj,
        head_start_s=head_start,
        e_end_ideal=end_id,
        e_end_rigid=end_rigid,
        e_gain=gain,
        e_gain_theta=v_mj - v_id,
        e_gain_transient=end_sig - end_id,
        e_gain_ratio=end_mj - end_sig,
        e_gain_sampling=end_id - end_rigid,
        sampling_time_s=sampling_time,
        e_gain_momentum=0.5 * (sigma_mj**2 - sigma_id**2),
        sigma_old_foot=float(sigma_old_foot),
        e_gain_old_foot=0.5 * (sigma_mj**2 - (sigma_mj - sigma_old_foot) ** 2),
    )


def gait_budget(zd: zero_dynamics.ZeroDynamics, steps: Sequence[BudgetStep], periods: np.ndarray, lengths: np.ndarray,
                pre_states: np.ndarray, zoh_gain: float) -> GaitBudget | BudgetUnavailable:
    """The gait-level budget of a MuJoCo walk.

    The per-step gains are the means over the converged half of the walk; the model they feed
    (the fixed point, its period and the Shapley shares) is ``hzd.budget_model``'s.

    Args:
      zd: the gait's zero dynamics.
      steps: per footstrike, its ``BudgetStep`` (``footstrike_terms`` and MuJoCo's own E and
        stance time).
      periods: (n,) the walk's step periods [s]; lengths: (n,) its step lengths [m].
      pre_states: (n + 1, 6) the seed pre-impact states (q [rad], dq [rad/s]) of its footstrikes.
      zoh_gain: ``control_sampling_gain`` [kg^2 m^4/s^2] of the walk's control period (nan: none).
    Returns:
      A ``GaitBudget``, or a ``BudgetUnavailable`` when the walk has not converged or the
      analytic closed loop does not reach the end of the step from its post-footstrike states.
    """
    rate = zd.delta_zero**2
    t_conv = converged(periods, rate)
    l_conv = converged(lengths, rate)
    convergence = Convergence(
        converged=t_conv["converged"],
        steps_to_converge=t_conv["steps_to_converge"],
        convergence_rate=t_conv["rate"],
        convergence_rate_uncertainty=t_conv["rate_uncertainty"],
        convergence_rate_assumed=t_conv["rate_assumed"],
        footstrikes_needed=t_conv["footstrikes_needed"],
        footstrikes=len(periods) + 1,
        period_gap_extrapolated=t_conv["value"] / zd.period_s - 1.0,
        period_gap_extrapolated_uncertainty=t_conv["uncertainty"] / zd.period_s,
    )
    half = steps[len(steps) // 2 :]
    not_finite = {FootstrikeTerms.METRIC_KEYS.get(name, name) for s in half for name in NOT_FINITE_CHECKED
                  if not math.isfinite(getattr(s.terms, name))}
    reason = unavailable_reason(t_conv, not_finite)
    if reason is not None:
        return BudgetUnavailable(reason=reason, convergence=convergence,
                                 transient_median_period_gap=float(np.median(periods)) / zd.period_s - 1.0 if len(periods) else None)
    pairs = [(s, n) for s, n in zip(steps[:-1], steps[1:]) if s.e_pre_next is not None]
    late_pairs = pairs[len(pairs) // 2 :] or pairs
    d2 = rate
    v_minus = zd.V_zero_minus
    g_tr = float(np.mean([s.terms.e_gain_transient for s in half]))
    g_ratio = float(np.mean([s.terms.e_gain_ratio for s in half]))
    g_old_foot = float(np.mean([s.terms.e_gain_old_foot for s in half]))
    g_samp = float(np.mean([s.terms.e_gain_sampling for s in half]))
    # the stance: MuJoCo's next pre-contact E against where the analytic closed loop takes the
    # same post-footstrike state; the map: the rigid impact of MuJoCo's pre-contact state, at
    # the common section, against the ideal's linear map
    g_stance = (float(np.mean([_known(s.e_pre_next) - s.terms.e_end_analytic for s, _ in late_pairs])) if late_pairs
                else math.nan)
    g_map = float(np.mean([s.terms.e_end_rigid - d2 * (s.e_pre - v_minus) for s in half]))
    g_zoh = zoh_gain if math.isfinite(zoh_gain) else 0.0
    g_contact = g_stance - g_zoh
    t_star = zd.period_s
    gap = functools.partial(period_gap, zd)
    effects = {  # each effect's per-step gains: (footstrike, stance, map)
        "impact_transient": (g_tr, 0.0, 0.0),
        "impact_ratio": (g_ratio, 0.0, 0.0),
        "stance_contact": (0.0, g_contact, g_map),
        "control_sampling": (g_samp, g_zoh, 0.0),
    }
    contributions = shapley_shares(effects, gap)
    # the two timing effects at equal energy: the head start (MuJoCo ends the footstrike further
    # along, so it reaches the end of the step that much earlier) and the stance's own timing
    # (MuJoCo's stance against the analytic one from the same state, its energy effect removed)
    head_start_s = float(np.mean([s.terms.head_start_s for s in half]))
    sampling_time_s = float(np.mean([s.terms.sampling_time_s for s in half]))
    g_fs = g_tr + g_ratio + g_samp
    energy_part = stance_energy_time(zd, g_fs, g_stance, g_map)
    stance_timing_s = float(np.mean([_known(s.stance_time_s) - s.terms.stance_time_analytic_s for s, _ in late_pairs])) - energy_part
    contributions["impact_transient"] -= head_start_s / t_star
    contributions["stance_contact"] += stance_timing_s / t_star
    contributions["control_sampling"] += sampling_time_s / t_star
    measured = t_conv["value"] / t_star - 1.0
    predicted = sum(contributions.values())
    contributions["residual"] = measured - predicted
    speed = l_conv["value"] / t_conv["value"]
    speed_rel_unc = math.hypot(t_conv["uncertainty"] / t_conv["value"], l_conv["uncertainty"] / abs(l_conv["value"]))
    return GaitBudget(
        period_gap_measured=measured,
        period_gap_measured_uncertainty=t_conv["uncertainty"] / t_star,
        period_gap_predicted=predicted,
        closure=measured - predicted,
        contributions=contributions,
        converged_period_s=t_conv["value"],
        converged_period_uncertainty_s=t_conv["uncertainty"],
        converged_speed_mps=speed,
        converged_speed_uncertainty_mps=speed * speed_rel_unc,
        converged_step_length_m=l_conv["value"],
        speed_gap_measured=speed / zd.speed_mps - 1.0,
        convergence=convergence,
        step_jitter_s=t_conv.get("jitter"),
        transient_median_period_s=float(np.median(periods)) if len(periods) else math.nan,
        transient_median_period_gap=float(np.median(periods)) / t_star - 1.0 if len(periods) else math.nan,
        converged_pre_impact_state=np.mean(pre_states[len(pre_states) // 2 :], axis=0) if len(pre_states) else None,
        per_step_e_gain={"impact_transient": g_tr, "impact_ratio": g_ratio, "stance_contact": g_contact,
                         "control_sampling": g_zoh, "control_sampling_footstrike": g_samp, "impact_map": g_map},
        impact_ratio_split={"old_foot": g_old_foot, "other": g_ratio - g_old_foot},
        theta_offset_rad=float(np.mean([s.terms.theta_offset_rad for s in half])),
        head_start_s=head_start_s,
        stance_timing_s=stance_timing_s,
        sampling_time_s=sampling_time_s,
        momentum_ratio=float(np.mean([s.terms.momentum_ratio for s in half])),
        control_sampling_alone=gap(g_stance=g_zoh),
        footstrike_sampling_alone=gap(g_footstrike=g_samp) + sampling_time_s / t_star,
        old_foot_alone=gap(g_footstrike=g_old_foot),
        amplification=energy_amplification(zd),
        period_gap_per_unit_e_gain=gap(g_footstrike=1.0),
        zeta_plus_analytic=zd.zeta_plus,
        steps_used=len(half),
    )


def _known(value: float | None) -> float:
    """A per-step value that a footstrike with a next one always has (``BudgetStep``)."""
    if value is None:
        raise ValueError("gait_budget: a footstrike with a next one has no next pre-contact E or stance time")
    return value
