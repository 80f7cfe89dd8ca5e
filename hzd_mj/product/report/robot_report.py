"""The report of a described robot's run folder (metrics.json a ``records.robot_metrics.RobotMetrics``):
the verdicts first, then what was run, the gait, the zero dynamics and the closed loop, the
MuJoCo walk's footstrikes against the rigid impact map, the figures and the video, in the same
document (``document.Doc``) and files (report.html, report.md) as the three-link biped's."""

from __future__ import annotations

import math
from pathlib import Path

from ...engine import registry
from ...records.base import ABSENT
from ...records.metrics import Check, RoundoffEnsemble, Skipped
from ...records.robot_metrics import RobotMetrics, RobotVideo, RobotWalkSection
from ...tolerances import IMPACT_TOLERANCE
from ..figures.ablation import ABLATION_LABELS
from .ablation import write_ablation
from .document import Doc, Verdict, num, pct, vec

__all__ = ["FIGURE_CAPTIONS", "finite_or_none", "section_stances", "stance_verdict", "budget_verdict", "build", "engine_of_run", "gap_text", "section_budget", "section_ablation", "verdicts"]

FIGURE_CAPTIONS = {
    "robot_phase_portrait.png": "The phase variable's (theta, dtheta/dt): the zero dynamics' periodic orbit (black), the analytic "
                                "closed loop's steps (green) and MuJoCo's (red, darker later).",
    "robot_joints.png": "Every coordinate against the phase s: the orbit's Phi(theta) (black) and MuJoCo's steps (red), each in its "
                        "stance side's coordinates.",
    "robot_torques.png": "Every motor role's torque against s: the orbit's (black), the analytic closed loop's (green) and MuJoCo's (red).",
    "robot_budget.png": "Left: the zero dynamics' energy E at each footstrike's four states against the orbit's and the gains' "
                        "fixed point. Right: the period gap each per-step gain predicts on its own, against the predicted and the "
                        "measured gap (the gait budget's section).",
    "robot_footstrikes.png": "Left: each footstrike's velocity error against the rigid impact map (kinetic-energy metric), with the "
                             "tolerance. Right: each step's period against the orbit's, with the converged period and its uncertainty.",
}


def engine_of_run(m: RobotMetrics) -> tuple[str, str]:
    """The walking engine's name and label ("mujoco", "MuJoCo")."""
    name = "mujoco" if m.engine is ABSENT else m.engine.name
    return name, registry.get(name).label if name in registry.names() else name


def _unc(u: float | None) -> str:
    """An uncertainty as a percentage, or why there is none."""
    return f"{100 * u:.2g}" if u is not None else "n/a (too few steps for the fit)"


def _status(checks: tuple[Check, ...], *names: str) -> tuple[str, str]:
    found = [c for c in checks if c.name in names]
    if not found:
        return "na", "not run"
    bad = [c for c in found if not c.passed]
    if bad:
        return "bad", "; ".join(f"{c.name}: {c.detail}" if isinstance(c.detail, str) else c.name for c in bad)
    return "ok", ""


