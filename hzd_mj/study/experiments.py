"""The sweep experiments (footstrike, walk, poincare, ladder, ablation), evaluated for a list of points at once (one fleet per call).

* ``footstrike``: isolated footstrikes. Each simulation starts on the periodic orbit
  ``lead_s`` before the impact, leg a in stance and resting on the ground, and is walked by
  the control law through one footstrike; ``api.compare_footstrike`` scores it against the
  impact map at MuJoCo's own pre-impact state. ``random_states`` more start from random
  perturbations of that state (the same ones for every point).
* ``walk``: ``steps`` footstrikes from the fixed point's post-impact state (after the point's
  start perturbation and with its push), scored by ``api.compare_walk``; with ``analytic``
  the analytic hybrid model walks from the same start (``simulate.simulate``, with the same
  push, and its contact checks at MuJoCo's foot friction).
* ``poincare``: the MuJoCo walk's Poincaré map P at the pre-impact section, in the analytic
  section coordinates ``z = (q2, q3, dq1, dq2, dq3)`` (``poincare.project``). P(z) is one stride
  of MuJoCo started at the lifted pre-impact state (both feet on the ground, the swing foot's
  contact on): its second footstrike's state at the instant the foot reaches the ground.
  The walk first settles for ``steps`` footstrikes from the analytic fixed point; then
  ``iterations`` Newton steps with a finite-difference Jacobian find P's fixed point, and
  the Jacobian is evaluated there for every half-span in ``eps`` (the repeats; each column
  is the least-squares slope of ``samples`` strides, see ``_fd_jacobian``). A second estimate
  of the dominant eigenvalue comes from the settling walk itself: the ratio of successive
  distances to the fixed point.
* ``ladder``: the ladder of control experiments at each point (the pinned chain, one contact
  stance, one isolated footstrike: ``api.ladder_rungs``) beside the point's walk and its budget.
* ``ablation``: the ablation ladder at each point (``api.ablation_ladder``): the counterfactual
  walks, each ingredient alone or every subset, and what each does to the converged gap.

Everything here is deterministic given the points (the wall-time columns aside), whichever
executor runs it and however the points are chunked.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..engine import api
from ..errors import NoFixedPointError, SpecError
from ..hzd import poincare, zero_dynamics
from ..hzd.controller import ControllerParams
from ..hzd.gait import BezierGait
from ..hzd.simulate import SimulationParams, simulate
from ..model import dynamics, impact
from ..model.params import BipedParams
from .heartbeat import Heartbeat
from .plan import Point, SweepSpec, settings_columns

__all__ = [
    "COLUMNS", "FINISH_COLUMNS", "FOOTSTRIKE_METRICS", "SETTINGS_COLUMNS", "WALK_SUMMARY", "Context",
    "evaluate", "make_context", "perturbed_start", "settings_columns",
]


@dataclass(frozen=True)
class Context:
    """What every point of a sweep shares: the gait file's biped, controller and simulation
    settings, the gait, its zero dynamics and reference states (``make_context``)."""

    params: BipedParams
    gains: ControllerParams
    simulation: SimulationParams
    gait: BezierGait
    zd: zero_dynamics.ZeroDynamics
    q_minus: np.ndarray  # (3,) [rad] fixed point, pre-impact (analytic)
    dq_minus: np.ndarray  # (3,) [rad/s]
    analytic_eigenvalues: np.ndarray | None  # (5,) complex full-order Poincaré eigenvalues (poincare experiment)
    stance_unforced_acceleration: float  # a_u of MuJoCo's penetration formula [m/s^2]


def make_context(params: BipedParams, gains: ControllerParams, simulation: SimulationParams, gait: BezierGait,
                 need_poincare: bool) -> Context:
    """The shared context of a sweep's points (one per sweep, shipped to every worker).

    Args:
      params, gains, simulation, gait: the gait file's biped, PD gains, simulation settings, gait.
      need_poincare: also find the full-order fixed point (its state becomes q_minus, dq_minus,
        its eigenvalues analytic_eigenvalues); else q_minus, dq_minus are the zero dynamics'
        orbit at s = 1.
    Returns:
      ``Context``. Raises ``SpecError`` when the gait has no periodic orbit (and
      ``NoFixedPointError`` from the full-order Newton).
    """
    zd = zero_dynamics.analyze(gait, params)
    if not zd.fixed_point_exists:
        raise SpecError("gait: the gait has no periodic orbit; a sweep needs a walking gait")
    orb = zero_dynamics.orbit_at(zd, np.array([1.0]))
    eig = None
    q_m, dq_m = orb.q[0], orb.dq[0]
    if need_poincare:
        fp = poincare.fixed_point(gait, gains, params, simulation, q_m, dq_m)
        eig = fp.eigenvalues
        q_m, dq_m = fp.q_minus, fp.dq_minus
    return Context(params, gains, simulation, gait, zd, q_m, dq_m, eig, _stance_unforced_acceleration(zd, params))


SETTINGS_COLUMNS = ("preset", "timestep_s", "coarse_timestep_s", "integrator", "solref_0", "solref_1", "solimp", "cone", "impratio", "friction",
                    "foot_radius_m", "control_dt_s", "old_foot_frictionless")
"""The resolved settings of a point, as results.csv columns (``_settings_columns``)."""
FOOTSTRIKE_METRICS = ("velocity_error", "velocity_error_two_contact", "velocity_error_closed_loop", "restitution",
                      "peak_penetration_m", "impact_duration_s", "energy_loss_ratio", "slip_transient_m", "impulse_total_error",
                      "old_foot_liftoff_after_s", "transient_capped", "approach_speed_mps")
WALK_SUMMARY = ("median_velocity_error", "worst_velocity_error", "median_restitution", "max_penetration_m", "steady_penetration_m",
                "hip_drift_per_step_m", "period_s", "speed_mps", "step_length_m", "median_impact_duration_s", "rebounds", "grazes",
                "energy_loss_ratio", "pre_impact_state_error")
BUDGET_COLUMNS = ("period_gap_measured", "period_gap_measured_uncertainty", "period_gap_predicted", "budget_closure",
                  "gap_impact_transient", "gap_impact_ratio", "gap_stance_contact", "gap_control_sampling", "gap_residual",
                  "gap_control_sampling_alone", "converged_period_s", "converged_speed_mps", "steps_to_converge", "theta_offset_rad", "momentum_ratio",
                  "head_start_s", "zeta_gain_transient_per_step", "zeta_gain_ratio_per_step", "zeta_gain_old_foot_per_step",
                  "zeta_gain_sampling_per_step", "zeta_gain_stance_per_step")
"""The gait-level budget of a walk point (engine.experiments.budget.gait_budget; docs/metrics.md)."""
LADDER_COLUMNS = ("pinned_stance_gap", "pinned_zeta_gain", "contact_stance_gap", "contact_zeta_gain", "footstrike_theta_offset_rad",
                  "footstrike_momentum_ratio", "footstrike_zeta_gain", "footstrike_velocity_error")
"""The rungs of the ladder experiment (engine.experiments.ladder) besides the walk's budget."""
FINISH_COLUMNS = ("simulated_s", "physics_steps", "wall_share_s", "wall_per_sim_s", "mujoco_warnings", "mujoco_version")
ABLATION_COLUMNS = ("base_gap", "base_gap_uncertainty", "base_converged",
                    *(f"{n}_{k}" for n in (*api.ABLATIONS, "ideal") for k in ("gap", "effect", "effect_uncertainty", "converged")),
                    "rigid_limit", "rigid_limit_uncertainty", "sum_of_single_effects", "interaction", "all_converged",
                    *(f"shapley_{n}" for n in api.ABLATIONS), "ablation_walks", "ablation_wall_s")
