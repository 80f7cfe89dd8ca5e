"""The verdicts on a run, from its metrics.json alone: the run stage turns each FAIL into a
failed check, the report and compare show them. Each takes the metrics record
(``records.metrics.Metrics``, as the run writes it or as a folder reads back), never a run
folder; the words for a budget and a walk's convergence are here too.
"""

from __future__ import annotations

import math
from typing import Any

from ...hzd.gait import IMPACT_INVARIANCE_TOL
from ...tolerances import BUDGET_CLOSURE_TOL, IMPACT_TOLERANCE, MUJOCO_SINK_TOL_M, SINK_TOL_M
from ...records.base import ABSENT, given
from ...records.metrics import Ablation, GaitBudget, Metrics, RoundoffEnsemble, Skipped
from .document import Verdict, mean, mm, num, pct, real
from ..run.metrics import GROUND_TOL_M
from .reader import engine_label, walk_section, walk_section_raw

__all__ = [
    "BUDGET_SHORT", "ablation_verdict", "roundoff_verdict", "uncertainty_text", "analytic_walk_verdict", "budget_available", "budget_unavailable_text", "check_verdicts",
    "clearance_verdict", "convergence_text", "gait_level_verdict", "impact_verdict", "invariance_verdict", "invariant",
    "largest_eigenvalue", "mujoco_sinking_verdict", "mujoco_walk_verdict", "physical_verdict", "poincare_verdict", "sinking_verdict",
    "verdicts", "zero_dynamics_verdict",
]




def analytic_walk_verdict(metrics: Metrics) -> Verdict:
    """Whether the analytic full-order walk completed its steps (FAIL if it fell; WARN with
    contact violations recorded)."""
    an = metrics.analytic
    req = given(an.steps_requested)
    done = an.steps_completed
    of = f"{num(done)} of {num(req)}" if req is not None else num(done)
    violations = an.contact_violations
    if an.fell:
        return Verdict("bad", "Analytic walk", f"falls after {of} steps: {an.fall_reason or 'no reason recorded'}")
    text = f"walks {of} steps (guard {an.guard})"
    if violations:
        return Verdict("warn", "Analytic walk", f"{text}, but with {len(violations)} contact violation(s) recorded; first: {violations[0]}. "
                       "WARN, not FAIL: the analytic model holds the stance foot bilaterally, so the walk itself is valid; "
                       "whether the orbit is physical is the Physical gait verdict's")
    return Verdict("ok", "Analytic walk", text)


def mujoco_walk_verdict(metrics: Metrics) -> Verdict:
    """Whether the MuJoCo walk completed its footstrikes (FAIL if it fell; WARN with a settings
    warning or MuJoCo warnings; n/a when not run or skipped). Another engine's walk (Drake,
    DART) is judged the same way, under its name."""
    engine = engine_label(metrics)
    walk = f"{engine} walk"
    mj = walk_section_raw(metrics)
    if mj is None:
        return Verdict("na", walk, "not run (--no-mujoco)")
    if isinstance(mj, Skipped):
        return Verdict("na", walk, f"skipped: {mj.skipped}")
    eng = given(metrics.engine)
    on = (f"{(eng.version if eng else None) or engine} ({_engine_settings_text(eng.settings if eng else None)})" if engine != "MuJoCo"
          else f"the {given(mj.preset_label) or given(mj.preset, 'n/a') + ' preset'}")
    of = f"{num(mj.steps_completed)} of {num(mj.steps_requested)} footstrikes on {on}"
    if isinstance(mj.settings_warning, str) and not mj.fell:
        return Verdict("warn", walk, f"walks {of}; {mj.settings_warning}. WARN, not FAIL: the walk completed, but "
                       "its footstrikes are resolved more coarsely than the preset's")
    warnings = mj.warnings
    wtext = ""
    if warnings:
        wtext = "; MuJoCo warnings: " + ", ".join(f"{k} x{v}" for k, v in warnings.items())
    if mj.fell:
        return Verdict("bad", walk, f"falls after {of}: {mj.fall_reason or 'no reason recorded'}{wtext}")
    if warnings:
        return Verdict("warn", walk, f"walks {of}{wtext}. WARN, not FAIL: the walk completed; the warnings say where "
                       "MuJoCo had to cap or skip work (see docs/mujoco.md)")
    return Verdict("ok", walk, f"walks {of}")


