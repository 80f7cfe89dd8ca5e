"""The three sweep experiments, evaluated for a list of points at once (one fleet per call).

* ``footstrike``: isolated footstrikes. Each simulation starts on the periodic orbit
  ``lead_s`` before the impact, leg a in stance and resting on the ground, and is walked by
  the control law through one footstrike; ``comparison.compare_strike`` scores it against the
  impact map at MuJoCo's own pre-impact state. ``random_states`` more start from random
  perturbations of that state (the same ones for every point).
* ``walk``: ``steps`` footstrikes from the fixed point's post-impact state (after the point's
  start perturbation and with its push), scored by ``comparison.compare``; with ``analytic``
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

Everything here is deterministic given the points (the wall-time columns aside), whichever
executor runs it and however the points are chunked.
"""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np

from . import comparison, contact_theory, impact, poincare, zero_dynamics
from .errors import NoFixedPointError
from .fleet import Start, run_fleet
from .mjcf import Indices, build_model
from .simulate import simulate
from .spec import load_spec, resolve_gait
from .sweep_spec import Point, SweepSpec
from .twin import seed_state

COST_WINDOW_S = 0.02
"""Simulated time [s] over which each setting's bare mj_step cost is timed (at least
COST_MIN_STEPS steps, best of COST_REPEATS: a shared machine's load only ever adds time)."""
COST_MIN_STEPS = 2000
COST_REPEATS = 3
_COSTS: dict[str, float] = {}  # settings -> cost, measured once per process


@dataclass(frozen=True)
class Context:
    """What every point of a sweep shares: the gait, its zero dynamics and reference states."""

    run: object  # spec.RunSpec of the gait file
    gait: object
    zd: object
    q_minus: np.ndarray  # fixed point, pre-impact (analytic)
    dq_minus: np.ndarray
    analytic_eigenvalues: np.ndarray | None  # full-order Poincaré eigenvalues (poincare experiment)


@lru_cache(maxsize=4)
def _context(gait_path: str, need_poincare: bool) -> Context:
    run = load_spec(gait_path)
    gait = resolve_gait(run.gait, run.model).gait
    zd = zero_dynamics.analyze(gait, run.model)
    if not zd.fixed_point_exists:
        from .errors import SpecError

        raise SpecError(f"gait: {gait_path}: the gait has no periodic orbit; a sweep needs a walking gait")
    orb = zero_dynamics.orbit_at(zd, np.array([1.0]))
    eig = None
    q_m, dq_m = orb.q[0], orb.dq[0]
    if need_poincare:
        fp = poincare.fixed_point(gait, run.controller, run.model, run.simulation, q_m, dq_m)
        eig = fp.eigenvalues
        q_m, dq_m = fp.q_minus, fp.dq_minus
    return Context(run, gait, zd, q_m, dq_m, eig)


def context(spec: SweepSpec) -> Context:
    return _context(str(spec.gait_path), spec.experiment.kind == "poincare")


def _cost(model, start: Start | None = None, params=None) -> float:
    """Wall seconds of bare mj_step per simulated second on one thread: the best of
    COST_REPEATS timings of COST_WINDOW_S (at least COST_MIN_STEPS steps) from the first start state
    seen with these settings (standing on both feet from qpos = 0 without one), under zero
    torque; measured once per setting in a process. A measure of what the settings cost,
    apart from the batch and the controller (which cost the same for every setting)."""
    import mujoco

    key = repr((model.opt.timestep, model.opt.integrator, model.opt.cone, model.geom_solref.tolist(), model.geom_solimp.tolist(),
                model.geom_friction.tolist(), model.geom_size.tolist()))
    if key in _COSTS:
        return _COSTS[key]
    m = copy.copy(model)
    d = mujoco.MjData(m)
    n = max(COST_MIN_STEPS, int(round(COST_WINDOW_S / m.opt.timestep)))
    best = float("inf")
    for _ in range(COST_REPEATS):
        mujoco.mj_resetData(m, d)
        if start is not None:
            idx = Indices.of(m)
            from .twin import start_state

            qpos, qvel = start_state(np.asarray(start.q), np.asarray(start.dq), idx, params, float(m.geom_size[idx.foot_geom[0], 0]), m.nq)
            d.qpos[:], d.qvel[:] = qpos, qvel
        t0 = time.perf_counter()
        mujoco.mj_step(m, d, n)
        best = min(best, time.perf_counter() - t0)
    _COSTS[key] = best / (n * m.opt.timestep)
    return _COSTS[key]


