"""Run a gait file through the hzd_mj pipeline and write a self-contained run folder.

usage: python -m hzd_mj.run GAIT.json [--out DIR] [--steps N] [--no-mujoco] [--no-video]
                                      [--video] [--quiet] [--force]

Stages, in order: gait design or optimization, zero dynamics, the full-order analytic
simulation and its Poincaré analysis, the MuJoCo model check and walk, the footstrike
comparison with the ideal impact map, figures, videos (offscreen, EGL) and the report.

The run folder (default runs/<name>/) holds report.html and report.md, gait.json (the input),
gait_resolved.json (the explicit gait, runnable on its own), metrics.json (docs/metrics.md),
trajectory_analytic.npz, trajectory_mujoco.npz, biped3_run.xml, mujoco.mp4,
impact_slowmo.mp4 and the figures. The folder is written under a temporary name and renamed
at the end, so a failed or interrupted run leaves nothing half-written.

--steps N caps both walks. Without offscreen rendering the run finishes without video;
--video (or a "render" section in the gait file) makes that a failed check.

Exit codes: 0 success; 1 the run completed but the biped fell or a check failed (metrics.json
"checks" and the report's verdicts say which); 2 bad input (a one-line message names the
field); 3 the installed MuJoCo is outside the supported range (hzd_mj/versions.py).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import sys
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering; must precede the first mujoco import

from . import __version__, kinematics, metrics, plots, poincare, versions, zero_dynamics  # noqa: E402
from .errors import HzdError, NoFixedPointError, SpecError, UnsupportedEngineError  # noqa: E402
from .outdir import atomic_folder, check_out_dir
from .simulate import pre_impact_start, simulate
from .spec import RunSpec, load_spec, resolve_gait

RUNS_DIR = Path("runs")


@dataclass
class Options:
    steps: int | None = None
    mujoco: bool = True
    video: bool = True
    video_required: bool = False
    quiet: bool = False


@dataclass
class Progress:
    """Stage and loop progress on stderr (silent with --quiet)."""

    quiet: bool = False
    t0: float = field(default_factory=time.perf_counter)

    def stage(self, text: str) -> None:
        if not self.quiet:
            print(f"[{time.perf_counter() - self.t0:6.1f} s] {text}", file=sys.stderr, flush=True)

    def loop(self, label: str):
        tty = sys.stderr.isatty()

        def report(k: int, n: int) -> None:
            if self.quiet:
                return
            if tty:
                self._open = k < n
                print(f"\r           {label} {k}/{n}", end="\n" if k == n else "", file=sys.stderr, flush=True)
            elif k == n or k % max(1, n // 10) == 0:
                print(f"           {label} {k}/{n}", file=sys.stderr, flush=True)

        return report

    def end_loop(self) -> None:
        if not self.quiet and getattr(self, "_open", False):
            self._open = False
            print(file=sys.stderr, flush=True)


@dataclass
class RunOutcome:
    metrics: dict
    exit_code: int


def resolved_gait_file(spec: RunSpec, gait, dq1_minus_nominal) -> dict:
    """The explicit gait file of a run: every coefficient, model and controller spelled out."""
    sim = spec.simulation
    out = {
        "name": f"{spec.name}_resolved",
        "description": f"Explicit gait resolved from '{spec.name}' ({spec.gait.form}) by hzd_mj {__version__}",
        "model": spec.model.as_dict(),
        "gait": {"bezier": gait.to_json()},
        "controller": {"kp": list(spec.controller.kp), "kd": list(spec.controller.kd)},
        "simulation": {
            "steps": sim.steps,
            "guard": sim.guard,
            "start": sim.start if sim.start == "fixed_point" else {"dq1_minus": sim.start},
            "contact_violation": sim.contact_violation,
            "mu": sim.mu,
            "max_step_time": sim.max_step_time,
            "sample_dt": sim.sample_dt,
        },
        "mujoco": {**{k: v for k, v in spec.mujoco.as_dict().items()}, **({"steps": spec.mujoco_steps} if spec.mujoco_steps else {})},
        "render": {k: getattr(spec.render, k) for k in spec.render.__dataclass_fields__ if getattr(spec.render, k) is not None},
    }
    return out


def run(spec: RunSpec, out_dir: Path, options: Options, progress: Progress | None = None) -> RunOutcome:
    """Run every stage for ``spec`` and write the run folder's files into ``out_dir``."""
    progress = progress or Progress(quiet=True)
    params = spec.model
    if options.steps is not None:  # --steps caps both walks
        spec = replace(spec, simulation=replace(spec.simulation, steps=options.steps), mujoco_steps=options.steps)
    sim = spec.simulation
    checks: list[dict] = []

    progress.stage(f"gait design ({spec.gait.form})")
    resolved = resolve_gait(spec.gait, params)
    gait = resolved.gait
    resolved_file = resolved_gait_file(spec, gait, resolved.dq1_minus_nominal)
    (out_dir / "gait_resolved.json").write_text(json.dumps(metrics.json_safe(resolved_file), indent=2) + "\n")
    opt_metrics = None
    if resolved.optimization is not None:
        r = resolved.optimization
        opt_metrics = {
            "cost_u2": r.cost_u2,
            "start_cost_u2": r.start_cost_u2,
            "start_violation": r.start_violation,
            "iterations": r.iterations,
            "evaluations": r.evaluations,
            "message": r.message,
            "max_constraint_violation": r.max_violation,
            "dtheta_minus": r.dtheta_minus,
        }
        (out_dir / "gait_optimized.json").write_text(json.dumps(metrics.json_safe(resolved_file), indent=2) + "\n")
        progress.stage(f"  optimized in {r.wall_time_s:.2f} s ({r.iterations} iterations): J = {r.cost_u2:.1f} N^2 m^2 s")

    progress.stage("zero dynamics")
    zd = zero_dynamics.analyze(gait, params)
    zd_metrics = metrics.zero_dynamics_metrics(zd, sim.mu)
    checks.append({"name": "zero-dynamics fixed point exists", "passed": zd.fixed_point_exists})
    checks.append({"name": "zero-dynamics fixed point stable", "passed": zd.stable})
    if zd.fixed_point_exists:
        checks.append({"name": "physical gait (contact, impulse, lift-off, foot on ground at s = 1)", "passed": zd_metrics["physical"]})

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

    progress.stage(f"full-order simulation ({sim.steps} steps, guard {sim.guard})")
    result = simulate(gait, params, spec.controller, sim, q0, dq0, progress=progress.loop("step"))
    if result.fell:
        progress.end_loop()
        progress.stage(f"  fell: {result.fall_reason}")
    checks.append({"name": f"analytic walk completes {sim.steps} steps", "passed": not result.fell, "detail": result.fall_reason})

    fp = None
    distances = None
    if not result.fell and zd.fixed_point_exists:
        progress.stage("Poincaré analysis of the full-order map")
        start = result.steps[-1]
        try:
            fp = poincare.fixed_point(gait, spec.controller, params, sim, start.q_minus, start.dq_minus)
            delta = np.array([0.0, 0.05, 0.1 * abs(fp.z[2]), 0.0, 0.0])  # torso +0.05 rad, dq1 10% slower
            distances = poincare.perturbation_test(gait, spec.controller, params, sim, fp, delta, steps=10)
            checks.append({"name": "full-order Poincaré map stable", "passed": fp.stable})
        except NoFixedPointError as err:
            checks.append({"name": "full-order Poincaré fixed point", "passed": False, "detail": str(err)})

    progress.stage("figures")
    world_y = result.stance_foot_world[:, 1]
    swing_height = kinematics.swing_foot(result.q, params)[:, 1]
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
    plots.zero_dynamics_cycle(zd, out_dir / "zero_dynamics_limit_cycle.png")
    plots.phase_portrait(result.t, result.q, result.dq, result.step_index, zd, out_dir / "phase_portrait_q1.png")
    plots.joints_and_torques(result.t, result.q, result.motor_torque, result.step_index, out_dir / "joints_and_torques.png")
    plots.ground_force(result.t, result.ground_force, sim.mu, out_dir / "ground_force_analytic.png")
    plots.foot_height_and_drop(result.t, swing_height, world_y, out_dir / "feet_heights_analytic.png")
    if fp is not None:
        plots.poincare(fp.eigenvalues, zd.poincare_eigenvalue, distances, out_dir / "poincare.png")

    mujoco_section = None
    video_section = None
    if options.mujoco:
        mujoco_section, twin_run = mujoco_stage(spec, sim, gait, zd, result, out_dir, progress, checks)
        if options.video and twin_run is not None:
            video_section = video_stage(spec, twin_run, result, out_dir, progress, checks, options.video_required)

    out = {
        "hzd_mj_version": __version__,
        "name": spec.name,
        "gait_form": spec.gait.form,
        "model": params.as_dict(),
        "controller": {"kp": spec.controller.kp, "kd": spec.controller.kd},
        "start": {"dq1_minus": dq1_minus, "from": "fixed_point" if sim.start == "fixed_point" else "file"},
        "simulation": resolved_file["simulation"],
        "gait": {**metrics.gait_metrics(gait, params), "dq1_minus_nominal": resolved.dq1_minus_nominal},
        "optimization": opt_metrics,
        "zero_dynamics": zd_metrics,
        "analytic": metrics.analytic_metrics(result, sim.guard, fp, distances),
        "mujoco": mujoco_section,
        "video": video_section,
        "checks": checks,
        "environment": environment(),
    }
    exit_code = 0 if all(c["passed"] for c in checks) else 1
    return RunOutcome(metrics=metrics.json_safe(out), exit_code=exit_code)


