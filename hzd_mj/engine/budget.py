"""The gait-level error budget: how far MuJoCo's limit cycle is from the HZD orbit, and why.

Everything is measured in the zero dynamics' own coordinates. For a state with leg k in
stance: ``theta`` is the stance leg's absolute angle (seed q1), ``sigma`` the angular momentum
of the whole biped about the stance foot's contact point [kg m^2/s], and

    E = sigma^2 / 2 + V_zero(theta)                                   [kg^2 m^4 / s^2]

the zero dynamics' conserved energy: on the HZD orbit ``E`` is constant through a stance
(``zeta = E - V_zero``, ``hzd.zero_dynamics``) and the rigid impact maps ``E`` to
``delta_zero^2 (E - V_zero(theta-))``. MuJoCo's sigma is computed from its full state (the
point masses' world positions and velocities) about the sphere's lowest point, so a creeping or
rolling foot is measured as it is, not dropped as in seed coordinates.

Per step of a MuJoCo walk, every departure from the ideal is a gain in E:

* the footstrike (``footstrike_terms``): MuJoCo's state at the end of the footstrike
  transient against the rigid impact of the same pre-contact state, carried to the same
  instant under the same torques. ``theta_offset_rad`` (negative: further along) is the head
  start the soft impact's finite duration gives; ``zeta_gain_transient = V(theta_mj) -
  V(theta_id)`` is what it is worth in E; ``zeta_gain_ratio`` is the momentum part (the robot
  leaves the footstrike with sigma_mj instead of sigma_id);
* the stance: E at the next pre-contact state minus E after the footstrike; the part the
  zero-order hold of the controller causes on its own (``control_sampling_gain``, from the
  analytic model with the same sampling, no contact) is told apart from the contact's;
* the map: the rigid impact of MuJoCo's own pre-contact states against the ideal's linear map
  (landing a little off the orbit).

The fixed point of ``E+ = delta^2 (E+ + g_footstrike + g_stance - V-) + g_map`` is shifted by
``(delta^2 (g_footstrike + g_stance) + g_map) / (1 - delta^2)``, and the period follows from
the zero dynamics' flow time at the shifted energy (``stance_time``). ``gait_budget`` gives
the measured, converged period gap, the gap this predicts, and each contribution alone.
"""

from __future__ import annotations

import math

import numpy as np

from ..hzd import zero_dynamics
from ..hzd.convergence import converged
from ..hzd.controller import ControlLaw, ControllerParams
from ..hzd.simulate import SimulationParams, propagate_zoh, swing_phase
from ..model import dynamics, impact
from ..model.params import BipedParams
from .mjcf import Indices

__all__ = [
    "FLOW_POINTS", "contact_point", "control_sampling_gain", "contact_point_momentum", "footstrike_terms",
    "gait_budget", "old_foot_moment", "orbit_energy", "stance_time", "unavailable_reason",
]

FLOW_POINTS = 4001
"""Trapezoid points of the flow-time integral over a stance (converged to 1e-7 relative)."""


