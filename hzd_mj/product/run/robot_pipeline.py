"""The run pipeline of a described robot (a gait file naming ``"robot"``, e.g. gaits/rabbit.json):
the same stages as the three-link biped's ``pipeline.run``, on the robot's description.

1. the gait design: a ``bezier`` gait as given, or the ∫‖τ‖² design (``hzd.robot_optimize``);
   gait_resolved.json (the explicit gait, with the robot file copied beside it as robot.json);
2. the analytic stage: the zero dynamics and its periodic orbit (``hzd.robot_zero_dynamics``),
   the full-order closed loop under the feedback-linearizing PD law from the orbit's fixed
   point, and the full-order Poincaré map at each gain of ``simulation.poincare_epsilons``;
3. the physical stage: MuJoCo's model (written from the description and the ``mujoco``
   section) checked against the analytic model, the walk (``engine.walk.robot_walker``) with
   every footstrike against the rigid impact map, the converged period against the orbit's;
   trajectory_mujoco.npz, robot_run.xml, the figures and mujoco.mp4;
4. the checks (``records.metrics.Check``), each backing a verdict of the report.
"""

from __future__ import annotations

import shutil
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ... import __version__
from ...errors import NoFixedPointError, SpecError
from ...hzd import robot_gait as rg, robot_walk as rw, robot_zero_dynamics as rz
from ...hzd.gait import IMPACT_INVARIANCE_TOL
from ...model.planar import PlanarModel, model_of
from ...records.metrics import Check
from ...tolerances import IMPACT_TOLERANCE
from ...engine import registry
from ...engine.settings import walk_settings
from ..input.robot_gait_file import RobotRunSpec, resolve_robot_gait as resolve
from . import metrics
from .staging import StageClock
from .summary import environment

__all__ = ["POINCARE_DELTA2_TOL", "RETURN_TOL", "MODEL_CHECK_TOL", "RobotDesign", "design_stage", "resolve", "run"]

RETURN_TOL = 1e-6
"""The closed loop returns to the orbit: one step from the fixed point ends within this of it
(max over q [rad] and dq [rad/s]; the integration's tolerance is 1e-10)."""
POINCARE_DELTA2_TOL = 1e-3
"""At the stiffest gain, the full-order Poincaré map's dominant eigenvalue is delta^2 within this
(the HZD identity: the transverse eigenvalues vanish as the gains grow)."""
MODEL_CHECK_TOL = 1e-9
"""MuJoCo's mass matrix and bias forces equal the analytic model's to this relative error."""


@dataclass(frozen=True, eq=False)
class RobotDesign:
    """The design stage's result."""

    model: PlanarModel
    gait: rg.RobotGait
    optimization: dict | None


def _resolved_file(spec: RobotRunSpec, gait: rg.RobotGait) -> dict:
    out: dict[str, Any] = {
        "name": f"{spec.name}_resolved",
        "description": f"Explicit gait resolved from '{spec.name}' ({spec.gait.form}) by hzd_mj {__version__}",
        "robot": "robot.json",
        "gait": {"bezier": gait.to_json()},
        "controller": ({"epsilon": spec.controller.epsilon} if spec.controller.epsilon is not None
                       else {"kp": list(spec.controller.kp), "kd": list(spec.controller.kd)}),
        "simulation": {"steps": spec.simulation.steps, "max_step_time": spec.simulation.max_step_time,
                       "poincare_epsilons": list(spec.simulation.poincare_epsilons)},
        "mujoco": {k: v for k, v in spec.mujoco.as_dict().items() if k not in ("coarse_timestep", "fine_before_s", "fine_after_s",
                                                                               "hold_torque_through_footstrike", "old_foot_released")},
    }
    if spec.mujoco_steps:
        out["mujoco"]["steps"] = spec.mujoco_steps
    if spec.roundoff_walks:
        out["mujoco"]["roundoff_walks"] = spec.roundoff_walks
    if spec.engine is not None:  # rerun: the same engine, at the same settings
        out["engine"] = registry.section_of(spec.engine)
    return out


