"""Write the report of a run folder: report.html (one self-contained file) and report.md.

usage: python -m hzd_mj.report RUN_DIR

The report reads RUN_DIR/metrics.json (docs/metrics.md), gait.json, gait_resolved.json and
every PNG figure and MP4 video in the folder. It starts with the verdicts: does the biped
walk (analytically and in MuJoCo), is the zero-dynamics orbit stable, is the full-order
Poincaré map stable, does MuJoCo reproduce the ideal impact map within tolerance, does the
stance foot sink, is the gait physical, and which checks failed. Then it shows what was run,
the gait, the tables, the figures (embedded as base64 PNG in report.html) and the videos
(relative links). report.md has the same content for a terminal or a repository.

Exit codes: 0 written; 2 bad input (a one-line message names the path).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Any, Callable

from ...errors import SpecError
from .document import Doc, get, maxabs, mean, mm, msec, num, pct, real, render_html, render_md, vec, write_text_atomic
from .ablation import ABLATION_FIGURE, section_ablation
from .captions import FIGURE_CAPTIONS, FIGURE_TITLES, VIDEO_CAPTIONS
from .reader import RunFolder, engine_label, engine_of, load_run, walk_section_raw
from .verdicts import budget_available, convergence_text, verdicts

__all__ = [
    "BUDGET_FIGURE", "FIGURE_SECTIONS", "ZD_SPEC", "build", "main", "section_figures", "section_gait", "section_tables", "section_videos",
    "section_what_was_run", "write_report",
]

# ---------------------------------------------------------------------------------------------
# Sections


def _rows(d: dict, spec: list[tuple[str, str, Callable[[Any], str]]]) -> list[tuple[str, str]]:
    """(label, formatted value) for each key of ``spec`` present in ``d``."""
    return [(label, fmt(d[key])) for key, label, fmt in spec if isinstance(d, dict) and key in d]


def _u(unit: str, sig: int = 4) -> Callable[[Any], str]:
    return lambda v: vec(v, unit, sig) if isinstance(v, list) else num(v, unit, sig)


def _text(v: Any) -> str:
    return "n/a" if v is None else num(v) if isinstance(v, (bool, int, float)) else str(v)


def _torques(v: Any) -> str:
    return f"stance {num(get(v, 'stance'), 'N m')}, swing {num(get(v, 'swing'), 'N m')}" if isinstance(v, dict) else _text(v)


def _gains(v: Any, unit: str) -> str:
    if isinstance(v, list) and len(v) == 2:
        return f"q2: {num(v[0], unit)}, q3: {num(v[1], unit)}"
    return num(v, unit)


def section_what_was_run(doc: Doc, run: RunFolder) -> None:
    """"What was run": the model, the controller, the analytic simulation, the optimization (if
    any), the MuJoCo settings and the versions.

    Args:
      doc: the report, appended to.
      run: the run folder.
    """
    m = run.metrics
    doc.h(2, "What was run", "what-was-run")
    model = m.get("model") or {}
    doc.h(3, "Model")
    doc.kv(_rows(model, [
        ("r", "leg length r", _u("m")), ("l", "hip to torso mass l", _u("m")), ("m", "leg mass m (at mid-leg)", _u("kg")),
        ("Mh", "hip mass Mh", _u("kg")), ("Mt", "torso mass Mt", _u("kg")), ("g", "gravity g", _u("m/s²")),
    ]) or [("model", "n/a")])
    ctl = m.get("controller") or {}
    doc.h(3, "Controller (feedback-linearizing PD on the outputs)")
    doc.kv([("kp", _gains(ctl.get("kp"), "1/s²")), ("kd", _gains(ctl.get("kd"), "1/s"))])

    doc.h(3, "Simulation (analytic)")
    sim = get(run.resolved, "simulation", default={})
    start = m.get("start") or {}
    rows = [
        ("steps requested", num(run.steps_requested)),
        ("guard", _text(sim.get("guard") or get(m, "analytic", "guard"))),
        ("start", f"{start.get('from', 'n/a')}, dq1⁻ = {num(start.get('dq1_minus'), 'rad/s')}"),
        ("contact violation", _text(sim.get("contact_violation"))),
        ("friction mu for the checks", num(sim.get("mu", get(m, "zero_dynamics", "friction_mu")))),
        ("max step time", num(sim.get("max_step_time"), "s")),
        ("sample dt", num(sim.get("sample_dt"), "s")),
    ]
    doc.kv(rows, None if sim else "gait_resolved.json is missing or unreadable: only the settings in metrics.json are shown.")

    opt = m.get("optimization")
    if isinstance(opt, dict):
        doc.h(3, "Gait optimization")
        doc.kv(_rows(opt, [
            ("cost_u2", "J = ∫‖u‖² dt at the optimum", _u("N² m² s")),
            ("start_cost_u2", "J at the start", _u("N² m² s")),
            ("start_violation", "constraint violation at the start", _u("")),
            ("iterations", "SLSQP iterations", _text), ("evaluations", "evaluations", _text),
            ("max_constraint_violation", "constraint violation at the optimum", _u("")),
            ("dtheta_minus", "pre-impact dtheta of the optimum", _u("rad/s")),
            ("message", "message", _text),
        ]))

    label = engine_label(m)
    doc.h(3, label)
    mj = walk_section_raw(m)
    if mj is None:
        doc.p("Not run (--no-mujoco).")
    elif isinstance(mj, dict) and "skipped" in mj:
        doc.p(f"Skipped: {mj['skipped']}.")
    elif isinstance(mj, dict) and engine_of(m) != "mujoco":
        eng = m.get("engine") or {}
        rows = [("engine", _text(eng.get("version")))]
        rows += [(k.replace("_", " "), _text(v)) for k, v in (eng.get("settings") or {}).items()]
        st = mj.get("settings") or {}
        rows.append(("controller period", num(st.get("control_dt"), "s")))
        rows.append(("the walk's bookkeeping", "the run's MuJoCo model at the engine's timestep, friction and foot radius "
                     "(biped3_run.xml): indices, foot switches, energies and the video's scene; the physics is the engine's"))
        rows += _consistency_and_cost(mj)
        doc.kv(rows)
    elif isinstance(mj, dict):
        st = mj.get("settings") or {}
        rows = [("preset", _text(mj.get("preset") or st.get("preset")))]
        rows += _rows(st, [
            ("timestep", "timestep", _u("s")), ("integrator", "integrator", _text),
            ("solref", "solref", _u("")), ("solimp", "solimp (d0, dwidth, width m, midpoint, power)", _u("")),
            ("cone", "friction cone", _text), ("impratio", "impratio", _u("")), ("friction", "foot friction", _u("")),
            ("foot_radius", "foot radius", lambda v: mm(v)), ("control_dt", "controller period", _u("s")),
            ("old_foot_frictionless", "old foot frictionless (diagnostic)", _text),
            ("old_foot_released", "old foot released at the footstrike (counterfactual)", _text),
        ])
        eff = mj.get("effective_contact") or {}
        if eff:
            rows.append(("effective contact (read back from MuJoCo)",
                         f"solref {vec(eff.get('solref'))}, solimp {vec(eff.get('solimp'))}, friction {num(eff.get('friction'))}, condim {num(eff.get('condim'))}"))
        rows += _consistency_and_cost(mj)
        w = mj.get("warnings")
        rows.append(("MuJoCo warnings", ", ".join(f"{k} x{v}" for k, v in w.items()) if isinstance(w, dict) and w else ("none" if not w else str(w))))
        doc.kv(rows)

    env = m.get("environment") or {}
    doc.h(3, "Versions")
    rows = [(k, _text(v)) for k, v in env.items()] if isinstance(env, dict) else []
    if "hzd_mj" not in env and m.get("hzd_mj_version"):
        rows.insert(0, ("hzd_mj", str(m["hzd_mj_version"])))
    doc.kv(rows or [("environment", "n/a")])


def _consistency_and_cost(mj: dict) -> list[tuple[str, str]]:
    """The walk section's model-consistency row (the foot Jacobian where the engine's check has
    one: MuJoCo's) and its footstrikes, simulated time and physics steps."""
    rows = []
    cons = mj.get("model_consistency") or {}
    if cons:
        jac = f", foot Jacobian {num(cons.get('foot_jacobian'), sig=3)}" if "foot_jacobian" in cons else ""
        rows.append(("model consistency (max relative error)",
                     f"mass matrix {num(cons.get('mass_matrix'), sig=3)}, bias {num(cons.get('bias'), sig=3)}{jac} over {num(cons.get('samples'))} states"))
    return rows + _rows(mj, [
        ("steps_requested", "footstrikes requested", _text),
        ("simulated_s", "simulated time", _u("s")), ("physics_steps", "physics steps", _text),
    ])