def contact_point_momentum(qpos, qvel, idx: Indices, params: BipedParams, rho: float, leg) -> np.ndarray:
    """sigma [kg m^2/s]: the biped's angular momentum about the lowest point of leg ``leg``'s
    foot sphere, from MuJoCo's full state (anticlockwise positive, as the seed's sigma).

    Broadcasts over states (qpos, qvel of shape (..., nq)); ``leg`` a scalar or of shape (...).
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
    """World (x, z) [m] of the lowest point of leg ``leg``'s foot sphere (broadcasts as
    ``contact_point_momentum``)."""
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


def orbit_energy(zd: zero_dynamics.ZeroDynamics, theta, sigma) -> np.ndarray:
    """E = sigma^2 / 2 + V_zero(theta): constant through a stance on the HZD orbit."""
    theta, sigma = np.asarray(theta, dtype=float), np.asarray(sigma, dtype=float)
    return 0.5 * sigma**2 + zd.V(zd.gait.phase(theta))


def footstrike_terms(zd: zero_dynamics.ZeroDynamics, gains: ControllerParams, det: impact.ImpactDetails, *, sigma_pre: float,
                     q_id, dq_id, q_end, dq_end, sigma_end: float, elapsed: float, sigma_old_foot: float = 0.0) -> dict:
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
    ``momentum_ratio`` (sigma_mj / sigma_id) and ``zeta_gain_immediate`` (E_mj - E+ of the rigid
    impact). At the common section, the end of the stance that the analytic closed loop would
    walk from each state (``stance_end_energy``): ``zeta_gain`` = E from MuJoCo's state - E
    from the ideal's, both from the end of the transient after the same torques, so what it
    measures is the contact alone. It splits in two by changing one thing at a time:
    ``zeta_gain_transient``, MuJoCo's configuration and joint rates with the ideal's momentum
    against the ideal (the head start: while the soft impulse builds, the robot keeps moving
    with its pre-impact rates, so it leaves the footstrike further along in theta and off the
    constraint surface), and ``zeta_gain_ratio``, MuJoCo's state against that one (the
    momentum the footstrike leaves). ``zeta_gain_theta`` = V(theta_mj) - V(theta_id) is what
    the offset in theta alone is worth on the zero dynamics. ``zeta_gain_sampling``: E from the ideal's state less E from the rigid
    impact's own post-impact state under continuous control, what the held torques do through
    the footstrike (a tick that falls just after the contact holds a torque computed mid-impact
    for a whole control period). ``head_start_s``: how much earlier the analytic closed loop
    from MuJoCo's state (``elapsed`` [s] after the pre-contact state) ends the step than from
    the ideal's, at equal energy (the energy's own effect on the step time removed);
    ``sampling_time_s`` the same for the ideal against the rigid impact's post-impact state."""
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
    return {
        "theta_offset_rad": float(q_mj[0] - q_id[0]),
        "theta_rate_end_radps": float(dq_mj[0]),
        "sigma_end": sigma_mj,
        "sigma_ideal": sigma_id,
        "momentum_ratio": sigma_mj / sigma_id,
        "momentum_ratio_rigid": sigma_plus / float(sigma_pre),
        "zeta_plus_rigid": e_plus,
        "zeta_gain_immediate": 0.5 * sigma_mj**2 + v_mj - e_plus,
        "zeta_end_analytic": end_mj,
        "stance_time_analytic_s": time_mj,
        "head_start_s": head_start,
        "zeta_end_ideal": end_id,
        "zeta_end_rigid": end_rigid,
        "zeta_gain": gain,
        "zeta_gain_theta": v_mj - v_id,
        "zeta_gain_transient": end_sig - end_id,
        "zeta_gain_ratio": end_mj - end_sig,
        "zeta_gain_sampling": end_id - end_rigid,
        "sampling_time_s": sampling_time,
        "zeta_gain_momentum": 0.5 * (sigma_mj**2 - sigma_id**2),
        "sigma_old_foot": float(sigma_old_foot),
        "zeta_gain_old_foot": 0.5 * (sigma_mj**2 - (sigma_mj - sigma_old_foot) ** 2),
    }


def stance_end_energy(zd: zero_dynamics.ZeroDynamics, gains: ControllerParams, q0, dq0) -> tuple[float, float]:
    """(E, duration [s]) where the analytic closed loop (continuous control, pinned foot) started
    at (q0, dq0) reaches the guard: the common section at which two post-impact states are
    compared (the controller's response to an off-manifold state included). NaNs if it falls."""
    sim = SimulationParams(steps=1, max_step_time=3.0 * zd.period_s)
    phase = swing_phase(zd.gait, gains, zd.params, sim, np.asarray(q0, dtype=float), np.asarray(dq0, dtype=float), sample_dt=10.0)
    if phase["end"] != "guard":
        return math.nan, math.nan
    x = phase["x"][-1]
    sigma = dynamics.angular_momentum_about_stance_foot(x[:3], x[3:], zd.params)
    return float(orbit_energy(zd, x[0], sigma)), float(phase["t"][-1] - phase["t"][0])


