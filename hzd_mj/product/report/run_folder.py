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

from ...errors import SpecError
from ...hzd.gait import IMPACT_INVARIANCE_TOL
from ...tolerances import IMPACT_TOLERANCE
from .document import TINY_M, Verdict, get, mean, mm, num, pct, read_regular_file, real, vec  # noqa: F401  (TINY_M: compare's)
from ..run.metrics import FOOT_AT_S1_TOL_M, FRICTION_TOL, GROUND_TOL_M, NORMAL_FORCE_TOL_N

__all__ = [
    "BUDGET_CLOSURE_TOL", "BUDGET_SHORT", "FIGURE_CAPTIONS", "FIGURE_TITLES", "MUJOCO_SINK_TOL_M", "SINK_TOL_M", "VIDEO_CAPTIONS",
    "analytic_walk_verdict", "budget_available", "budget_unavailable_text", "check_verdicts", "convergence_text", "clearance_verdict", "invariance_verdict", "invariant", "impact_verdict", "largest_eigenvalue", "load_run",
    "mujoco_walk_verdict", "physical_reasons", "physical_verdict", "poincare_verdict", "RunFolder",
    "mujoco_sinking_verdict", "sinking_verdict", "steps_requested", "verdicts", "zero_dynamics_verdict",
]

# ---------------------------------------------------------------------------------------------
# Known files of a run folder

