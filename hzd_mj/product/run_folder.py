"""A run folder, read back: its metrics, gait files and own figures and videos, and the
verdict rules the run report and the comparison both apply to it."""

from __future__ import annotations

import json
import math
import os
import stat
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable

from ..errors import SpecError
from ..hzd.gait import IMPACT_INVARIANCE_TOL
from .document import TINY_M, Verdict, get, mean, mm, num, pct, read_regular_file, real, vec  # noqa: F401  (TINY_M: compare's)
from .metrics import FOOT_AT_S1_TOL_M, FRICTION_TOL, GROUND_TOL_M, NORMAL_FORCE_TOL_N

__all__ = [
    "BUDGET_CLOSURE_TOL", "BUDGET_SHORT", "FIGURE_CAPTIONS", "FIGURE_TITLES", "SINK_TOL_M", "TOLERANCE_DEFAULT", "VIDEO_CAPTIONS",
    "analytic_walk_verdict", "budget_available", "budget_unavailable_text", "check_verdicts", "convergence_text", "clearance_verdict", "invariance_verdict", "invariant", "impact_verdict", "largest_eigenvalue", "load_run",
    "mujoco_walk_verdict", "physical_reasons", "physical_verdict", "poincare_verdict", "RunFolder",
    "sinking_verdict", "steps_requested", "verdicts", "zero_dynamics_verdict",
]

# ---------------------------------------------------------------------------------------------
# Known files of a run folder

FIGURE_CAPTIONS: dict[str, str] = {
    "zero_dynamics_limit_cycle.png": (
        "Zero dynamics. Left: the periodic orbit (theta = q1 [rad], dtheta/dt [rad/s]) with the impact "
        "jump (red dashed) and one step from a pre-impact speed 20 % lower and higher (grey). "
        "Right: the zero-dynamics potential V_zero(theta) [kg² m⁴/s²] and its maximum K."
    ),
    "phase_portrait_q1.png": (
        "Analytic full-order closed loop: phase portrait of the stance-leg angle q1 [rad] against "
        "dq1/dt [rad/s], coloured by step (colour bar), over the zero-dynamics orbit (thick grey)."
    ),
    "phase_portrait_q1_mujoco.png": (
        "MuJoCo walk (dashed, one line per stance: the line breaks over each footstrike transient) over "
        "the analytic phase portrait of q1 [rad] against dq1/dt [rad/s]."
    ),
    "joints_and_torques.png": (
        "Analytic walk: joint angles q1 (absolute), q2, q3 (relative) [rad] and the stance and swing "
        "hip motor torques [N m] over time; grey lines are the impacts."
    ),
    "joints_and_torques_mujoco.png": (
        "MuJoCo walk, step by step: joint angles [rad], hip motor torques [N m] and the stance normal force [N] "
        "against the time since each footstrike (colour: step), over the analytic walk's converged step (black "
        "dashed). Torque and force axes are scaled to the stance; the clipped spikes at t = 0 are the control "
        "tick that samples the state in the middle of a footstrike: its torque, up to several hundred N m for "
        "1 ms, grows with how far into the impulse the tick falls, like the force sample beside it."
    ),
    "ground_force_analytic.png": (
        "Analytic ground reaction force on the stance foot: normal Fn and tangential Ft [N], and the "
        "friction ratio |Ft|/Fn against mu."
    ),
    "ground_force_mujoco.png": (
        "MuJoCo stance-foot contact force: normal and tangential [N] and the friction ratio against "
        "mu, the analytic force dashed. The axis shows the stance force; footstrike peaks above it are "
        "marked at the top edge (red) with their range in the legend: their heights vary only with where "
        "the 1 ms log samples fall within the few-ms transient."
    ),
    "feet_heights_analytic.png": (
        "Analytic feet heights [cm]: the swing foot above the stance foot, and the stance foot in the "
        "world (below 0 is the seed's sinking)."
    ),
    "poincare.png": (
        "Full-order Poincaré map. Left: eigenvalues of its Jacobian on the unit circle, with the zero "
        "dynamics' delta_zero² (red cross). Middle: every eigenvalue's magnitude (log scale; the small ones "
        "are one dot on the circle). Right: distance to the fixed point after a perturbation, normalized by "
        "the first, against delta_zero²^k drawn through the last step (the slowest mode)."
    ),
    "impact_forces.png": (
        "MuJoCo footstrikes, coloured by footstrike (colour bar). Left: normal force on the new stance foot "
        "[N] against time after first contact [ms] (dashed: end of the transient). Right: running normal "
        "impulse [N s], MuJoCo (solid) against the ideal impulse plus the weight carried (dotted)."
    ),
    "gait_budget.png": (
        "The gait-level budget: the converged period gap of MuJoCo's limit cycle against the HZD orbit [%] "
        "(black, with its uncertainty), and what each effect contributes to it (engine/budget.py): the soft "
        "impact's finite duration (the head start it leaves), the momentum the footstrike leaves and the "
        "off-manifold motion it excites, the stance on soft contact, the controller's zero-order hold, and the "
        "residual the budget leaves unexplained. Red bars make the walk faster, blue slower."
    ),
    "converged_step.png": (
        "The converged step: the last complete MuJoCo step (blue) over the analytic walk's converged step "
        "(black dashed), against the time since the footstrike: joint angles [rad], hip torques [N m] and "
        "the stance normal force [N]. Where the two part is the gait-level gap of the budget."
    ),
    "impact_comparison.png": (
        "MuJoCo against the ideal impact, footstrike by footstrike. Left: post-impact velocity error "
        "[%] (kinetic-energy metric) against the plastic impact map and the two-contact rigid impact, "
        "which the tolerance applies to, and in closed loop, which also holds the controller's response "
        "over the transient and so is larger. Right: kinetic energy lost, MuJoCo against the ideal [% off 1]."
    ),
    "penetration_and_hip.png": (
        "MuJoCo, step by step against the time since each footstrike (colour: step): stance-foot "
        "penetration [µm] (the sinking, log scale) and hip height [m] over the analytic walk's converged "
        "step (dashed)."
    ),
}
"""Caption of every figure the run stage writes; figures not listed here appear under their file name."""