SETTINGS_COLUMNS = ("preset", "timestep_s", "integrator", "solref_0", "solref_1", "solimp", "cone", "impratio", "friction",
                    "foot_radius_m", "control_dt_s", "old_foot_frictionless")
"""The resolved settings of a point, as results.csv columns (``_settings_columns``)."""
FOOTSTRIKE_METRICS = ("velocity_error", "velocity_error_two_contact", "velocity_error_closed_loop", "restitution",
                      "peak_penetration_m", "impact_duration_s", "energy_loss_ratio", "slip_transient_m", "impulse_total_error",
                      "old_foot_liftoff_after_s", "transient_capped", "approach_speed_mps")
WALK_SUMMARY = ("median_velocity_error", "worst_velocity_error", "median_restitution", "max_penetration_m", "steady_penetration_m",
                "hip_drift_per_step_m", "period_s", "speed_mps", "step_length_m", "median_impact_duration_s", "rebounds", "grazes",
                "energy_loss_ratio", "pre_impact_state_error")
FINISH_COLUMNS = ("simulated_s", "physics_steps", "wall_share_s", "wall_per_sim_s", "mujoco_warnings", "mujoco_version")
COLUMNS = {
    "footstrike": ("point_id", "key", *SETTINGS_COLUMNS, "status", "failure", *FOOTSTRIKE_METRICS, "random_states",
                   "random_completed", "random_velocity_error_median", "random_velocity_error_max", "cost_s_per_sim_s",
                   *FINISH_COLUMNS),
    "walk": ("point_id", "key", *SETTINGS_COLUMNS, "status", "walked", "steps_completed", "failure", *WALK_SUMMARY,
             "speed_error", "stance_slip_median_m", "stance_slip_max_m", "steady_penetration_formula_m", "recovery_time_s",
             "stance_regularization_mps2", "stance_pivot_mps2", "contact_work_per_step_J", "contact_work_fraction",
             "analytic_walked", "analytic_steps_completed", "analytic_failure", "cost_s_per_sim_s", *FINISH_COLUMNS),
    "poincare": ("point_id", "key", *SETTINGS_COLUMNS, "cost_s_per_sim_s", "settle_steps_completed", "settle_failure",
                 "dominant_eigenvalue_settling_walk", "start_from", "status", "failure", "fixed_point_residual",
                 *(f"eig{i}_{w}" for i in range(1, 6) for w in ("abs", "spread")), "eig1", "fixed_point_z",
                 "fixed_point_offset_from_analytic", *(f"analytic_eig{i}_abs" for i in range(1, 6)), *FINISH_COLUMNS),
}
"""results.csv's declared schema: every column each experiment writes, in the order written
(a row may leave some out; tests/test_sweep.py keeps the rows to this declaration)."""


def settings_columns(p: Point) -> dict:
    s = p.settings
    return {
        "preset": s.preset,
        "timestep_s": s.timestep,
        "integrator": s.integrator,
        "solref_0": s.solref[0],
        "solref_1": s.solref[1],
        "solimp": " ".join(f"{v:g}" for v in s.solimp),
        "cone": s.cone,
        "impratio": s.impratio,
        "friction": s.friction,
        "foot_radius_m": s.foot_radius,
        "control_dt_s": s.control_dt,
        "old_foot_frictionless": s.old_foot_frictionless,
    }


