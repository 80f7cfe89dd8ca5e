"""The run pipeline: every stage of ``python -m hzd_mj.run`` for one gait file, written into a
folder (``run``), plus the summary table. The command line is ``hzd_mj.run``."""

from __future__ import annotations

import copy
import json
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, NamedTuple, cast

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering; must precede the first mujoco import

from ... import __version__
from ...errors import NoFixedPointError, SpecError
from ...hzd import poincare, zero_dynamics
from ...hzd.gait import IMPACT_INVARIANCE_TOL, BezierGait
from ...hzd.simulate import HybridResult, SimulationParams, pre_impact_start, simulate
from ...hzd.zero_dynamics import ZeroDynamics
from ...model import kinematics
from ...records.base import ABSENT
from ...records.metrics import Check
from ...tolerances import IMPACT_TOLERANCE
from . import metrics
from ..figures import plots, walk_figures
from ..input.gait_file import RunSpec, resolve_gait, resolved_gait_file
from ..interrupts import raise_pending
from ..figures.render_settings import threaded_gl
from ..report.verdicts import verdicts
from .staging import Background, StageClock, video_stage
from .summary import environment

if TYPE_CHECKING:  # the engine imports mujoco: a run without the MuJoCo stages never does
    from ...engine.api import WalkResult

__all__ = [
    "check_budget", "engine_ablation", "engine_metrics", "environment", "mujoco_stage", "MujocoStage", "Options", "Progress",
    "run", "RunOutcome", "write_json",
]


@dataclass
class Options:
    """What the command line asks of ``run`` beyond the gait file: ``steps`` (--steps: caps both
    walks; None: the file's), ``mujoco`` (False: --no-mujoco), ``video`` (False: --no-video, or
    no offscreen rendering), ``video_required`` (--video or a "render" section: a video not
    rendered is a failed check), ``quiet``, ``stage`` and ``ablation``."""

    steps: int | None = None
    mujoco: bool = True
    video: bool = True
    video_required: bool = False
    quiet: bool = False
    stage: object = None  # called with each stage's name (cli.Stage: named in an internal-error line)
    ablation: str | None = None  # None, or the ablation ladder's subsets ("singles", "all")

    def enter(self, name: str) -> None:
        """Tell ``stage`` (when callable) that the run enters stage ``name``."""
        if callable(self.stage):
            self.stage(name)


def write_json(path: Path, value) -> None:
    """``value`` as indented JSON (NaN and infinities as null: metrics.json_safe).

    Args:
      path: the file written (UTF-8, replaced if there).
      value: numbers, arrays, and dicts, lists and tuples of them.
    """
    path.write_text(json.dumps(metrics.json_safe(value), indent=2) + "\n", encoding="utf-8")