"""The ablation ladder of a point (engine.experiments.ablation; gaps and effects as fractions)."""
COLUMNS = {
    "footstrike": ("point_id", "key", *SETTINGS_COLUMNS, "status", "failure", *FOOTSTRIKE_METRICS, "random_states",
                   "random_completed", "random_velocity_error_median", "random_velocity_error_max", "cost_s_per_sim_s",
                   *FINISH_COLUMNS),
    "walk": ("point_id", "key", *SETTINGS_COLUMNS, "status", "walked", "steps_completed", "failure", *WALK_SUMMARY,
             "speed_error", "stance_slip_median_m", "stance_slip_max_m", "steady_penetration_formula_m", "recovery_time_s",
             "stance_regularization_mps2", "stance_pivot_mps2", "contact_work_per_step_J", "contact_work_fraction",
             *BUDGET_COLUMNS, "analytic_walked", "analytic_steps_completed", "analytic_failure", "cost_s_per_sim_s",
             *FINISH_COLUMNS),
    "ladder": ("point_id", "key", *SETTINGS_COLUMNS, "status", "walked", "steps_completed", "failure", *WALK_SUMMARY,
               "speed_error", *LADDER_COLUMNS,
               *BUDGET_COLUMNS, "cost_s_per_sim_s", *FINISH_COLUMNS),
    "ablation": ("point_id", "key", *SETTINGS_COLUMNS, "status", "failure", *ABLATION_COLUMNS, "simulated_s", "physics_steps",
                 "mujoco_version"),
    "poincare": ("point_id", "key", *SETTINGS_COLUMNS, "cost_s_per_sim_s", "settle_steps_completed", "settle_failure",
                 "dominant_eigenvalue_settling_walk", "start_from", "status", "failure", "fixed_point_residual",
                 *(f"eig{i}_{w}" for i in range(1, 6) for w in ("abs", "spread")), "eig1", "fixed_point_z",
                 "fixed_point_offset_from_analytic", *(f"analytic_eig{i}_abs" for i in range(1, 6)), *FINISH_COLUMNS),
}
"""results.csv's declared schema: every column each experiment writes, in the order written
(a row may leave some out; tests/test_sweep.py keeps the rows to this declaration)."""