def section_gait(doc: Doc, run: RunFolder) -> None:
    """"The gait": its form, theta⁺ and theta⁻ [rad], degree, swing foot at s = 1, impact
    invariance and the Bézier coefficients [rad].

    Args:
      doc: the report, appended to.
      run: the run folder.
    """
    g = run.metrics.get("gait") or {}
    doc.h(2, "The gait", "gait")
    foot = g.get("swing_foot_at_s1_m")
    foot_text = "n/a"
    if isinstance(foot, list) and len(foot) == 2:
        y = real(foot[1])
        height = "n/a" if y is None else f"{mm(y, 4)} high" if y >= 0 else f"{mm(-y, 4)} below the ground"
        foot_text = f"{num(foot[0], 'm')} ahead, {height}"
    rows = [
        ("gait form", _text(run.metrics.get("gait_form"))),
        ("theta⁺ (q1 at s = 0)", num(g.get("theta_plus"), "rad")),
        ("theta⁻ (q1 at s = 1)", num(g.get("theta_minus"), "rad")),
        ("Bézier degree M", num(g.get("degree"))),
        ("swing foot at s = 1 (relative to the stance foot)", foot_text),
        ("impact invariant", f"{num(g.get('impact_invariant'))} (residual {num(g.get('impact_invariance_residual'), sig=3)})"),
        ("nominal dq1⁻ of the gait file", num(g.get("dq1_minus_nominal"), "rad/s")),
    ]
    doc.kv(rows)
    q2, q3 = g.get("q2") or [], g.get("q3") or []
    if q2 or q3:
        n = max(len(q2), len(q3))
        doc.table(["k", "q2 coefficient a_k [rad]", "q3 coefficient g_k [rad]"],
                  [[str(k), num(get(q2, k), sig=6), num(get(q3, k), sig=6)] for k in range(n)],
                  "Bézier coefficients of the virtual constraints q2 = h2(s), q3 = h3(s), s from 0 to 1.")