def _engine_settings_text(settings: Any) -> str:
    """Another engine's settings on one line ("timestep 0.0001 s, solver sap, ...")."""
    if not isinstance(settings, dict):
        return "settings n/a"
    units = {"timestep": " s", "stiffness": " N/m", "dissipation": " s/m", "relaxation_time": " s", "foot_radius": " m"}
    return ", ".join(f"{k.replace('_', ' ')} {num(v) if not isinstance(v, str) else v}{units.get(k, '') if v is not None else ''}"
                     for k, v in settings.items() if v is not None)


def invariance_verdict(metrics: Metrics) -> Verdict:
    """Impact invariance: the impact maps the zero-dynamics manifold into itself. Without it the
    zero dynamics do not describe the closed loop (delta_zero² and the fixed point mean nothing)."""
    g = metrics.gait
    res = real(g.impact_invariance_residual)
    if res is None:
        return Verdict("na", "Impact invariance", "not in metrics.json")
    if g.impact_invariant:
        return Verdict("ok", "Impact invariance", f"yes: the impact maps the zero-dynamics manifold into itself (residual {num(res)} < {num(IMPACT_INVARIANCE_TOL)})")
    return Verdict("bad", "Impact invariance", f"no: residual {num(res)} ≥ {num(IMPACT_INVARIANCE_TOL)}; the impact throws the state off the "
                   "zero-dynamics manifold, so the zero dynamics do not describe the walk and their fixed point and δ² are not verdicts")


def invariant(metrics: Metrics) -> bool:
    """False only when the gait is known not to be impact invariant."""
    return metrics.gait.impact_invariant is not False


def zero_dynamics_verdict(metrics: Metrics) -> Verdict:
    """Whether the zero dynamics have a fixed point and it is stable (delta_zero² < 1); n/a for a
    gait that is not impact invariant."""
    zd = metrics.zero_dynamics
    if not invariant(metrics):
        return Verdict("na", "Zero-dynamics fixed point", "not a verdict: the gait is not impact invariant (see Impact invariance)")
    d2 = num(zd.poincare_eigenvalue)
    if not zd.fixed_point_exists:
        return Verdict("bad", "Zero-dynamics fixed point", f"none: no periodic orbit (delta_zero² = {d2}, V_zero⁻ = {num(zd.V_zero_minus)}, K = {num(zd.K)})")
    orbit = f"period {num(zd.period_s, 's')}, step {num(zd.step_length_m, 'm')}, speed {num(zd.speed_mps, 'm/s')}"
    if not zd.stable:
        return Verdict("bad", "Zero-dynamics fixed point", f"exists but unstable: delta_zero² = {d2} ≥ 1 ({orbit})")
    return Verdict("ok", "Zero-dynamics fixed point", f"exists and is stable: delta_zero² = {d2} < 1 ({orbit})")


def largest_eigenvalue(metrics: Metrics) -> float | None:
    """The largest |eigenvalue| of the analytic full-order Poincaré map, or None (not computed)."""
    eig = [abs(x) for x in (metrics.analytic.poincare_eigenvalues or ()) if x is not None and real(x) is not None]
    return max(eig) if eig else None


def poincare_verdict(metrics: Metrics) -> Verdict:
    """Whether the full-order Poincaré map is stable (largest |eigenvalue| < 1); n/a, with why,
    when it was not computed."""
    lam = largest_eigenvalue(metrics)
    if lam is None:
        why = "not computed"
        for c in metrics.checks:
            if "Poincaré" in c.name and not c.passed:
                why += f": {given(c.detail) or c.name}"
                break
        else:
            if metrics.analytic.fell:
                why += " (the analytic walk fell)"
            elif not metrics.zero_dynamics.fixed_point_exists:
                why += " (no zero-dynamics fixed point)"
        return Verdict("na", "Full-order Poincaré map", why)
    if lam < 1.0:
        return Verdict("ok", "Full-order Poincaré map", f"stable: largest |eigenvalue| = {num(lam)} < 1")
    return Verdict("bad", "Full-order Poincaré map", f"unstable: largest |eigenvalue| = {num(lam)} ≥ 1")