def _stance_unforced_acceleration(zd, params: BipedParams) -> float:
    """Median over mid-stance (s in [0.25, 0.75]) of the periodic orbit of the stance foot's
    downward acceleration with the ground removed, under the orbit's torques [m/s^2] (the a_u
    of MuJoCo's penetration formula, from the analytic unpinned model)."""
    orb = zero_dynamics.orbit_at(zd, np.linspace(0.25, 0.75, 41))
    out = []
    for q, dq, u in zip(orb.q, orb.dq, orb.u):
        de = dynamics.extended_mass_matrix(q, params)
        rhs = np.concatenate([dynamics.B @ u, [0.0, 0.0]]) - dynamics.extended_bias(q, np.asarray(dq), params)
        dde = np.linalg.solve(de, rhs)
        out.append(-dde[4])  # y_e acceleration, downward positive
    return float(np.median(out))


# ---------------------------------------------------------------------------------------


def _models(points: list[Point], params, per_point: list[int]):
    models, settings, owner = [], [], []
    for p, n in zip(points, per_point):
        base = api.build_model(params, p.settings)
        for _ in range(n):
            models.append(api.copy_model(base))
            settings.append(p.settings)
            owner.append(p.id)
    return models, settings, owner


def _random_approach_states(ctx: Context, spec: SweepSpec):
    ex = spec.experiment
    t_a = ctx.zd.period_s - ex.lead_s
    s_a = float(ctx.zd.phase_at_time(np.array([t_a]))[0])
    orb = zero_dynamics.orbit_at(ctx.zd, np.array([s_a]))
    q0, dq0 = orb.q[0], orb.dq[0]
    states = [(q0, dq0)]
    rng = np.random.default_rng(ex.seed)
    for _ in range(ex.random_states):
        q = q0.copy()
        q[2] += ex.torso_spread * rng.uniform(-1, 1)
        dq = dq0 * (1.0 + ex.dq_spread * rng.uniform(-1, 1, 3))
        states.append((q, dq))
    return states