FIGURE_TITLES: dict[str, str] = {
    "zero_dynamics_limit_cycle.png": "Zero-dynamics limit cycle and potential",
    "phase_portrait_q1.png": "Phase portrait of q1, analytic",
    "phase_portrait_q1_mujoco.png": "Phase portrait of q1, MuJoCo vs analytic",
    "joints_and_torques.png": "Joint angles and hip torques, analytic",
    "joints_and_torques_mujoco.png": "Joint angles and hip torques, MuJoCo, step by step",
    "ground_force_analytic.png": "Ground reaction force, analytic",
    "ground_force_mujoco.png": "Stance-foot contact force, MuJoCo",
    "feet_heights_analytic.png": "Feet heights, analytic",
    "poincare.png": "Full-order Poincaré eigenvalues and perturbation decay",
    "impact_forces.png": "Contact force and impulse at each footstrike",
    "gait_budget.png": "The gait-level budget: why MuJoCo's limit cycle differs from the HZD orbit",
    "converged_step.png": "The converged step, MuJoCo over analytic",
    "impact_comparison.png": "MuJoCo vs ideal impact, per footstrike",
    "penetration_and_hip.png": "Stance-foot penetration and hip height, MuJoCo",
}
"""Short titles (alt text, Markdown image text)."""

VIDEO_CAPTIONS: dict[str, str] = {
    "mujoco.mp4": ("The MuJoCo walk in real time, the camera following the centre of mass; the analytic walk as a ghost, "
                   "the contact forces as orange bars beside the feet (0.5 m per body weight), simulated time, stance force "
                   "and penetration on every frame. A walk that falls ends on a held frame that says why."),
    "impact_slowmo.mp4": ("A footstrike in slow motion: render.slowmo_factor (default 20x) slower around it, and 667x slower (50 µs per frame) from 1 ms before "
                          "the first contact to 2 ms after the transient's end, with the time since the first contact on every frame."),
}