BUDGET_SHORT = {"impact_transient": "soft footstrike head start", "impact_ratio": "soft footstrike momentum",
                "stance_contact": "stance on soft contact", "control_sampling": "control sampling (ZOH)",
                "residual": "residual (unexplained)"}
"""The budget's contributions by name, on one line (plots.BUDGET_LABELS are the figure's)."""


def budget_available(b: GaitBudget | None) -> bool:
    """A gait budget that was formed (engine.experiments.budget.gait_budget: ``available`` true)."""
    return isinstance(b, GaitBudget) and b.available is not False and b.contributions is not ABSENT


def convergence_text(b: GaitBudget) -> str:
    """How the walk's step periods converge, on one line: "converged after K footstrikes (rate
    R ± dR)", or "not converged after N footstrikes: period gap extrapolated X ± Y %; walk at
    least M footstrikes" (hzd.convergence.converged)."""
    rate, d_rate = real(b.convergence_rate), real(b.convergence_rate_uncertainty)
    assumed = real(b.convergence_rate_assumed)
    if rate is not None:
        rate_text = f"rate {rate:.3g}" + (f" ± {d_rate:.2g}" if d_rate is not None else "")
    elif assumed is not None:
        rate_text = f"rate {assumed:.3g} assumed, too few steps to fit it"
    else:
        rate_text = "rate n/a"
    if b.converged:
        k = given(b.steps_to_converge)
        return f"converged after {num(k)} footstrikes ({rate_text})"
    n = given(b.footstrikes)
    x, dx = real(b.period_gap_extrapolated), real(b.period_gap_extrapolated_uncertainty)
    if x is None:
        extra = "no extrapolation (too few steps)"
    else:
        extra = f"period gap extrapolated {100 * x:+.2f}" + (f" ± {100 * dx:.2f} %" if dx is not None else " % (uncertainty n/a)")
    need = b.footstrikes_needed
    walk = f"; walk at least {need} footstrikes" if isinstance(need, int) and not isinstance(need, bool) else "; walk longer"
    return f"not converged after {num(n)} footstrikes: {extra} ({rate_text}){walk}"


def budget_unavailable_text(b: GaitBudget) -> str:
    """Why a walk has no gait budget, on one line: the convergence text of a walk that has not
    converged, else the budget's reason (a walk that bounces or falls off the orbit)."""
    if not b.converged:
        return convergence_text(b)
    return f"{convergence_text(b)}, but the budget is n/a: {given(b.reason) or 'no reason recorded'}"


def budget_of(metrics: Metrics) -> GaitBudget | None:
    """The physical walk's gait budget; None when there is no walk or no budget (under 4 footstrikes)."""
    walk = walk_section(metrics)
    return walk.gait_budget if walk is not None else None


def uncertainty_text(b: GaitBudget, walk) -> str:
    """The converged gap's ± and what it covers: the larger of the fit's and the round-off
    ensemble's spread where the run walked one (``mujoco.roundoff``), else the fit's alone."""
    fit = real(b.period_gap_measured_uncertainty)
    ens = getattr(walk, "roundoff", ABSENT) if walk is not None else ABSENT
    unc = real(ens.uncertainty) if isinstance(ens, RoundoffEnsemble) else None
    if isinstance(ens, RoundoffEnsemble) and unc is not None:
        other = (f"the fit's ± {100 * (fit or 0):.2f}" if ens.uncertainty_source != "fit" else
                 f"the spread of {ens.walks} round-off walks {100 * (real(ens.spread) or 0):.2f}")
        return f"{100 * unc:.2f}, the {ens.uncertainty_source}'s ({other})"
    return f"{100 * (fit or 0):.2f}, the fit's only (no round-off ensemble: mujoco.roundoff_walks)"