def budget_columns(b: dict | None) -> dict:
    """BUDGET_COLUMNS of a walk's gait budget (empty when the walk was too short or fell early;
    None but for steps_to_converge when its budget is not available: a walk that has not
    converged, or bounces or falls off the orbit, engine.experiments.budget.unavailable_reason)."""
    if not b:
        return {}
    if not b.get("available", True):
        return {**{k: None for k in BUDGET_COLUMNS}, "steps_to_converge": b.get("steps_to_converge")}
    c, g = b["contributions"], b["per_step_zeta_gain"]
    return {
        "period_gap_measured": b["period_gap_measured"], "period_gap_measured_uncertainty": b["period_gap_measured_uncertainty"],
        "period_gap_predicted": b["period_gap_predicted"], "budget_closure": b["closure"],
        **{f"gap_{k}": v for k, v in c.items()}, "gap_control_sampling_alone": b["control_sampling_alone"],
        "converged_period_s": b["converged_period_s"], "converged_speed_mps": b["converged_speed_mps"],
        "steps_to_converge": b["steps_to_converge"], "theta_offset_rad": b["theta_offset_rad"], "momentum_ratio": b["momentum_ratio"],
        "head_start_s": b["head_start_s"], "zeta_gain_transient_per_step": g["impact_transient"],
        "zeta_gain_ratio_per_step": g["impact_ratio"], "zeta_gain_old_foot_per_step": b["impact_ratio_split"]["old_foot"],
        "zeta_gain_sampling_per_step": g["control_sampling_footstrike"],
        "zeta_gain_stance_per_step": g["stance_contact"] + g["impact_map"],
    }


def _footstrike_row(imp: dict) -> dict:
    return {k: imp.get(k) for k in FOOTSTRIKE_METRICS}


_heartbeat: Heartbeat | None = None


def _walk_fleet(models, settings, starts, gait, gains, params, period_s, executor, nthread, engines=None):
    """api.walk_fleet, reporting progress to the chunk's heartbeat (if any); ``engines``: each
    simulation's engine settings (None: MuJoCo), or None for a MuJoCo fleet."""
    report = _heartbeat.for_fleet(starts) if _heartbeat is not None else None
    return api.walk_fleet(models, settings, starts, gait, gains, params, period_s, executor, nthread, progress=report, engines=engines)


def _engines(points: list[Point], per_point: list[int]) -> list | None:
    """Each simulation's engine settings (None: MuJoCo), or None when every point walks on MuJoCo."""
    if all(p.engine is None for p in points):
        return None
    return [p.engine for p, n in zip(points, per_point) for _ in range(n)]


def _walk_cost(model, start, params, p: Point, result) -> float:
    """Wall time per simulated second of the point's walk: MuJoCo's ``step_cost`` (timed apart),
    or another engine's walk itself (its share of the wall time over its simulated time)."""
    if p.engine is None:
        return api.step_cost(model, start, params)
    return result.wall_time_s / result.simulated_s if result.simulated_s > 0 else math.nan


def evaluate(spec: SweepSpec, points: list[Point], executor: str, nthread: int, ctx: Context, progress=None) -> list[dict]:
    """One result row per point (see docs/validation.md for the columns).

    ``ctx``: the sweep's context, resolved once by the driver and shipped to workers (Ray), so
    that every process walks the same gait to the last bit (an optimized gait resolved again in
    another process, with another BLAS thread count, can differ in its last digits).
    ``progress(message)``: lines at most every HEARTBEAT_S while the chunk runs.

    Args:
      spec: the sweep (its experiment).
      points: the chunk's points.
      executor: ``"batch"`` (one fleet on mujoco's batch), ``"serial"`` or ``"warp"``.
      nthread: threads of the batch.
      ctx: the sweep's context.
      progress: ``progress(line)``, or None.
    Returns:
      One dict per point, in the points' order, with the columns of ``COLUMNS[kind]``
      (SI units, as the column names say).
    """
    global _heartbeat
    label = f"point {points[0].id}" if len(points) == 1 else f"points {points[0].id}-{points[-1].id}"
    _heartbeat = Heartbeat(progress, label) if progress is not None and points else None
    try:
        return _evaluate(spec, points, executor, nthread, ctx)
    finally:
        _heartbeat = None


def _evaluate(spec: SweepSpec, points: list[Point], executor: str, nthread: int, ctx: Context) -> list[dict]:
    from .robot_experiments import RobotContext, robot_walks

    if isinstance(ctx, RobotContext):  # a described robot's sweep: its walks (the parse allows walk only)
        return robot_walks(spec, ctx, points)
    kind = spec.experiment.kind
    if kind == "footstrike":
        return _footstrikes(spec, ctx, points, executor, nthread)
    if kind == "walk":
        return _walks(spec, ctx, points, executor, nthread)
    if kind == "ladder":
        return _ladder(spec, ctx, points, executor, nthread)
    if kind == "ablation":
        return _ablations(spec, ctx, points, executor, nthread)
    return _poincare(spec, ctx, points, executor, nthread)