def design_stage(spec: RobotRunSpec, out_dir: Path, progress, clock: StageClock) -> RobotDesign:
    """The explicit gait (designed for an optimize gait), written as gait_resolved.json with the
    robot's description beside it (robot.json)."""
    clock.mark("gait design")
    progress.stage(f"gait design ({spec.gait.form}, {spec.robot.name}: {len(spec.robot.links)} links)")
    model = model_of(spec.robot)
    gait, opt = resolve(spec, model, progress)
    shutil.copyfile(spec.robot_file, out_dir / "robot.json")
    metrics_path = out_dir / "gait_resolved.json"
    from .pipeline import write_json

    write_json(metrics_path, _resolved_file(spec, gait))
    return RobotDesign(model, gait, opt)


def _zero_dynamics_section(zd: rz.RobotZeroDynamics) -> dict:
    fp = zd.fixed_point_exists
    return {"delta_zero_squared": zd.delta_zero**2, "V_zero_minus": zd.V_zero_minus, "K": zd.K, "fixed_point_exists": fp,
            "stable": zd.stable, "zeta_minus": zd.zeta_minus if fp else None, "dtheta_minus": zd.dtheta_minus if fp else None,
            "period_s": zd.period_s if fp else None, "step_length_m": zd.step_length_m, "speed_mps": zd.speed_mps if fp else None}


def _orbit_section(orbit: rz.OrbitSamples) -> dict:
    mid = (orbit.s >= 0.25) & (orbit.s <= 0.75)
    fy = orbit.ground_force[:, 1]
    return {"max_abs_torque_Nm": np.max(np.abs(orbit.torque), axis=0), "min_normal_force_N": float(np.min(fy)),
            "max_friction_ratio": float(np.max(np.abs(orbit.ground_force[:, 0]) / np.where(fy > 0, fy, np.nan))) if np.all(fy > 0) else None,
            "min_mid_step_clearance_m": float(np.min(orbit.swing_foot[mid, 1]))}