IMPACT_TOLERANCE = 0.01
"""The per-footstrike velocity error (kinetic-energy metric) a run's verdict calls 'matches'."""


def mujoco_stage(spec: RunSpec, sim, gait, zd, analytic, out_dir: Path, progress: Progress, checks: list) -> dict:
    """Build the MuJoCo model, check it, walk it, and compare every footstrike with the ideal."""
    from . import comparison, mjcf, twin

    params, settings = spec.model, spec.mujoco
    steps = spec.mujoco_steps or sim.steps
    if not zd.fixed_point_exists:
        progress.stage("MuJoCo twin skipped: the gait has no periodic orbit to start from")
        return {"skipped": "the gait has no periodic orbit to start from"}, None
    orb = zero_dynamics.orbit_at(zd, np.array([0.0]))
    q_plus, dq_plus = orb.q[0], orb.dq[0]
    spec_model = mjcf.build_spec(params, settings)
    model = spec_model.compile()
    idx = mjcf.Indices.of(model)
    qpos0, qvel0 = twin.mujoco_state(q_plus, dq_plus, 0, np.zeros(2), idx, params)
    spec_model.key("post_impact").qpos = list(map(float, qpos0))
    spec_model.key("post_impact").qvel = list(map(float, qvel0))
    model = spec_model.compile()
    (out_dir / "biped3_run.xml").write_text(spec_model.to_xml())
    progress.stage(f"MuJoCo model ({settings.preset} preset): consistency check")
    consistency = twin.model_consistency(model, params)
    effective = mjcf.effective_contact(model)
    ok = max(consistency["mass_matrix"], consistency["bias"], consistency["foot_jacobian"]) < 1e-6
    checks.append({"name": "MuJoCo model matches the analytic model (1e-6)", "passed": ok, "detail": None if ok else str(consistency)})
    progress.stage(f"MuJoCo walk ({steps} footstrikes, timestep {settings.timestep:g} s, control every {settings.control_dt:g} s)")
    result = twin.walk(model, gait, spec.controller, params, settings, q_plus, dq_plus, steps, zd.period_s, progress=progress.loop("footstrike"))
    if result.fell:
        progress.end_loop()
        progress.stage(f"  MuJoCo walk fell: {result.fall_reason}")
    checks.append({"name": f"MuJoCo walk completes {steps} steps", "passed": not result.fell, "detail": result.fall_reason})
    progress.stage("comparison with the ideal impact map")
    cmp = comparison.compare(result, zd, spec.controller, settings, idx, model.opt.timestep)
    log = result.log
    q_seed, dq_seed = twin.seed_state(log["qpos"], log["qvel"], idx, log["stance"])
    np.savez_compressed(
        out_dir / "trajectory_mujoco.npz",
        **{k: log[k] for k in ("t", "qpos", "qvel", "ctrl", "stance", "force_a", "force_b", "pen_a", "pen_b", "contact_a", "contact_b", "y", "dy")},
        q=q_seed,
        dq=dq_seed,
        qpos_names=np.array(mjcf.JOINTS),
    )
    # figures
    strikes = [s for s in result.strikes if s.done]
    step_index = np.searchsorted([s.t_contact for s in strikes], log["t"], side="right") + 1
    plots.phase_portrait(
        analytic.t, analytic.q, analytic.dq, analytic.step_index, zd, out_dir / "phase_portrait_q1_mujoco.png",
        others=[("MuJoCo (gaps: footstrikes)", *_break_at_strikes(log["t"], q_seed[:, 0], dq_seed[:, 0], strikes))],
    )
    motor = np.column_stack([np.where(log["stance"] == 0, log["ctrl"][:, 0], log["ctrl"][:, 1]), np.where(log["stance"] == 0, log["ctrl"][:, 1], log["ctrl"][:, 0])])
    plots.joints_and_torques(
        log["t"], q_seed, motor, step_index, out_dir / "joints_and_torques_mujoco.png",
        overlay={"t": analytic.t, "q": analytic.q, "motor_torque": analytic.motor_torque, "label": "analytic"},
    )
    if cmp["impacts"]:
        plots.impact_forces(strikes, cmp["impacts"], params, out_dir / "impact_forces.png")
        plots.impact_comparison(cmp["impacts"], out_dir / "impact_comparison.png", IMPACT_TOLERANCE)
    pen_stance = np.where(log["stance"] == 0, log["pen_a"], log["pen_b"])
    hip_z = log["qpos"][:, idx.qpos[1]] + idx.hip_offset[1]
    hip_an = analytic.stance_foot_world[:, 1] + params.r * np.cos(analytic.q[:, 0])
    plots.penetration_and_hip(log["t"], pen_stance, hip_z, [s.t_contact for s in strikes], out_dir / "penetration_and_hip.png", analytic=(analytic.t, hip_an))
    force_stance = np.where((log["stance"] == 0)[:, None], log["force_a"], log["force_b"])
    plots.ground_force(log["t"], force_stance, sim.mu, out_dir / "ground_force_mujoco.png", title="MuJoCo stance-foot contact force (dashed: analytic)",
                       overlay={"t": analytic.t, "force": analytic.ground_force, "label": "analytic"})
    summary = cmp["summary"]
    within = summary["worst_velocity_error"] is not None and summary["worst_velocity_error"] <= IMPACT_TOLERANCE
    section = {
        "preset": settings.preset,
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
        "impacts": cmp["impacts"],
        "stances": cmp["stances"],
        "summary": summary,
    }
    return section, (model, result)