@lru_cache(maxsize=4)
def _stance_unforced_acceleration(gait_path: str) -> float:
    """Median over mid-stance (s in [0.25, 0.75]) of the periodic orbit of the stance foot's
    downward acceleration with the ground removed, under the orbit's torques [m/s^2] (the a_u
    of MuJoCo's penetration formula, from the analytic unpinned model)."""
    from . import dynamics

    ctx = _context(gait_path, False)
    params = ctx.run.model
    orb = zero_dynamics.orbit_at(ctx.zd, np.linspace(0.25, 0.75, 41))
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
        base = build_model(params, p.settings)
        for _ in range(n):
            models.append(copy.copy(base))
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


def _footstrike_row(imp: dict) -> dict:
    return {k: imp.get(k) for k in FOOTSTRIKE_METRICS}


def evaluate(spec: SweepSpec, points: list[Point], executor: str = "batch", nthread: int = 2, ctx: Context | None = None) -> list[dict]:
    """One result row per point (see docs/validation.md for the columns).

    ``ctx``: the sweep's context, resolved once by the driver and shipped to workers (Ray), so
    that every process walks the same gait to the last bit (an optimized gait resolved again in
    another process, with another BLAS thread count, can differ in its last digits).
    """
    ctx = ctx or context(spec)
    kind = spec.experiment.kind
    if kind == "footstrike":
        return _footstrikes(spec, ctx, points, executor, nthread)
    if kind == "walk":
        return _walks(spec, ctx, points, executor, nthread)
    return _poincare(spec, ctx, points, executor, nthread)


def _finish_rows(rows, points, results, owner):
    import mujoco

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
        row["mujoco_version"] = mujoco.__version__  # the engine that computed this row (a Ray worker's own)
    return rows


def _footstrikes(spec, ctx, points, executor, nthread):
    run, params = ctx.run, ctx.run.model
    states = _random_approach_states(ctx, spec)
    per = [len(states)] * len(points)
    models, settings, owner = _models(points, params, per)
    starts = [Start(tuple(q), tuple(dq), 1, swing_enabled=True) for _ in points for (q, dq) in states]
    for k in range(0, len(models), len(states)):  # timed before the batch's threads exist
        _cost(models[k], starts[k], params)
    results = run_fleet(models, settings, starts, ctx.gait, run.controller, params, ctx.zd.period_s, executor, nthread)
    rows = []
    k = 0
    for p in points:
        mine = results[k : k + len(states)]
        model = models[k]
        k += len(states)
        idx = Indices.of(model)
        row = {"point_id": p.id, "key": p.key, **settings_columns(p)}
        scored = []
        for r in mine:
            strikes = [s for s in r.strikes if s.done]
            if strikes and not r.fell:
                scored.append(comparison.compare_strike(strikes[0], ctx.gait, run.controller, params, p.settings, idx, model.opt.timestep))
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
        row["cost_s_per_sim_s"] = _cost(model, Start(tuple(states[0][0]), tuple(states[0][1]), 1), params)
        rows.append(row)
    return _finish_rows(rows, points, results, owner)


def _perturbed_start(ctx: Context, p: Point):
    """Pre-impact state of the fixed point with the point's perturbation, and its impact."""
    q, dq = ctx.q_minus.copy(), ctx.dq_minus.copy() * p.start_dq_scale
    q[2] += p.start_torso_offset
    q_plus, dq_plus, _ = impact.impact_map(q, dq, ctx.run.model)
    return q, dq, q_plus, dq_plus