def run(spec: RobotRunSpec, out_dir: Path, options, progress=None):
    """Every stage for a described robot's gait file (module docstring), written into ``out_dir``.

    Args:
      spec: the parsed gait file.
      out_dir: the run's temporary folder.
      options: ``pipeline.Options`` (``steps``, ``mujoco``, ``video``, ``video_required``).
      progress: ``pipeline.Progress`` (None: silent).
    Returns:
      ``pipeline.RunOutcome``. Raises ``NoFixedPointError`` for a gait without a periodic orbit.
    """
    from .pipeline import Progress, RunOutcome

    progress = progress or Progress(quiet=True)
    spec = spec.with_steps(options.steps)
    clock = StageClock()
    checks: list[Check] = []
    d = design_stage(spec, out_dir, progress, clock)
    model, gait = d.model, d.gait
    robot = spec.robot

    clock.mark("zero dynamics")
    options.enter("zero dynamics")
    progress.stage("zero dynamics")
    zd = rz.analyze(model, gait)
    residual = rg.impact_invariance_residual(model, gait)
    checks.append(Check(name="gait impact invariant", passed=bool(residual < IMPACT_INVARIANCE_TOL),
                        detail=None if residual < IMPACT_INVARIANCE_TOL else f"residual {residual:.3g} rad"))
    if not zd.fixed_point_exists:
        raise NoFixedPointError(f"gait: the zero dynamics of this gait on {robot.name} have no periodic orbit "
                                f"(delta^2 = {zd.delta_zero**2:.4g}, V_zero(theta-) = {zd.V_zero_minus:.4g}, K = {zd.K:.4g}); "
                                "change the gait or its design target")
    if options.mujoco:
        _check_budget(spec, zd, options)
    orbit = rz.orbit(zd, np.linspace(0.0, 1.0, 201))
    orbit_sec = _orbit_section(orbit)
    _orbit_checks(robot, spec, orbit_sec, zd, checks)

    clock.mark("analytic simulation")
    options.enter("analytic simulation")
    gains = rw.Gains(np.array(spec.controller.kp), np.array(spec.controller.kd))
    q_star, dq_star = rw.fixed_point_state(zd)
    progress.stage(f"analytic closed loop: {spec.simulation.steps} steps from the periodic orbit")
    walk = rw.walk(model, gait, gains, q_star, dq_star, spec.simulation.steps, spec.simulation.max_step_time)

    def off(step) -> float:
        return float(max(np.max(np.abs(step.q_minus - q_star)), np.max(np.abs(step.dq_minus - dq_star))))

    poincare = []
    for eps in spec.simulation.poincare_epsilons:
        progress.stage(f"full-order Poincaré map at epsilon = {eps:g} s")
        ev = np.linalg.eigvals(rw.poincare_jacobian(model, gait, rw.Gains.critically_damped(model.n - 1, eps), q_star, dq_star))
        mags = sorted((float(abs(v)) for v in ev), reverse=True)
        poincare.append({"epsilon": eps, "eigenvalue_magnitudes": mags, "dominant": mags[0]})
    analytic = {
        "steps_requested": spec.simulation.steps, "steps_completed": sum(s.ended == "guard" for s in walk.steps),
        "fell": walk.fell, "fall_reason": walk.fall_reason,
        "one_step_return_error": off(walk.steps[0]), "last_step_error": off(walk.steps[-1]),
        "periods_s": [float(s.t[-1]) for s in walk.steps if s.ended == "guard"],
        "max_abs_torque_Nm": np.max(np.abs(np.concatenate([s.torque for s in walk.steps])), axis=0), "poincare": poincare,
    }
    _analytic_checks(zd, analytic, checks)
    analytic_log: dict[str, Any] = {
        "t": np.concatenate([s.t + sum(float(p.t[-1]) for p in walk.steps[:i]) for i, s in enumerate(walk.steps)]),
        "step": np.concatenate([np.full(len(s.t), i) for i, s in enumerate(walk.steps)]),
        "q": np.concatenate([s.q for s in walk.steps]), "dq": np.concatenate([s.dq for s in walk.steps]),
        "tau": np.concatenate([s.torque for s in walk.steps]), "coordinates": np.array([c.name for c in robot.coordinates])}
    np.savez_compressed(out_dir / "trajectory_analytic.npz", **analytic_log)

    walk_sec: Any = None
    video: Any = None
    mj_walk = None
    if options.mujoco:
        walk_sec, mj_walk = _physical(spec, model, zd, gains, out_dir, options, progress, clock, checks)
    clock.mark("figures")
    options.enter("figures")
    progress.stage("figures")
    from ..figures import robot_figures

    robot_figures.write_all(out_dir, model, zd, orbit, walk, mj_walk, spec.footstrikes, IMPACT_TOLERANCE)
    if isinstance(walk_sec, dict) and "budget" in walk_sec:
        robot_figures.budget_figure(metrics.json_safe(walk_sec["budget"]), f"{robot.name} on {spec.engine_entry.label}",
                                    out_dir / "robot_budget.png")
    if isinstance(walk_sec, dict) and "ablation" in walk_sec:
        from ..figures.ablation import ladder_figure

        ladder_figure(metrics.json_safe(walk_sec["ablation"]), out_dir / "robot_ablation.png")
    if mj_walk is not None and options.video:
        clock.mark("video")
        options.enter("video")
        video = _video(spec, model, zd, mj_walk, out_dir, progress, checks, options.video_required)
    clock.mark(None)
    out = metrics.json_safe({
        "hzd_mj_version": __version__,
        "name": spec.name,
        "robot": {"name": robot.name, "source": spec.robot_source, "description": robot.description, "links": len(robot.links),
                  "coordinates": [c.name for c in robot.coordinates],
                  "undriven": robot.coordinates[rg.outputs_of(model).unactuated].name,
                  "actuated": [j.name for j in robot.actuated], "torque_limits_Nm": [j.torque_limit for j in robot.actuated],
                  "armature_kg_m2": [j.armature for j in robot.actuated], "total_mass_kg": robot.total_mass,
                  "phase": dict(robot.phase) if robot.phase else {robot.coordinates[rg.outputs_of(model).unactuated].name: 1.0}},
        "gait_form": spec.gait.form,
        "controller": {"kp": spec.controller.kp, "kd": spec.controller.kd, "epsilon": spec.controller.epsilon},
        "gait": {**gait.to_json(), "degree": gait.degree, "impact_invariance_residual": residual,
                 "outputs": [c.name for i, c in enumerate(robot.coordinates) if i != rg.outputs_of(model).unactuated]},
        "optimization": d.optimization,
        "zero_dynamics": _zero_dynamics_section(zd),
        "orbit": orbit_sec,
        "analytic": analytic,
        **({"engine": _engine_record(spec)} if spec.engine is not None else {}),
        "mujoco": walk_sec if spec.engine is None else None,
        **({spec.engine_name: walk_sec} if spec.engine is not None else {}),
        "video": video,
        "checks": [c.as_dict() for c in checks],
        "stage_wall_time_s": clock.times,
        "environment": environment(),
    })
    record = metrics.as_record(out)
    return RunOutcome(metrics=record.as_dict(), exit_code=0 if all(c.passed for c in record.checks) else 1)