FIGURE_CAPTIONS: dict[str, str] = {
    "ghost_lag.png": (
        "A still of the video at MuJoCo's last footstrike, closer in: MuJoCo's biped solid, the analytic walk as the translucent "
        "ghost at the same time into the step, placed on MuJoCo's stance foot. MuJoCo's new foot touches the ground while the "
        "ghost's swing foot is still in the air: MuJoCo's step is shorter (the converged period gap, in the summary); the banner "
        "says by how many ms and how high the ghost's foot still is (metrics.json video.ghost_lag_png)."
    ),
    "zero_dynamics_limit_cycle.png": (
        "Zero dynamics. Left: the periodic orbit (θ = q1 [rad] against dθ/dt [rad/s]) with the impact jump (red "
        "dashed), and one step from a pre-impact speed dθ⁻ 20 % lower (purple dash-dot) and 20 % higher (green "
        "dashed), each converging towards the orbit. Right: the zero-dynamics potential V_zero(θ) [kg² m⁴/s²] with "
        "its maximum K (red dotted), and the post-impact level δ₀²ζ⁻ (ζ = σ²/2) of the orbit (black, its margin over "
        "K marked) and of the two neighbouring steps (their colours): a step goes on while ζ = δ₀²ζ⁻ - V_zero(θ) > 0,"
        " so it reaches the next impact only if its level clears K."
    ),
    "phase_portrait_q1.png": (
        "Analytic full-order closed loop: phase portrait of the stance-leg angle q1 [rad] against dq1/dt [rad/s] over"
        " the zero-dynamics orbit (thick grey). A walk whose steps coincide (one started on the fixed point) is one "
        "black line; otherwise each step is its own line, coloured by step (colour bar)."
    ),
    "phase_portrait_q1_mujoco.png": (
        "MuJoCo walk: one dashed line per stance, coloured by its step (colour bar; the line breaks over each "
        "footstrike transient), over the analytic walk (black, one line: its steps coincide) and the zero-dynamics "
        "orbit (thick grey), q1 [rad] against dq1/dt [rad/s]. Step 1 starts on the analytic orbit; the later stances "
        "settle onto MuJoCo's own limit cycle."
    ),
    "joints_and_torques.png": (
        "Analytic walk: joint angles q1 (absolute), q2, q3 (relative) [rad] and the stance and swing "
        "hip motor torques [N m] over time; grey lines are the impacts."
    ),
    "joints_and_torques_mujoco.png": (
        "MuJoCo walk, step by step: joint angles [rad], hip motor torques [N m] and the stance normal force [N] "
        "against the time since each footstrike (colour: step), over the analytic walk's converged step (black "
        "dashed). Steps are counted from the walk's start: step 1 runs from the analytic fixed point to the first "
        "footstrike and each footstrike begins the next, so N footstrikes make N + 1 steps, the last cut by the "
        "walk's end (the title says how many of each). Torque and force axes are scaled to the stance; the clipped "
        "spikes at t = 0 are the control tick that samples the state in the middle of a footstrike: its torque, up to"
        " several hundred N m for 1 ms, grows with how far into the impulse the tick falls, like the force sample "
        "beside it. Red crosses: stance ticks where the normal force is 0 N, the foot out of contact. MuJoCo's "
        "contact leaves out the rolling foot's centripetal acceleration (dJ/dt) v, so a loaded foot with no impact "
        "penetration left hovers at the edge of contact, nanometres deep (docs/validation.md section 4). That is all "
        "of step 1, which starts on the analytic fixed point exactly on the ground with no footstrike behind it, and "
        "the last few ms of a few later stances, once their footstrike's penetration has recovered; in between, the "
        "footstrike's penetration keeps the contact closed. These zero samples make nearly all of step 1's "
        "normal-force RMS error in the stance table. A longer run of 0 N ticks is a foot off the ground (a fall, a "
        "bounce); the note under the title says which is which."
    ),
    "ground_force_analytic.png": (
        "Analytic ground reaction force on the stance foot: normal Fn and tangential Ft [N], and the "
        "friction ratio |Ft|/Fn against mu."
    ),
    "ground_force_mujoco.png": (
        "MuJoCo stance-foot contact force: normal and tangential [N], with the analytic converged step laid from each"
        " footstrike (dashed, up to MuJoCo's last sample), and the friction ratio |Ft|/Fn against μ, the friction "
        "coefficient of the model walked (the foot on the floor, as MuJoCo mixes them: mujoco.effective_contact), not"
        " the gait's design limit. The axis shows the stance force; footstrike peaks above it are marked at the top "
        "edge (red triangles) with their range in the legend: their heights vary only with where the 1 ms log samples"
        " fall within the few-ms transient. Red crosses: stance samples at 0 N, the foot out of contact at the edge "
        "of contact (step 1, which no footstrike pressed into the ground, and a few ticks at the end of later "
        "stances; the note beside the legend and joints_and_torques_mujoco.png say why), or, in a longer run, off the"
        " ground."
    ),
    "feet_heights_analytic.png": (
        "Analytic feet heights [cm]: the swing foot above the stance foot, and the stance foot in the "
        "world (below 0 is the seed's sinking)."
    ),
    "poincare.png": (
        "Full-order Poincaré map of the analytic closed loop. Left: eigenvalues of its Jacobian against the unit "
        "circle, with the zero dynamics' δ₀² (red cross). Middle: every eigenvalue's magnitude (log scale; the small "
        "ones are one dot at the circle's centre on the left). Right: distance to the fixed point after a "
        "perturbation (torso +0.05 rad, dq1 10 % slower), normalized by the first, against δ₀²ᵏ drawn through the "
        "last step (the slowest mode). The distance is Euclidean in the section's z = (q2, q3, dq1, dq2, dq3). Within"
        " the first step the controller removes the perturbation's part off the orbit's manifold (the other "
        "eigenvalues are near 0); what is left lies on the slow mode along the orbit, whose eigenvector is mostly the"
        " swing-leg rate dq2 (the note gives by how much), so the distance rises at k = 1 before it shrinks by δ₀² "
        "per step. No MuJoCo footstrike is in this figure."
    ),
    "impact_forces.png": (
        "MuJoCo footstrikes, coloured by footstrike (colour bar). Left: normal force on the new stance foot [N] "
        "against time after first contact [ms] (dashed: end of the transient). Right: running normal impulse [N s], "
        "MuJoCo (solid) against the ideal impulse plus the weight carried (dotted). The contact's solref (τ, ζ), (1 "
        "ms, 10) at the validation preset, sets the shape: its damping term (b = 2/τ) stops the foot's approach with "
        "a force that decays as exp(-2t/τ), a time constant of τ/2 = 0.5 ms (the fitted value is in the title), so "
        "the transient is over in about 3.5 ms. Its spring term is weak against it (k τ² = 1/ζ² = 0.01), so the "
        "penetration the footstrike leaves recovers only on the slow mode, with a time constant of 2ζ²τ = 0.2 s "
        "(penetration_and_hip.png). Black dots: the control ticks inside the window, where the held hip torque steps;"
        " the kinks in the curves are there, 1 ms apart. Where the first tick falls in the impulse differs from "
        "footstrike to footstrike (the contact instant is not on the control grid): a tick early in the impulse (a "
        "few tenths of a ms after contact) samples the state mid-footstrike and answers with a large torque, so those"
        " footstrikes end with a larger impulse (the spread on the right) and the largest closed-loop error in "
        "impact_comparison.png."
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
        "MuJoCo against the ideal impact, footstrike by footstrike, after the contact transient. Left: post-impact "
        "velocity error [%] (kinetic-energy metric) against the plastic impact map and the two-contact rigid impact, "
        "with the tolerance that applies to them. Middle, on its own axis and with no tolerance: the closed-loop "
        "error against the ideal state carried to the transient's end by the control law, which also holds the "
        "controller's response over the transient and so is larger, most where the first control tick falls early in "
        "the impulse (impact_forces.png). Right: kinetic energy lost, MuJoCo against the ideal [% off 1]."
    ),
    "penetration_and_hip.png": (
        "MuJoCo, step by step against the time since each footstrike (colour: step): stance-foot penetration [µm] "
        "(log scale, floored at 1 nm) and hip height [m] over the analytic walk's converged step (dashed). Each "
        "footstrike presses the new stance foot about 0.75 mm into the ground; the overdamped contact lets it out "
        "over the stance on its slow mode (time constant 2ζ²τ, 0.2 s at the validation preset), down to the edge of "
        "contact (a fraction of a µm) near the step's end. Step 1 began on the analytic fixed point with no "
        "footstrike, so its foot stays at the edge of contact all through it."
    ),
}
"""Caption of every figure the run stage writes; figures not listed here appear under their file name."""