def video_stage(spec: RunSpec, twin_run, analytic, out_dir: Path, progress: Progress, checks: list, required: bool):
    """Render mujoco.mp4 and impact_slowmo.mp4 offscreen (EGL). Without EGL the run goes on
    without video and says so, unless video was explicitly asked for (--video)."""
    import mujoco

    model, result = twin_run
    settings = spec.render
    progress.stage(f"video ({settings.width}x{settings.height}, {settings.fps} fps, {settings.preset} preset)")
    try:
        from . import render

        out = render.render_walk(model, result, analytic, spec.model, settings, out_dir, progress=progress.loop("frame"))
    except (mujoco.FatalError, RuntimeError, OSError, ImportError, AttributeError) as err:  # no EGL, display or ffmpeg
        message = f"no video: offscreen rendering is not available here ({str(err).splitlines()[0]})"
        progress.stage(message)
        if required:
            checks.append({"name": "video rendered", "passed": False, "detail": message})
        return {"skipped": message}
    checks.append({"name": "video rendered", "passed": True})
    return out


def _break_at_strikes(t, x, y, strikes):
    """x, y with NaN from each first contact to the end of its transient (a line per stance)."""
    x, y = x.astype(float).copy(), y.astype(float).copy()
    for s in strikes:
        gap = (t >= s.t_contact) & (t <= s.t_transient_end)
        x[gap], y[gap] = np.nan, np.nan
    return x, y