def _check_budget(spec: RobotRunSpec, zd: rz.RobotZeroDynamics, options) -> None:
    """Refuse, before the walks, a walk or a ladder that cannot finish here: the physics steps
    against ``limits.MAX_PHYSICS_STEPS`` and the ladder's estimate against
    ``limits.MAX_ABLATION_WALL_S``, from the orbit's period; the message names what to change."""
    from ...engine import api
    from ...limits import MAX_ABLATION_WALL_S, MAX_PHYSICS_STEPS

    n = spec.footstrikes
    h, field = (spec.mujoco.timestep, "mujoco.timestep") if spec.engine is None else (spec.engine.timestep, "engine.timestep")
    physics = n * zd.period_s * 1.1 / h
    if physics > MAX_PHYSICS_STEPS:
        raise SpecError(f"mujoco.steps: {n} footstrikes of about {zd.period_s:.3g} s at timestep {h:g} s are about {physics:.3g} "
                        f"physics steps, more than the {MAX_PHYSICS_STEPS:.3g} one run may take; use fewer steps or a larger {field}")
    if options.ablation:
        cost = api.robot_ablation_estimate(spec.mujoco, zd, n, options.ablation)
        if cost["estimated_wall_s"] > MAX_ABLATION_WALL_S:
            raise SpecError(f"--ablation: {cost['walks']} walks of {n} footstrikes at timestep {spec.mujoco.timestep:g} s would take about "
                            f"{cost['estimated_wall_s'] / 3600:.1f} h here, more than the {MAX_ABLATION_WALL_S / 3600:g} h one run may take;"
                            " use --steps to walk fewer footstrikes, a larger mujoco.timestep, or --ablation singles")


def _orbit_checks(robot, spec: RobotRunSpec, orbit_sec: dict, zd: rz.RobotZeroDynamics, checks: list[Check]) -> None:
    checks.append(Check(name="periodic orbit stable", passed=bool(zd.stable),
                        detail=None if zd.stable else f"delta^2 = {zd.delta_zero**2:.4g} (stable needs 0 < delta^2 < 1)"))
    limits = [j.torque_limit for j in robot.actuated]
    over = [f"{j.name} {t:.1f} > {j.torque_limit:g} N m" for j, t in zip(robot.actuated, orbit_sec["max_abs_torque_Nm"])
            if j.torque_limit is not None and t > j.torque_limit]
    if any(v is not None for v in limits):
        checks.append(Check(name="orbit torques within limits", passed=not over, detail="; ".join(over) or None))
    fy = orbit_sec["min_normal_force_N"]
    checks.append(Check(name="orbit stance foot pushes on the ground", passed=bool(fy > 0),
                        detail=None if fy > 0 else f"least normal force {fy:.3g} N"))
    if spec.gait.form == "optimize":
        mu = spec.gait.data.mu
        ratio = orbit_sec["max_friction_ratio"]
        ok = ratio is not None and ratio <= mu + 1e-6
        checks.append(Check(name="orbit inside the friction cone", passed=bool(ok),
                            detail=None if ok else f"max |Fx|/Fy {ratio} > mu {mu:g}"))


