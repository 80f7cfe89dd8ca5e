"""Run a gait file through the hzd_mj pipeline and write a self-contained run folder.

usage: python -m hzd_mj.run GAIT.json [--out DIR] [--steps N] [--engine mujoco|drake|dart]
                                      [--no-mujoco] [--no-video] [--video] [--ablation [singles|all]]
                                      [--roundoff K] [--quiet] [--force]

Stages, in order: gait design or optimization, zero dynamics, the full-order analytic
simulation and its Poincaré analysis, the MuJoCo model check and walk, the footstrike
comparison with the ideal impact map, figures, videos (offscreen, EGL) and the report.

The run folder (default runs/<name>/) holds report.html and report.md, gait.json (the input),
gait_resolved.json (the explicit gait, runnable on its own), metrics.json (docs/metrics.md),
trajectory_analytic.npz, trajectory_mujoco.npz, biped3_run.xml, mujoco.mp4,
impact_slowmo.mp4 and the figures. The folder is written under a temporary name and renamed
at the end, so a failed or interrupted run leaves nothing half-written.

--steps N caps both walks. --engine walks the biped on Drake (compliant point contact) or DART
(rigid contact, a boxed LCP) instead of MuJoCo, with the same control law at the same rate and
every footstrike compared with the same ideal impact map; the walk's section of metrics.json is
then under the engine's name (docs/engines.md; pip install -e '.[drake]' or '.[dart]').
--ablation walks the ablation ladder as well (engine/experiments/ablation.py):
counterfactual MuJoCo walks of the same gait, each without one ingredient (control sampling,
the rolling foot, the soft footstrike's duration, the timestep, the control law's reaction to
the impact), and all of them together; "all" walks every subset too, for Shapley shares. Its
cost is printed before it starts (several minutes). --roundoff K walks the round-off ensemble
(engine/experiments/roundoff.py): K MuJoCo walks, the first unperturbed and the others from starts
perturbed at 1e-12, whose spread bounds the converged gap's uncertainty from below. Without offscreen rendering the run finishes without video;
--video (or a "render" section in the gait file) makes that a failed check.

Exit codes: 0 success; 1 the run completed but the biped fell or a check failed (metrics.json
"checks" and the report's verdicts say which); 2 bad input (a one-line message names the
field); 3 the installed MuJoCo is outside the supported range (hzd_mj/engine/versions.py), or the
engine asked for is not installed (the line gives the install command); 4 internal
error (one line, the traceback saved to a file it names); 5 the output could not be written
(disk full, read-only); 130, 143, 129 interrupted by SIGINT, SIGTERM, SIGHUP. Nothing
half-written is ever left, and --force only replaces a folder hzd_mj wrote.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from ... import limits  # (standard library only, like cli)
from .. import cli

__all__ = ["RUNS_DIR", "main", "parser"]

os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering; must precede the first mujoco import

RUNS_DIR = Path("runs")
def parser() -> cli.OneLineParser:
    """The command line of ``python -m hzd_mj.run`` (this module's docstring is its help)."""
    p = cli.OneLineParser(prog="python -m hzd_mj.run", description=__doc__, usage=cli.SUPPRESS_USAGE,
                          formatter_class=cli.RawDescription)
    p.add_argument("gait", help="gait file (JSON), e.g. gaits/optimized.json")
    p.add_argument("--out", help="run folder (default runs/<name>/)")
    p.add_argument("--steps", type=int, help="override simulation.steps (and mujoco.steps)")
    from ...engine import registry  # pure data: the engines' names, no engine imported

    p.add_argument("--engine", choices=registry.names(),
                   help="the engine of the physical walk (default: the gait file's \"engine\", else mujoco); docs/engines.md")
    p.add_argument("--no-mujoco", action="store_true", help="skip the MuJoCo stages (the physical walk, on any engine)")
    p.add_argument("--no-video", action="store_true", help="skip the videos")
    p.add_argument("--video", action="store_true", help="require the videos: a run without offscreen rendering fails a check")
    p.add_argument("--ablation", nargs="?", const="singles", choices=("singles", "all"),
                   help="walk the ablation ladder too: each ingredient alone and all together (singles, the default), or every subset (all)")
    p.add_argument("--roundoff", type=int, metavar="K",
                   help="the round-off ensemble: K MuJoCo walks, the first unperturbed, the others from starts perturbed "
                        "at 1e-12 (overrides mujoco.roundoff_walks; 0: none)")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    p.add_argument("--force", action="store_true", help="replace an existing run folder (only one hzd_mj wrote)")
    return p


def main(argv: list[str] | None = None) -> int:
    """``python -m hzd_mj.run``: ``argv`` (None: sys.argv[1:]) to the exit code (the module's
    docstring lists them)."""
    args = parser().parse_args(argv)
    from ..outdir import interrupted_line  # (standard library only, like cli)

    return cli.guarded("run", lambda stage: _main(args, stage), interrupted_line("interrupted: no run folder written"))


def _main(args, stage: cli.Stage) -> int:
    from ...engine import versions
    from ...errors import SpecError, UnsupportedEngineError
    from ..outdir import OutputFolder, writing

    stage("checks")
    if not args.no_mujoco:
        versions.check_mujoco()
    if args.steps is not None and not 1 <= args.steps <= limits.MAX_STEPS:
        raise SpecError(f"--steps: must be an integer from 1 to {limits.MAX_STEPS}, got {args.steps}")
    if args.ablation and args.no_mujoco:
        raise SpecError("--ablation: cannot be combined with --no-mujoco (the ablations are MuJoCo walks)")
    if args.roundoff is not None and not (args.roundoff == 0 or limits.MIN_ROUNDOFF_WALKS <= args.roundoff <= limits.MAX_ROUNDOFF_WALKS):
        raise SpecError(f"--roundoff: 0 or a whole number from {limits.MIN_ROUNDOFF_WALKS} to {limits.MAX_ROUNDOFF_WALKS}, "
                        f"got {args.roundoff}")
    if args.video and (args.no_video or args.no_mujoco):
        raise SpecError("--video: cannot be combined with --no-video or --no-mujoco (the video shows the MuJoCo walk)")
    stage("gait file")
    from ..input import gait_file as spec_mod

    text = spec_mod.read_gait_file(args.gait)
    from ..input.robot_gait_file import RobotRunSpec, parse_any

    parsed = parse_any(text, args.gait)

    if isinstance(parsed, RobotRunSpec):
        return _robot_main(args, stage, text, parsed)
    spec = parsed
    if args.engine is not None:
        spec = spec_mod.engine_override(spec, args.engine)
    if args.roundoff is not None:
        import dataclasses

        spec = dataclasses.replace(spec, roundoff_walks=args.roundoff)
    if args.ablation and not spec.engine_entry.capabilities.ablation:
        from .pipeline import engine_ablation

        raise SpecError(engine_ablation(spec.engine_entry.label))
    if not args.no_mujoco and spec.engine is not None:
        from ...engine import api

        if (why := api.engine_problem(spec.engine_name)) is not None:  # before any work: one line with the install command
            raise UnsupportedEngineError(why)
    if args.ablation:
        from ...engine import api

        why = api.ablation_problem(spec.mujoco)  # before any work: the settings alone decide it
        if why is not None:
            raise SpecError(f"{why} (asked for by --ablation)")
    out_dir = Path(args.out) if args.out is not None else RUNS_DIR / spec.name
    folder = OutputFolder.claim(out_dir, "run", args.force)
    from . import pipeline
    from .summary import summary_table
    from ..figures.render_settings import offscreen_problem

    progress = pipeline.Progress(quiet=args.quiet)
    no_video = None if args.no_video or args.no_mujoco else offscreen_problem()
    if no_video is not None:  # known before mujoco is imported: the run goes on without video and says so
        no_video = f"no video: offscreen rendering is not available here ({no_video})"
        progress.stage(no_video)
    options = pipeline.Options(
        steps=args.steps,
        mujoco=not args.no_mujoco,
        video=not args.no_video and no_video is None,
        video_required=args.video or "render" in spec.raw,
        quiet=args.quiet,
        stage=stage,
        ablation=args.ablation,
    )
    with writing(folder) as tmp:
        (tmp / "gait.json").write_text(text, encoding="utf-8")
        outcome = pipeline.run(spec, tmp, options, progress)
        _no_video(outcome, no_video, options.video_required)
        from .metrics import recorded

        pipeline.write_json(tmp / "metrics.json", recorded(outcome.metrics))
        from ..report import report

        stage("report")
        progress.stage("report")
        report.write_report(tmp, folder_name=out_dir.name)
    if not args.quiet:
        try:  # the folder is complete: a reader that has gone does not make the run fail
            progress.stage(f"done: {out_dir}/")
            print(summary_table(outcome.metrics), flush=True)
        except BrokenPipeError:
            pass
    return outcome.exit_code


def _robot_main(args, stage: cli.Stage, text: str, spec) -> int:
    """``python -m hzd_mj.run`` on a described robot's gait file (``robot_pipeline``)."""
    from ...errors import SpecError
    from ..outdir import OutputFolder, writing

    if args.roundoff is not None:
        import dataclasses

        spec = dataclasses.replace(spec, roundoff_walks=args.roundoff)
    if args.engine is not None:
        from ..input.robot_gait_file import engine_override

        spec = engine_override(spec, args.engine)
    if args.ablation and spec.engine is not None:
        raise SpecError(f"--ablation: the ablation ladder is MuJoCo's; {spec.engine_entry.label} does not have it (walk on MuJoCo)")
    if args.ablation:
        from ...engine import api

        why = api.ablation_problem(spec.mujoco)  # before any work: the settings alone decide it
        if why is not None:
            raise SpecError(f"{why} (asked for by --ablation)")
    if not args.no_mujoco and spec.engine is not None:
        from ...engine import api
        from ...errors import UnsupportedEngineError

        if (why := api.engine_problem(spec.engine_name)) is not None:  # before any work: one line with the install command
            raise UnsupportedEngineError(why)
    out_dir = Path(args.out) if args.out is not None else RUNS_DIR / spec.name
    folder = OutputFolder.claim(out_dir, "run", args.force)
    from . import pipeline, robot_pipeline
    from ..figures.render_settings import offscreen_problem

    progress = pipeline.Progress(quiet=args.quiet)
    no_video = None if args.no_video or args.no_mujoco else offscreen_problem()
    if no_video is not None:
        no_video = f"no video: offscreen rendering is not available here ({no_video})"
        progress.stage(no_video)
    options = pipeline.Options(steps=args.steps, mujoco=not args.no_mujoco, video=not args.no_video and no_video is None,
                               video_required=args.video or "render" in spec.raw, quiet=args.quiet, stage=stage, ablation=args.ablation)
    with writing(folder) as tmp:
        (tmp / "gait.json").write_text(text, encoding="utf-8")
        outcome = robot_pipeline.run(spec, tmp, options, progress)
        if no_video is not None and outcome.metrics.get("mujoco") is not None:
            outcome.metrics["video"] = {"skipped": no_video}
            if options.video_required:
                outcome.metrics["checks"].append({"name": "video rendered", "passed": False, "detail": no_video})
                outcome.exit_code = max(outcome.exit_code, 1)
        from .metrics import recorded

        pipeline.write_json(tmp / "metrics.json", recorded(outcome.metrics))
        from ..report import report

        stage("report")
        progress.stage("report")
        report.write_report(tmp, folder_name=out_dir.name)
    if not args.quiet:
        try:
            progress.stage(f"done: {out_dir}/")
            failed = [c["name"] for c in outcome.metrics["checks"] if not c["passed"]]
            print(f"{spec.name} ({spec.robot.name}): {len(outcome.metrics['checks']) - len(failed)} of {len(outcome.metrics['checks'])} checks "
                  f"passed" + (f"; failed: {', '.join(failed)}" if failed else ""), flush=True)
        except BrokenPipeError:
            pass
    return outcome.exit_code


def _no_video(outcome, message: str | None, required: bool) -> None:
    """Record a video skipped at start-up (``offscreen_problem``) as the video stage records one
    it could not render: the reason in metrics.json, and a failed check if video was required."""
    from ...records.metrics import Check, WalkSection
    from .metrics import as_record

    if message is None or outcome.metrics.get("video") is not None:
        return
    if not isinstance(as_record(outcome.metrics).walk, WalkSection):
        return
    outcome.metrics["video"] = {"skipped": message}
    if required:
        outcome.metrics.setdefault("checks", []).append(Check(name="video rendered", passed=False, detail=message).as_dict())
        outcome.exit_code = max(outcome.exit_code, 1)


if __name__ == "__main__":
    sys.exit(main())