FIGURE_TITLES: dict[str, str] = {
    "ghost_lag.png": "MuJoCo's last footstrike, the analytic walk as a ghost",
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
    "penetration_and_hip.png": "Penetration after each footstrike and hip height, MuJoCo",
}
"""Short titles (alt text, Markdown image text)."""

VIDEO_CAPTIONS: dict[str, str] = {
    "mujoco.mp4": ("The MuJoCo walk in real time, the camera following the centre of mass; the analytic walk as a ghost, "
                   "the contact forces as orange bars beside the feet (0.5 m per body weight up to one weight, then 0.5 m more per "
                   "factor of ten, so a footstrike's tens of weights show unclipped), simulated time, stance force "
                   "and penetration on every frame. A walk that falls ends on a held frame that says why."),
    "impact_slowmo.mp4": ("A footstrike in slow motion: render.slowmo_factor (default 20x) slower around it, and 667x slower (50 µs per frame) from 1 ms before "
                          "the first contact to 2 ms after the transient's end (at most 15 ms of it: a transient that never settles is shown that far, "
                          "and the banner says how long it lasts), with the time since the first contact on every frame. Each force bar stands "
                          "on the side of its foot away from that foot's leg, so the contact itself stays in view."),
}

SINK_TOL_M = 1e-6
"""An analytic stance foot that ends a step more than this below the old one is 'sinking'."""
MUJOCO_SINK_TOL_M = 1e-6
"""A MuJoCo stance foot whose end-of-stance penetration grows more than this per step is
'sinking'; a hip that drifts more than this per step without it is a gait still changing."""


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
    files with one name only. A listed name that is a symbolic link or a hard link (a file with
    a second name, possibly a user's) is a one-line SpecError: never read through."""
    from ...folders import written_files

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
        if stat.S_ISLNK(st.st_mode) or (stat.S_ISREG(st.st_mode) and st.st_nlink > 1):
            what = "a symbolic link" if stat.S_ISLNK(st.st_mode) else f"a hard link ({st.st_nlink} names)"
            raise SpecError(f"report: {run_dir / name} is {what}; a report reads only the run's own files, never"
                            " through a link: move it away")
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
    tol = real(mj.get("impact_tolerance")) or IMPACT_TOLERANCE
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
    """The seed's sinking, on the analytic walk: each new stance foot lower than the old one."""
    drops = get(run.metrics, "analytic", "stance_foot_drop_per_step_m", default=[])
    drop = mean(drops)
    label = "Sinking per step (analytic)"
    text = f"analytic stance foot {mm(drop, 4)} lower per step (mean; tolerance {mm(SINK_TOL_M)})"
    if drop is None:
        return Verdict("na", label, text)
    if drop > SINK_TOL_M:
        return Verdict("bad", label, f"sinks: {text}")
    return Verdict("ok", label, f"no sinking: {text}")


def mujoco_sinking_verdict(run: RunFolder) -> Verdict | None:
    """MuJoCo's own sinking: a stance foot that sinks ends each stance deeper than the last.

    The penetration at the end of each stance (just before the next footstrike) is the measure:
    its growth per step against MUJOCO_SINK_TOL_M. The hip's drift per step is reported beside
    it, and named for what it is when the two disagree: a gait that is still converging, or
    falling, moves the hip without any sinking."""
    mj = run.mujoco
    if mj is None:
        return None
    label = "MuJoCo stance-foot sinking"
    summ = mj.get("summary") or {}
    growth, end = real(summ.get("end_penetration_growth_per_step_m")), real(summ.get("end_penetration_m"))
    drift = real(summ.get("hip_drift_per_step_m"))
    if growth is None:
        return Verdict("na", label, "fewer than two stances ended by a footstrike")
    text = (f"end-of-stance penetration {mm(end)} (median), growing {mm(growth)} per step (tolerance {mm(MUJOCO_SINK_TOL_M)}); "
            f"hip drift {mm(drift)} per step; mid-stance penetration {mm(real(summ.get('steady_penetration_m')))}")
    if growth > MUJOCO_SINK_TOL_M:
        return Verdict("bad", label, f"sinks: {text}")
    if drift is not None and abs(drift) > MUJOCO_SINK_TOL_M:
        why = "the walk falls" if mj.get("fell") else "the gait is still converging"
        return Verdict("warn", label, f"{text}. WARN, not FAIL: no sinking (the foot's penetration does not grow), but the hip height "
                                      f"changes {mm(drift)} per step: {why}")
    return Verdict("ok", label, f"no sinking: {text}")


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
        *([v] if (v := mujoco_sinking_verdict(run)) is not None else []),
        physical_verdict(run),
        clearance_verdict(run),
        *check_verdicts(run),
    ]