def _analytic_checks(zd: rz.RobotZeroDynamics, analytic: dict, checks: list[Check]) -> None:
    walked = not analytic["fell"]
    checks.append(Check(name="analytic walk completed", passed=walked, detail=analytic["fall_reason"]))
    err = analytic["one_step_return_error"]
    checks.append(Check(name="closed loop returns to the orbit", passed=bool(err < RETURN_TOL),
                        detail=None if err < RETURN_TOL else f"one step from the fixed point ends {err:.3g} from it (tolerance {RETURN_TOL:g})"))
    stiff = min(analytic["poincare"], key=lambda p: p["epsilon"])
    gap = abs(stiff["dominant"] - zd.delta_zero**2)
    checks.append(Check(name="full-order Poincaré map's dominant eigenvalue is delta^2", passed=bool(gap < POINCARE_DELTA2_TOL),
                        detail=None if gap < POINCARE_DELTA2_TOL else
                        f"at epsilon {stiff['epsilon']:g} s: {stiff['dominant']:.6g} against delta^2 {zd.delta_zero**2:.6g}"))
    checks.append(Check(name="full-order map stable", passed=bool(all(p["dominant"] < 1 for p in analytic["poincare"])),
                        detail=None if all(p["dominant"] < 1 for p in analytic["poincare"]) else
                        "; ".join(f"epsilon {p['epsilon']:g}: {p['dominant']:.4g}" for p in analytic["poincare"] if p["dominant"] >= 1)))