def stance_time(zd: zero_dynamics.ZeroDynamics, e_start: float, e_end: float | None = None) -> float:
    """Flow time [s] of the zero dynamics from theta+ to theta- with E going linearly in theta
    from ``e_start`` to ``e_end`` (default: constant). ``stance_time(zd, zd.zeta_plus)`` is the
    analytic period."""
    gait = zd.gait
    e_end = e_start if e_end is None else e_end
    s = np.linspace(0.0, 1.0, FLOW_POINTS)
    theta = gait.theta(s)
    zeta = e_start + (e_end - e_start) * s - zd.V(s)
    if np.any(zeta <= 0):
        return math.inf  # the walk stops before the end of the step
    dt_ds = abs(gait.delta_theta) * np.abs(zero_dynamics.inertia(gait, theta, zd.params)) / np.sqrt(2.0 * zeta)
    return float(np.trapezoid(dt_ds, s))


def control_sampling_gain(zd: zero_dynamics.ZeroDynamics, gains: ControllerParams, control_dt: float) -> float:
    """The E gain of one stance that the zero-order hold causes by itself: the analytic model
    from the orbit's post-impact state, the control law evaluated every ``control_dt`` and held,
    no contact (``hzd.simulate.propagate_zoh``); E where theta crosses theta- minus E+."""
    params, gait = zd.params, zd.gait
    orb = zero_dynamics.orbit_at(zd, np.array([0.0]))
    law = ControlLaw(gait, gains, params)
    t_end = 1.05 * zd.period_s
    ticks = np.arange(control_dt, t_end, control_dt)
    first = law.evaluate(*orb.q[0], *orb.dq[0])
    u0 = (first.u2, first.u3)
    out = propagate_zoh(law, orb.q[0], orb.dq[0], 0.0, t_end, ticks, u0)
    theta = out["q"][:, 0]
    sigma = dynamics.angular_momentum_about_stance_foot(out["q"], out["dq"], params)
    e = orbit_energy(zd, theta, sigma)
    past = np.flatnonzero((theta - gait.theta_minus) * math.copysign(1.0, gait.delta_theta) >= 0)
    if not len(past) or past[0] == 0:
        return math.nan
    k = past[0]
    lam = (gait.theta_minus - theta[k - 1]) / (theta[k] - theta[k - 1])
    return float(e[k - 1] + lam * (e[k] - e[k - 1]) - zd.zeta_plus)


def _fixed_point_period(zd, g_footstrike: float, g_stance: float, g_map: float) -> float:
    """The period [s] of the zero dynamics' walk with these per-step E gains."""
    d2 = zd.delta_zero**2
    e_plus = (d2 * (g_footstrike + g_stance - zd.V_zero_minus) + g_map) / (1.0 - d2)
    start = e_plus + g_footstrike
    return stance_time(zd, start, start + g_stance)


def _shapley(effects: dict[str, tuple[float, float, float]], gap) -> dict[str, float]:
    """Each effect's share of the predicted gap: its marginal gap averaged over every order in
    which the effects can be added (Shapley values). The period is not linear in the gains (the
    flow time is convex in E), so effects taken alone do not add up; these shares add up to the
    gap of all effects together, whatever the order."""
    import itertools

    names = list(effects)
    memo: dict[frozenset, float] = {}

    def value(subset: frozenset) -> float:
        if subset not in memo:
            g = [sum(effects[n][i] for n in subset) for i in range(3)]
            memo[subset] = gap(*g)
        return memo[subset]

    share = dict.fromkeys(names, 0.0)
    orders = list(itertools.permutations(names))
    for order in orders:
        have: frozenset = frozenset()
        for n in order:
            share[n] += value(have | {n}) - value(have)
            have = have | {n}
    return {n: v / len(orders) for n, v in share.items()}