ZD_SPEC = [
    ("fixed_point_exists", "fixed point exists", _text), ("stable", "stable", _text),
    ("delta_zero", "delta_zero = sigma⁺/sigma⁻", _u("")), ("poincare_eigenvalue", "delta_zero² (restricted Poincaré map)", _u("")),
    ("V_zero_minus", "V_zero(theta⁻)", _u("kg² m⁴/s²")), ("K", "K = max V_zero", _u("kg² m⁴/s²")),
    ("dtheta_minus", "dtheta⁻ (before impact)", _u("rad/s")), ("dtheta_plus", "dtheta⁺ (after impact)", _u("rad/s")),
    ("period_s", "period", _u("s")), ("step_length_m", "step length", _u("m")), ("speed_mps", "speed", _u("m/s")),
    ("cost_u2_per_step", "∫‖u‖² dt per step", _u("N² m² s")), ("mechanical_cot", "mechanical cost of transport", _u("")),
    ("min_normal_force_N", "min normal force", _u("N")), ("max_friction_ratio", "max |Ft|/Fn", _u("")),
    ("friction_mu", "mu", _u("")), ("impact_impulse_Ns", "impact impulse (horizontal, vertical)", _u("N s")),
    ("impact_energy_loss_J", "kinetic energy lost at impact", _u("J")),
    ("trailing_foot_lift_velocity_mps", "trailing-foot lift velocity", _u("m/s")),
    ("peak_hip_torque_Nm", "peak hip torque", _torques),
    ("min_swing_height_after_midstance_m", "min swing height after mid-stance", lambda v: mm(v)),
    ("max_swing_penetration_before_midstance_m", "max swing penetration before mid-stance (scuff)", lambda v: mm(v)),
    ("physical", "physical", _text),
]