def _ladder(spec, ctx, points, executor, nthread):
    """The walk of every point (its budget: the ladder's last rung) and the three rungs below it."""
    rows = _walks(spec, ctx, points, executor, nthread)
    by_id = {r["point_id"]: r for r in rows}
    for p in points:
        model = api.build_model(ctx.params, p.settings)
        rungs = api.ladder_rungs(ctx.zd, ctx.gains, p.settings, model)
        pin, cs, fs = rungs["pinned"], rungs["contact_stance"], rungs["footstrike"]
        by_id[p.id].update({
            "pinned_stance_gap": pin.get("stance_time_gap"), "pinned_zeta_gain": pin.get("zeta_gain"),
            "contact_stance_gap": cs.get("stance_time_gap"), "contact_zeta_gain": cs.get("zeta_gain"),
            "footstrike_theta_offset_rad": fs.get("theta_offset_rad"), "footstrike_momentum_ratio": fs.get("momentum_ratio"),
            "footstrike_zeta_gain": fs.get("zeta_gain"), "footstrike_velocity_error": fs.get("velocity_error"),
        })
    keep = COLUMNS["ladder"]
    return [{k: r[k] for k in keep if k in r} for r in rows]


def _ablations(spec, ctx, points, executor, nthread):
    """The ablation ladder of every point, one fleet of counterfactual walks per point."""
    rows = []
    for p in points:
        row = {"point_id": p.id, "key": p.key, **settings_columns(p)}
        why = api.ablation_problem(p.settings)
        if why is not None:
            rows.append({**row, "status": "failed", "failure": why, "mujoco_version": api.engine_version(executor)})
            continue
        report = _heartbeat.for_count(spec.experiment.steps * api.ablation_cost(p.settings, ctx.zd.period_s, spec.experiment.steps,
                                                                                spec.experiment.subsets)["walks"]) if _heartbeat else None
        a = api.ablation_ladder(ctx.zd, ctx.gains, ctx.params, p.settings, footstrikes=spec.experiment.steps,
                                subsets=spec.experiment.subsets, executor="serial" if executor == "serial" else "batch",
                                nthread=nthread, progress=report)
        row.update(status="ok", failure=None, base_gap=a["base"]["gap"], base_gap_uncertainty=a["base"]["gap_uncertainty"],
                   base_converged=a["base"]["converged"])
        for n in (*api.ABLATIONS, "ideal"):
            for k in ("gap", "effect", "effect_uncertainty", "converged"):
                row[f"{n}_{k}"] = a[n].get(k)
        row.update({k: a[k] for k in ("rigid_limit", "rigid_limit_uncertainty", "sum_of_single_effects", "interaction", "all_converged")})
        for n in api.ABLATIONS:
            row[f"shapley_{n}"] = (a["shapley"] or {}).get(n)
        row.update(ablation_walks=a["cost"]["walks"], ablation_wall_s=a["cost"]["wall_s"], simulated_s=a["cost"]["simulated_s"],
                   physics_steps=a["cost"]["physics_steps"], mujoco_version=api.engine_version(executor))
        rows.append(row)
    return rows


def _finish_rows(rows, points, results, owner, executor):
    for row, p in zip(rows, points):
        mine = [r for r, o in zip(results, owner) if o == p.id]
        sim_s = sum(r.simulated_s for r in mine)
        share = sum(r.wall_time_s for r in mine)
        row["simulated_s"] = sim_s
        row["physics_steps"] = sum(r.physics_steps for r in mine)
        row["wall_share_s"] = share
        row["wall_per_sim_s"] = share / sim_s if sim_s > 0 else None
        warn = sorted({k for r in mine for k in r.warnings})
        row["mujoco_warnings"] = " ".join(warn)
        row["mujoco_version"] = api.engine_version(executor)  # the engine that computed this row (a Ray worker's own)
        if p.engine is not None:  # the walk's physics was another engine's: its version too
            row["engine_version"] = api.contact_engine_version(p.engine)
    return rows