def gait_level_verdict(metrics: Metrics) -> Verdict:
    """How far the engine's limit cycle is from the HZD orbit, and whether the budget explains it.
    A walk that has not converged is not called a limit cycle and gets no closure verdict."""
    engine = engine_label(metrics)
    label = f"{engine}'s limit cycle vs the HZD orbit"
    b = budget_of(metrics)
    if b is None:
        return Verdict("na", label, f"no converged walk to measure (the {engine} walk fell, was too short, or did not run)")
    if not budget_available(b):
        walk_label = f"{engine}'s walk vs the HZD orbit"
        if not b.converged:
            return Verdict("warn", walk_label, f"{convergence_text(b)}; no limit cycle to measure, so no budget and no closure "
                           "verdict. WARN, not FAIL: the walk is too short for its limit cycle, not wrong (--steps or mujoco.steps)")
        return Verdict("na", walk_label, f"budget n/a: {given(b.reason) or 'no reason recorded'} ({convergence_text(b)})")
    gap = real(b.period_gap_measured)
    speed = real(b.speed_gap_measured)
    if gap is None or speed is None:
        return Verdict("na", label, "the walk did not converge to a limit cycle")
    short = {k: v.replace("soft ", "") if engine == "DART" else v for k, v in BUDGET_SHORT.items()}  # DART's contact is rigid
    parts = ", ".join(f"{short[k]} {100 * v:+.2f}" for k, v in b.contributions.as_dict().items()
                      if k in BUDGET_SHORT and real(v) is not None)
    pace = f"{100 * abs(speed):.2f} % {'faster' if speed > 0 else 'slower'}"
    conv = convergence_text(b) if b.converged is not ABSENT else f"converged after {num(given(b.steps_to_converge))} steps"
    walk = walk_section(metrics)
    text = (f"{engine}'s limit cycle is {pace} (period {100 * gap:+.2f} % ± {uncertainty_text(b, walk)}), {conv}; "
            f"budget of the period gap [points]: {parts}")
    closure = real(b.closure)
    measured_by = ("the shares are the budget model's bookkeeping, not causes; the ablation verdict says which of them the "
                   "counterfactual walks confirm" if walk is not None and isinstance(walk.ablation, Ablation) else
                   "the shares are the budget model's bookkeeping, not causes: --ablation walks without each ingredient to "
                   "measure what it contributes")
    if closure is not None and abs(closure) <= BUDGET_CLOSURE_TOL:
        return Verdict("ok", label, f"{text}; the model closes to {100 * abs(closure):.2f} points; {measured_by}")
    if closure is None:
        return Verdict("na", label, f"{text}; the budget's closure is n/a; {measured_by}")
    return Verdict("warn", label, f"{text}; the budget leaves {100 * closure:+.2f} "
                   f"points unexplained (more than {100 * BUDGET_CLOSURE_TOL:.1f}). WARN, not FAIL: the gap itself is "
                   f"measured; it is its explanation that is incomplete; {measured_by}")


def impact_verdict(metrics: Metrics) -> Verdict:
    """Whether the engine's footstrikes reproduce the ideal impact map: the worst post-impact
    velocity error against the run's impact tolerance (IMPACT_TOLERANCE in a folder without one)."""
    engine = engine_label(metrics)
    label = f"{engine} vs ideal impact"
    mj = walk_section(metrics)
    if mj is None:
        return Verdict("na", label, f"no {engine} walk to compare")
    impacts = mj.impacts
    summ = mj.summary
    worst, med = summ.worst_velocity_error, summ.median_velocity_error
    if not impacts or worst is None:
        return Verdict("na", label, "no completed footstrike to compare")
    tol = real(mj.impact_tolerance) or IMPACT_TOLERANCE
    within = mj.impacts_within_tolerance
    text = f"post-impact velocity error worst {pct(worst)}, median {pct(med)} over {len(impacts)} footstrike(s)"
    two = summ.median_velocity_error_two_contact
    if two is not None:
        text += f" (two-contact reference: median {pct(two)})"
    if within:
        return Verdict("ok", label, f"within tolerance: {text} ≤ {pct(tol)}")
    return Verdict("bad", label, f"outside tolerance: {text} > {pct(tol)}")


def sinking_verdict(metrics: Metrics) -> Verdict:
    """The seed's sinking, on the analytic walk: each new stance foot lower than the old one."""
    drops = metrics.analytic.stance_foot_drop_per_step_m
    drop = mean(drops)
    label = "Sinking per step (analytic)"
    text = f"analytic stance foot {mm(drop, 4)} lower per step (mean; tolerance {mm(SINK_TOL_M)})"
    if drop is None:
        return Verdict("na", label, text)
    if drop > SINK_TOL_M:
        return Verdict("bad", label, f"sinks: {text}")
    return Verdict("ok", label, f"no sinking: {text}")