def section_tables(doc: Doc, run: RunFolder) -> None:
    """"Tables": the zero dynamics (ZD_SPEC), the analytic walk, and the MuJoCo walk's summary,
    footstrikes and stance phases.

    Args:
      doc: the report, appended to.
      run: the run folder.
    """
    m = run.metrics
    doc.h(2, "Tables", "tables")
    doc.h(3, "Zero dynamics")
    doc.kv(_rows(m.get("zero_dynamics") or {}, ZD_SPEC) or [("zero dynamics", "n/a")])

    doc.h(3, "Analytic walk (full-order closed loop)")
    an = m.get("analytic") or {}
    eig = an.get("poincare_eigenvalues") or []
    dist = an.get("perturbation_distances") or []
    drops = an.get("stance_foot_drop_per_step_m")
    viol = an.get("contact_violations") or []
    rows = [
        ("guard", _text(an.get("guard"))),
        ("steps completed", f"{num(an.get('steps_completed'))} of {num(run.steps_requested)}"),
        ("fell", _text(an.get("fell"))),
        ("fall reason", _text(an.get("fall_reason")) if an.get("fall_reason") else "none"),
        ("contact violations", f"{len(viol)}" + (f"; first: {viol[0]}" if viol else "")),
        ("Poincaré |eigenvalues|", ", ".join(num(x, sig=3) for x in eig) if eig else "n/a"),
        ("Poincaré fixed-point residual", num(an.get("poincare_fixed_point_residual"), sig=3)),
        ("perturbation distance, first → last", f"{num(get(dist, 0), sig=3)} → {num(get(dist, -1), sig=3)} over {len(dist)} samples" if dist else "n/a"),
        ("stance-foot drop per step, mean / max", f"{mm(mean(drops), 4)} / {mm(maxabs(drops), 4)}"),
        ("step duration, mean", num(mean(an.get("step_duration_s")), "s")),
        ("energy lost per impact, mean", num(mean(an.get("energy_loss_per_impact_J")), "J")),
        ("∫‖u‖² dt per step, mean", num(mean(an.get("cost_u2_per_step")), "N² m² s")),
        ("peak hip torque", _torques(an.get("peak_hip_torque_Nm"))),
        ("min normal force", num(an.get("min_normal_force_N"), "N")),
        ("max output error |y|", num(an.get("max_output_error_rad"), "rad", 3)),
        ("deepest mid-stance scuff", mm(maxabs(an.get("scuff_depth_per_step_m")))),
    ]
    doc.kv(rows)
    if len(viol) > 1:
        doc.table(["#", "contact violation"], [[str(i + 1), str(v)] for i, v in enumerate(viol[:20])],
                  f"{len(viol)} violations; the first 20 are listed." if len(viol) > 20 else None)

    label = engine_label(m)
    doc.h(3, f"{label} summary")
    mj = walk_section_raw(m)
    if run.mujoco is None:
        doc.p(f"No {label} walk: " + ("not run (--no-mujoco)." if mj is None else f"skipped ({get(mj, 'skipped', default='?')})."))
        return
    mj = run.mujoco
    s = mj.get("summary") or {}
    rows = [
        ("footstrikes completed", f"{num(mj.get('steps_completed'))} of {num(mj.get('steps_requested'))}"),
        ("fell", f"{num(mj.get('fell'))}" + (f" ({mj.get('fall_reason')})" if mj.get("fell") else "")),
        ("velocity error, median / worst", f"{pct(s.get('median_velocity_error'))} / {pct(s.get('worst_velocity_error'))} (tolerance {pct(mj.get('impact_tolerance'))})"),
        ("velocity error vs two-contact reference, median", pct(s.get("median_velocity_error_two_contact"))),
        (f"energy loss {label} / ideal, median", num(s.get("energy_loss_ratio"))),
        ("restitution, median", num(s.get("median_restitution"), sig=3)),
        ("impact duration, median", msec(s.get("median_impact_duration_s"))),
        ("max penetration (any foot)", mm(s.get("max_penetration_m"))),
        ("mid-stance penetration (median over s from 1/4 to 3/4, all stances)", mm(s.get("steady_penetration_m"))),
        ("hip drift per step", mm(s.get("hip_drift_per_step_m"))),
        (f"period, {label} / analytic", f"{num(s.get('period_s'), 's')} / {num(s.get('analytic_period_s'), 's')}"),
        (f"step length, {label} / analytic", f"{num(s.get('step_length_m'), 'm')} / {num(s.get('analytic_step_length_m'), 'm')}"),
        (f"speed, {label} / analytic", f"{num(s.get('speed_mps'), 'm/s')} / {num(s.get('analytic_speed_mps'), 'm/s')}"),
        ("rebounds", num(s.get("rebounds"))),
        ("grazes (mid-stance scuffs), max depth", f"{num(s.get('grazes'))}, {mm(s.get('max_graze_depth_m'))}"),
        (f"pre-impact state {label} (q rad, dq rad/s)", vec(s.get("pre_impact_state_mujoco"), sig=4)),
        ("pre-impact state analytic (q rad, dq rad/s)", vec(s.get("pre_impact_state_analytic"), sig=4)),
        ("pre-impact state error, largest of |Δq| [rad] and |Δdq/dt| [rad/s]", num(s.get("pre_impact_state_error"), sig=3)),
    ]
    doc.kv(rows)

    impacts = [i for i in (mj.get("impacts") or []) if isinstance(i, dict)]
    doc.h(3, f"{label} footstrikes")
    if impacts:
        doc.table(
            ["#", "leg", "velocity error", "vs two-contact", "energy loss ratio", "restitution", "impact duration", "peak penetration", "old foot lift-off after"],
            [[
                num(i.get("index")), _text(i.get("new_stance_leg")),
                pct(i.get("velocity_error")), pct(i.get("velocity_error_two_contact")),
                num(i.get("energy_loss_ratio")), num(i.get("restitution"), sig=3),
                msec(i.get("impact_duration_s")) + (" (capped)" if i.get("transient_capped") else ""),
                mm(i.get("peak_penetration_m")), msec(i.get("old_foot_liftoff_after_s")),
            ] for i in impacts],
            f"Velocity errors in the kinetic-energy metric after the contact transient; energy loss ratio = {label} / ideal; "
            "restitution = separating / approach normal speed of the new foot.",
        )
    else:
        doc.p("No footstrike completed.")

    stances = [x for x in (mj.get("stances") or []) if isinstance(x, dict)]
    if stances:
        doc.h(3, f"{label} stance phases")
        doc.table(
            ["step", "leg", "mid-stance penetration", "max penetration", "normal force RMS error", "tangential force RMS error", "slip"],
            [[num(x.get("step")), _text(x.get("stance_leg")), mm(x.get("steady_penetration_m")), mm(x.get("max_penetration_m")),
              pct(x.get("normal_force_rms_error")), pct(x.get("tangential_force_rms_error")), mm(x.get("slip_m"))] for x in stances],
            f"Force errors: RMS of ({label} - analytic) at the same phase s, relative to M g." + _first_stance_note(stances),
        )