def verdicts(m: RobotMetrics) -> list[Verdict]:
    """The verdict list, each backed by the run's checks."""
    zd = m.zero_dynamics
    out = []
    st, why = _status(m.checks, "gait impact invariant", "periodic orbit stable")
    out.append(Verdict(st, "Zero dynamics", why or f"impact invariant, periodic orbit stable: delta^2 = {zd.delta_zero_squared:.4g}, "
                       f"period {num(zd.period_s, 's')}, speed {num(zd.speed_mps, 'm/s')}"))
    st, why = _status(m.checks, "orbit torques within limits", "orbit stance foot pushes on the ground", "orbit inside the friction cone")
    orbit = m.orbit
    out.append(Verdict(st, "Physical gait", why or (f"peak torques {vec(orbit.max_abs_torque_Nm, 'N m', 3)}, least normal force "
                                                    f"{num(orbit.min_normal_force_N, 'N', 3)}, max |Fx|/Fy {num(orbit.max_friction_ratio, '', 3)}"
                                                    if orbit is not None else "")))
    st, why = _status(m.checks, "analytic walk completed", "closed loop returns to the orbit")
    a = m.analytic
    out.append(Verdict(st, "Analytic closed loop", why or (f"{a.steps_completed} steps, one step from the fixed point returns within "
                                                           f"{a.one_step_return_error:.2g}" if not isinstance(a, Skipped) else "")))
    st, why = _status(m.checks, "full-order Poincaré map's dominant eigenvalue is delta^2", "full-order map stable")
    dom = "" if isinstance(a, Skipped) else ", ".join(f"{p.dominant:.6g} at epsilon {p.epsilon:g} s" for p in a.poincare)
    out.append(Verdict(st, "Full-order Poincaré map", why or f"dominant eigenvalue {dom} (delta^2 = {zd.delta_zero_squared:.6g})"))
    w = m.walk
    name, label = engine_of_run(m)
    if isinstance(w, RobotWalkSection):
        st, why = _status(m.checks, f"{name} model matches the analytic model")
        out.append(Verdict(st, f"{label} model", why or f"mass matrix within {w.model_check.mass_matrix:.2g}, bias forces within "
                           f"{w.model_check.bias:.2g} of the analytic model's"))
        st, why = _status(m.checks, f"{name} walk completed")
        out.append(Verdict(st, f"{label} walk", why or f"{w.footstrikes_completed} footstrikes, {w.simulated_s:.2f} s walked"))
        st, why = _status(m.checks, "footstrikes match the impact map")
        out.append(Verdict(st, "Impact map", why or f"every footstrike within {pct(IMPACT_TOLERANCE)}: median {pct(w.median_velocity_error)}, "
                           f"worst {pct(w.worst_velocity_error)}"))
        c = w.converged_period
        ens = w.roundoff if isinstance(w.roundoff, RoundoffEnsemble) else None
        if c.gap is not None:
            unc, which = c.gap_uncertainty, "the fit's uncertainty"
            if ens is not None and ens.uncertainty is not None:
                unc, which = ens.uncertainty, f"the {ens.uncertainty_source}'s, of {ens.walks} walks; the fit's ± {_unc(c.gap_uncertainty)}"
            out.append(Verdict("ok" if c.converged else "warn", "Converged gap",
                               f"{label}'s converged period is the orbit's {100 * c.gap:+.3f} ± {_unc(unc)} % "
                               f"({which}; {'converged' if c.converged else 'not converged within the walk'})"))
        if isinstance(w.roundoff, Skipped):
            out.append(Verdict("na", "Round-off ensemble", w.roundoff.skipped))
        elif ens is not None:
            gaps = [g for g in ens.gaps if g is not None and math.isfinite(g)]
            out.append(Verdict("ok" if len(gaps) >= 2 else "warn", "Round-off ensemble",
                               f"{ens.walks} walks from starts perturbed at {ens.level:g}: converged gaps "
                               + (f"{100 * min(gaps):+.3f} to {100 * max(gaps):+.3f} %, spread {100 * (ens.spread or 0):.3f} points"
                                  if len(gaps) >= 2 else f"{len(gaps)} finished, no spread")))
        st, why = _status(m.checks, f"{name} walk torques within limits")
        if st != "na":
            out.append(Verdict(st, f"{label} torques", why or f"peak {vec(w.max_abs_torque_Nm, 'N m', 3)} outside the footstrikes' "
                               "transients, within the description's limits"))
            limits = [t for t in m.robot.torque_limits_Nm]
            over = [f"{j} {t:.0f} N m" for j, t, lim in zip(m.robot.actuated, w.max_abs_torque_transient_Nm, limits)
                    if lim is not None and t > lim]
            if over:
                out.append(Verdict("warn", "Torques inside footstrikes",
                                   f"inside the transients of {w.transient_over_limit} of {w.footstrikes_completed} footstrikes the law asks "
                                   f"for more than the limits (at most {', '.join(over)}): its first tick there sees a velocity the soft "
                                   "impact has only partly changed; a real motor would saturate (docs/robots.md)"))
        if w.stances is not ABSENT and w.stances:
            out.append(stance_verdict(label, w.stances))
        if w.budget is not ABSENT:
            out.append(budget_verdict(w.budget))
    elif isinstance(w, Skipped):
        out.append(Verdict("na", f"{label} walk", w.skipped))
    else:
        out.append(Verdict("na", f"{label} walk", "not run (--no-mujoco)"))
    if isinstance(w, RobotWalkSection) and w.ablation is not ABSENT:
        ab = w.ablation
        effects = [(k, getattr(ab, k)) for k in ABLATION_LABELS]
        ranked = sorted((e for e in effects if _finite(e[1].effect)), key=lambda e: -abs(e[1].effect))
        single = ", ".join(f"{gap_text(e.effect, finite_or_none(e.effect_uncertainty), points=True)} points "
                           f"({' '.join(ABLATION_LABELS[k].split())})" for k, e in ranked)
        together = gap_text(finite_or_none(ab.ideal.effect), finite_or_none(ab.ideal.effect_uncertainty), points=True)
        interaction = f" (their interaction {100 * (ab.interaction or 0.0):+.3f})" if _finite(ab.interaction) else ""
        limit = gap_text(finite_or_none(ab.rigid_limit), finite_or_none(ab.rigid_limit_uncertainty))
        out.append(Verdict("ok" if ab.all_converged else "warn", "By experiment",
                           f"each ingredient's effect (the base walk's gap minus the gap of the walk without it): {single}; "
                           f"all together {together} points{interaction}; the rigid limit (every ingredient gone) {limit}"
                           + ("" if ab.all_converged else " (some walks did not converge: see the ladder's section)")))
    st, why = _status(m.checks, "video rendered")
    if st != "na":
        out.append(Verdict(st, "Video", why or "rendered"))
    failed = [c for c in m.checks if not c.passed]
    out.append(Verdict("bad" if failed else "ok", "Checks", f"{len(failed)} of {len(m.checks)} failed: " + ", ".join(c.name for c in failed)
                       if failed else f"all {len(m.checks)} passed"))
    return out