TOLERANCE_DEFAULT = 0.01
SINK_TOL_M = 1e-6
"""An analytic stance foot that ends a step more than this below the old one is 'sinking'."""


# ---------------------------------------------------------------------------------------------
# Reading a run folder


@dataclass
class RunFolder:
    path: Path
    metrics: dict
    gait_file: dict  # gait.json (the input), {} if absent or unreadable
    resolved: dict  # gait_resolved.json, {} if absent or unreadable
    figures: list[str]  # PNG file names, known ones first in the run stage's order
    videos: list[str]  # MP4 file names, known ones first

    @property
    def name(self) -> str:
        return str(self.metrics.get("name") or self.path.name)

    @property
    def mujoco(self) -> dict | None:
        """The MuJoCo section when the twin ran; None when it was skipped or not run."""
        mj = self.metrics.get("mujoco")
        return mj if isinstance(mj, dict) and "skipped" not in mj else None


def _own_files(run_dir: Path) -> list[str]:
    """The files of a run folder a report may show: those its marker says the run wrote, else
    (a folder written before the marker) the run stage's own figure and video names; regular
    files only, never a symbolic link."""
    from ..folders import written_files

    listed = written_files(run_dir)
    names = listed if listed is not None else [*FIGURE_CAPTIONS, *VIDEO_CAPTIONS]
    out = []
    for name in names:
        if "/" in name or name.startswith("."):
            continue
        try:
            st = os.lstat(run_dir / name)
        except OSError:
            continue
        if stat.S_ISREG(st.st_mode):
            out.append(name)
    return out


def _read_json(path: Path) -> Any:
    try:
        return json.loads(read_regular_file(path).decode("utf-8"))
    except (OSError, ValueError, SpecError):
        return None


def _ordered(names: Iterable[str], known: dict[str, str]) -> list[str]:
    names = set(names)
    return [n for n in known if n in names] + sorted(n for n in names if n not in known)


def load_run(run_dir: Path | str, what: str = "report") -> RunFolder:
    """Read a run folder. A missing folder or metrics.json raises SpecError naming the path."""
    run_dir = Path(run_dir)
    if not run_dir.exists():
        raise SpecError(f"{what}: run folder {run_dir} does not exist")
    if not run_dir.is_dir():
        raise SpecError(f"{what}: {run_dir} is not a folder; give a run folder written by python -m hzd_mj.run")
    metrics_path = run_dir / "metrics.json"
    if not metrics_path.is_file():
        raise SpecError(f"{what}: {metrics_path} not found; is {run_dir} a run folder written by python -m hzd_mj.run?")
    try:
        metrics = json.loads(read_regular_file(metrics_path).decode("utf-8"))
    except (OSError, ValueError) as err:
        raise SpecError(f"{what}: {metrics_path} is not valid JSON ({str(err).splitlines()[0]})") from None
    if not isinstance(metrics, dict):
        raise SpecError(f"{what}: {metrics_path} does not hold a JSON object")
    gait_file = _read_json(run_dir / "gait.json")
    resolved = _read_json(run_dir / "gait_resolved.json")
    files = _own_files(run_dir)
    return RunFolder(
        path=run_dir,
        metrics=metrics,
        gait_file=gait_file if isinstance(gait_file, dict) else {},
        resolved=resolved if isinstance(resolved, dict) else {},
        figures=_ordered((f for f in files if f.lower().endswith(".png")), FIGURE_CAPTIONS),
        videos=_ordered((f for f in files if f.lower().endswith(".mp4")), VIDEO_CAPTIONS),
    )


# ---------------------------------------------------------------------------------------------
# Verdicts (shared with compare)


def steps_requested(run: RunFolder) -> int | None:
    """Analytic steps the run asked for: from its check "analytic walk completes N steps" (which
    sees --steps), else gait_resolved.json's simulation.steps."""
    for c in run.metrics.get("checks") or []:
        name = str(get(c, "name", default=""))
        if name.startswith("analytic walk completes "):
            try:
                return int(name.split()[3])
            except (IndexError, ValueError):
                pass
    steps = get(run.resolved, "simulation", "steps")
    return steps if isinstance(steps, int) and not isinstance(steps, bool) else None