@dataclass
class Progress:
    """Stage and loop progress on stderr (silent with --quiet)."""

    quiet: bool = False
    t0: float = field(default_factory=time.perf_counter)

    def stage(self, text: str) -> None:
        """One line, ``text`` after the time since ``t0`` [s]; a pending signal is raised first."""
        raise_pending()
        if not self.quiet:
            print(f"[{time.perf_counter() - self.t0:6.1f} s] {text}", file=sys.stderr, flush=True)

    def loop(self, label: str):
        """A ``report(k, n)`` for a loop's progress ("``label`` k/n"): on a terminal one line
        rewritten in place, else a line per tenth of ``n``; a pending signal is raised first."""
        tty = sys.stderr.isatty()

        def report(k: int, n: int) -> None:
            raise_pending()
            if self.quiet:
                return
            if tty:
                self._open = k < n
                print(f"\r           {label} {k}/{n}", end="\n" if k == n else "", file=sys.stderr, flush=True)
            elif k == n or k % max(1, n // 10) == 0:
                print(f"           {label} {k}/{n}", file=sys.stderr, flush=True)

        return report

    def end_loop(self) -> None:
        """End a terminal's loop line that stopped before k = n (a walk that fell)."""
        if not self.quiet and getattr(self, "_open", False):
            self._open = False
            print(file=sys.stderr, flush=True)


@dataclass
class RunOutcome:
    """What ``run`` returns: ``metrics``, metrics.json's content (JSON-safe, docs/metrics.md),
    and ``exit_code``, 0 when every check passed, else 1 (README: "Verdicts and exit codes")."""

    metrics: dict
    exit_code: int


def run(spec: RunSpec, out_dir: Path, options: Options, progress: Progress | None = None) -> RunOutcome:
    """Run every stage for ``spec`` and write the run folder's files into ``out_dir``: the gait
    design (``design_stage``), the analytic walk and its Poincaré analysis (``analytic_stage``),
    the physical walk with its figures, ablation and video (``physical_stage``), then
    metrics.json's record (``records.metrics.Metrics``) with a failed check for every FAIL verdict.

    Args:
      spec: the parsed gait file.
      out_dir: the folder written (the run's temporary folder; metrics.json and the report are
        the caller's).
      options: the command line's choices.
      progress: where progress goes (None: nowhere).
    Returns:
      The metrics and the exit code. Raises ``SpecError`` for a run too large to finish here
      (``check_budget``), ``NoFixedPointError`` for a fixed-point start without a fixed point.
    """
    progress = progress or Progress(quiet=True)
    spec = spec.with_steps(options.steps)  # --steps caps both walks
    checks: list[Check] = []
    clock = StageClock()
    design = design_stage(spec, out_dir, options, progress, clock)
    analytic = analytic_stage(spec, design, out_dir, options, progress, clock, checks)
    physical = physical_stage(spec, analytic, out_dir, options, progress, clock, checks)
    clock.mark(None)
    sim = spec.simulation
    out = metrics.json_safe({
        "hzd_mj_version": __version__,
        "name": spec.name,
        "gait_form": spec.gait.form,
        "model": spec.model.as_dict(),
        "controller": {"kp": spec.controller.kp, "kd": spec.controller.kd},
        "start": {"dq1_minus": analytic.dq1_minus, "from": "fixed_point" if sim.start == "fixed_point" else "file"},
        "simulation": design.resolved_file["simulation"],
        "gait": {**analytic.gait, "dq1_minus_nominal": design.resolved.dq1_minus_nominal},
        "optimization": design.optimization,
        "zero_dynamics": analytic.zero_dynamics,
        "analytic": metrics.analytic_metrics(analytic.result, sim.guard, analytic.fixed_point, analytic.distances,
                                             steps_requested=sim.steps),
        **({"engine": physical.engine} if physical.engine is not None else {}),
        "mujoco": physical.walk if spec.engine is None else None,
        **({spec.engine_name: physical.walk} if spec.engine is not None else {}),
        "video": physical.video,
        "checks": [],
        "stage_wall_time_s": clock.times,
        "environment": environment(),
    })
    checks += verdict_checks(out, checks)
    record = metrics.as_record({**out, "checks": [c.as_dict() for c in checks]})
    return RunOutcome(metrics=record.as_dict(), exit_code=0 if all(c.passed for c in record.checks) else 1)


@dataclass
class Design:
    """The gait design stage's result (``design_stage``)."""

    resolved: Any
    """The explicit gait (``gait_file.ResolvedGait``)."""
    resolved_file: dict
    """gait_resolved.json's content."""
    optimization: dict | None
    """metrics.json's ``optimization`` (an optimize gait's), else None."""


def design_stage(spec: RunSpec, out_dir: Path, options: Options, progress: Progress, clock: StageClock) -> Design:
    """The gait: resolved (optimized when the form asks), written as gait_resolved.json (and
    gait_optimized.json for an optimize gait)."""
    clock.mark("gait design")
    options.enter("gait design")
    progress.stage(f"gait design ({spec.gait.form})")
    resolved = resolve_gait(spec.gait, spec.model)
    resolved_file = resolved_gait_file(spec, resolved.gait, resolved.dq1_minus_nominal)
    write_json(out_dir / "gait_resolved.json", resolved_file)
    opt = None
    if resolved.optimization is not None:
        r = resolved.optimization
        opt = {
            "cost_u2": r.cost_u2,
            "start_cost_u2": r.start_cost_u2,
            "start_violation": r.start_violation,
            "iterations": r.iterations,
            "evaluations": r.evaluations,
            "message": r.message,
            "max_constraint_violation": r.max_violation,
            "constraint_points": r.constraint_points,
            "dtheta_minus": r.dtheta_minus,
        }
        write_json(out_dir / "gait_optimized.json", resolved_file)
        progress.stage(f"  optimized in {r.wall_time_s:.2f} s ({r.iterations} iterations): J = {r.cost_u2:.1f} N^2 m^2 s")
    return Design(resolved, resolved_file, opt)


@dataclass
class AnalyticStage:
    """The analytic stage's result (``analytic_stage``): the zero dynamics, the full-order walk
    and its Poincaré analysis, and their metrics.json sections."""

    gait_curve: BezierGait
    zd: ZeroDynamics
    gait: dict
    """metrics.json's ``gait`` (without the pipeline's dq1_minus_nominal)."""
    zero_dynamics: dict
    """metrics.json's ``zero_dynamics``."""
    dq1_minus: float
    """The pre-impact stance-leg rate the walks start from [rad/s]."""
    result: HybridResult
    fixed_point: Any
    """The full-order Poincaré fixed point (``poincare.fixed_point``), or None."""
    distances: Any
    """The perturbed start's distances to it, or None."""


def analytic_stage(spec: RunSpec, design: Design, out_dir: Path, options: Options, progress: Progress, clock: StageClock,
                   checks: list[Check]) -> AnalyticStage:
    """The zero dynamics, the full-order analytic walk from the start, its Poincaré analysis, and
    trajectory_analytic.npz; each verdict it backs a check appended to ``checks``."""
    params, sim, gait = spec.model, spec.simulation, design.resolved.gait
    options.enter("zero dynamics")
    clock.mark("zero dynamics")
    progress.stage("zero dynamics")
    zd = zero_dynamics.analyze(gait, params)
    check_budget(spec, zd.period_s if zd.fixed_point_exists else None, options)
    zd_metrics = metrics.zero_dynamics_metrics(zd, sim.mu)
    g_metrics = metrics.gait_metrics(gait, params)
    checks.append(check(f"gait impact invariant (residual < {IMPACT_INVARIANCE_TOL:g})", g_metrics["impact_invariant"],
                        verdict="Impact invariance"))
    checks.append(check("zero-dynamics fixed point exists", zd.fixed_point_exists, verdict="Zero-dynamics fixed point"))
    checks.append(check("zero-dynamics fixed point stable", zd.stable, verdict="Zero-dynamics fixed point"))
    if zd.fixed_point_exists:
        checks.append(check("physical gait (contact, impulse, lift-off, foot on ground at s = 1)", zd_metrics["physical"],
                            verdict="Physical gait"))

    if sim.start == "fixed_point":
        if not zd.fixed_point_exists:
            raise NoFixedPointError(
                "gait: the zero dynamics have no periodic orbit, so there is no fixed point to start from; "
                'set simulation.start to {"dq1_minus": value} to simulate anyway'
            )
        dq1_minus = zd.dtheta_minus
    else:
        dq1_minus = float(sim.start)
    q0, dq0 = pre_impact_start(gait, dq1_minus)

    options.enter("full-order simulation")
    clock.mark("analytic walk")
    progress.stage(f"full-order simulation ({sim.steps} steps, guard {sim.guard})")
    result = simulate(gait, params, spec.controller, sim, q0, dq0, progress=progress.loop("step"))
    if result.fell:
        progress.end_loop()
        progress.stage(f"  fell: {result.fall_reason}")
    checks.append(check(f"analytic walk completes {sim.steps} steps", not result.fell, result.fall_reason, verdict="Analytic walk"))

    fp = None
    distances = None
    if not result.fell and zd.fixed_point_exists:
        options.enter("Poincaré analysis")
        clock.mark("Poincaré analysis")
        progress.stage("Poincaré analysis of the full-order map")
        start = result.steps[-1]
        assert start.q_minus is not None and start.dq_minus is not None  # a walk that did not fall finished its last step
        try:
            fp = poincare.fixed_point(gait, spec.controller, params, sim, start.q_minus, start.dq_minus)
            delta = np.array([0.0, 0.05, 0.1 * abs(fp.z[2]), 0.0, 0.0])  # torso +0.05 rad, dq1 10% slower
            distances = poincare.perturbation_test(gait, spec.controller, params, sim, fp, delta, steps=10)
            checks.append(check("full-order Poincaré map stable", fp.stable, verdict="Full-order Poincaré map"))
        except NoFixedPointError as err:
            checks.append(check("full-order Poincaré fixed point", False, str(err), verdict="Full-order Poincaré map"))

    options.enter("figures")
    clock.mark("analytic trajectory")
    progress.stage("figures")
    hip_world = result.stance_foot_world + kinematics.points(result.q, params)["hip"]
    np.savez_compressed(
        out_dir / "trajectory_analytic.npz",
        t=result.t,
        q=result.q,
        dq=result.dq,
        u=result.u,
        motor_torque=result.motor_torque,
        y=result.y,
        dy=result.dy,
        ground_force=result.ground_force,
        stance_foot_world=result.stance_foot_world,
        hip_world=hip_world,
        step_index=result.step_index,
    )
    return AnalyticStage(gait, zd, g_metrics, zd_metrics, dq1_minus, result, fp, distances)


def analytic_figures(spec: RunSpec, analytic: AnalyticStage, out_dir: Path) -> None:
    """The analytic walk's figures (the zero dynamics' limit cycle, the phase portrait, joints
    and torques, ground force, feet heights, and the Poincaré map's when it was found)."""
    result, zd, fp = analytic.result, analytic.zd, analytic.fixed_point
    plots.zero_dynamics_cycle(zd, out_dir / "zero_dynamics_limit_cycle.png")
    plots.phase_portrait(result.t, result.q, result.dq, result.step_index, zd, out_dir / "phase_portrait_q1.png")
    plots.joints_and_torques(result.t, result.q, result.motor_torque, result.step_index, out_dir / "joints_and_torques.png")
    plots.ground_force(result.t, result.ground_force, spec.simulation.mu, out_dir / "ground_force_analytic.png")
    swing_height = kinematics.swing_foot(result.q, spec.model)[:, 1]
    plots.foot_height_and_drop(result.t, swing_height, result.stance_foot_world[:, 1], out_dir / "feet_heights_analytic.png")
    if fp is not None:
        assert analytic.distances is not None  # set right after fp (perturbation_test stops early, it does not raise)
        plots.poincare(fp.eigenvalues, zd.poincare_eigenvalue, analytic.distances, out_dir / "poincare.png", jacobian=fp.jacobian)


@dataclass
class PhysicalStage:
    """The physical walk's stage result (``physical_stage``): its metrics.json sections."""

    walk: dict | None
    """The walk's section (under the engine's name), None when no walk ran (--no-mujoco)."""
    video: dict | None
    """metrics.json's ``video``."""
    engine: dict | None
    """metrics.json's ``engine`` (another engine than MuJoCo), else None."""


def physical_stage(spec: RunSpec, analytic: AnalyticStage, out_dir: Path, options: Options, progress: Progress, clock: StageClock,
                   checks: list[Check]) -> PhysicalStage:
    """The walk on the run's engine (``mujoco_stage``), the analytic figures while its video
    renders, the ablation ladder when asked, and the video; the analytic figures alone with
    --no-mujoco."""
    if not options.mujoco:
        clock.mark("analytic figures")
        analytic_figures(spec, analytic, out_dir)
        return PhysicalStage(None, None, None)
    zd, result = analytic.zd, analytic.result
    video_section = None
    options.enter(spec.engine_entry.label)
    clock.mark(f"{spec.engine_entry.label} walk")
    video_checks: list[Check] = []
    job: list[Background] = []

    def start_video(model, walked) -> None:  # right after the walk: the video overlaps the comparison and figures
        if options.video and threaded_gl():
            preload_video_modules()
            twin = (copy.copy(model), walked)
            job.append(Background(lambda stop: video_stage(spec, twin, result, out_dir, progress, video_checks,
                                                           options.video_required, stop)))

    try:
        mujoco_section, twin_run = mujoco_stage(spec, spec.simulation, analytic.gait_curve, zd, result, out_dir, progress, checks,
                                                start_video, clock)
        engine_record = engine_metrics(spec, mujoco_section)
        options.enter("figures")
        clock.mark("analytic figures")
        analytic_figures(spec, analytic, out_dir)  # while the video renders
        if options.ablation and mujoco_section is not None and twin_run is not None:
            options.enter("ablation")
            clock.mark("ablation ladder")
            footstrikes = ablation_footstrikes(spec, options)
            mujoco_section.update(ablation_stage(spec, zd, mujoco_section.get("gait_budget"), options.ablation, footstrikes,
                                                 out_dir, progress))
        if spec.roundoff_walks and mujoco_section is not None and twin_run is not None:
            options.enter("round-off ensemble")
            clock.mark("round-off ensemble")
            mujoco_section["roundoff"] = roundoff_stage(spec, zd, mujoco_section.get("gait_budget"), progress)
        if job:
            clock.mark("video (after the MuJoCo stage)")
            options.enter("video")
            video_section = job[0].join()
        elif options.video and twin_run is not None:  # a GL without offscreen threads (GLX): here, after the rest
            clock.mark("video")
            options.enter("video")
            video_section = video_stage(spec, twin_run, result, out_dir, progress, video_checks, options.video_required)
    except BaseException:
        for j in job:
            j.cancel()  # never leave a thread or a child writing into a folder that is about to be removed
        raise
    checks += video_checks
    return PhysicalStage(mujoco_section, video_section, engine_record)


def roundoff_stage(spec: RunSpec, zd, gait_budget: dict | None, progress: Progress) -> dict:
    """The round-off ensemble (``engine.experiments.roundoff``): ``spec.roundoff_walks`` MuJoCo
    walks of the run's length from the orbit, their velocities perturbed at 1e-12, as one fleet;
    metrics.json's ``mujoco.roundoff`` with the run's gap's uncertainty: the larger of the fit's
    and the ensemble's spread, and which. On another engine: skipped, with why."""
    from ...engine import api

    if spec.engine is not None:
        return {"skipped": f"the round-off ensemble walks MuJoCo's fleet; {spec.engine_entry.label} has none here"}
    walks, n = spec.roundoff_walks, spec.footstrikes
    progress.stage(f"round-off ensemble: {walks} MuJoCo walks of {n} footstrikes, their starts perturbed at 1e-12")
    loop = progress.loop("footstrike")
    out = api.roundoff_ensemble(zd, spec.controller, spec.model, spec.mujoco, walks, n, progress=loop)
    progress.end_loop()
    b = gait_budget or {}
    fit = b.get("period_gap_measured_uncertainty", b.get("period_gap_extrapolated_uncertainty"))  # a walk not converged: its fit's
    unc, source = api.combined_uncertainty(fit, out["spread"])
    return {**out, "fit_uncertainty": fit, "uncertainty": unc, "uncertainty_source": source}


def engine_ablation(label: str) -> str:
    """Why --ablation is refused on an engine without the capability (one line; ``label``: the
    engine's, "Drake")."""
    return ("--ablation: the ablation ladder walks MuJoCo without each of its ingredients (its contact's time constant, "
            f"the rolling foot, ...), which {label} does not have; run it with engine mujoco, and see "
            "sweeps/engines.json for each engine's convergence to the rigid limit")


def engine_metrics(spec: RunSpec, section: dict | None) -> dict | None:
    """metrics.json's ``engine`` for a walk on another engine than MuJoCo: its name, version and
    own settings; None for MuJoCo (whose version is ``environment.mujoco`` and whose settings
    are the ``mujoco`` section's, as in every folder written before other engines existed)."""
    if spec.engine is None:
        return None
    from dataclasses import asdict

    eff = (section or {}).get("effective_contact") or {}
    return {"name": spec.engine_name, "version": eff.get("version"), "settings": asdict(spec.engine)}


def ablation_footstrikes(spec: RunSpec, options: Options) -> int:
    """Footstrikes per walk of the ablation ladder: --steps, else mujoco.steps when larger than the
    ladder's default (24), else the default."""
    from ...engine import api

    return options.steps or max(api.ABLATION_FOOTSTRIKES, spec.mujoco_steps or 0)


def ablation_stage(spec: RunSpec, zd, gait_budget: dict | None, subsets: str, footstrikes: int, out_dir: Path,
                   progress: Progress) -> dict:
    """The ablation ladder of the run's gait on its settings (``engine.experiments.ablation``), ``footstrikes``
    per walk, each share of the budget beside the effect that tests it, and the figure; the keys
    for metrics.json's ``mujoco`` section (``ablation``, ``ablation_ties``)."""
    from ...engine import api

    cost = api.ablation_cost(spec.mujoco, zd.period_s, footstrikes, subsets)
    progress.stage(f"ablation ladder ({subsets}): {cost['walks']} MuJoCo walks of {cost['footstrikes']} footstrikes, "
                   f"{cost['physics_steps']:.3g} physics steps and {cost['control_updates']:.3g} control updates, "
                   f"about {cost['estimated_wall_s'] / 60:.0f} min (estimated from a 2-core machine's cost per step)")
    report = progress.loop("footstrike (all walks)")
    out = api.ablation_ladder(zd, spec.controller, spec.model, spec.mujoco, footstrikes=footstrikes, subsets=subsets, progress=report)
    out["cost"]["estimated"] = cost
    progress.end_loop()
    ties = api.ablation_ties(out, gait_budget)
    from ...records.metrics import Ablation, AblationTie
    from ..figures.ablation import ablation_effects

    where = "metrics.json as the run made it: "
    ablation_effects(Ablation.from_dict(metrics.json_safe(out), where, "ablation"),
                     tuple(AblationTie.from_dict(t, where, f"ablation_ties[{k}]") for k, t in enumerate(metrics.json_safe(ties))),
                     out_dir / "ablation.png")
    return {"ablation": out, "ablation_ties": ties}


def preload_video_modules() -> None:
    """Import what the video thread needs here, in the main thread: mediapy imports IPython, and
    a thread importing it while matplotlib (main thread) looks for a half-imported IPython in
    sys.modules crashes matplotlib (found by benchmarks/bench.py). A missing module is the video
    stage's to report."""
    try:
        import imageio_ffmpeg  # noqa: F401
        import mediapy  # noqa: F401

        from ..figures import render  # noqa: F401
    except (ImportError, OSError):
        pass


def check(name: str, passed, detail: str | None | Any = ABSENT, *, verdict: str | Any = ABSENT) -> Check:
    """A check of the run (``records.metrics.Check``): ``passed`` as a bool (a numpy bool too);
    ``detail`` why it failed (None: no reason; left out: the check has no detail), ``verdict``
    the report verdict it backs."""
    return Check(name=name, passed=bool(passed), detail=detail, verdict=verdict)


def verdict_checks(out: dict, checks: list[Check]) -> list[Check]:
    """A failed check for every FAIL verdict that no failed check backs yet, so that every FAIL
    the report shows is a failed check and exit code 1 (README: "Verdicts and exit codes").

    Args:
      out: metrics.json as the run has made it so far (JSON-safe; its checks are ``checks``).
      checks: the run's checks.
    """
    backed = {c.verdict for c in checks if not c.passed}
    added = []
    for v in verdicts(metrics.as_record({**out, "checks": [c.as_dict() for c in checks]})):
        if v.status == "bad" and v.label != "Check failed" and v.label not in backed:
            added.append(check(v.label, False, v.text, verdict=v.label))
            backed.add(v.label)
    return added


def check_budget(spec: RunSpec, period_s: float | None, options: Options) -> None:
    """Refuse, before the walks, a run that cannot finish here: its recorded samples, MuJoCo
    physics steps and video frames, estimated from the analytic period, against ``limits``.
    The message names the field to change and the estimate.

    Args:
      spec: the parsed gait file.
      period_s: the zero dynamics' period [s], or None (no orbit: ``simulation.max_step_time``
        per step instead).
      options: the command line's choices (--steps, --no-mujoco, --no-video, --ablation).
    Raises:
      SpecError: the run would not finish here.
    """
    from ...limits import MAX_ANALYTIC_SAMPLES, MAX_PHYSICS_STEPS, MAX_VIDEO_FRAMES

    sim = spec.simulation
    steps = sim.steps  # --steps is applied already (RunSpec.with_steps)
    per_step = period_s if period_s is not None and period_s > 0 else sim.max_step_time
    samples = steps * min(per_step * 1.5, sim.max_step_time) / sim.sample_dt
    if samples > MAX_ANALYTIC_SAMPLES:
        raise SpecError(
            f"simulation.sample_dt: {steps} steps of about {per_step:.3g} s at {sim.sample_dt:g} s spacing are about"
            f" {samples:.3g} samples, more than the {MAX_ANALYTIC_SAMPLES:.3g} this program keeps in memory;"
            " use a larger sample_dt or fewer steps")
    if not options.mujoco:
        return
    mj = spec.mujoco
    if options.ablation and not spec.engine_entry.capabilities.ablation:
        raise SpecError(engine_ablation(spec.engine_entry.label))
    if options.ablation:
        from ...engine import api

        why = api.ablation_problem(mj)  # run.py asks first; pipeline.run's other callers too
        if why is not None:
            raise SpecError(f"{why} (asked for by --ablation)")
        from ...limits import MAX_ABLATION_WALL_S

        footstrikes = ablation_footstrikes(spec, options)
        cost = api.ablation_cost(mj, per_step, footstrikes, options.ablation)
        if cost["estimated_wall_s"] > MAX_ABLATION_WALL_S:
            raise SpecError(f"--ablation: {cost['walks']} walks of {footstrikes} footstrikes at timestep {mj.timestep:g} s would take about "
                            f"{cost['estimated_wall_s'] / 3600:.1f} h here, more than the {MAX_ABLATION_WALL_S / 3600:g} h one run may take;"
                            " use --steps to walk fewer footstrikes, a larger mujoco.timestep, or --ablation singles")
    strikes = spec.footstrikes
    h, h_field = (mj.timestep, "mujoco.timestep") if spec.engine is None else (spec.engine.timestep, "engine.timestep")
    physics = strikes * per_step * 1.1 / h
    if physics > MAX_PHYSICS_STEPS:
        raise SpecError(
            f"mujoco.steps: {strikes} footstrikes of about {per_step:.3g} s at timestep {h:g} s are about"
            f" {physics:.3g} physics steps, more than the {MAX_PHYSICS_STEPS:.3g} one run may take (about 15 minutes here);"
            f" use fewer steps or a larger {h_field}")
    if options.video:
        r = spec.render
        shown = min(r.duration_s or float("inf"), strikes * per_step * 1.1)
        frames = shown * r.fps + (r.slowmo_factor * 0.02 * r.fps if r.slowmo else 0.0)  # a 20 ms slow-motion window
        if frames > MAX_VIDEO_FRAMES:
            field = "render.slowmo_factor" if r.slowmo and r.slowmo_factor * 0.02 * r.fps > MAX_VIDEO_FRAMES / 2 else "render.duration_s"
            raise SpecError(f"{field}: the videos would have about {frames:.3g} frames, more than {MAX_VIDEO_FRAMES};"
                            " show less of the walk, or slow it down less")


class MujocoStage(NamedTuple):
    """What ``mujoco_stage`` returns."""

    section: dict
    """metrics.json's ``mujoco`` section (``{"skipped": reason}`` when the gait has no orbit)."""
    twin_run: tuple[Any, WalkResult] | None
    """(the walked mujoco.MjModel, its walk), what the video renders; None when skipped."""


def mujoco_stage(spec: RunSpec, sim: SimulationParams, gait: BezierGait, zd: ZeroDynamics, analytic: HybridResult, out_dir: Path,
                 progress: Progress, checks: list[Check], after_walk: Callable[[Any, WalkResult], None] | None = None,
                 clock: StageClock | None = None) -> MujocoStage:
    """Build the MuJoCo model, check it, walk it, and compare every footstrike with the ideal.
    ``after_walk(model, walk)`` is called as soon as the walk is over (the video starts there).

    Args:
      spec: the parsed gait file (its model, MuJoCo settings, controller and mujoco.steps).
      sim: its simulation settings (``steps`` when ``spec.mujoco_steps`` is not set).
      gait: the resolved gait.
      zd: its zero dynamics (the walk starts on the orbit's post-impact state).
      analytic: the analytic full-order walk, the figures' reference.
      out_dir: the folder written: biped3_run.xml, trajectory_mujoco.npz and the MuJoCo figures.
      progress: the run's progress.
      checks: the run's checks, appended to (model consistency, walk, footstrikes).
      after_walk: called with the walked model and its walk, or None.
      clock: the run's stage clock (None: a clock of its own).
    Returns:
      The ``mujoco`` section and the twin's (model, walk).
    """
    clock = clock or StageClock()
    from ...engine import api
    from ...engine.settings import preset_label, resolution_warning

    params, settings = spec.model, spec.mujoco
    label = spec.engine_entry.label
    steps = spec.footstrikes
    if not zd.fixed_point_exists:
        progress.stage(f"{label} walk skipped: the gait has no periodic orbit to start from")
        return MujocoStage({"skipped": "the gait has no periodic orbit to start from"}, None)
    orb = zero_dynamics.orbit_at(zd, np.array([0.0]))
    q_plus, dq_plus = orb.q[0], orb.dq[0]
    after: dict = {}

    def on_model(consistency, effective):
        on = preset_label(settings) if spec.engine is None else effective["version"]
        progress.stage(f"{label} model ({on}): consistency check")
        if spec.engine is None and (warning := resolution_warning(settings)) is not None:
            progress.stage(f"  warning: {warning}")
        ok = max(consistency[k] for k in ("mass_matrix", "bias", "foot_jacobian") if k in consistency) < 1e-6
        checks.append(check(f"{label} model matches the analytic model (1e-6)", ok, None if ok else str(consistency)))
        h = settings.timestep if spec.engine is None else spec.engine.timestep
        progress.stage(f"{label} walk ({steps} footstrikes, timestep {h:g} s, control every {settings.control_dt:g} s)")

    def on_walk(model, result):
        if result.fell:
            progress.end_loop()
            progress.stage(f"  {label} walk fell: {result.fall_reason}")
        checks.append(check(f"{label} walk completes {steps} steps", not result.fell, result.fall_reason, verdict=f"{label} walk"))
        after["strikes"] = [s for s in result.strikes if s.done]
        after["no_figures"] = walk_figures.skip_reason(result.log, after["strikes"], zd, result, engine=spec.engine_entry)
        if after_walk is not None:
            after_walk(model, result)

    def on_compare():
        clock.mark("comparison and budget")
        progress.stage("comparison with the ideal impact map")

    twin = api.walk_twin(params, settings, gait, spec.controller, zd, q_plus, dq_plus, steps, on_model=on_model, on_walk=on_walk,
                         on_compare=on_compare, progress=progress.loop("footstrike"), engine=spec.engine)
    (out_dir / "biped3_run.xml").write_text(twin.xml)
    model, result, cmp, strikes, no_figures = twin.model, twin.walk, twin.comparison.as_dict(), after["strikes"], after["no_figures"]
    consistency, effective, log, q_seed, dq_seed = twin.consistency, twin.effective_contact, result.log, twin.q_seed, twin.dq_seed
    np.savez_compressed(
        out_dir / "trajectory_mujoco.npz",
        # numpy's stub gives savez_compressed a keyword allow_pickle: bool, which mypy matches a **dict of arrays
        # against; these keys are all array names (none is allow_pickle)
        **cast("dict[str, Any]", {k: log[k] for k in ("t", "qpos", "qvel", "ctrl", "stance", "force_a", "force_b", "pen_a", "pen_b",
                                                      "contact_a", "contact_b", "y", "dy")}),
        q=q_seed,
        dq=dq_seed,
        qpos_names=np.array(api.JOINTS),
    )
    clock.mark(f"{label} figures")
    if no_figures is None:
        walk_figures.mujoco_figures(log, strikes, q_seed, dq_seed, twin.indices, analytic, zd, params, effective["friction"], out_dir,
                                    engine=spec.engine_entry)
    section = _compare_and_finish(spec, twin.settings, model, zd, params=params, strikes=strikes, cmp=cmp, result=result, steps=steps,
                                  consistency=consistency, effective=effective, no_figures=no_figures, out_dir=out_dir,
                                  progress=progress, clock=clock, checks=checks)
    return MujocoStage(section, (model, result))


def _compare_and_finish(spec, settings, model, zd, *, params, strikes, cmp, result, steps, consistency, effective, no_figures,
                        out_dir, progress, clock, checks) -> dict:
    """The footstrike figures, the budget figure, the ladder and the MuJoCo section of metrics.json."""
    from ...engine import api
    from ...engine.settings import preset_label, resolution_warning

    from ...records.metrics import GaitBudget, Impact

    where = "metrics.json as the run made it: "
    if cmp["impacts"]:
        impacts = tuple(Impact.from_dict(i, where, f"impacts[{k}]") for k, i in enumerate(metrics.json_safe(cmp["impacts"])))
        plots.impact_forces(strikes, impacts, params, out_dir / "impact_forces.png", engine=spec.engine_entry)
        plots.impact_comparison(impacts, out_dir / "impact_comparison.png", IMPACT_TOLERANCE, engine=spec.engine_entry)
    gait_budget = cmp.get("gait_budget")
    if gait_budget is not None:
        plots.gait_budget(GaitBudget.from_dict(metrics.json_safe(gait_budget), where, "gait_budget"), out_dir / "gait_budget.png",
                          engine=spec.engine_entry)
    clock.mark("ladder")
    progress.stage("the ladder of control experiments (pinned chain, one contact stance, one footstrike)")
    rungs = api.twin_ladder(zd, spec.controller, settings, model, gait_budget, engine=spec.engine)
    summary = cmp["summary"]
    within = summary["worst_velocity_error"] is not None and summary["worst_velocity_error"] <= IMPACT_TOLERANCE
    engine = spec.engine_entry.label
    if cmp["impacts"]:
        checks.append(check(f"{engine} footstrikes match the ideal impact within {100 * IMPACT_TOLERANCE:g} %", within,
                            None if within else f"worst post-impact velocity error {100 * summary['worst_velocity_error']:.3g} %",
                            verdict=f"{engine} vs ideal impact"))
    mujoco_only = {} if spec.engine is not None else {
        "preset": settings.preset,
        **({"preset_label": label} if (label := preset_label(settings)) != f"{settings.preset} preset" else {}),
        **({"settings_warning": warning} if (warning := resolution_warning(settings)) else {}),
    }
    section = {
        **mujoco_only,
        "settings": settings.as_dict(),
        "effective_contact": effective,
        "steps_requested": steps,
        "model_consistency": consistency,
        "steps_completed": result.steps_completed,
        "fell": result.fell,
        "fall_reason": result.fall_reason,
        "warnings": result.warnings,
        "grazes": result.grazes,
        "simulated_s": result.simulated_s,
        "physics_steps": result.physics_steps,
        "impact_tolerance": IMPACT_TOLERANCE,
        "impacts_within_tolerance": within,
        "gait_budget": gait_budget,
        "ladder": rungs,
        **({"figures_skipped": no_figures} if no_figures else {}),
        "impacts": cmp["impacts"],
        "stances": cmp["stances"],
        "summary": summary,
    }
    return section