def stance_verdict(label: str, stances) -> Verdict:
    """The stances against the orbit: penetration, slip, force error, and whether the engine ever
    let go of the stance foot (a warning: the rigid model's stance foot never leaves the floor)."""
    import numpy as np

    pen = [x.steady_penetration_m for x in stances if x.steady_penetration_m is not None]
    slip = max(abs(x.slip_m) for x in stances)
    force = [x.normal_force_rms_error for x in stances if x.normal_force_rms_error is not None]
    drops = sum(x.contact_drops for x in stances)
    text = (f"{len(stances)} stances: mid-stance penetration {1e6 * float(np.median(pen)):.3g} µm (median), slip at most "
            f"{1e6 * slip:.3g} µm, normal force against the orbit's {pct(float(np.median(force)))} of M g RMS (median)"
            if pen and force else f"{len(stances)} stances")
    if drops:
        return Verdict("warn", "Stances", text + f"; {label} let go of the stance foot at {drops} control ticks "
                       f"(in {sum(x.contact_drops > 0 for x in stances)} of the {len(stances)} stances; the force is 0 there, "
                       "which dominates the RMS): the rigid model's stance foot never leaves the floor")
    return Verdict("ok", "Stances", text)


BUDGET_LABELS = {"map": "the impact of its own pre-impact state", "carry": "the analytic loop through the transient",
                 "footstrike": "the soft footstrike", "stance": "the stance"}


def budget_verdict(b) -> Verdict:
    """The gait budget: the gap its energy predicts against the measured one, the closure in
    units of their combined uncertainty (``engine.experiments.robot_budget``)."""
    if not b.available:
        return Verdict("na", "Gait budget", b.reason or "not available")
    sigmas = b.closure_sigmas
    text = (f"measured {gap_text(b.period_gap_measured, b.period_gap_measured_uncertainty)}, predicted from the walk's energy and "
            f"head start {gap_text(b.period_gap_predicted, b.period_gap_predicted_uncertainty)}: closure "
            f"{100 * b.closure:+.3f} points ({sigmas:.1f} σ)")
    if sigmas <= 2.0:
        return Verdict("ok", "Gait budget", text + ", within 2 σ")
    return Verdict("warn", "Gait budget", text + ": beyond 2 σ, so part of the gap is timing the energy and the head start do not "
                   "account for (docs/robots.md)")