def analytic_walk_verdict(run: RunFolder) -> Verdict:
    an = run.metrics.get("analytic") or {}
    if not an:
        return Verdict("na", "Analytic walk", "not in metrics.json")
    req = steps_requested(run)
    done = an.get("steps_completed")
    of = f"{num(done)} of {num(req)}" if req is not None else num(done)
    violations = an.get("contact_violations") or []
    if an.get("fell"):
        return Verdict("bad", "Analytic walk", f"falls after {of} steps: {an.get('fall_reason') or 'no reason recorded'}")
    text = f"walks {of} steps (guard {an.get('guard', 'n/a')})"
    if violations:
        return Verdict("warn", "Analytic walk", f"{text}, but with {len(violations)} contact violation(s) recorded; first: {violations[0]}. "
                       "WARN, not FAIL: the analytic model holds the stance foot bilaterally, so the walk itself is valid; "
                       "whether the orbit is physical is the Physical gait verdict's")
    return Verdict("ok", "Analytic walk", text)


def mujoco_walk_verdict(run: RunFolder) -> Verdict:
    mj = run.metrics.get("mujoco")
    if mj is None:
        return Verdict("na", "MuJoCo walk", "not run (--no-mujoco)")
    if isinstance(mj, dict) and "skipped" in mj:
        return Verdict("na", "MuJoCo walk", f"skipped: {mj['skipped']}")
    if not isinstance(mj, dict):
        return Verdict("na", "MuJoCo walk", "no MuJoCo section")
    of = f"{num(mj.get('steps_completed'))} of {num(mj.get('steps_requested'))} footstrikes on the {mj.get('preset_label') or str(mj.get('preset', 'n/a')) + ' preset'}"
    if isinstance(mj.get("settings_warning"), str) and not mj.get("fell"):
        return Verdict("warn", "MuJoCo walk", f"walks {of}; {mj['settings_warning']}. WARN, not FAIL: the walk completed, but "
                       "its footstrikes are resolved more coarsely than the preset's")
    warnings = mj.get("warnings") or {}
    wtext = ""
    if warnings:
        wtext = "; MuJoCo warnings: " + ", ".join(f"{k} x{v}" for k, v in warnings.items()) if isinstance(warnings, dict) else f"; MuJoCo warnings: {warnings}"
    if mj.get("fell"):
        return Verdict("bad", "MuJoCo walk", f"falls after {of}: {mj.get('fall_reason') or 'no reason recorded'}{wtext}")
    if warnings:
        return Verdict("warn", "MuJoCo walk", f"walks {of}{wtext}. WARN, not FAIL: the walk completed; the warnings say where "
                       "MuJoCo had to cap or skip work (see docs/mujoco.md)")
    return Verdict("ok", "MuJoCo walk", f"walks {of}")


def invariance_verdict(run: RunFolder) -> Verdict:
    """Impact invariance: the impact maps the zero-dynamics manifold into itself. Without it the
    zero dynamics do not describe the closed loop (delta_zero² and the fixed point mean nothing)."""
    g = run.metrics.get("gait") or {}
    res = real(g.get("impact_invariance_residual"))
    if res is None:
        return Verdict("na", "Impact invariance", "not in metrics.json")
    if g.get("impact_invariant"):
        return Verdict("ok", "Impact invariance", f"yes: the impact maps the zero-dynamics manifold into itself (residual {num(res)} < {num(IMPACT_INVARIANCE_TOL)})")
    return Verdict("bad", "Impact invariance", f"no: residual {num(res)} ≥ {num(IMPACT_INVARIANCE_TOL)}; the impact throws the state off the "
                   "zero-dynamics manifold, so the zero dynamics do not describe the walk and their fixed point and δ² are not verdicts")


def invariant(run: RunFolder) -> bool:
    """False only when the gait is known not to be impact invariant."""
    return get(run.metrics, "gait", "impact_invariant", default=True) is not False


