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
from ...records.names import get as quantity
from ...records.base import ABSENT, Record, given
from ...records.metrics import GaitBudget, HipTorques, LadderWalk, MujocoContact, Optimization, Skipped, Stance, WalkSection
from .document import Doc, maxabs, mean, mm, msec, num, pct, real, render_html, render_md, vec, write_text_atomic
from .ablation import ABLATION_FIGURE, section_ablation
from .captions import FIGURE_TITLES, VIDEO_CAPTIONS, caption_for
from .reader import RunFolder, engine_label, engine_of, load_run, walk_section_raw
from .verdicts import budget_available, convergence_text, verdicts

__all__ = [
    "BUDGET_FIGURE", "FIGURE_SECTIONS", "ZD_SPEC", "build", "main", "section_figures", "section_gait", "section_tables", "section_videos",
    "section_what_was_run", "write_report",
]

# ---------------------------------------------------------------------------------------------
# Sections


def _rows(rec: Record, spec: list[tuple[str, str, Callable[[Any], str]]]) -> list[tuple[str, str]]:
    """(label, formatted value) for each field of ``spec`` that ``rec`` has (not ``ABSENT``)."""
    return [(label, fmt(v)) for key, label, fmt in spec if (v := getattr(rec, key)) is not ABSENT]


def _u(unit: str, sig: int = 4) -> Callable[[Any], str]:
    return lambda v: vec(v, unit, sig) if isinstance(v, (list, tuple)) else num(v, unit, sig)


def _text(v: Any) -> str:
    return "n/a" if v is None or v is ABSENT else num(v) if isinstance(v, (bool, int, float)) else str(v)


def _torques(v: Any) -> str:
    return f"stance {num(v.stance, 'N m')}, swing {num(v.swing, 'N m')}" if isinstance(v, HipTorques) else _text(v)


def _gains(v: Any, unit: str) -> str:
    if isinstance(v, (list, tuple)) and len(v) == 2:
        return f"q2: {num(v[0], unit)}, q3: {num(v[1], unit)}"
    return num(v, unit)


def section_what_was_run(doc: Doc, run: RunFolder) -> None:
    """"What was run": the model, the controller, the analytic simulation, the optimization (if
    any), the MuJoCo settings and the versions.

    Args:
      doc: the report, appended to.
      run: the run folder.
    """
    m = run.record
    doc.h(2, "What was run", "what-was-run")
    doc.h(3, "Model")
    doc.kv(_rows(m.model, [
        ("r", "leg length r", _u("m")), ("l", "hip to torso mass l", _u("m")), ("m", "leg mass m (at mid-leg)", _u("kg")),
        ("Mh", "hip mass Mh", _u("kg")), ("Mt", "torso mass Mt", _u("kg")), ("g", "gravity g", _u("m/s²")),
    ]) or [("model", "n/a")])
    doc.h(3, "Controller (feedback-linearizing PD on the outputs)")
    doc.kv([("kp", _gains(m.controller.kp, "1/s²")), ("kd", _gains(m.controller.kd, "1/s"))])

    doc.h(3, "Simulation (analytic)")
    sim = m.simulation  # the settings in effect, as gait_resolved.json holds them
    rows = [
        (quantity("steps_requested").label, num(run.steps_requested)),
        ("guard", _text(sim.guard or m.analytic.guard)),
        ("start", f"{m.start.from_}, dq1⁻ = {num(m.start.dq1_minus, 'rad/s')}"),
        ("contact violation", _text(sim.contact_violation)),
        (quantity("mu").label, num(sim.mu)),
        ("max step time", num(sim.max_step_time, "s")),
        ("sample dt", num(sim.sample_dt, "s")),
    ]
    doc.kv(rows)

    opt = m.optimization
    if isinstance(opt, Optimization):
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
    elif isinstance(mj, Skipped):
        doc.p(f"Skipped: {mj.skipped}.")
    elif engine_of(m) != "mujoco":
        eng = given(m.engine)
        rows = [("engine", _text(eng.version if eng else None))]
        rows += [(k.replace("_", " "), _text(v)) for k, v in (eng.settings if eng else {}).items()]
        rows.append(("controller period", num(mj.settings.control_dt, "s")))
        rows.append(("the walk's bookkeeping", "the run's MuJoCo model at the engine's timestep, friction and foot radius "
                     "(biped3_run.xml): indices, foot switches, energies and the video's scene; the physics is the engine's"))
        rows += _consistency_and_cost(mj)
        doc.kv(rows)
    else:
        st = mj.settings
        rows = [("preset", _text(given(mj.preset) or st.preset))]
        rows += _rows(st, [
            ("timestep", "timestep", _u("s")), ("integrator", "integrator", _text),
            ("solref", "solref", _u("")), ("solimp", "solimp (d0, dwidth, width m, midpoint, power)", _u("")),
            ("cone", "friction cone", _text), ("impratio", "impratio", _u("")), ("friction", "foot friction", _u("")),
            ("foot_radius", "foot radius", lambda v: mm(v)), ("control_dt", "controller period", _u("s")),
            ("old_foot_frictionless", "old foot frictionless (diagnostic)", _text),
            ("old_foot_released", "old foot released at the footstrike (counterfactual)", _text),
        ])
        eff = mj.effective_contact
        if isinstance(eff, MujocoContact):
            rows.append(("effective contact (read back from MuJoCo)",
                         f"solref {vec(eff.solref)}, solimp {vec(eff.solimp)}, friction {num(eff.friction)}, condim {num(eff.condim)}"))
        rows += _consistency_and_cost(mj)
        w = mj.warnings
        rows.append(("MuJoCo warnings", ", ".join(f"{k} x{v}" for k, v in w.items()) if w else "none"))
        doc.kv(rows)

    doc.h(3, "Versions")
    doc.kv([(k, _text(v)) for k, v in m.environment.as_dict().items()] or [("environment", "n/a")])