def _first_stance_note(stances: list[dict]) -> str:
    """Why step 1's normal-force error stands out, when it does (more than twice the others' median)."""
    errs = {x.get("step"): real(x.get("normal_force_rms_error")) for x in stances}
    first, rest = errs.get(1), [v for k, v in errs.items() if k != 1 and v is not None]
    if first is None or not rest or first <= 2.0 * float(sorted(rest)[len(rest) // 2]):
        return ""
    return (f" Step 1's normal-force error ({pct(first)}, against a median of {pct(sorted(rest)[len(rest) // 2])} over the other steps) is "
            "its contact dropping out: it starts on the analytic fixed point exactly on the ground, with no footstrike penetration "
            "behind it, and MuJoCo's contact (which leaves out the rolling foot's centripetal acceleration) lets the loaded foot "
            "hover at the edge of contact, so the normal force is 0 N at some ticks (marked in ground_force_mujoco.png; "
            "docs/validation.md section 4).")


def section_budget(doc: Doc, run: RunFolder) -> None:
    """The gait-level budget and the ladder of control experiments."""
    b = get(run.mujoco, "gait_budget")
    if not isinstance(b, dict):
        return
    doc.h(2, "Gait-level budget", "budget")
    if not budget_available(b):
        _budget_unavailable(doc, run, b)
        _place_figure(doc, run, BUDGET_FIGURE)  # not drawn without a budget; a folder that has one shows it here
        _ladder_section(doc, run)
        return
    doc.p(f"{engine_label(run.metrics)}'s walk starts on the analytic fixed point and converges to its own limit cycle. Its converged "
          "period is compared with the HZD orbit's, and every per-step departure from the ideal is measured in the "
          "zero dynamics' energy E = sigma²/2 + V_zero(theta) and carried through the zero dynamics' fixed point "
          "(amplified by 1/(1 - delta_zero²)) to a share of the period gap (engine/experiments/budget.py, docs/metrics.md).")
    c = b.get("contributions") or {}
    g = b.get("per_step_zeta_gain") or {}
    gains = dict(g)
    if "stance_contact" in gains:  # its period share includes what the stance leaves the next impact map
        gains["stance_contact"] = gains["stance_contact"] + gains.pop("impact_map", 0.0)
    if "control_sampling" in gains:  # the hold's gain in the stance and through the footstrikes
        gains["control_sampling"] = gains["control_sampling"] + gains.pop("control_sampling_footstrike", 0.0)

    def signed(v) -> str:
        v = real(v)
        return "n/a" if v is None else f"{100 * v:+.2f} %"

    timing = budget_timing_parts(b)
    rows = []
    for k in BUDGET_ROWS:
        total, t_part = real(c.get(k)), timing.get(k)
        e_part = None if total is None or t_part is None else total - t_part
        label = BUDGET_ROWS[k]
        gain = real(gains.get(k))
        if (e_part is not None and total is not None and gain is not None and t_part is not None and gain * total > 0
                and abs(t_part) > abs(e_part)):
            # a gain of E shortens the period (a loss lengthens it): a share whose sign is the gain's is its timing's
            label += (f". Its sign is not its E gain's: the {'loss' if gain < 0 else 'gain'} of E alone would move the period by "
                      f"{signed(e_part)}, but at equal E its timing moves it by {signed(t_part)} "
                      f"({'shorter' if t_part < 0 else 'longer'}), and that wins")
        rows.append([label, signed(total), signed(e_part) if k in timing else "–", signed(t_part) if k in timing else "–",
                     num(gain, sig=3) if k in gains else "–"])
    rows.append(["predicted (the four effects together)", signed(b.get("period_gap_predicted")), "–", "–", num(sum(gains.values()) if gains else None, sig=3)])
    rows.append(["measured, converged", f"{signed(b.get('period_gap_measured'))} ± {pct(b.get('period_gap_measured_uncertainty'), 2)}", "–", "–", "–"])
    rows.append(["median over the walk's steps, transient included (for reference)", signed(b.get("transient_median_period_gap")), "–", "–", "–"])
    doc.table(["contribution", "period gap", "of it, through E (the fixed point)", "of it, timing at equal E", "E gain per step [kg² m⁴/s²]"], rows,
              f"Converged period {num(b.get('converged_period_s'), 's', 6)} ± {num(b.get('converged_period_uncertainty_s'), 's', 2)} "
              f"(analytic {num(get(run.metrics, 'zero_dynamics', 'period_s'), 's', 6)}), speed {num(b.get('converged_speed_mps'), 'm/s', 5)}, "
              f"{_converged_caption(b)}. "
              f"Footstrike head start {num(1e3 * (real(b.get('theta_offset_rad')) or math.nan), 'mrad', 3)} "
              f"({num(1e3 * (real(b.get('head_start_s')) or math.nan), 'ms', 3)} earlier), momentum ratio {num(b.get('momentum_ratio'), sig=5)}. "
              f"Of the momentum's gain, the old foot's ground force during the footstrike is "
              f"{num(get(b, 'impact_ratio_split', 'old_foot'), sig=3)}. The zero-order hold alone would move the period by "
              f"{signed(b.get('control_sampling_alone'))}; a per-step gain of 1 in E moves it by "
              f"{pct(b.get('period_gap_per_unit_zeta_gain'), 3)}.")
    _place_figure(doc, run, BUDGET_FIGURE)
    _ladder_section(doc, run)


def budget_timing_parts(b: dict) -> dict:
    """Each budget share's timing part [fraction of the period]: the time it moves the step by at
    equal energy (engine/experiments/budget.py adds these to the energy shares); its energy part is the rest."""
    t_star = real(b.get("converged_period_s"))
    gap = real(b.get("period_gap_measured"))
    if t_star is None or gap is None:
        return {}
    t_star = t_star / (1.0 + gap)  # the analytic period: the shares are fractions of it
    parts = {"impact_transient": -(real(b.get("head_start_s")) or 0.0), "stance_contact": real(b.get("stance_timing_s")),
             "control_sampling": real(b.get("sampling_time_s")), "impact_ratio": 0.0}
    return {k: (v / t_star if v is not None else None) for k, v in parts.items()}


def _converged_caption(b: dict) -> str:
    """The budget table's words on convergence (a folder from before the convergence keys: its steps and rate)."""
    if "converged" in b:
        return convergence_text(b)
    return f"converged after {num(b.get('steps_to_converge'))} steps (rate {num(b.get('convergence_rate'), sig=3)})"


def _budget_unavailable(doc: Doc, run: RunFolder, b: dict) -> None:
    """The budget section of a walk whose budget cannot be formed: n/a with the reason, and what
    the walk says about its convergence (the extrapolated period gap and its uncertainty)."""
    def signed(v, unc=None) -> str:
        v, u = real(v), real(unc)
        if v is None:
            return "n/a"
        return f"{100 * v:+.2f} %" if u is None else f"{100 * v:+.2f} ± {100 * u:.2f} %"

    why = convergence_text(b) if not b.get("converged") else f"{b.get('reason') or 'no reason recorded'} ({convergence_text(b)})"
    doc.p(f"n/a: {why}. The budget splits the period gap of MuJoCo's converged limit cycle into its causes; a walk that has not reached "
          "its limit cycle (or whose footstrikes throw the state off the orbit) has no such gap to split, so there is no "
          "budget and no closure verdict.")
    rate = real(b.get("convergence_rate"))
    assumed = real(b.get("convergence_rate_assumed"))
    rate_text = (f"{num(rate, sig=3)} ± {num(b.get('convergence_rate_uncertainty'), sig=2)}" if rate is not None
                 else f"{num(assumed, sig=3)} (assumed: too few steps to fit it)" if assumed is not None else "n/a")
    rows = [
        ["footstrikes walked", num(b.get("footstrikes"))],
        ["converged", num(bool(b.get("converged")))],
        ["footstrikes to converge", num(b.get("steps_to_converge"))],
        ["convergence rate per step", rate_text],
        ["period gap, extrapolated (the fit's T∞ against the HZD period)", signed(b.get("period_gap_extrapolated"), b.get("period_gap_extrapolated_uncertainty"))],
        ["footstrikes a walk needs to converge (estimated)", num(b.get("footstrikes_needed"))],
        ["median over the walk's steps, transient included (for reference)", signed(b.get("transient_median_period_gap"))],
    ]
    doc.table(["convergence", "value"], rows,
              "The step periods fitted as T∞ + A λᵏ (engine/experiments/budget.py converged); the extrapolation is that fit's T∞ "
              "against the HZD orbit's period, with its uncertainty.")


def _ladder_section(doc: Doc, run: RunFolder) -> None:
    """The ladder of control experiments (its walk rung from the budget, where there is one)."""
    ladder = get(run.mujoco, "ladder")
    if isinstance(ladder, dict):
        doc.h(3, "The ladder of control experiments", "ladder")
        label = engine_label(run.metrics)
        on = "" if label == "MuJoCo" else f" Rungs 2 and 3 walk on {label}; rung 1 has no contact and is MuJoCo's pinned chain."
        doc.p(f"Each rung adds one ingredient of the {label} walk, against the analytic zero dynamics: where the error enters.{on}")
        lrows = []
        p, cs, fs, w = (ladder.get(k) or {} for k in ("pinned", "contact_stance", "footstrike", "walk"))
        lrows.append(["1. pinned chain, no contact (integration, zero-order hold)", pct(p.get("stance_time_gap"), 3), num(p.get("zeta_gain"), sig=3), "–"])
        lrows.append(["2. one stance on the real contact, from the ideal state (the foot)", pct(cs.get("stance_time_gap"), 3), num(cs.get("zeta_gain"), sig=3), "–"])
        lrows.append(["3. one footstrike against the rigid impact of the same state", "–", num(fs.get("zeta_gain"), sig=3),
                      f"head start {num(1e3 * (real(fs.get('theta_offset_rad')) or math.nan), 'mrad', 3)}, momentum ratio {num(fs.get('momentum_ratio'), sig=5)}, velocity error {pct(fs.get('velocity_error'))}"])
        if w.get("available", True) is False:
            lrows.append(["4. the walk: n/a (no converged limit cycle)", "n/a", "n/a", str(w.get("reason") or "no budget")])
        else:
            lrows.append(["4. the walk (converged)", pct(w.get("period_gap"), 3), num(w.get("zeta_gain_per_step"), sig=3), f"budget predicts {pct(w.get('period_gap_predicted'), 3)}"])
        doc.table(["rung", "stance / period time gap", "E gain [kg² m⁴/s²]", "footstrike"], lrows)


BUDGET_ROWS = {
    "impact_transient": "soft footstrike, head start: while the impulse builds, the robot keeps moving with its pre-impact "
                        "rates and leaves the footstrike further along, off the constraint surface",
    "impact_ratio": "soft footstrike, momentum: the angular momentum it leaves beyond the rigid map's (the old foot's "
                    "ground force, the new foot sinking)",
    "stance_contact": "stance on soft contact (the rolling foot, the recovery of the impact penetration, the landing "
                      "off the orbit)",
    "control_sampling": "control sampling: the zero-order hold, in the stance and through each footstrike",
    "residual": "residual (unexplained)",
}


BUDGET_FIGURE = "gait_budget.png"
"""The budget's figure: shown in the budget section, under its table."""

FIGURE_SECTIONS: tuple[tuple[str, str, tuple[str, ...]], ...] = (
    ("Zero dynamics and the Poincaré map", "figures-zero-dynamics", ("zero_dynamics_limit_cycle.png", "poincare.png")),
    ("Analytic walk", "figures-analytic",
     ("phase_portrait_q1.png", "joints_and_torques.png", "ground_force_analytic.png", "feet_heights_analytic.png")),
    ("MuJoCo walk", "figures-mujoco", ("phase_portrait_q1_mujoco.png", "joints_and_torques_mujoco.png", "converged_step.png",
                                       "ghost_lag.png", "ground_force_mujoco.png", "penetration_and_hip.png")),
    ("MuJoCo footstrikes", "figures-footstrikes", ("impact_comparison.png", "impact_forces.png")),
)
"""The Figures section's subsections (title, anchor, figures in order), as the Tables section's. The
budget's and the ablation's figures are in their own sections; a figure no subsection names is
shown last, under "Other figures"."""


def _placed(doc: Doc) -> set[str]:
    """The figures the document already shows (by file name)."""
    return {blk[2] for blk in doc.blocks if blk[0] == "figure"}


def _place_figure(doc: Doc, run: RunFolder, name: str) -> None:
    """Show figure ``name`` here if the run folder has it and the document does not show it yet."""
    if name in run.figures and name not in _placed(doc):
        doc.figure(run.path / name, name, FIGURE_CAPTIONS.get(name, name), FIGURE_TITLES.get(name, name))


def section_figures(doc: Doc, run: RunFolder) -> None:
    """Every figure not shown in its own section yet, by subsection (FIGURE_SECTIONS).

    Args:
      doc: the report, appended to.
      run: the run folder.
    """
    doc.h(2, "Figures", "figures")
    skipped = get(run.mujoco, "figures_skipped")
    if isinstance(skipped, str):
        doc.p(skipped)
    if not run.figures:
        doc.p("No PNG figure in the run folder.")
    shown = _placed(doc) | {ABLATION_FIGURE}  # the ablation's is in its own section, even where that section is absent
    named = {n for _, _, names in FIGURE_SECTIONS for n in names}
    groups = [(title, anchor, [n for n in names if n in run.figures]) for title, anchor, names in FIGURE_SECTIONS]
    groups.append(("Other figures", "figures-other", [n for n in run.figures if n not in named]))
    for title, anchor, names in groups:
        names = [n for n in names if n not in shown]
        if names:
            doc.h(3, title.replace("MuJoCo", engine_label(run.metrics)), anchor)
            for name in names:
                _place_figure(doc, run, name)


def section_videos(doc: Doc, run: RunFolder) -> None:
    """"Videos": each of the run's videos, linked by file name with its caption.

    Args:
      doc: the report, appended to.
      run: the run folder.
    """
    doc.h(2, "Videos", "videos")
    if not run.videos:
        doc.p("No video in the run folder (mujoco.mp4, impact_slowmo.mp4 are written when the run makes videos).")
        return
    doc.p("The figures are embedded in report.html; the videos are linked beside it, by file name, so they play "
          "wherever the run folder is moved as a whole (report.html alone, without the folder, shows no video).")
    for name in run.videos:
        doc.video(name, VIDEO_CAPTIONS.get(name, name))


def build(run: RunFolder, folder_name: str | None = None) -> Doc:
    """The run's report: title, verdicts, then every section in order.

    Args:
      run: the run folder.
      folder_name: the folder's name as the report shows it (None: its current name).
    """
    folder_name = folder_name or run.path.name
    m = run.metrics
    doc = Doc(title=f"hzd_mj report: {run.name}")
    doc.h(1, f"hzd_mj run report: {run.name}")
    engine = get(m, "environment", "mujoco")
    walked = engine_of(m)
    sub = (f"Gait form: {m.get('gait_form', 'n/a')} · run folder: {folder_name} · hzd_mj {m.get('hzd_mj_version', 'n/a')}"
           + (f" · MuJoCo {engine or 'n/a'}" + ("" if m.get("mujoco") else " (installed; no MuJoCo stage ran)") if walked == "mujoco"
              else f" · physical walk on {get(m, 'engine', 'version') or walked} (MuJoCo {engine or 'n/a'} for its bookkeeping and video)"))
    doc.p(sub)
    desc = run.gait_file.get("description")
    if isinstance(desc, str) and desc.strip():
        doc.p(desc.strip())
    doc.h(2, "Verdicts", "verdicts")
    doc.verdicts(verdicts(run.metrics))
    section_what_was_run(doc, run)
    section_gait(doc, run)
    section_ablation(doc, run)  # the measured effects lead; the budget's model follows
    section_budget(doc, run)
    section_tables(doc, run)
    section_figures(doc, run)
    section_videos(doc, run)
    return doc


def write_report(run_dir: Path | str, folder_name: str | None = None) -> tuple[Path, Path]:
    """Write ``run_dir/report.html`` (self-contained) and ``run_dir/report.md``; return their paths.

    ``folder_name``: the name the folder will have (the run stage writes into a temporary folder
    and renames it at the end). Raises SpecError (one line naming the path) if run_dir or its
    metrics.json is missing.

    Args:
      run_dir: the run folder, written into.
      folder_name: its final name, or None (its current name).
    """
    run = load_run(run_dir)
    run.record  # noqa: B018  (the folder read as its record first: one line naming the key that does not fit)
    doc = build(run, folder_name or run.path.name)
    html_path, md_path = run.path / "report.html", run.path / "report.md"
    write_text_atomic(html_path, render_html(doc))
    write_text_atomic(md_path, render_md(doc))
    return html_path, md_path


def main(argv: list[str] | None = None) -> int:
    """``python -m hzd_mj.report``: ``argv`` (None: sys.argv[1:]) to the exit code (the module's
    docstring lists them)."""
    from .. import cli

    parser = cli.OneLineParser(prog="python -m hzd_mj.report", description=__doc__, usage=cli.SUPPRESS_USAGE,
                               formatter_class=cli.RawDescription)
    parser.add_argument("run_dir", help="run folder written by python -m hzd_mj.run")
    args = parser.parse_args(argv)

    def body(stage) -> int:
        from ...folders import folder_kind

        stage("report")
        run_dir = Path(args.run_dir)
        load_run(run_dir)  # one-line errors for a missing folder or metrics.json
        if folder_kind(run_dir) != "run":
            raise SpecError(f"report: {run_dir} is not a run folder hzd_mj wrote (no .hzd_mj marker, or other files in it);"
                            " the report is only written into a run folder")
        html_path, md_path = write_report(run_dir)
        print(f"{html_path}\n{md_path}")
        return 0

    return cli.guarded("report", body, "interrupted: the report files are unchanged")


if __name__ == "__main__":
    sys.exit(main())