def mujoco_sinking_verdict(metrics: Metrics) -> Verdict | None:
    """MuJoCo's own sinking: a stance foot that sinks ends each stance deeper than the last.

    The penetration at the end of each stance (just before the next footstrike) is the measure:
    its growth per step against MUJOCO_SINK_TOL_M. The hip's drift per step is reported beside
    it, and named for what it is when the two disagree: a gait that is still converging, or
    falling, moves the hip without any sinking."""
    mj = walk_section(metrics)
    if mj is None:
        return None
    label = f"{engine_label(metrics)} stance-foot sinking"
    summ = mj.summary
    growth, end = real(summ.end_penetration_growth_per_step_m), real(summ.end_penetration_m)
    drift = real(summ.hip_drift_per_step_m)
    if growth is None:
        return Verdict("na", label, "fewer than two stances ended by a footstrike")
    text = (f"end-of-stance penetration {mm(end)} (median), growing {mm(growth)} per step (tolerance {mm(MUJOCO_SINK_TOL_M)}); "
            f"hip drift {mm(drift)} per step; mid-stance penetration {mm(real(summ.steady_penetration_m))}")
    if growth > MUJOCO_SINK_TOL_M:
        return Verdict("bad", label, f"sinks: {text}")
    if drift is not None and abs(drift) > MUJOCO_SINK_TOL_M:
        why = "the walk falls" if mj.fell else "the gait is still converging"
        return Verdict("warn", label, f"{text}. WARN, not FAIL: no sinking (the foot's penetration does not grow), but the hip height "
                                      f"changes {mm(drift)} per step: {why}")
    return Verdict("ok", label, f"no sinking: {text}")


def clearance_verdict(metrics: Metrics) -> Verdict:
    """The swing foot against the ground along the zero-dynamics orbit (dense grid)."""
    zd = metrics.zero_dynamics
    before = real(zd.max_swing_penetration_before_midstance_m)
    after = real(zd.min_swing_height_after_midstance_m)
    if before is None and after is None:
        return Verdict("na", "Swing-foot clearance", "not evaluated (no zero-dynamics fixed point)")
    if after is not None and after < -GROUND_TOL_M:
        return Verdict("bad", "Swing-foot clearance", f"the swing foot goes {mm(-after)} below the ground after mid-stance, where it swings forward to the next footstrike")
    if before is not None and before > GROUND_TOL_M:
        return Verdict("warn", "Swing-foot clearance", f"the straight swing leg passes {mm(before)} below the ground before mid-stance (a scuff the "
                       "three-link model cannot avoid unless the legs are aligned at mid-stance); WARN, not FAIL: neither the analytic "
                       "guard nor the MuJoCo twin (swing foot without contact until mid-stance) sees it")
    return Verdict("ok", "Swing-foot clearance", f"above the ground all along the step, to {mm(GROUND_TOL_M, 4)}")


def physical_verdict(metrics: Metrics) -> Verdict:
    """Whether the zero-dynamics orbit is physical (``zero_dynamics.physical``), quoting the
    reasons the run stored when it is not; n/a for a gait that is not impact invariant."""
    if not invariant(metrics):
        return Verdict("na", "Physical gait", "not a verdict: the gait is not impact invariant, so its zero-dynamics orbit is not the walk")
    phys = given(metrics.zero_dynamics.physical)
    if phys is None:
        return Verdict("na", "Physical gait", "not evaluated (no zero-dynamics fixed point)")
    if phys:
        return Verdict("ok", "Physical gait", "yes: normal force positive and inside the friction cone, impulse pushing and inside the cone, trailing foot lifts off, foot on the ground at s = 1")
    reasons = given(metrics.zero_dynamics.physical_reasons)  # written with the verdict (run.metrics.zero_dynamics_metrics)
    if not reasons:
        return Verdict("bad", "Physical gait", "no: see the zero-dynamics table")
    return Verdict("bad", "Physical gait", "no: " + "; ".join(str(r) for r in reasons))