def zero_dynamics_verdict(run: RunFolder) -> Verdict:
    zd = run.metrics.get("zero_dynamics") or {}
    if not zd:
        return Verdict("na", "Zero-dynamics fixed point", "not in metrics.json")
    if not invariant(run):
        return Verdict("na", "Zero-dynamics fixed point", "not a verdict: the gait is not impact invariant (see Impact invariance)")
    d2 = num(zd.get("poincare_eigenvalue"))
    if not zd.get("fixed_point_exists"):
        return Verdict("bad", "Zero-dynamics fixed point", f"none: no periodic orbit (delta_zero² = {d2}, V_zero⁻ = {num(zd.get('V_zero_minus'))}, K = {num(zd.get('K'))})")
    orbit = f"period {num(zd.get('period_s'), 's')}, step {num(zd.get('step_length_m'), 'm')}, speed {num(zd.get('speed_mps'), 'm/s')}"
    if not zd.get("stable"):
        return Verdict("bad", "Zero-dynamics fixed point", f"exists but unstable: delta_zero² = {d2} ≥ 1 ({orbit})")
    return Verdict("ok", "Zero-dynamics fixed point", f"exists and is stable: delta_zero² = {d2} < 1 ({orbit})")


def largest_eigenvalue(run: RunFolder) -> float | None:
    eig = [abs(x) for x in (get(run.metrics, "analytic", "poincare_eigenvalues", default=[]) or []) if real(x) is not None]
    return max(eig) if eig else None


def poincare_verdict(run: RunFolder) -> Verdict:
    lam = largest_eigenvalue(run)
    if lam is None:
        why = "not computed"
        for c in run.metrics.get("checks") or []:
            if "Poincaré" in str(get(c, "name", default="")) and not get(c, "passed", default=True):
                why += f": {get(c, 'detail', default=c.get('name'))}"
                break
        else:
            if get(run.metrics, "analytic", "fell"):
                why += " (the analytic walk fell)"
            elif not get(run.metrics, "zero_dynamics", "fixed_point_exists"):
                why += " (no zero-dynamics fixed point)"
        return Verdict("na", "Full-order Poincaré map", why)
    if lam < 1.0:
        return Verdict("ok", "Full-order Poincaré map", f"stable: largest |eigenvalue| = {num(lam)} < 1")
    return Verdict("bad", "Full-order Poincaré map", f"unstable: largest |eigenvalue| = {num(lam)} ≥ 1")


BUDGET_CLOSURE_TOL = 0.002
"""The budget explains the gap when predicted and measured converged period gaps differ by at
most this (0.2 percentage points)."""
BUDGET_SHORT = {"impact_transient": "soft footstrike head start", "impact_ratio": "soft footstrike momentum",
                "stance_contact": "stance on soft contact", "control_sampling": "control sampling (ZOH)",
                "residual": "residual (unexplained)"}
"""The budget's contributions by name, on one line (plots.BUDGET_LABELS are the figure's)."""


def budget_available(b: Any) -> bool:
    """A gait budget that was formed (engine.budget.gait_budget: ``available`` true, or a folder
    written before the key existed, which only had budgets of converged walks)."""
    return isinstance(b, dict) and b.get("available", True) is not False and isinstance(b.get("contributions"), dict)


def convergence_text(b: dict) -> str:
    """How the walk's step periods converge, on one line: "converged after K footstrikes (rate
    R ± dR)", or "not converged after N footstrikes: period gap extrapolated X ± Y %; walk at
    least M footstrikes" (hzd.convergence.converged)."""
    rate, d_rate = real(b.get("convergence_rate")), real(b.get("convergence_rate_uncertainty"))
    assumed = real(b.get("convergence_rate_assumed"))
    if rate is not None:
        rate_text = f"rate {rate:.3g}" + (f" ± {d_rate:.2g}" if d_rate is not None else "")
    elif assumed is not None:
        rate_text = f"rate {assumed:.3g} assumed, too few steps to fit it"
    else:
        rate_text = "rate n/a"
    if b.get("converged"):
        k = b.get("steps_to_converge")
        return f"converged after {num(k)} footstrikes ({rate_text})"
    n = b.get("footstrikes")
    x, dx = real(b.get("period_gap_extrapolated")), real(b.get("period_gap_extrapolated_uncertainty"))
    if x is None:
        extra = "no extrapolation (too few steps)"
    else:
        extra = f"period gap extrapolated {100 * x:+.2f}" + (f" ± {100 * dx:.2f} %" if dx is not None else " % (uncertainty n/a)")
    need = b.get("footstrikes_needed")
    walk = f"; walk at least {need} footstrikes" if isinstance(need, int) and not isinstance(need, bool) else "; walk longer"
    return f"not converged after {num(n)} footstrikes: {extra} ({rate_text}){walk}"