def _footstrikes(spec, ctx, points, executor, nthread):
    params = ctx.params
    states = _random_approach_states(ctx, spec)
    per = [len(states)] * len(points)
    models, settings, owner = _models(points, params, per)
    starts = [api.Start(tuple(q), tuple(dq), 1, swing_enabled=True) for _ in points for (q, dq) in states]
    for k, p in zip(range(0, len(models), len(states)), points):  # timed before the batch's threads exist
        if p.engine is None:
            api.step_cost(models[k], starts[k], params)
    results = _walk_fleet(models, settings, starts, ctx.gait, ctx.gains, params, ctx.zd.period_s, executor, nthread,
                          _engines(points, per))
    rows = []
    k = 0
    for p in points:
        mine = results[k : k + len(states)]
        model = models[k]
        k += len(states)
        row = {"point_id": p.id, "key": p.key, **settings_columns(p)}
        scored = []
        for r in mine:
            strikes = [s for s in r.strikes if s.done]
            if strikes and not r.fell:
                scored.append(api.compare_footstrike(strikes[0], ctx.gait, ctx.gains, params, p.settings, model).as_dict())
            else:
                scored.append(None)
        nominal = scored[0]
        row["status"] = "ok" if nominal is not None else "failed"
        row["failure"] = mine[0].fall_reason or ("" if nominal is not None else "no completed footstrike")
        row.update(_footstrike_row(nominal) if nominal is not None else {})
        errs = [s["velocity_error"] for s in scored[1:] if s is not None]
        row["random_states"] = len(states) - 1
        row["random_completed"] = len(errs)
        row["random_velocity_error_median"] = float(np.median(errs)) if errs else None
        row["random_velocity_error_max"] = float(np.max(errs)) if errs else None
        row["cost_s_per_sim_s"] = _walk_cost(model, api.Start(tuple(states[0][0]), tuple(states[0][1]), 1), params, p, mine[0])
        rows.append(row)
    return _finish_rows(rows, points, results, owner, executor)


def perturbed_start(ctx: Context, p: Point):
    """Pre-impact state of the fixed point with the point's perturbation, and its impact.

    Args:
      ctx: the sweep's context (its fixed point).
      p: the point (start_dq_scale, start_torso_offset).
    Returns:
      ``(q-, dq-, q+, dq+)``: (3,) each, [rad] and [rad/s].
    """
    q, dq = ctx.q_minus.copy(), ctx.dq_minus.copy() * p.start_dq_scale
    q[2] += p.start_torso_offset
    q_plus, dq_plus, _ = impact.impact_map(q, dq, ctx.params)
    return q, dq, q_plus, dq_plus