def _consistency_and_cost(mj: WalkSection) -> list[tuple[str, str]]:
    """The walk section's model-consistency row (the foot Jacobian where the engine's check has
    one: MuJoCo's) and its footstrikes, simulated time and physics steps."""
    rows = []
    cons = mj.model_consistency
    jac = f", foot Jacobian {num(cons.foot_jacobian, sig=3)}" if cons.foot_jacobian is not ABSENT else ""
    rows.append(("model consistency (max relative error)",
                 f"mass matrix {num(cons.mass_matrix, sig=3)}, bias {num(cons.bias, sig=3)}{jac} over {num(cons.samples)} states"))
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
    g = run.record.gait
    doc.h(2, "The gait", "gait")
    foot = g.swing_foot_at_s1_m
    foot_text = "n/a"
    if len(foot) == 2:
        y = real(foot[1])
        height = "n/a" if y is None else f"{mm(y, 4)} high" if y >= 0 else f"{mm(-y, 4)} below the ground"
        foot_text = f"{num(foot[0], 'm')} ahead, {height}"
    rows = [
        ("gait form", _text(run.record.gait_form)),
        ("theta⁺ (q1 at s = 0)", num(g.theta_plus, "rad")),
        ("theta⁻ (q1 at s = 1)", num(g.theta_minus, "rad")),
        ("Bézier degree M", num(g.degree)),
        ("swing foot at s = 1 (relative to the stance foot)", foot_text),
        ("impact invariant", f"{num(g.impact_invariant)} (residual {num(g.impact_invariance_residual, sig=3)})"),
        ("nominal dq1⁻ of the gait file", num(g.dq1_minus_nominal, "rad/s")),
    ]
    doc.kv(rows)
    q2, q3 = g.q2, g.q3
    if q2 or q3:
        n = max(len(q2), len(q3))
        doc.table(["k", "q2 coefficient a_k [rad]", "q3 coefficient g_k [rad]"],
                  [[str(k), num(q2[k] if k < len(q2) else None, sig=6), num(q3[k] if k < len(q3) else None, sig=6)] for k in range(n)],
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
    m = run.record
    doc.h(2, "Tables", "tables")
    doc.h(3, "Zero dynamics")
    doc.kv(_rows(m.zero_dynamics, ZD_SPEC) or [("zero dynamics", "n/a")])

    doc.h(3, "Analytic walk (full-order closed loop)")
    an = m.analytic
    eig = an.poincare_eigenvalues or ()
    dist = an.perturbation_distances or ()
    drops = an.stance_foot_drop_per_step_m
    viol = an.contact_violations
    rows = [
        ("guard", _text(an.guard)),
        (quantity("steps_completed").label, f"{num(an.steps_completed)} of {num(run.steps_requested)}"),
        ("fell", _text(an.fell)),
        ("fall reason", _text(an.fall_reason) if an.fall_reason else "none"),
        ("contact violations", f"{len(viol)}" + (f"; first: {viol[0]}" if viol else "")),
        ("Poincaré |eigenvalues|", ", ".join(num(x, sig=3) for x in eig) if eig else "n/a"),
        ("Poincaré fixed-point residual", num(an.poincare_fixed_point_residual, sig=3)),
        ("perturbation distance, first → last", f"{num(dist[0], sig=3)} → {num(dist[-1], sig=3)} over {len(dist)} samples" if dist else "n/a"),
        ("stance-foot drop per step, mean / max", f"{mm(mean(drops), 4)} / {mm(maxabs(drops), 4)}"),
        ("step duration, mean", num(mean(an.step_duration_s), "s")),
        ("energy lost per impact, mean", num(mean(an.energy_loss_per_impact_J), "J")),
        ("∫‖u‖² dt per step, mean", num(mean(an.cost_u2_per_step), "N² m² s")),
        ("peak hip torque", _torques(an.peak_hip_torque_Nm)),
        ("min normal force", num(an.min_normal_force_N, "N")),
        ("max output error |y|", num(an.max_output_error_rad, "rad", 3)),
        ("deepest mid-stance scuff", mm(maxabs(an.scuff_depth_per_step_m))),
    ]
    doc.kv(rows)
    if len(viol) > 1:
        doc.table(["#", "contact violation"], [[str(i + 1), str(v)] for i, v in enumerate(viol[:20])],
                  f"{len(viol)} violations; the first 20 are listed." if len(viol) > 20 else None)

    label = engine_label(m)
    doc.h(3, f"{label} summary")
    mj = run.walk
    if mj is None:
        raw = walk_section_raw(m)
        doc.p(f"No {label} walk: " + ("not run (--no-mujoco)." if not isinstance(raw, Skipped) else f"skipped ({raw.skipped})."))
        return
    s = mj.summary
    rows = [
        (quantity("footstrikes_completed").label, f"{num(mj.steps_completed)} of {num(mj.steps_requested)}"),
        ("fell", f"{num(mj.fell)}" + (f" ({mj.fall_reason})" if mj.fell else "")),
        ("velocity error, median / worst", f"{pct(s.median_velocity_error)} / {pct(s.worst_velocity_error)} (tolerance {pct(mj.impact_tolerance)})"),
        ("velocity error vs two-contact reference, median", pct(s.median_velocity_error_two_contact)),
        (f"energy loss {label} / ideal, median", num(s.energy_loss_ratio)),
        ("restitution, median", num(s.median_restitution, sig=3)),
        ("impact duration, median", msec(s.median_impact_duration_s)),
        ("max penetration (any foot)", mm(s.max_penetration_m)),
        ("mid-stance penetration (median over s from 1/4 to 3/4, all stances)", mm(s.steady_penetration_m)),
        ("hip drift per step", mm(s.hip_drift_per_step_m)),
        (f"period, {label} / analytic", f"{num(s.period_s, 's')} / {num(s.analytic_period_s, 's')}"),
        (f"step length, {label} / analytic", f"{num(s.step_length_m, 'm')} / {num(s.analytic_step_length_m, 'm')}"),
        (f"speed, {label} / analytic", f"{num(s.speed_mps, 'm/s')} / {num(s.analytic_speed_mps, 'm/s')}"),
        ("rebounds", num(s.rebounds)),
        ("grazes (mid-stance scuffs), max depth", f"{num(s.grazes)}, {mm(s.max_graze_depth_m)}"),
        (f"pre-impact state {label} (q rad, dq rad/s)", vec(s.pre_impact_state_mujoco, sig=4)),
        ("pre-impact state analytic (q rad, dq rad/s)", vec(s.pre_impact_state_analytic, sig=4)),
        ("pre-impact state error, largest of |Δq| [rad] and |Δdq/dt| [rad/s]", num(s.pre_impact_state_error, sig=3)),
    ]
    doc.kv(rows)

    impacts = mj.impacts
    doc.h(3, f"{label} footstrikes")
    if impacts:
        doc.table(
            ["#", "leg", "velocity error", "vs two-contact", "energy loss ratio", "restitution", "impact duration", "peak penetration", "old foot lift-off after"],
            [[
                num(i.index), _text(i.new_stance_leg),
                pct(i.velocity_error), pct(i.velocity_error_two_contact),
                num(i.energy_loss_ratio), num(i.restitution, sig=3),
                msec(i.impact_duration_s) + (" (capped)" if i.transient_capped else ""),
                mm(i.peak_penetration_m), msec(i.old_foot_liftoff_after_s),
            ] for i in impacts],
            f"Velocity errors in the kinetic-energy metric after the contact transient; energy loss ratio = {label} / ideal; "
            "restitution = separating / approach normal speed of the new foot.",
        )
    else:
        doc.p("No footstrike completed.")

    stances = mj.stances
    if stances:
        doc.h(3, f"{label} stance phases")
        doc.table(
            ["step", "leg", "mid-stance penetration", "max penetration", "normal force RMS error", "tangential force RMS error", "slip"],
            [[num(x.step), _text(x.stance_leg), mm(x.steady_penetration_m), mm(x.max_penetration_m),
              pct(x.normal_force_rms_error), pct(x.tangential_force_rms_error), mm(x.slip_m)] for x in stances],
            f"Force errors: RMS of ({label} - analytic) at the same phase s, relative to M g." + _first_stance_note(stances),
        )


def _first_stance_note(stances: tuple[Stance, ...]) -> str:
    """Why step 1's normal-force error stands out, when it does (more than twice the others' median)."""
    errs = {x.step: real(x.normal_force_rms_error) for x in stances}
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
    b = run.walk.gait_budget if run.walk is not None else None
    if b is None:
        return
    doc.h(2, "Gait-level budget", "budget")
    if not budget_available(b):
        _budget_unavailable(doc, run, b)
        _place_figure(doc, run, BUDGET_FIGURE)  # not drawn without a budget; a folder that has one shows it here
        _ladder_section(doc, run)
        return
    doc.p(f"{engine_label(run.record)}'s walk starts on the analytic fixed point and converges to its own limit cycle. Its converged "
          "period is compared with the HZD orbit's, and every per-step departure from the ideal is measured in the "
          "zero dynamics' energy E = sigma²/2 + V_zero(theta) and carried through the zero dynamics' fixed point "
          "(amplified by 1/(1 - delta_zero²)) to a share of the period gap (engine/experiments/budget.py, docs/metrics.md).")
    def plus(x: float | None, y: float | None) -> float | None:
        return None if x is None or y is None else x + y

    g = b.per_step_zeta_gain
    gains = {} if g is ABSENT else {  # the per-step gains in E of BUDGET_ROWS' shares
        "impact_transient": g.impact_transient, "impact_ratio": g.impact_ratio,
        "stance_contact": plus(g.stance_contact, g.impact_map),  # its period share includes what the stance leaves the next impact map
        "control_sampling": plus(g.control_sampling, g.control_sampling_footstrike)}  # the hold's gain in the stance and through the footstrikes

    def signed(v) -> str:
        v = real(v)
        return "n/a" if v is None else f"{100 * v:+.2f} %"

    timing = budget_timing_parts(b)
    rows = []
    for k in BUDGET_ROWS:
        total, t_part = real(getattr(b.contributions, k)), timing.get(k)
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
    rows.append(["predicted (the four effects together)", signed(b.period_gap_predicted), "–", "–", num(sum(v for v in gains.values() if v is not None) if gains else None, sig=3)])
    rows.append(["measured, converged", f"{signed(b.period_gap_measured)} ± {pct(b.period_gap_measured_uncertainty, 2)}", "–", "–", "–"])
    rows.append(["median over the walk's steps, transient included (for reference)", signed(b.transient_median_period_gap), "–", "–", "–"])
    doc.table(["contribution", "period gap", "of it, through E (the fixed point)", "of it, timing at equal E", "E gain per step [kg² m⁴/s²]"], rows,
              f"Converged period {num(b.converged_period_s, 's', 6)} ± {num(b.converged_period_uncertainty_s, 's', 2)} "
              f"(analytic {num(run.record.zero_dynamics.period_s, 's', 6)}), speed {num(b.converged_speed_mps, 'm/s', 5)}, "
              f"{_converged_caption(b)}. "
              f"Footstrike head start {num(1e3 * (real(b.theta_offset_rad) or math.nan), 'mrad', 3)} "
              f"({num(1e3 * (real(b.head_start_s) or math.nan), 'ms', 3)} earlier), momentum ratio {num(b.momentum_ratio, sig=5)}. "
              f"Of the momentum's gain, the old foot's ground force during the footstrike is "
              f"{num(b.impact_ratio_split.old_foot if b.impact_ratio_split is not ABSENT else None, sig=3)}. The zero-order hold alone would move the period by "
              f"{signed(b.control_sampling_alone)}; a per-step gain of 1 in E moves it by "
              f"{pct(b.period_gap_per_unit_zeta_gain, 3)}.")
    _place_figure(doc, run, BUDGET_FIGURE)
    _ladder_section(doc, run)


def budget_timing_parts(b: GaitBudget) -> dict:
    """Each budget share's timing part [fraction of the period]: the time it moves the step by at
    equal energy (engine/experiments/budget.py adds these to the energy shares); its energy part is the rest."""
    t_star = real(b.converged_period_s)
    gap = real(b.period_gap_measured)
    if t_star is None or gap is None:
        return {}
    t_star = t_star / (1.0 + gap)  # the analytic period: the shares are fractions of it
    parts = {"impact_transient": -(real(b.head_start_s) or 0.0), "stance_contact": real(b.stance_timing_s),
             "control_sampling": real(b.sampling_time_s), "impact_ratio": 0.0}
    return {k: (v / t_star if v is not None else None) for k, v in parts.items()}


def _converged_caption(b: GaitBudget) -> str:
    """The budget table's words on convergence (a folder from before the convergence keys: its steps and rate)."""
    if b.converged is not ABSENT:
        return convergence_text(b)
    return f"converged after {num(given(b.steps_to_converge))} steps (rate {num(b.convergence_rate, sig=3)})"


def _budget_unavailable(doc: Doc, run: RunFolder, b: GaitBudget) -> None:
    """The budget section of a walk whose budget cannot be formed: n/a with the reason, and what
    the walk says about its convergence (the extrapolated period gap and its uncertainty)."""
    def signed(v, unc=None) -> str:
        v, u = real(v), real(unc)
        if v is None:
            return "n/a"
        return f"{100 * v:+.2f} %" if u is None else f"{100 * v:+.2f} ± {100 * u:.2f} %"

    why = convergence_text(b) if not b.converged else f"{given(b.reason) or 'no reason recorded'} ({convergence_text(b)})"
    doc.p(f"n/a: {why}. The budget splits the period gap of MuJoCo's converged limit cycle into its causes; a walk that has not reached "
          "its limit cycle (or whose footstrikes throw the state off the orbit) has no such gap to split, so there is no "
          "budget and no closure verdict.")
    rate = real(b.convergence_rate)
    assumed = real(b.convergence_rate_assumed)
    rate_text = (f"{num(rate, sig=3)} ± {num(b.convergence_rate_uncertainty, sig=2)}" if rate is not None
                 else f"{num(assumed, sig=3)} (assumed: too few steps to fit it)" if assumed is not None else "n/a")
    rows = [
        ["footstrikes walked", num(b.footstrikes)],
        ["converged", num(bool(b.converged))],
        ["footstrikes to converge", num(b.steps_to_converge)],
        ["convergence rate per step", rate_text],
        ["period gap, extrapolated (the fit's T∞ against the HZD period)", signed(b.period_gap_extrapolated, b.period_gap_extrapolated_uncertainty)],
        ["footstrikes a walk needs to converge (estimated)", num(b.footstrikes_needed)],
        ["median over the walk's steps, transient included (for reference)", signed(b.transient_median_period_gap)],
    ]
    doc.table(["convergence", "value"], rows,
              "The step periods fitted as T∞ + A λᵏ (engine/experiments/budget.py converged); the extrapolation is that fit's T∞ "
              "against the HZD orbit's period, with its uncertainty.")


def _ladder_section(doc: Doc, run: RunFolder) -> None:
    """The ladder of control experiments (its walk rung from the budget, where there is one)."""
    ladder = run.walk.ladder if run.walk is not None else None
    if ladder is not None:
        doc.h(3, "The ladder of control experiments", "ladder")
        label = engine_label(run.record)
        on = "" if label == "MuJoCo" else f" Rungs 2 and 3 walk on {label}; rung 1 has no contact and is MuJoCo's pinned chain."
        doc.p(f"Each rung adds one ingredient of the {label} walk, against the analytic zero dynamics: where the error enters.{on}")
        lrows = []
        p, cs, fs, w = ladder.pinned, ladder.contact_stance, ladder.footstrike, given(ladder.walk, LadderWalk())
        lrows.append(["1. pinned chain, no contact (integration, zero-order hold)", pct(p.stance_time_gap, 3), num(p.zeta_gain, sig=3), "–"])
        lrows.append(["2. one stance on the real contact, from the ideal state (the foot)", pct(cs.stance_time_gap, 3), num(cs.zeta_gain, sig=3), "–"])
        lrows.append(["3. one footstrike against the rigid impact of the same state", "–", num(fs.zeta_gain, sig=3),
                      f"head start {num(1e3 * (real(fs.theta_offset_rad) or math.nan), 'mrad', 3)}, momentum ratio {num(fs.momentum_ratio, sig=5)}, velocity error {pct(fs.velocity_error)}"])
        if w.available is False:
            lrows.append(["4. the walk: n/a (no converged limit cycle)", "n/a", "n/a", str(given(w.reason) or "no budget")])
        else:
            lrows.append(["4. the walk (converged)", pct(w.period_gap, 3), num(w.zeta_gain_per_step, sig=3), f"budget predicts {pct(w.period_gap_predicted, 3)}"])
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
        label = engine_label(run.record)
        doc.figure(run.path / name, name, caption_for(name, label), caption_for(name, label, FIGURE_TITLES))


def section_figures(doc: Doc, run: RunFolder) -> None:
    """Every figure not shown in its own section yet, by subsection (FIGURE_SECTIONS).

    Args:
      doc: the report, appended to.
      run: the run folder.
    """
    doc.h(2, "Figures", "figures")
    skipped = run.walk.figures_skipped if run.walk is not None else None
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
            doc.h(3, title.replace("MuJoCo", engine_label(run.record)), anchor)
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
    m = run.record
    doc = Doc(title=f"hzd_mj report: {run.name}")
    doc.h(1, f"hzd_mj run report: {run.name}")
    engine = m.environment.mujoco
    walked = engine_of(m)
    sub = (f"Gait form: {m.gait_form} · run folder: {folder_name} · hzd_mj {m.hzd_mj_version}"
           + (f" · MuJoCo {engine or 'n/a'}" + ("" if m.mujoco else " (installed; no MuJoCo stage ran)") if walked == "mujoco"
              else f" · physical walk on {given(m.engine).version or walked} (MuJoCo {engine or 'n/a'} for its bookkeeping and video)"))
    doc.p(sub)
    desc = run.gait_file.get("description")
    if isinstance(desc, str) and desc.strip():
        doc.p(desc.strip())
    doc.h(2, "Verdicts", "verdicts")
    doc.verdicts(verdicts(run.record))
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
    from ...records.robot_metrics import is_robot_metrics

    if is_robot_metrics(run.metrics):  # a described robot's run (robot_report)
        from . import robot_report

        doc = robot_report.build(run.path, run.metrics, run.gait_file, folder_name or run.path.name)
        html_path, md_path = run.path / "report.html", run.path / "report.md"
        write_text_atomic(html_path, render_html(doc))
        write_text_atomic(md_path, render_md(doc))
        return html_path, md_path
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