def environment() -> dict:
    """Versions and platform, so a run can be reproduced."""
    import scipy

    env = {"python": platform.python_version(), "platform": platform.platform(), "numpy": np.__version__, "scipy": scipy.__version__, "hzd_mj": __version__}
    mj = sys.modules.get("mujoco")  # the engine this process ran, else the installed one
    env["mujoco"] = getattr(mj, "__version__", None) or versions.installed_mujoco()
    return env


def summary_table(m: dict) -> str:
    """A short human-readable table of the main results."""
    zd, an = m["zero_dynamics"], m["analytic"]

    def fmt(v, spec=".4g"):
        return "n/a" if v is None else format(v, spec) if isinstance(v, (int, float)) and not isinstance(v, bool) else str(v)

    rows = [
        ("zero-dynamics fixed point", f"{zd['fixed_point_exists']} (stable: {zd['stable']}, delta_zero^2 = {fmt(zd['poincare_eigenvalue'])})"),
        ("period / step / speed", f"{fmt(zd['period_s'])} s / {fmt(zd['step_length_m'])} m / {fmt(zd['speed_mps'])} m/s"),
        ("swing foot at s = 1", f"{fmt(m['gait']['swing_foot_at_s1_m'][0])} m ahead, {fmt(m['gait']['swing_foot_at_s1_m'][1])} m high"),
        ("analytic walk", f"{an['steps_completed']} steps, fell: {an['fell']}" + (f" ({an['fall_reason']})" if an["fell"] else "")),
        ("Poincaré |eigenvalues|", ", ".join(fmt(v, ".3g") for v in an["poincare_eigenvalues"]) if an["poincare_eigenvalues"] else "n/a"),
        ("stance-foot drop per step", f"{fmt(np.mean(an['stance_foot_drop_per_step_m']) if an['stance_foot_drop_per_step_m'] else None)} m"),
    ]
    mj = m.get("mujoco")
    if mj and "summary" in mj:
        s = mj["summary"]
        rows.append(("MuJoCo walk", f"{mj['preset']} preset: {mj['steps_completed']} footstrikes, fell: {mj['fell']}" + (f" ({mj['fall_reason']})" if mj["fell"] else "")))
        if s["median_velocity_error"] is not None:
            rows.append(("MuJoCo vs impact map", f"velocity error median {100 * s['median_velocity_error']:.2f} %, worst {100 * s['worst_velocity_error']:.2f} %, energy loss ratio {fmt(s['energy_loss_ratio'])}"))
        rows.append(("MuJoCo sinking", f"steady {fmt((s['steady_penetration_m'] or 0) * 1e3)} mm, peak {fmt(s['max_penetration_m'] * 1e3)} mm, hip drift {fmt(s['hip_drift_per_step_m'])} m/step"))
    video = m.get("video")
    if video:
        rows.append(("video", video.get("skipped") or f"mujoco.mp4 ({video['mujoco_mp4']['frames']} frames)" + (", impact_slowmo.mp4" if "impact_slowmo_mp4" in video else "")))
    failed = [c["name"] for c in m["checks"] if not c["passed"]]
    rows.append(("checks", "all passed" if not failed else "FAILED: " + "; ".join(failed)))
    width = max(len(r[0]) for r in rows)
    return "\n".join(f"  {k.ljust(width)}  {v}" for k, v in rows)