def section_budget(doc: Doc, b) -> None:
    """The gait budget's table (``engine.experiments.robot_budget``)."""
    doc.h(2, "Gait budget", "budget")
    if not b.available:
        doc.p(f"No budget: {b.reason}.")
        return
    g, u, alone = b.gains, b.gain_uncertainties, b.alone
    rows = [[f"{k}: {BUDGET_LABELS[k]}", f"{getattr(g, k):+.4f} ± {getattr(u, k):.4f}", f"{100 * getattr(alone, k):+.3f}"]
            for k in ("map", "carry", "footstrike", "stance")]
    rows.append(["interaction of the four (the model is not linear)", "", f"{100 * b.interaction:+.3f}"])
    rows.append([f"the transient's head start ({1e3 * b.head_start_s:+.3f} ms; negative: behind the ideal)", "",
                 f"{100 * b.head_start_gap:+.3f}"])
    rows.append(["predicted", "", gap_text(b.period_gap_predicted, b.period_gap_predicted_uncertainty, points=True)])
    rows.append(["measured (the converged period)", "", gap_text(b.period_gap_measured, b.period_gap_measured_uncertainty, points=True)])
    rows.append(["closure (measured - predicted)", "", f"{100 * b.closure:+.3f}"])
    doc.table(["per-step gain in E", "E [kg² m⁴/s²]", "period gap [points]"], rows,
              note=f"E = sigma²/2 + V_zero(theta), the zero dynamics' energy (zeta+ = {b.zeta_plus:.6g} on the orbit; the walk's fixed "
                   f"point {b.fixed_point_energy:.6g}), measured at each footstrike's pre-impact state, after the rigid impact of it, at "
                   f"the transient's end for the ideal and for the engine; the gains are means over the converged half ({b.steps_used} "
                   "footstrikes) with their standard errors. Each gain's period gap is what it predicts on its own through delta² and "
                   "the flow time: an energy-equivalent, not a cause (the ablation ladder walks without each ingredient). The chain "
                   "closes on E by construction; the closure is the timing that neither E nor the head start accounts for "
                   "(engine/experiments/robot_budget.py).")


def section_stances(doc: Doc, label: str, stances) -> None:
    """The stances' table (``engine.experiments.robot_stances``)."""
    doc.table(["stance", "side", "mid-stance penetration [µm]", "max [µm]", "end [µm]", "normal force error (RMS / M g)",
               "tangential", "contact drops [ticks]", "slip [µm]"],
              [[str(x.step), str(x.stance_side), num(None if x.steady_penetration_m is None else 1e6 * x.steady_penetration_m, "", 3),
                f"{1e6 * x.max_penetration_m:.3g}", f"{1e6 * x.end_penetration_m:.3g}", pct(x.normal_force_rms_error),
                pct(x.tangential_force_rms_error), str(x.contact_drops), f"{1e6 * x.slip_m:.3g}"] for x in stances],
              note=f"Each stance from its footstrike's transient's end to the next footstrike, at every control tick: {label}'s "
                   "contact depth, its floor force against the orbit's ground reaction at the same phase s, the ticks at which "
                   "it had no contact on the stance foot, and the slip of the foot's material contact point "
                   "(engine/experiments/robot_stances.py).")


def section_ablation(doc: Doc, w: RobotWalkSection, run_dir: Path) -> None:
    """The ablation ladder: the three-link run's section (``report.ablation.write_ablation``), no budget to tie."""
    write_ablation(doc, w.ablation, run_dir / "robot_ablation.png")


def gap_text(v: float | None, u: float | None, points: bool = False) -> str:
    """A gap (a ratio) and its uncertainty as "+2.784 ± 0.0096 %" (``points``: without the %, in
    percentage points), "n/a" where there is none."""
    if v is None:
        return "n/a"
    return f"{100 * v:+.3f} ± {_unc(u)}" + ("" if points else " %")