def check_verdicts(metrics: Metrics) -> list[Verdict]:
    """One "Check failed" verdict per failed check of metrics.json, else one "Checks" verdict
    (all passed, or none recorded)."""
    checks = metrics.checks
    failed = [c for c in checks if not c.passed]
    if not checks:
        return [Verdict("na", "Checks", "none recorded")]
    if not failed:
        return [Verdict("ok", "Checks", f"all {len(checks)} passed")]
    out = []
    for c in failed:
        detail = given(c.detail)
        out.append(Verdict("bad", "Check failed", c.name + (f" ({detail})" if detail else "")))
    return out


def roundoff_verdict(metrics: Metrics) -> Verdict | None:
    """The round-off ensemble (``mujoco.roundoff``): how far round-off alone moves the converged
    gap, against the fit's uncertainty; None when the run walked none."""
    walk = walk_section(metrics)
    ens = getattr(walk, "roundoff", ABSENT) if walk is not None else ABSENT
    label = "Round-off ensemble"
    if isinstance(ens, Skipped):
        return Verdict("na", label, ens.skipped)
    if not isinstance(ens, RoundoffEnsemble):
        return None
    gaps = [g for g in ens.gaps if g is not None and math.isfinite(g)]
    unc, spread, fit = real(ens.uncertainty), real(ens.spread), real(ens.fit_uncertainty)
    if len(gaps) < 2 or unc is None or spread is None:
        return Verdict("warn", label, f"{len(gaps)} of {ens.walks} walks finished: no spread to measure")
    text = (f"{ens.walks} walks from starts perturbed at {ens.level:g}: converged gaps {100 * min(gaps):+.3f} to "
            f"{100 * max(gaps):+.3f} %, spread {100 * spread:.3f} points against the fit's ± "
            f"{'n/a' if fit is None else f'{100 * fit:.3f}'}; the gap's uncertainty is the larger, {100 * unc:.3f} "
            f"(the {ens.uncertainty_source}'s)")
    return Verdict("ok", label, text)


def ablation_verdict(metrics: Metrics) -> Verdict | None:
    """What each ingredient does to the gap, by experiment (--ablation), and how many of the
    budget's shares those walks confirm; None when the ladder did not run."""
    walk = walk_section(metrics)
    a = walk.ablation if walk is not None else None
    if walk is None or not isinstance(a, Ablation):
        return None
    label = "What each ingredient does, by experiment"
    names = {"rigid_impact": "soft footstrike (tau -> 0)", "small_foot": "rolling foot", "law_through_footstrike": "law's reaction to the impact",
             "fine_timestep": "timestep", "control_every_step": "control sampling"}
    effects = ", ".join(f"{text} {100 * v:+.2f}" for n, text in names.items() if (v := real(getattr(a, n).effect)) is not None)
    ties = given(walk.ablation_ties, ())
    confirmed = [t.share for t in ties if t.agrees]
    ties_text = (f"; of the budget's shares, {len(confirmed)} of {len(ties)} match their ablation"
                 + (f" ({', '.join(confirmed)})" if confirmed else "") + ", the rest are by definition") if ties else ""
    limit, d_limit = real(a.rigid_limit), real(a.rigid_limit_uncertainty)
    text = (f"effects on the period gap [points]: {effects}; interaction {100 * (real(a.interaction) or math.nan):+.2f}; "
            f"rigid limit (all ablated) {100 * (limit if limit is not None else math.nan):+.3f} ± {100 * (d_limit or math.nan):.3f} %{ties_text}")
    if not a.all_converged:
        return Verdict("warn", label, f"{text}. WARN, not FAIL: some walks of the ladder did not converge (--steps)")
    return Verdict("ok", label, text)


def verdicts(metrics: Metrics) -> list[Verdict]:
    """Every verdict on a run, in the report's order (the headline first, the checks last)."""
    return [
        gait_level_verdict(metrics),
        *([v] if (v := ablation_verdict(metrics)) is not None else []),
        *([v] if (v := roundoff_verdict(metrics)) is not None else []),
        impact_verdict(metrics),
        analytic_walk_verdict(metrics),
        mujoco_walk_verdict(metrics),
        invariance_verdict(metrics),
        zero_dynamics_verdict(metrics),
        poincare_verdict(metrics),
        sinking_verdict(metrics),
        *([v] if (v := mujoco_sinking_verdict(metrics)) is not None else []),
        physical_verdict(metrics),
        clearance_verdict(metrics),
        *check_verdicts(metrics),
    ]