def unavailable_reason(t_conv: dict, steps: list[dict]) -> str | None:
    """Why a walk's budget cannot be formed (one line), or None: a limit cycle that the walk did
    not reach, or footstrike terms that are not finite (the analytic closed loop from MuJoCo's
    post-footstrike state fell: a bouncing or falling walk)."""
    if not t_conv["converged"]:
        need = t_conv["footstrikes_needed"]
        return ("the walk has not converged to its limit cycle"
                + (f" (walk at least {need} footstrikes)" if need is not None else ""))
    keys = ("zeta_gain_transient", "zeta_gain_ratio", "zeta_gain_sampling", "zeta_end_analytic", "zeta_end_rigid", "head_start_s")
    bad = sorted({key for s in steps[len(steps) // 2:] for key in keys if not math.isfinite(s.get(key, math.nan))})
    if bad:
        return ("the analytic closed loop does not reach the end of the step from MuJoCo's post-footstrike states "
                f"({', '.join(bad)} not finite): the walk bounces or falls off the orbit")
    return None


def gait_budget(zd: zero_dynamics.ZeroDynamics, steps: list[dict], periods: np.ndarray, lengths: np.ndarray,
                pre_states: np.ndarray, zoh_gain: float) -> dict:
    """The gait-level budget of a MuJoCo walk.

    ``steps``: per footstrike, its ``footstrike_terms`` plus ``zeta_pre`` (MuJoCo's E at its
    pre-contact state), ``zeta_pre_next`` (at the next one; None for the last) and
    ``stance_time_s`` (MuJoCo's time from the end of the footstrike to the next pre-contact
    state; None for the last);
    ``periods``/``lengths``: the walk's step periods [s] and lengths [m]; ``pre_states``: the
    seed pre-impact states (n, 6) of its footstrikes; ``zoh_gain``: ``control_sampling_gain``.
    The per-step gains are the means over the converged half of the walk.
    """
    rate = zd.delta_zero**2
    t_conv = converged(periods, rate)
    l_conv = converged(lengths, rate)
    convergence = {
        "converged": t_conv["converged"],
        "steps_to_converge": t_conv["steps_to_converge"],
        "convergence_rate": t_conv["rate"],
        "convergence_rate_uncertainty": t_conv["rate_uncertainty"],
        "convergence_rate_assumed": t_conv["rate_assumed"],
        "footstrikes_needed": t_conv["footstrikes_needed"],
        "footstrikes": len(periods) + 1,
        "period_gap_extrapolated": t_conv["value"] / zd.period_s - 1.0,
        "period_gap_extrapolated_uncertainty": t_conv["uncertainty"] / zd.period_s,
    }
    reason = unavailable_reason(t_conv, steps)
    if reason is not None:
        return {"available": False, "reason": reason, **convergence,
                "transient_median_period_gap": float(np.median(periods)) / zd.period_s - 1.0 if len(periods) else None}
    half = steps[len(steps) // 2 :]
    pairs = [(s, n) for s, n in zip(steps[:-1], steps[1:]) if s.get("zeta_pre_next") is not None]
    late_pairs = pairs[len(pairs) // 2 :] or pairs
    d2 = rate
    v_minus = zd.V_zero_minus
    g_tr = float(np.mean([s["zeta_gain_transient"] for s in half]))
    g_ratio = float(np.mean([s["zeta_gain_ratio"] for s in half]))
    g_old_foot = float(np.mean([s["zeta_gain_old_foot"] for s in half]))
    g_samp = float(np.mean([s["zeta_gain_sampling"] for s in half]))
    # the stance: MuJoCo's next pre-contact E against where the analytic closed loop takes the
    # same post-footstrike state; the map: the rigid impact of MuJoCo's pre-contact state, at
    # the common section, against the ideal's linear map
    g_stance = float(np.mean([s["zeta_pre_next"] - s["zeta_end_analytic"] for s, _ in late_pairs])) if late_pairs else math.nan
    g_map = float(np.mean([s["zeta_end_rigid"] - d2 * (s["zeta_pre"] - v_minus) for s in half]))
    g_zoh = zoh_gain if math.isfinite(zoh_gain) else 0.0
    g_contact = g_stance - g_zoh
    t_star = zd.period_s

    def gap(g_fs=0.0, g_st=0.0, g_mp=0.0) -> float:
        return _fixed_point_period(zd, g_fs, g_st, g_mp) / t_star - 1.0

    effects = {  # each effect's per-step gains: (footstrike, stance, map)
        "impact_transient": (g_tr, 0.0, 0.0),
        "impact_ratio": (g_ratio, 0.0, 0.0),
        "stance_contact": (0.0, g_contact, g_map),
        "control_sampling": (g_samp, g_zoh, 0.0),
    }
    contributions = _shapley(effects, gap)
    # the two timing effects at equal energy: the head start (MuJoCo ends the footstrike further
    # along, so it reaches the end of the step that much earlier) and the stance's own timing
    # (MuJoCo's stance against the analytic one from the same state, its energy effect removed)
    head_start_s = float(np.mean([s["head_start_s"] for s in half]))
    sampling_time_s = float(np.mean([s["sampling_time_s"] for s in half]))
    g_fs = g_tr + g_ratio + g_samp
    e_plus = (d2 * (g_fs + g_stance - v_minus) + g_map) / (1.0 - d2)
    e_start = e_plus + g_fs
    energy_part = stance_time(zd, e_start, e_start + g_stance) - stance_time(zd, e_start)
    stance_timing_s = float(np.mean([s["stance_time_s"] - s["stance_time_analytic_s"] for s, _ in late_pairs])) - energy_part
    contributions["impact_transient"] -= head_start_s / t_star
    contributions["stance_contact"] += stance_timing_s / t_star
    contributions["control_sampling"] += sampling_time_s / t_star
    measured = t_conv["value"] / t_star - 1.0
    predicted = sum(contributions.values())
    contributions["residual"] = measured - predicted
    unit = gap(g_fs=1.0)
    speed = l_conv["value"] / t_conv["value"]
    speed_rel_unc = math.hypot(t_conv["uncertainty"] / t_conv["value"], l_conv["uncertainty"] / abs(l_conv["value"]))
    return {
        "period_gap_measured": measured,
        "period_gap_measured_uncertainty": t_conv["uncertainty"] / t_star,
        "period_gap_predicted": predicted,
        "closure": measured - predicted,
        "contributions": contributions,
        "converged_period_s": t_conv["value"],
        "converged_period_uncertainty_s": t_conv["uncertainty"],
        "converged_speed_mps": speed,
        "converged_speed_uncertainty_mps": speed * speed_rel_unc,
        "converged_step_length_m": l_conv["value"],
        "speed_gap_measured": speed / zd.speed_mps - 1.0,
        **convergence,
        "available": True,
        "step_jitter_s": t_conv.get("jitter"),
        "transient_median_period_s": float(np.median(periods)) if len(periods) else math.nan,
        "transient_median_period_gap": float(np.median(periods)) / t_star - 1.0 if len(periods) else math.nan,
        "converged_pre_impact_state": np.mean(pre_states[len(pre_states) // 2 :], axis=0) if len(pre_states) else None,
        "per_step_zeta_gain": {"impact_transient": g_tr, "impact_ratio": g_ratio, "stance_contact": g_contact,
                               "control_sampling": g_zoh, "control_sampling_footstrike": g_samp, "impact_map": g_map},
        "impact_ratio_split": {"old_foot": g_old_foot, "other": g_ratio - g_old_foot},
        "theta_offset_rad": float(np.mean([s["theta_offset_rad"] for s in half])),
        "head_start_s": head_start_s,
        "stance_timing_s": stance_timing_s,
        "sampling_time_s": sampling_time_s,
        "momentum_ratio": float(np.mean([s["momentum_ratio"] for s in half])),
        "control_sampling_alone": gap(g_st=g_zoh),
        "footstrike_sampling_alone": gap(g_fs=g_samp) + sampling_time_s / t_star,
        "old_foot_alone": gap(g_fs=g_old_foot),
        "amplification": 1.0 / (1.0 - d2),
        "period_gap_per_unit_zeta_gain": unit,
        "zeta_plus_analytic": zd.zeta_plus,
        "steps_used": len(half),
    }