def _walks(spec, ctx, points, executor, nthread):
    params = ctx.params
    steps = spec.experiment.steps
    models, settings, owner = _models(points, params, [1] * len(points))
    starts, pre = [], []
    for p in points:
        q, dq, q_plus, dq_plus = perturbed_start(ctx, p)
        pre.append((q, dq))
        push = None
        if p.push is not None:
            phase, dur, force = p.push
            push = (float(ctx.zd.time(np.array([phase]))[0]), dur, force)
        starts.append(api.Start(tuple(q_plus), tuple(dq_plus), steps, push))
    for model, start, p in zip(models, starts, points):  # timed before the batch's threads exist
        if p.engine is None:
            api.step_cost(model, start, params)
    results = _walk_fleet(models, settings, starts, ctx.gait, ctx.gains, params, ctx.zd.period_s, executor, nthread,
                          _engines(points, [1] * len(points)))
    a_u = ctx.stance_unforced_acceleration
    rows = []
    for p, r, model, (q, dq), start in zip(points, results, models, pre, starts):
        row = {"point_id": p.id, "key": p.key, **settings_columns(p)}
        cmp = api.compare_walk(r, ctx.zd, ctx.gains, p.settings, model).as_dict()
        s = cmp["summary"]
        row["status"] = "ok"
        row["walked"] = not r.fell and r.steps_completed >= steps
        row["steps_completed"] = r.steps_completed
        row["failure"] = r.fall_reason or ""
        for key in WALK_SUMMARY:
            row[key] = s.get(key)
        row["speed_error"] = (s["speed_mps"] / ctx.zd.speed_mps - 1.0) if s.get("speed_mps") else None
        slips = [abs(x["slip_m"]) for x in cmp["stances"] if x.get("slip_m") is not None]
        row["stance_slip_median_m"] = float(np.median(slips)) if slips else None
        row["stance_slip_max_m"] = float(np.max(slips)) if slips else None
        mujoco_contact = p.engine is None  # MuJoCo's contact formulas: none for another engine's contact
        row["steady_penetration_formula_m"] = api.steady_penetration(p.settings, a_u) if mujoco_contact else None
        row["recovery_time_s"] = api.recovery_time(p.settings) if mujoco_contact else None
        row.update(api.stance_contact_terms(model, r.log, ctx.gait, params, p.settings.foot_radius))
        row.update(api.contact_work(model, r, params, ctx.q_minus, ctx.dq_minus))
        row.update(budget_columns(cmp.get("gait_budget")))
        if spec.experiment.analytic:
            sim = replace(ctx.simulation, steps=steps, mu=p.settings.friction)  # the same friction as MuJoCo's feet
            push = None if start.push is None else start.push
            a = simulate(ctx.gait, params, ctx.gains, sim, q, dq, push=push)
            row["analytic_walked"] = not a.fell
            row["analytic_steps_completed"] = a.steps_completed
            row["analytic_failure"] = a.fall_reason or ""
        row["cost_s_per_sim_s"] = _walk_cost(model, start, params, p, r)
        rows.append(row)
    return _finish_rows(rows, points, results, [p.id for p in points], executor)


# ---------------------------------------------------------------------------------------
# the MuJoCo walk's Poincaré map


def _section(model, strike) -> np.ndarray:
    q, dq = api.guard_state(model, strike)
    return poincare.project(q, dq)


def _stride_map(ctx, p: Point, zs: list[np.ndarray], executor, nthread, foot=None):
    """P(z) for each z (nan where the stride fails), all in one fleet. ``foot``: the stance leg
    end's (position, velocity) at the walk's own section (``api.guard_foot``): lifted with it,
    a stride keeps the foot's penetration and creep, which seed coordinates alone drop (that
    biased the section's E by -0.24 % on the optimized gait, docs/validation.md)."""
    params = ctx.params
    models, settings, _ = _models([p], params, [len(zs)])
    starts = []
    for z in zs:
        q, dq = poincare.lift(z, ctx.gait, "foot_height")
        kw = {} if foot is None else {"foot": foot[0], "foot_velocity": foot[1]}
        starts.append(api.Start(tuple(q), tuple(dq), 2, swing_enabled=True, **kw))
    results = _walk_fleet(models, settings, starts, ctx.gait, ctx.gains, params, ctx.zd.period_s, executor, nthread)
    out = []
    for r in results:
        done = [s for s in r.strikes if s.done or s.qpos_guard is not None]
        out.append(_section(models[0], done[1]) if len(done) >= 2 and r.strikes[1].qpos_guard is not None else np.full(5, np.nan))
    return out, results


def _fd_jacobian(ctx, p, z, spans, samples, executor, nthread, foot=None):
    """P(z) and one Jacobian per half-span in ``spans``: along each coordinate, P is evaluated at
    ``samples`` offsets spread evenly over [-span, span] and the column is their least-squares
    slope. The MuJoCo walk is a sampled-data system with contact found at physics-step
    resolution, so P jitters from one stride to the next at small offsets: a slope fitted over
    a span averages the jitter out where a two-point difference would not
    (tests/test_sweep.py checks the dominant eigenvalue against the analytic one)."""
    offsets = [np.linspace(-span, span, samples) for span in spans]
    zs = [z]
    for offs in offsets:
        for i in range(5):
            zs += [z + t * np.eye(5)[i] for t in offs]
    out, results = _stride_map(ctx, p, zs, executor, nthread, foot)
    jacs = []
    k = 1
    for offs in offsets:
        cols = []
        for _ in range(5):  # one column of the Jacobian per state coordinate, in zs' order
            f = np.array(out[k : k + len(offs)])
            k += len(offs)
            design = np.column_stack([offs, np.ones_like(offs)])
            cols.append(np.linalg.lstsq(design, f, rcond=None)[0][0])
        jacs.append(np.column_stack(cols))
    return out[0], jacs, results