def budget_unavailable_text(b: dict) -> str:
    """Why a walk has no gait budget, on one line: the convergence text of a walk that has not
    converged, else the budget's reason (a walk that bounces or falls off the orbit)."""
    if not b.get("converged"):
        return convergence_text(b)
    return f"{convergence_text(b)}, but the budget is n/a: {b.get('reason') or 'no reason recorded'}"


def gait_level_verdict(run: RunFolder) -> Verdict:
    """How far MuJoCo's limit cycle is from the HZD orbit, and whether the budget explains it. A
    walk that has not converged is not called a limit cycle and gets no closure verdict."""
    label = "MuJoCo's limit cycle vs the HZD orbit"
    b = get(run.mujoco, "gait_budget")
    if not isinstance(b, dict):
        return Verdict("na", label, "no converged walk to measure (the MuJoCo walk fell, was too short, or did not run)")
    if not budget_available(b):
        walk_label = "MuJoCo's walk vs the HZD orbit"
        if not b.get("converged"):
            return Verdict("warn", walk_label, f"{convergence_text(b)}; no limit cycle to measure, so no budget and no closure "
                           "verdict. WARN, not FAIL: the walk is too short for its limit cycle, not wrong (--steps or mujoco.steps)")
        return Verdict("na", walk_label, f"budget n/a: {b.get('reason') or 'no reason recorded'} ({convergence_text(b)})")
    gap = real(b.get("period_gap_measured"))
    speed = real(b.get("speed_gap_measured"))
    if gap is None or speed is None:
        return Verdict("na", label, "the walk did not converge to a limit cycle")
    parts = ", ".join(f"{BUDGET_SHORT[k]} {100 * v:+.2f}" for k, v in (b.get("contributions") or {}).items()
                      if k in BUDGET_SHORT and real(v) is not None)
    pace = f"{100 * abs(speed):.2f} % {'faster' if speed > 0 else 'slower'}"
    conv = convergence_text(b) if "converged" in b else f"converged after {num(b.get('steps_to_converge'))} steps"
    text = (f"MuJoCo's limit cycle is {pace} (period {100 * gap:+.2f} % ± "
            f"{100 * (real(b.get('period_gap_measured_uncertainty')) or 0):.2f}), {conv}; budget of the period gap [points]: {parts}")
    closure = real(b.get("closure"))
    if closure is not None and abs(closure) <= BUDGET_CLOSURE_TOL:
        return Verdict("ok", label, f"{text}; explained to {100 * abs(closure):.2f} points")
    if closure is None:
        return Verdict("na", label, f"{text}; the budget's closure is n/a")
    return Verdict("warn", label, f"{text}; the budget leaves {100 * closure:+.2f} "
                   f"points unexplained (more than {100 * BUDGET_CLOSURE_TOL:.1f}). WARN, not FAIL: the gap itself is "
                   "measured; it is its explanation that is incomplete")