def _physical(spec: RobotRunSpec, model: PlanarModel, zd, gains, out_dir: Path, options, progress, clock: StageClock,
              checks: list[Check]):
    """The MuJoCo stage: the model check, the walk, its section of metrics.json."""
    from ...engine import api, versions

    name, label = spec.engine_name, spec.engine_entry.label
    clock.mark(f"{name} model check")
    options.enter(f"{name} model check")
    versions.check_mujoco()
    progress.stage(f"{label} model check: mass matrix and bias forces against the analytic model")
    run_settings = spec.mujoco if spec.engine is None else walk_settings(spec.mujoco, spec.engine, "engine")
    (out_dir / "robot_run.xml").write_text(api.robot_mjcf(spec.robot, run_settings), encoding="utf-8")
    check = api.robot_model_check(model, spec.mujoco, spec.engine)
    ok = check["mass_matrix"] < MODEL_CHECK_TOL and check["bias"] < MODEL_CHECK_TOL
    checks.append(Check(name=f"{name} model matches the analytic model", passed=bool(ok),
                        detail=None if ok else f"mass matrix {check['mass_matrix']:.3g}, bias {check['bias']:.3g} (tolerance {MODEL_CHECK_TOL:g})"))
    clock.mark(f"{name} walk")
    options.enter(f"{name} walk")
    n = spec.footstrikes
    progress.stage(f"{label} walk: {n} footstrikes (timestep {run_settings.timestep:g} s, control every {run_settings.control_dt:g} s)")
    loop = progress.loop("footstrike")
    t0 = time.perf_counter()
    try:
        w = api.walk_robot(model, zd, gains, n, spec.mujoco, max_step_time=spec.simulation.max_step_time,
                           frame_dt=1.0 / spec.render.fps, progress=loop, engine=spec.engine,
                           fine_strike=(spec.render.slowmo_strike or n // 2 + 1) if options.video and spec.render.slowmo else None)
    except ValueError as err:  # the control period not a whole number of timesteps
        raise SpecError(f"mujoco.control_dt: {str(err).splitlines()[0]}") from None
    wall = time.perf_counter() - t0
    progress.end_loop()
    log = w.log or {}
    mujoco_log: dict[str, Any] = {**log, "coordinates": np.array([c.name for c in spec.robot.coordinates])}
    np.savez_compressed(out_dir / "trajectory_mujoco.npz", **mujoco_log)
    errors = [s.velocity_error for s in w.footstrikes]
    tau = np.asarray(log.get("tau", np.zeros((0, len(spec.robot.actuated)))))
    from ..figures.robot_figures import transient_mask

    inside = transient_mask(w)  # the ticks inside a footstrike's transient (the soft impact the law sees part of)

    def peak_of(mask) -> list[float]:
        return [float(v) for v in np.max(np.abs(tau[mask]), axis=0)] if np.any(mask) else [0.0] * tau.shape[1]

    conv = api.robot_converged_gap(w.periods_s, zd)
    s = run_settings
    section: dict[str, Any] = {
        "version": w.engine_version,
        "settings": {"preset": s.preset, "timestep": s.timestep, "control_dt": s.control_dt, "integrator": s.integrator,
                     "cone": s.cone, "impratio": s.impratio, "solref": s.solref, "solimp": s.solimp, "friction": s.friction,
                     "foot_radius": s.foot_radius, "old_foot_frictionless": s.old_foot_frictionless},
        "model_check": check,
        "footstrikes_requested": n, "footstrikes_completed": len(w.footstrikes), "fell": w.fell, "fall_reason": w.fall_reason,
        "simulated_s": w.simulated_s,
        "footstrikes": [{"index": f.index, "t_pre": f.t_pre, "t_end": f.t_end, "velocity_error": f.velocity_error,
                         "approach_speed": f.approach_speed, "peak_penetration_m": f.peak_penetration_m,
                         "transient_capped": f.transient_capped, "old_foot_contact_steps": f.old_foot_contact_steps,
                         **_transient_ticks(log, f)} for f in w.footstrikes],
        "median_velocity_error": float(np.median(errors)) if errors else None,
        "worst_velocity_error": float(np.max(errors)) if errors else None,
        "peak_penetration_m": float(max(f.peak_penetration_m for f in w.footstrikes)) if errors else None,
        "stances": api.robot_stances(model, zd, w, s.foot_radius),
        "periods_s": list(w.periods_s), "converged_period": conv, "budget": api.robot_budget(zd, w), "grazes": w.grazes, "max_graze_depth_m": w.max_graze_depth_m,
        "max_abs_torque_Nm": peak_of(~inside),
        "max_abs_torque_transient_Nm": peak_of(inside),
        "transient_ticks": int(np.sum(inside)),
        "wall_time_s": wall,
    }
    checks.append(Check(name=f"{name} walk completed", passed=not w.fell and len(w.footstrikes) == n,
                        detail=w.fall_reason if w.fell else None))
    bad = [f.index for f in w.footstrikes if f.velocity_error > IMPACT_TOLERANCE]
    if errors:
        checks.append(Check(name="footstrikes match the impact map", passed=not bad,
                            detail=None if not bad else f"footstrikes {bad} beyond {100 * IMPACT_TOLERANCE:g} % (worst {100 * max(errors):.3g} %)"))
    limits = [j.torque_limit for j in spec.robot.actuated]
    section["transient_over_limit"] = sum(
        any(lim is not None and t > lim for t, lim in zip(f["transient_max_abs_torque_Nm"], limits)) for f in section["footstrikes"])
    peak: list[float] = section["max_abs_torque_Nm"]
    over = [f"{j.name} {t:.1f} N m" for j, t, lim in zip(spec.robot.actuated, peak, limits) if lim is not None and t > lim]
    if any(v is not None for v in limits) and len(peak):
        checks.append(Check(name=f"{name} walk torques within limits", passed=not over,
                            detail=("outside the footstrikes' transients: " + "; ".join(over)) if over else None))
    if spec.roundoff_walks:
        section["roundoff"] = _roundoff(spec, model, zd, gains, conv, api.robot_walk_record(w, run_settings.timestep, wall), progress,
                                        clock, options)
    if options.ablation:
        section["ablation"] = _ablation(spec, model, zd, gains, api.robot_walk_record(w, run_settings.timestep, wall), progress,
                                        clock, options)
    return section, w


def _roundoff(spec: RobotRunSpec, model: PlanarModel, zd, gains, conv: dict, base_walk: dict, progress, clock: StageClock,
              options) -> dict:
    """The round-off ensemble (``engine.experiments.roundoff.robot_roundoff_ensemble``): the
    run's own walk and ``spec.roundoff_walks - 1`` more from starts perturbed at 1e-12, as
    metrics.json's ``roundoff`` with the gap's uncertainty (the larger of the fit's and the
    spread, and which); on another engine skipped, with why."""
    from ...engine import api

    if spec.engine is not None:
        return {"skipped": f"the round-off ensemble walks MuJoCo; {spec.engine_entry.label} has none here"}
    clock.mark("round-off ensemble")
    options.enter("round-off ensemble")
    n = spec.footstrikes
    progress.stage(f"round-off ensemble: {spec.roundoff_walks - 1} more MuJoCo walks of {n} footstrikes, their starts perturbed at 1e-12")
    out = api.robot_roundoff(model, zd, gains, spec.mujoco, spec.roundoff_walks, n, max_step_time=spec.simulation.max_step_time,
                             base_walk=base_walk, progress=progress.stage)
    unc, source = api.combined_uncertainty(conv.get("gap_uncertainty"), out["spread"])
    return {**out, "fit_uncertainty": conv.get("gap_uncertainty"), "uncertainty": unc, "uncertainty_source": source}


def _ablation(spec: RobotRunSpec, model: PlanarModel, zd, gains, base_walk: dict, progress, clock: StageClock, options) -> dict:
    """The ablation ladder (``engine.experiments.robot_ablation``, the three-link ladder walked
    by the described-robot walker), as metrics.json's ``mujoco.ablation``; the run's own walk is
    its base."""
    from ...engine import api

    clock.mark("ablation")
    options.enter("ablation")
    n, subsets = spec.footstrikes, options.ablation
    est = api.robot_ablation_estimate(spec.mujoco, zd, n, subsets)
    progress.stage(f"ablation ladder ({subsets}): {est['walks'] - 1} more MuJoCo walks of {n} footstrikes, "
                   f"{est['physics_steps']:.3g} physics steps, about {est['estimated_wall_s'] / 60:.0f} min")
    return api.robot_ablation(model, zd, gains, spec.mujoco, n, subsets, progress.stage, spec.simulation.max_step_time,
                              base_walk)


def _engine_record(spec: RobotRunSpec) -> dict:
    """metrics.json's ``engine`` for a walk on another engine than MuJoCo: its name, version and settings."""
    from dataclasses import asdict

    from ...engine import api

    engine = spec.engine
    assert engine is not None
    return {"name": spec.engine_name, "version": api.contact_engine_version(engine), "settings": asdict(engine)}


def _transient_ticks(log: dict, f) -> dict:
    """The control ticks inside one footstrike's transient: the first one's time after the last
    pre-contact step, and the law's peak torque over them (each motor role)."""
    t = log["t"]
    sel = (t >= f.t_pre) & (t <= f.t_end)
    if not np.any(sel):
        return {"first_tick_after_s": None, "transient_max_abs_torque_Nm": []}
    return {"first_tick_after_s": float(t[sel][0] - f.t_pre),
            "transient_max_abs_torque_Nm": [float(v) for v in np.max(np.abs(log["tau"][sel]), axis=0)]}


def _video(spec: RobotRunSpec, model: PlanarModel, zd, w, out_dir: Path, progress, checks: list[Check], required: bool):
    from ..figures.render import UNAVAILABLE, render_robot_walk

    st = spec.render
    progress.stage(f"video ({st.width}x{st.height}, {st.fps} fps)")
    try:
        settings = spec.mujoco if spec.engine is None else walk_settings(spec.mujoco, spec.engine, "engine")
        out = render_robot_walk(spec.robot, settings, w, st, out_dir / "mujoco.mp4", progress.loop("video frame"), model=model, zd=zd,
                                engine_label=spec.engine_entry.label)
    except UNAVAILABLE as err:
        (out_dir / "mujoco.mp4").unlink(missing_ok=True)
        message = f"no video: offscreen rendering is not available here ({str(err).splitlines()[0]})"
        progress.stage(message)
        if required:
            checks.append(Check(name="video rendered", passed=False, detail=message))
        return {"skipped": message}
    checks.append(Check(name="video rendered", passed=True))
    return out