def _eigs(jac):
    ev = np.linalg.eigvals(jac)
    return ev[np.argsort(-np.abs(ev))]


def _poincare(spec, ctx, points, executor, nthread):
    params = ctx.params
    ex = spec.experiment
    rows = []
    z_an = poincare.project(ctx.q_minus, ctx.dq_minus)
    all_results, owner = [], []
    for p in points:
        row = {"point_id": p.id, "key": p.key, **settings_columns(p)}
        models, settings, _ = _models([p], params, [1])
        q, dq, q_plus, dq_plus = perturbed_start(ctx, p)
        row["cost_s_per_sim_s"] = api.step_cost(models[0], api.Start(tuple(q_plus), tuple(dq_plus), 1), params)  # before the batch
        settle = _walk_fleet(models, settings, [api.Start(tuple(q_plus), tuple(dq_plus), ex.steps)], ctx.gait, ctx.gains, params,
                           ctx.zd.period_s, executor, nthread)[0]
        all_results.append(settle)
        owner.append(p.id)
        zs = [_section(models[0], s) for s in settle.strikes if s.qpos_guard is not None]
        row["settle_steps_completed"] = settle.steps_completed
        row["settle_failure"] = settle.fall_reason or ""
        lam_walk = None
        if len(zs) >= 4:
            dist = [np.linalg.norm(zk - zs[-1]) for zk in zs[:-1]]
            ratios = [dist[k + 1] / dist[k] for k in range(len(dist) - 2) if dist[k] > 0 and dist[k + 1] > 0]
            lam_walk = float(np.median(ratios[: max(1, len(ratios) // 2)])) if ratios else None
        row["dominant_eigenvalue_settling_walk"] = lam_walk
        z = zs[-1] if (zs and not settle.fell) else z_an
        row["start_from"] = "settled walk" if (zs and not settle.fell) else "analytic fixed point"
        guarded = [s for s in settle.strikes if s.qpos_guard is not None]
        foot = api.guard_foot(models[0], guarded[-1], params) if (guarded and not settle.fell) else None
        status, residual, jacs = "ok", None, None
        try:
            for it in range(ex.iterations + 1):
                fz, jacs, res = _fd_jacobian(ctx, p, z, ex.eps, ex.samples, executor, nthread, foot)
                all_results += res
                owner += [p.id] * len(res)
                if not np.all(np.isfinite(fz)) or not all(np.all(np.isfinite(j)) for j in jacs):
                    raise NoFixedPointError("a stride from the section failed (fell)")
                residual = float(np.max(np.abs(fz - z)))
                if it == ex.iterations:
                    break
                z = z - np.linalg.solve(jacs[0] - np.eye(5), fz - z)
        except (NoFixedPointError, np.linalg.LinAlgError) as err:
            status = f"failed: {err}"
        row["status"] = "ok" if status == "ok" else "failed"
        row["failure"] = "" if status == "ok" else status
        row["fixed_point_residual"] = residual
        if jacs is not None and status == "ok":
            eigs = [_eigs(j) for j in jacs]
            mags = np.array([np.abs(e) for e in eigs])
            for i in range(5):
                row[f"eig{i + 1}_abs"] = float(np.mean(mags[:, i]))
                row[f"eig{i + 1}_spread"] = float(np.max(mags[:, i]) - np.min(mags[:, i]))
            row["eig1"] = complex(eigs[0][0]).real
            row["fixed_point_z"] = " ".join(f"{v:.6g}" for v in z)
            row["fixed_point_offset_from_analytic"] = float(np.max(np.abs(z - z_an)))
        for i in range(5):
            row[f"analytic_eig{i + 1}_abs"] = float(abs(ctx.analytic_eigenvalues[i]))
        rows.append(row)
    return _finish_rows(rows, points, all_results, owner, executor)