def impact_verdict(run: RunFolder) -> Verdict:
    label = "MuJoCo vs ideal impact"
    mj = run.mujoco
    if mj is None:
        return Verdict("na", label, "no MuJoCo walk to compare")
    impacts = mj.get("impacts") or []
    summ = mj.get("summary") or {}
    worst, med = summ.get("worst_velocity_error"), summ.get("median_velocity_error")
    if not impacts or worst is None:
        return Verdict("na", label, "no completed footstrike to compare")
    tol = real(mj.get("impact_tolerance")) or TOLERANCE_DEFAULT
    within = mj.get("impacts_within_tolerance")
    if within is None:
        within = worst <= tol
    text = f"post-impact velocity error worst {pct(worst)}, median {pct(med)} over {len(impacts)} footstrike(s)"
    two = summ.get("median_velocity_error_two_contact")
    if two is not None:
        text += f" (two-contact reference: median {pct(two)})"
    if within:
        return Verdict("ok", label, f"within tolerance: {text} ≤ {pct(tol)}")
    return Verdict("bad", label, f"outside tolerance: {text} > {pct(tol)}")


def sinking_verdict(run: RunFolder) -> Verdict:
    drops = get(run.metrics, "analytic", "stance_foot_drop_per_step_m", default=[])
    drop = mean(drops)
    mj = run.mujoco
    steady = get(mj, "summary", "steady_penetration_m")
    drift = get(mj, "summary", "hip_drift_per_step_m")
    parts = [f"analytic stance foot {mm(drop, 4)} lower per step (mean)"]
    if mj is not None:
        parts.append(f"MuJoCo mid-stance penetration {mm(steady)} (median over s from 1/4 to 3/4), hip drift {mm(drift)} per step")
    text = "; ".join(parts)
    if drop is None:
        return Verdict("na", "Sinking per step", text)
    if drop > SINK_TOL_M:
        return Verdict("bad", "Sinking per step", f"sinks: {text}")
    return Verdict("ok", "Sinking per step", f"no sinking: {text}")


def physical_reasons(metrics: dict) -> list[str]:
    """Why the zero-dynamics orbit is not physical, from the zero_dynamics section."""
    zd = metrics.get("zero_dynamics") or {}
    mu = real(zd.get("friction_mu")) or 0.6
    out = []
    fn = real(zd.get("min_normal_force_N"))
    if fn is not None and fn <= NORMAL_FORCE_TOL_N:
        out.append(f"normal force down to {num(fn, 'N')} (the stance foot would pull)")
    fr = real(zd.get("max_friction_ratio"))
    if fr is not None and fr > mu * (1.0 + FRICTION_TOL):
        out.append(f"friction ratio up to {num(fr)} > mu = {num(mu)}")
    imp = zd.get("impact_impulse_Ns")
    if isinstance(imp, list) and len(imp) == 2 and real(imp[0]) is not None and real(imp[1]) is not None:
        if imp[1] <= 0:
            out.append(f"impact impulse pulls (vertical {num(imp[1], 'N s')})")
        elif abs(imp[0]) > mu * (1.0 + FRICTION_TOL) * imp[1]:
            out.append(f"impact impulse outside the friction cone ({vec(imp, 'N s')})")
    lift = real(zd.get("trailing_foot_lift_velocity_mps"))
    if lift is not None and lift <= 0:
        out.append(f"trailing foot does not lift off ({num(lift, 'm/s')})")
    foot = get(metrics, "gait", "swing_foot_at_s1_m") or zd.get("swing_foot_at_s1_m")
    if isinstance(foot, list) and len(foot) == 2 and real(foot[1]) is not None and abs(foot[1]) >= FOOT_AT_S1_TOL_M:
        out.append(f"swing foot {mm(abs(foot[1]), 4)} {'below' if foot[1] < 0 else 'above'} the ground at s = 1")
    return out


def clearance_verdict(run: RunFolder) -> Verdict:
    """The swing foot against the ground along the zero-dynamics orbit (dense grid)."""
    zd = run.metrics.get("zero_dynamics") or {}
    before = real(zd.get("max_swing_penetration_before_midstance_m"))
    after = real(zd.get("min_swing_height_after_midstance_m"))
    if before is None and after is None:
        return Verdict("na", "Swing-foot clearance", "not evaluated (no zero-dynamics fixed point)")
    if after is not None and after < -GROUND_TOL_M:
        return Verdict("bad", "Swing-foot clearance", f"the swing foot goes {mm(-after)} below the ground after mid-stance, where it swings forward to the next footstrike")
    if before is not None and before > GROUND_TOL_M:
        return Verdict("warn", "Swing-foot clearance", f"the straight swing leg passes {mm(before)} below the ground before mid-stance (a scuff the "
                       "three-link model cannot avoid unless the legs are aligned at mid-stance); WARN, not FAIL: neither the analytic "
                       "guard nor the MuJoCo twin (swing foot without contact until mid-stance) sees it")
    return Verdict("ok", "Swing-foot clearance", f"above the ground all along the step, to {mm(GROUND_TOL_M, 4)}")