def build(run_dir: Path, metrics: dict, gait_file: dict, folder_name: str) -> Doc:
    """The report of a described robot's run folder."""
    m = RobotMetrics.from_dict(metrics, f"{run_dir / 'metrics.json'}: ")
    r = m.robot
    doc = Doc(title=f"hzd_mj report: {m.name}")
    doc.h(1, f"hzd_mj run report: {m.name}")
    walked = "" if m.engine is ABSENT else f" · physical walk on {m.engine.version}"
    doc.p(f"Robot: {r.name} ({r.links} links) · gait form: {m.gait_form} · run folder: {folder_name} · hzd_mj {m.hzd_mj_version} · "
          f"MuJoCo {m.environment.mujoco or 'n/a'}{walked}")
    desc = gait_file.get("description")
    if isinstance(desc, str) and desc.strip():
        doc.p(desc.strip())
    doc.h(2, "Verdicts", "verdicts")
    doc.verdicts(verdicts(m))

    doc.h(2, "What was run")
    doc.kv([("robot", f"{r.name} (from {r.source}); {r.total_mass_kg:g} kg"),
            ("coordinates", ", ".join(r.coordinates) + f" (undriven: {r.undriven})"),
            ("actuated joints", ", ".join(f"{j} ({num(t, 'N m')} limit, armature {a:g} kg m²)" for j, t, a in
                                          zip(r.actuated, r.torque_limits_Nm, r.armature_kg_m2))),
            ("phase variable", " + ".join(f"{c:g} {k}" for k, c in r.phase.items())),
            ("controller", f"kp {vec(m.controller.kp)} 1/s², kd {vec(m.controller.kd)} 1/s"
             + (f" (epsilon {m.controller.epsilon:g} s)" if m.controller.epsilon is not None else "")),
            ("environment", f"Python {m.environment.python}, numpy {m.environment.numpy}, scipy {m.environment.scipy}, "
                            f"{m.environment.platform}")])

    doc.h(2, "Gait")
    g = m.gait
    rows = [[name, vec(list(row), "", 5)] for name, row in zip(g.outputs, g.alpha)]
    doc.table(["output", f"Bézier coefficients (degree {g.degree}) [rad]"], rows,
              note=f"theta+ = {g.theta_plus:.6g} rad, theta- = {g.theta_minus:.6g} rad; impact-invariance residual {g.impact_invariance_residual:.2g}")
    if m.optimization is not None:
        o = m.optimization
        doc.kv([("cost", f"{o.cost_per_m:.4g} N² m² s/m (int ||tau||² dt per metre)"),
                ("solver", f"{'converged' if o.success else 'NOT converged'} after {o.iterations} iterations, {o.wall_time_s:.1f} s ({o.message})"),
                ("target", ", ".join(f"{k} {v}" for k, v in o.target.items())),
                ("least slack by family (solver units)", ", ".join(f"{k} {v:.3g}" for k, v in o.constraints.items()))])

    doc.h(2, "Zero dynamics and the closed loop")
    zd = m.zero_dynamics
    rows2 = [("delta² (restricted Poincaré map's slope)", f"{zd.delta_zero_squared:.6g}"),
             ("zeta* = -V_zero(theta-) / (1 - delta²)", f"{num(zd.zeta_minus)} kg² m⁴/s² (V_zero(theta-) {zd.V_zero_minus:.6g}, K {zd.K:.6g})"),
             ("orbit", f"period {num(zd.period_s, 's')}, step {num(zd.step_length_m, 'm')}, speed {num(zd.speed_mps, 'm/s')}")]
    if m.orbit is not None:
        rows2.append(("orbit's peak torques", vec(m.orbit.max_abs_torque_Nm, "N m", 4)))
        rows2.append(("orbit's ground force", f"least normal {m.orbit.min_normal_force_N:.4g} N, max |Fx|/Fy {num(m.orbit.max_friction_ratio)}, "
                                              f"swing foot's least mid-step height {1e3 * m.orbit.min_mid_step_clearance_m:.3g} mm"))
    a = m.analytic
    if not isinstance(a, Skipped):
        rows2.append(("analytic closed loop", f"{a.steps_completed} of {a.steps_requested} steps; one step from the fixed point ends "
                                              f"{a.one_step_return_error:.2g} from it, the last {a.last_step_error:.2g}"))
    doc.kv(rows2)
    if not isinstance(a, Skipped):
        doc.table(["epsilon [s]", "dominant |eigenvalue|", "next three"],
                  [[f"{p.epsilon:g}", f"{p.dominant:.8g}", ", ".join(f"{v:.3g}" for v in p.eigenvalue_magnitudes[1:4])] for p in a.poincare],
                  note="The full-order Poincaré map linearized at the fixed point: its dominant eigenvalue approaches delta² as the gains grow.")

    w = m.walk
    name, label = engine_of_run(m)
    doc.h(2, f"{label} walk")
    if isinstance(w, RobotWalkSection):
        s = w.settings
        engine_rows = [] if m.engine is ABSENT else [
            ("engine", f"{m.engine.version}: " + ", ".join(f"{k} {v}" for k, v in m.engine.settings.items())
             + "; robot_run.xml (MuJoCo) keeps the walk's books and renders its video")]
        doc.kv(engine_rows + [("model", f"robot_run.xml: timestep {s.timestep:g} s ({s.preset} preset), {s.integrator}, {s.cone} cone, solref {vec(s.solref)}, "
                          f"solimp {vec(s.solimp)}, friction {s.friction:g}, foot radius {1e3 * s.foot_radius:g} mm; the law every {1e3 * s.control_dt:g} ms"),
                ("walk", f"{w.footstrikes_completed} of {w.footstrikes_requested} footstrikes"
                         + (f"; fell: {w.fall_reason}" if w.fell else "") + f"; {w.wall_time_s:.1f} s wall time"),
                ("footstrikes against the impact map", f"median {pct(w.median_velocity_error)}, worst {pct(w.worst_velocity_error)}; "
                                                       f"peak penetration {1e3 * (w.peak_penetration_m or 0):.3g} mm"),
                ("converged period", f"{num(w.converged_period.period_s, 's', 6)} ± {num(w.converged_period.uncertainty_s, 's', 2)}: the orbit's "
                                     + (f"{100 * w.converged_period.gap:+.3f} ± {_unc(w.converged_period.gap_uncertainty)} %"
                                        if w.converged_period.gap is not None else "n/a")),
                ("peak torques", f"{vec(w.max_abs_torque_Nm, 'N m', 4)} outside the footstrikes' transients; "
                                 f"{vec(w.max_abs_torque_transient_Nm, 'N m', 4)} at the {w.transient_ticks} control ticks inside them"),
                ("swing-foot grazes", f"{w.grazes} (deepest {1e3 * w.max_graze_depth_m:.3g} mm; the contact is off until past mid-step)")])
        doc.table(["footstrike", "t [s]", "velocity error", "approach [m/s]", "penetration [mm]", "old foot touching [steps]",
                   "first tick after [ms]", "peak torque in the transient [N m]"],
                  [[str(f.index), f"{f.t_pre:.4f}", pct(f.velocity_error), f"{f.approach_speed:.3g}", f"{1e3 * f.peak_penetration_m:.3g}",
                    str(f.old_foot_contact_steps), num(None if f.first_tick_after_s is None else 1e3 * f.first_tick_after_s, "", 3),
                    f"{max(f.transient_max_abs_torque_Nm):.0f}" if f.transient_max_abs_torque_Nm else "n/a"] for f in w.footstrikes],
                  note="The first control tick inside a footstrike's transient sees a velocity the soft impact has only partly changed: "
                       "the sooner after the contact, the larger the law's answer.")
        if w.stances is not ABSENT and w.stances:
            section_stances(doc, label, w.stances)
    else:
        doc.p(w.skipped if isinstance(w, Skipped) else "Not run (--no-mujoco).")

    if isinstance(w, RobotWalkSection) and w.budget is not ABSENT:
        section_budget(doc, w.budget)
    if isinstance(w, RobotWalkSection) and w.ablation is not ABSENT:
        section_ablation(doc, w, run_dir)
    doc.h(2, "Figures")
    for name, caption in FIGURE_CAPTIONS.items():
        if (run_dir / name).is_file():
            doc.figure(run_dir / name, name, caption)
    doc.h(2, "Video")
    if (run_dir / "mujoco.mp4").is_file():
        doc.video("mujoco.mp4", f"{label}'s {r.name} walking, from the tracking camera (drawn by MuJoCo), the floor's force on "
                  "each foot as an orange bar.")
    if (run_dir / "impact_slowmo.mp4").is_file() and isinstance(m.video, RobotVideo) and m.video.slowmo is not ABSENT:
        sm = m.video.slowmo
        doc.video("impact_slowmo.mp4", f"Footstrike {sm.footstrike} slowed {sm.factor:g} times around its first contact and "
                  f"{sm.transient_factor:.0f} times over its contact transient, every physics step recorded.")
    else:
        v = m.video
        doc.p(v.skipped if isinstance(v, Skipped) else "No video (--no-video or --no-mujoco).")
    return doc


def _finite(v) -> bool:
    return isinstance(v, (int, float)) and math.isfinite(v)


def finite_or_none(v):
    """A record's number, or None where it is absent, null or not finite."""
    return v if _finite(v) else None