def _walks(spec, ctx, points, executor, nthread):
    run, params = ctx.run, ctx.run.model
    steps = spec.experiment.steps
    models, settings, owner = _models(points, params, [1] * len(points))
    starts, pre = [], []
    for p in points:
        q, dq, q_plus, dq_plus = _perturbed_start(ctx, p)
        pre.append((q, dq))
        push = None
        if p.push is not None:
            phase, dur, force = p.push
            push = (float(ctx.zd.time(np.array([phase]))[0]), dur, force)
        starts.append(Start(tuple(q_plus), tuple(dq_plus), steps, push))
    for model, start in zip(models, starts):  # timed before the batch's threads exist
        _cost(model, start, params)
    results = run_fleet(models, settings, starts, ctx.gait, run.controller, params, ctx.zd.period_s, executor, nthread)
    a_u = _stance_unforced_acceleration(str(spec.gait_path))
    rows = []
    for p, r, model, (q, dq), start in zip(points, results, models, pre, starts):
        idx = Indices.of(model)
        row = {"point_id": p.id, "key": p.key, **settings_columns(p)}
        cmp = comparison.compare(r, ctx.zd, run.controller, p.settings, idx, model.opt.timestep)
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
        row["steady_penetration_formula_m"] = contact_theory.steady_penetration(p.settings, a_u)
        row["recovery_time_s"] = contact_theory.recovery_time(p.settings)
        row.update(_stance_contact_terms(model, r.log, idx, ctx.gait, params, p.settings.foot_radius))
        row.update(_contact_work(model, r, idx, ctx))
        if spec.experiment.analytic:
            sim = replace(run.simulation, steps=steps, mu=p.settings.friction)  # the same friction as MuJoCo's feet
            push = None if start.push is None else start.push
            a = simulate(ctx.gait, params, run.controller, sim, q, dq, push=push)
            row["analytic_walked"] = not a.fell
            row["analytic_steps_completed"] = a.steps_completed
            row["analytic_failure"] = a.fall_reason or ""
        row["cost_s_per_sim_s"] = _cost(model, start, params)
        rows.append(row)
    return _finish_rows(rows, points, results, [p.id for p in points])


def _contact_work(model, result, idx, ctx: Context) -> dict:
    """Energy budget of each MuJoCo stance phase, from the end of one footstrike's transient to
    the last tick before the next: the ground's work = change of mechanical energy (MuJoCo's
    own, mj_forward) - motor work. The motor work is exact under zero-order hold: each tick's
    torque times the hip angle travelled until the next tick. A pinned foot does no work, so in
    the analytic model this is zero; ``contact_work_fraction`` compares the median with the
    energy the rigid impact map dissipates per step at the analytic fixed point."""
    import mujoco

    log, t = result.log, result.log["t"]
    data = mujoco.MjData(model)
    hip_q = log["qpos"][:, [idx.qpos[3], idx.qpos[4]]]

    def energy(k):
        data.qpos[:], data.qvel[:] = log["qpos"][k], log["qvel"][k]
        mujoco.mj_forward(model, data)
        return float(data.energy.sum())

    done = [s for s in result.strikes if s.done]
    works = []
    for a, b in zip(done[:-1], done[1:]):
        k0 = int(np.searchsorted(t, a.t_transient_end))
        k1 = int(np.searchsorted(t, b.t_pre)) - 1
        if k1 <= k0:
            continue
        motor = float(np.sum(log["ctrl"][k0:k1] * np.diff(hip_q[k0 : k1 + 1], axis=0)))
        works.append(energy(k1) - energy(k0) - motor)
    loss = impact.impact_details(ctx.q_minus, ctx.dq_minus, ctx.run.model).energy_loss
    w = float(np.median(works)) if works else None
    return {"contact_work_per_step_J": w, "contact_work_fraction": None if w is None else w / loss}