def physical_verdict(run: RunFolder) -> Verdict:
    if not invariant(run):
        return Verdict("na", "Physical gait", "not a verdict: the gait is not impact invariant, so its zero-dynamics orbit is not the walk")
    phys = get(run.metrics, "zero_dynamics", "physical")
    if phys is None:
        return Verdict("na", "Physical gait", "not evaluated (no zero-dynamics fixed point)")
    if phys:
        return Verdict("ok", "Physical gait", "yes: normal force positive and inside the friction cone, impulse pushing and inside the cone, trailing foot lifts off, foot on the ground at s = 1")
    reasons = physical_reasons(run.metrics)
    return Verdict("bad", "Physical gait", "no: " + ("; ".join(reasons) if reasons else "see the zero-dynamics table"))


def check_verdicts(run: RunFolder) -> list[Verdict]:
    checks = [c for c in (run.metrics.get("checks") or []) if isinstance(c, dict)]
    failed = [c for c in checks if not c.get("passed")]
    if not checks:
        return [Verdict("na", "Checks", "none recorded")]
    if not failed:
        return [Verdict("ok", "Checks", f"all {len(checks)} passed")]
    out = []
    for c in failed:
        detail = c.get("detail")
        out.append(Verdict("bad", "Check failed", f"{c.get('name', '?')}" + (f" ({detail})" if detail else "")))
    return out


def ablation_verdict(run: RunFolder) -> Verdict | None:
    """What each ingredient does to the gap, by experiment (--ablation), and how many of the
    budget's shares those walks confirm; None when the ladder did not run."""
    a = get(run.mujoco, "ablation")
    if not isinstance(a, dict):
        return None
    label = "What each ingredient does, by experiment"
    names = {"rigid_impact": "soft footstrike (tau -> 0)", "small_foot": "rolling foot", "law_through_footstrike": "law's reaction to the impact",
             "fine_timestep": "timestep", "control_every_step": "control sampling"}
    effects = ", ".join(f"{text} {100 * v:+.2f}" for n, text in names.items() if (v := real(get(a, n, "effect"))) is not None)
    ties = get(run.mujoco, "ablation_ties") or []
    confirmed = [t["share"] for t in ties if t.get("agrees")]
    ties_text = (f"; of the budget's shares, {len(confirmed)} of {len(ties)} match their ablation"
                 + (f" ({', '.join(confirmed)})" if confirmed else "") + ", the rest are by definition") if ties else ""
    limit, d_limit = real(a.get("rigid_limit")), real(a.get("rigid_limit_uncertainty"))
    text = (f"effects on the period gap [points]: {effects}; interaction {100 * (real(a.get('interaction')) or math.nan):+.2f}; "
            f"rigid limit (all ablated) {100 * (limit if limit is not None else math.nan):+.3f} ± {100 * (d_limit or math.nan):.3f} %{ties_text}")
    if not a.get("all_converged"):
        return Verdict("warn", label, f"{text}. WARN, not FAIL: some walks of the ladder did not converge (--steps)")
    return Verdict("ok", label, text)


def verdicts(run: RunFolder) -> list[Verdict]:
    return [
        gait_level_verdict(run),
        *([v] if (v := ablation_verdict(run)) is not None else []),
        impact_verdict(run),
        analytic_walk_verdict(run),
        mujoco_walk_verdict(run),
        invariance_verdict(run),
        zero_dynamics_verdict(run),
        poincare_verdict(run),
        sinking_verdict(run),
        physical_verdict(run),
        clearance_verdict(run),
        *check_verdicts(run),
    ]