def _out_dir(spec: RunSpec, out: str | None) -> Path:
    if out is not None:
        return Path(out)
    return RUNS_DIR / spec.name


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m hzd_mj.run", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("gait", help="gait file (JSON), e.g. gaits/seed_phase_guard.json")
    parser.add_argument("--out", help="run folder (default runs/<name>/)")
    parser.add_argument("--steps", type=int, help="override simulation.steps")
    parser.add_argument("--no-mujoco", action="store_true", help="skip the MuJoCo stages")
    parser.add_argument("--no-video", action="store_true", help="skip the videos")
    parser.add_argument("--video", action="store_true", help="require the videos: a run without offscreen rendering fails a check")
    parser.add_argument("--quiet", action="store_true", help="print nothing but errors")
    parser.add_argument("--force", action="store_true", help="replace an existing run folder")
    args = parser.parse_args(argv)
    progress = Progress(quiet=args.quiet)
    try:
        if not args.no_mujoco:
            versions.check_mujoco()
    except UnsupportedEngineError as err:
        print(f"error: {err}", file=sys.stderr)
        return 3
    try:
        if args.steps is not None and args.steps < 1:
            raise SpecError(f"--steps: must be a positive integer, got {args.steps}")
        spec = load_spec(args.gait)
        out_dir = _out_dir(spec, args.out)
        check_out_dir(out_dir, args.force)
        if args.video and (args.no_video or args.no_mujoco):
            raise SpecError("--video: cannot be combined with --no-video or --no-mujoco (the video shows the MuJoCo walk)")
    except HzdError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    options = Options(
        steps=args.steps,
        mujoco=not args.no_mujoco,
        video=not args.no_video,
        video_required=args.video or "render" in spec.raw,
        quiet=args.quiet,
    )
    try:
        with atomic_folder(out_dir) as tmp:
            shutil.copyfile(args.gait, tmp / "gait.json")
            outcome = run(spec, tmp, options, progress)
            (tmp / "metrics.json").write_text(json.dumps(outcome.metrics, indent=2) + "\n")
            from . import report

            progress.stage("report")
            report.write_report(tmp, folder_name=out_dir.name)
    except HzdError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted: no run folder written", file=sys.stderr)
        return 130
    if not args.quiet:
        progress.stage(f"done: {out_dir}/")
        print(summary_table(outcome.metrics))
    return outcome.exit_code


if __name__ == "__main__":
    sys.exit(main())