def _stance_contact_terms(model, log, idx, gait, params, rho, every: int = 10) -> dict:
    """Medians over mid-stance (phase 0.25-0.75) ticks of the two accelerations that set a
    rolling stance foot's penetration in MuJoCo (contact_theory.pivot_acceleration):
    ``stance_regularization_mps2`` = R f of the stance contact's normal row, which the static
    formula balances against the stiffness, and ``stance_pivot_mps2``, the J'v term MuJoCo
    omits for contacts. Where the second exceeds the first the static formula cannot hold."""
    import mujoco

    from .twin import seed_state

    data = mujoco.MjData(model)
    q, _ = seed_state(log["qpos"], log["qvel"], idx, log["stance"])
    s = gait.phase(q[:, 0])
    ticks = np.flatnonzero((s >= 0.25) & (s <= 0.75))[::every]
    reg, piv = [], []
    for k in ticks:
        leg = int(log["stance"][k])
        data.qpos[:], data.qvel[:], data.ctrl[:] = log["qpos"][k], log["qvel"][k], log["ctrl"][k]
        mujoco.mj_forward(model, data)
        for i in range(data.ncon):
            c = data.contact[i]
            if idx.foot_geom[leg] in (c.geom1, c.geom2):
                adr = c.efc_address
                reg.append(float(data.efc_R[adr] * data.efc_force[adr]))
                w = log["qvel"][k][idx.dof[2]] + log["qvel"][k][idx.dof[3 + leg]]
                a = log["qpos"][k][idx.qpos[2]] + log["qpos"][k][idx.qpos[3 + leg]]
                piv.append(contact_theory.pivot_acceleration(w, a, params.r, rho))
                break
    return {
        "stance_regularization_mps2": float(np.median(reg)) if reg else None,
        "stance_pivot_mps2": float(np.median(piv)) if piv else None,
    }


# ---------------------------------------------------------------------------------------
# the MuJoCo walk's Poincaré map


def _section(strike, idx) -> np.ndarray:
    q, dq = seed_state(strike.qpos_guard, strike.qvel_guard, idx, 1 - strike.new_leg)
    return poincare.project(q, dq)


def _stride_map(ctx, p: Point, zs: list[np.ndarray], executor, nthread):
    """P(z) for each z (nan where the stride fails), all in one fleet."""
    run, params = ctx.run, ctx.run.model
    models, settings, _ = _models([p], params, [len(zs)])
    starts = []
    for z in zs:
        q, dq = poincare.lift(z, ctx.gait, "foot_height")
        starts.append(Start(tuple(q), tuple(dq), 2, swing_enabled=True))
    results = run_fleet(models, settings, starts, ctx.gait, run.controller, params, ctx.zd.period_s, executor, nthread)
    idx = Indices.of(models[0])
    out = []
    for r in results:
        done = [s for s in r.strikes if s.done or s.qpos_guard is not None]
        out.append(_section(done[1], idx) if len(done) >= 2 and r.strikes[1].qpos_guard is not None else np.full(5, np.nan))
    return out, results


def _fd_jacobian(ctx, p, z, spans, samples, executor, nthread):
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
    out, results = _stride_map(ctx, p, zs, executor, nthread)
    jacs = []
    k = 1
    for offs in offsets:
        cols = []
        for i in range(5):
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
    run, params = ctx.run, ctx.run.model
    ex = spec.experiment
    rows = []
    z_an = poincare.project(ctx.q_minus, ctx.dq_minus)
    all_results, owner = [], []
    for p in points:
        row = {"point_id": p.id, "key": p.key, **settings_columns(p)}
        models, settings, _ = _models([p], params, [1])
        q, dq, q_plus, dq_plus = _perturbed_start(ctx, p)
        row["cost_s_per_sim_s"] = _cost(models[0], Start(tuple(q_plus), tuple(dq_plus), 1), params)  # before the batch
        settle = run_fleet(models, settings, [Start(tuple(q_plus), tuple(dq_plus), ex.steps)], ctx.gait, run.controller, params,
                           ctx.zd.period_s, executor, nthread)[0]
        all_results.append(settle)
        owner.append(p.id)
        idx = Indices.of(models[0])
        zs = [_section(s, idx) for s in settle.strikes if s.qpos_guard is not None]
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
        status, residual, jacs = "ok", None, None
        try:
            for it in range(ex.iterations + 1):
                fz, jacs, res = _fd_jacobian(ctx, p, z, ex.eps, ex.samples, executor, nthread)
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
    return _finish_rows(rows, points, all_results, owner)

