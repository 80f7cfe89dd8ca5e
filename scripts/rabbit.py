"""RABBIT, the five-link biped of the HZD experiments, designed, walked and checked end to end
(docs/robots.md quotes what this writes):

    python scripts/rabbit.py            # design the gait, walk it, write docs/numbers/rabbit.json and docs/img/rabbit_*.png
    python scripts/rabbit.py --reuse    # walk the stored gait again (no design)
    python scripts/rabbit.py --reuse --ablation   # and the ablation ladder (about 15 min here)

1. the gait: the minimum of int ||tau||^2 per metre among impact-invariant Bézier gaits of degree
   5 at the experiments' 0.75 m/s and 0.39 m steps (hzd.robot_optimize; start: a pre-impact
   pose with the knees bent and the torso leaning forward, the swing knee bent mid-step);
2. its zero dynamics (delta^2, zeta*, period) and the full-order closed loop under the
   feedback-linearizing PD law (critically damped, eps = GAINS_EPS): one step from the periodic
   orbit back to it, and the full-order Poincaré map's eigenvalues at three gains;
3. the walk on MuJoCo (mjcf/rabbit.xml, the validation preset, the law every 1 ms): every
   footstrike against the rigid impact map, and the steps' periods against the orbit's;
4. with --ablation, the ablation ladder (engine.experiments.robot_ablation, the three-link
   run's ladder): each ingredient of the MuJoCo walk turned toward the HZD ideal alone (the law
   at every physics step; a 0.1 mm foot; the timestep / 4; the torques held through the
   footstrike; the contact's time constant halved and quartered at a fixed timestep / time
   constant, extrapolated linearly to a rigid contact) and all together, each walk's converged
   period (hzd.convergence, the fit's uncertainty) against the base walk's;
5. the cross-check of that walk (engine.walk.robot_walker) on the seed's biped: the shipped
   optimized gait walked from its description (robots/biped3.json's model of it) with the gait
   file's gains, to compare with what the three-link walker gives (docs/numbers/optimized.metrics.json).

The MuJoCo version and the CPU are recorded with the numbers.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering, before mujoco is imported
import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hzd_mj.engine.walk.robot_walker import walk_on_mujoco  # noqa: E402
from hzd_mj.hzd import robot_gait as rg, robot_optimize as ro, robot_walk as rw, robot_zero_dynamics as rz  # noqa: E402
from hzd_mj.model.planar import model_of  # noqa: E402
from hzd_mj.model.robot import load_robot  # noqa: E402

NUMBERS = ROOT / "docs" / "numbers" / "rabbit.json"
IMG = ROOT / "docs" / "img"
TARGET = ro.DesignTarget(speed=0.75, step_length=0.39)
START_POSE = (0.0, 0.5, -0.15, -0.25, -0.2)
"""The start's pre-impact guess: hips (solved to put the swing foot 0.39 m ahead), stance and swing knees, torso [rad]."""
SWING_KNEE_BUMP = -0.6
"""The start's swing knee bent this much more at mid-step [rad]."""
GAINS_EPS = 0.05
"""The law's outputs critically damped with poles at -1/eps [1/s]: kp = 400, kd = 40."""
POINCARE_EPS = (0.1, 0.05, 0.02)
FOOTSTRIKES = 20
CONTROL_DT = 1e-3


def gait_of(model, outputs, stored: dict) -> rg.RobotGait:
    return rg.RobotGait(outputs, stored["theta_plus"], stored["theta_minus"], np.array(stored["alpha"]))


def design(model, outputs) -> tuple[rg.RobotGait, dict]:
    q_minus = ro.pose_on_ground(model, np.array(START_POSE), TARGET.step_length or 0.39, (0, 1))
    start = ro.initial_gait(model, outputs, q_minus, 5, {3: SWING_KNEE_BUMP})
    res = ro.design(model, outputs, start, TARGET)
    if not res.success:
        raise SystemExit(f"rabbit: the design did not converge ({res.message}; worst constraint {res.worst_constraint:.3g})")
    print(f"design: {res.iterations} iterations, {res.wall_time_s:.1f} s, J = {res.cost_per_m:.1f} N^2 m^2 s/m", file=sys.stderr)
    return res.gait, {"cost_per_m": res.cost_per_m, "iterations": res.iterations, "constraints": res.constraints,
                      "target": {"speed_mps": TARGET.speed, "step_length_m": TARGET.step_length, "mu": TARGET.mu,
                                 "min_normal_force_N": TARGET.min_normal_force, "clearance_m": TARGET.clearance}}


def main(argv: list[str] | None = None) -> int:
    args = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    args.add_argument("--reuse", action="store_true", help="walk the gait stored in docs/numbers/rabbit.json")
    args.add_argument("--ablation", action="store_true", help="also the counterfactual walks (the stored ones are kept without it)")
    opts = args.parse_args(argv)
    robot = load_robot("rabbit")
    model = model_of(robot)
    outputs = rg.outputs_of(model)
    if opts.reuse:
        stored = json.loads(NUMBERS.read_text())
        gait, design_numbers = gait_of(model, outputs, stored["gait"]), stored["design"]
    else:
        gait, design_numbers = design(model, outputs)
    zd = rz.analyze(model, gait)
    orbit = rz.orbit(zd, np.linspace(0.0, 1.0, 201))
    gains = rw.Gains.critically_damped(model.n - 1, GAINS_EPS)
    q_minus, dq_minus = rw.fixed_point_state(zd)
    one = rw.walk(model, gait, gains, q_minus, dq_minus, 1)
    returned = float(max(np.max(np.abs(one.steps[0].q_minus - q_minus)), np.max(np.abs(one.steps[0].dq_minus - dq_minus))))
    eig = {}
    for eps in POINCARE_EPS:
        print(f"Poincaré map at eps = {eps}", file=sys.stderr)
        ev = np.linalg.eigvals(rw.poincare_jacobian(model, gait, rw.Gains.critically_damped(model.n - 1, eps), q_minus, dq_minus))
        eig[str(eps)] = sorted((float(abs(v)) for v in ev), reverse=True)
    print(f"MuJoCo walk: {FOOTSTRIKES} footstrikes", file=sys.stderr)
    t0 = time.perf_counter()
    walk = walk_on_mujoco(model, zd, gains, FOOTSTRIKES, CONTROL_DT, frame_dt=1.0 / 60.0)
    wall = time.perf_counter() - t0
    errors = [s.velocity_error for s in walk.footstrikes]
    out = {
        "robot": "rabbit",
        "gait": gait.to_json(),
        "design": design_numbers,
        "zero_dynamics": {"delta_zero_squared": zd.delta_zero**2, "zeta_minus": zd.zeta_minus, "V_zero_minus": zd.V_zero_minus,
                          "K": zd.K, "period_s": zd.period_s, "step_length_m": zd.step_length_m, "speed_mps": zd.speed_mps,
                          "stable": zd.stable, "impact_invariance_residual": rg.impact_invariance_residual(model, gait)},
        "orbit": {"max_abs_torque_Nm": [float(v) for v in np.max(np.abs(orbit.torque), axis=0)],
                  "min_normal_force_N": float(np.min(orbit.ground_force[:, 1])),
                  "max_friction_ratio": float(np.max(np.abs(orbit.ground_force[:, 0]) / orbit.ground_force[:, 1])),
                  "min_mid_step_clearance_m": float(np.min(orbit.swing_foot[50:151, 1]))},
        "closed_loop": {"gains_eps": GAINS_EPS, "one_step_return_error": returned, "poincare_eigenvalue_magnitudes": eig},
        "mujoco": {"version": mujoco.__version__, "footstrikes": len(walk.footstrikes), "fell": walk.fell, "fall_reason": walk.fall_reason,
                   "velocity_errors": errors, "median_velocity_error": float(np.median(errors)) if errors else None,
                   "worst_velocity_error": float(np.max(errors)) if errors else None,
                   "peak_penetration_m": float(max(s.peak_penetration_m for s in walk.footstrikes)) if errors else None,
                   "periods_s": list(walk.periods_s), "grazes": walk.grazes, "control_dt_s": CONTROL_DT,
                   "converged_period_gap": (walk.periods_s[-1] / zd.period_s - 1.0) if walk.periods_s else None,
                   "wall_time_s": wall},
        "environment": {"python": platform.python_version(), "numpy": np.__version__, "machine": platform.machine()},
    }
    out["mujoco"]["converged_period"] = _converged(walk.periods_s, zd)
    if opts.ablation:
        out["ablation"] = ablation(model, zd, gains, walk, wall)
    elif NUMBERS.exists() and "ablation" in (old := json.loads(NUMBERS.read_text())):
        out["ablation"] = old["ablation"]  # kept from the last --ablation run (same gait: checked by tests/test_robot_hzd.py)
    out["biped3_cross_check"] = cross_check()
    out["old_foot_frictionless"] = old_foot_counterfactual(model, zd, gains)
    NUMBERS.write_text(json.dumps(out, indent=1) + "\n")
    figures(model, gait, zd, orbit, walk)
    filmstrip(robot, walk)
    if "ablation" in out:
        ablation_figure(out["ablation"])
    print(f"wrote {NUMBERS} and {IMG}/rabbit_step.png, rabbit_mujoco.png, rabbit_walk.png, rabbit_ablation.png", file=sys.stderr)
    return 0


def _converged(periods, zd) -> dict:
    """The walk's converged step period and its gap to the orbit, each with the fit's uncertainty
    (``engine.experiments.robot_ablation.converged_gap``)."""
    from hzd_mj.engine.experiments.robot_ablation import converged_gap

    return converged_gap(periods, zd)


ABLATION_STEPS = FOOTSTRIKES


def ablation(model, zd, gains, walk, wall: float) -> dict:
    """The ablation ladder (module docstring, item 4; ``engine.experiments.robot_ablation``) on
    the validation preset, ``walk`` (of ``wall`` seconds) its base."""
    from hzd_mj.engine.experiments.robot_ablation import robot_ablation, walk_record
    from hzd_mj.engine.settings import PRESETS
    from hzd_mj.product.run.metrics import json_safe

    preset = PRESETS["validation"]
    return json_safe(robot_ablation(model, zd, gains, preset, ABLATION_STEPS, "singles",
                                    progress=lambda line: print(line, file=sys.stderr),
                                    base_walk=walk_record(walk, preset.timestep, wall)))


def filmstrip(robot, walk) -> None:
    """rabbit_walk.png: MuJoCo's RABBIT through its last complete step, five frames from one
    footstrike to the next (EGL, offscreen), each titled with its time."""
    from hzd_mj.engine.mujoco.robot_mjcf import robot_xml

    if len(walk.footstrikes) < 2 or not walk.frames:
        return
    m = mujoco.MjModel.from_xml_string(robot_xml(robot))
    d = mujoco.MjData(m)
    t0, t1 = walk.footstrikes[-2].t_pre, walk.footstrikes[-1].t_pre
    times = np.array([t for t, _ in walk.frames])
    picks = [int(np.argmin(np.abs(times - t))) for t in np.linspace(t0, t1, 5)]
    images = []
    with mujoco.Renderer(m, 360, 300) as renderer:
        for i in picks:
            d.qpos[:] = walk.frames[i][1]
            mujoco.mj_forward(m, d)
            renderer.update_scene(d, camera="track")
            images.append((walk.frames[i][0], renderer.render()))
    fig, axs = plt.subplots(1, len(images), figsize=(3.0 * len(images), 3.8))
    for ax, (t, img) in zip(axs, images):
        ax.imshow(img)
        ax.set_title(f"t = {t:.3f} s", fontsize=9)
        ax.axis("off")
    stance = (len(walk.footstrikes) - 1) % 2  # after footstrike k, side k % 2 stands (side 0, leg a, red, before the first)
    fig.suptitle(f"RABBIT on MuJoCo {walk.engine_version}: footstrike {len(walk.footstrikes) - 1} to {len(walk.footstrikes)}, "
                 f"the {'red' if stance == 0 else 'blue'} leg in stance", fontsize=10)
    fig.tight_layout()
    fig.savefig(IMG / "rabbit_walk.png", dpi=100)
    plt.close(fig)


def ablation_figure(ab: dict) -> None:
    """rabbit_ablation.png: the ladder's figure, the three-link run's (``figures.ablation.ladder_figure``)."""
    from hzd_mj.product.figures.ablation import ladder_figure

    ladder_figure(ab, IMG / "rabbit_ablation.png")


OLD_FOOT_STEPS = 8


def old_foot_counterfactual(model, zd, gains) -> dict:
    """Both robots' footstrikes with and without the old stance foot's friction from the new
    foot's first contact until it lifts (walk_on_mujoco's old_foot_frictionless), 8 each, and
    how many physics steps of each transient the old foot still touched the floor."""
    from hzd_mj.model.planar import PlanarModel
    from hzd_mj.model.robot import biped3
    from hzd_mj.product.input.gait_file import load_spec, resolve_gait

    spec = load_spec(ROOT / "gaits" / "optimized_resolved.json")
    g3 = resolve_gait(spec.gait, spec.model).gait
    m3 = PlanarModel(biped3(spec.model, spec.mujoco.foot_radius))
    gait3 = rg.RobotGait(rg.outputs_of(m3), g3.theta_plus, g3.theta_minus, g3.alpha)
    cases = {"rabbit": (model, zd, gains, CONTROL_DT),
             "biped3": (m3, rz.analyze(m3, gait3), rw.Gains(np.array(spec.controller.kp, float), np.array(spec.controller.kd, float)),
                        spec.mujoco.control_dt)}
    out = {}
    for name, (m, z, k, dt) in cases.items():
        print(f"old-foot counterfactual: {name}", file=sys.stderr)
        errs, steps = {}, {}
        for frictionless in (False, True):
            w = walk_on_mujoco(m, z, k, OLD_FOOT_STEPS, dt, old_foot_frictionless=frictionless)
            errs[frictionless] = [s.velocity_error for s in w.footstrikes]
            steps[frictionless] = [s.old_foot_contact_steps for s in w.footstrikes]
        out[name] = {"velocity_errors": errs[False], "velocity_errors_frictionless": errs[True],
                     "identical": errs[False] == errs[True], "old_foot_contact_steps": steps[False],
                     "largest_change": float(max(abs(a - b) for a, b in zip(errs[False], errs[True])))}
    return out


def cross_check() -> dict:
    """The seed biped's shipped optimized gait walked by the described-robot walker."""
    from hzd_mj.model.planar import PlanarModel
    from hzd_mj.model.robot import biped3
    from hzd_mj.product.input.gait_file import load_spec, resolve_gait

    spec = load_spec(ROOT / "gaits" / "optimized_resolved.json")
    g3 = resolve_gait(spec.gait, spec.model).gait
    model = PlanarModel(biped3(spec.model, spec.mujoco.foot_radius))
    gait = rg.RobotGait(rg.outputs_of(model), g3.theta_plus, g3.theta_minus, g3.alpha)
    zd = rz.analyze(model, gait)
    gains = rw.Gains(np.array(spec.controller.kp, float), np.array(spec.controller.kd, float))
    print(f"cross-check: the seed biped's optimized gait, {FOOTSTRIKES} footstrikes", file=sys.stderr)
    walk = walk_on_mujoco(model, zd, gains, FOOTSTRIKES, spec.mujoco.control_dt)
    errors = [s.velocity_error for s in walk.footstrikes]
    return {"gait": "gaits/optimized_resolved.json", "footstrikes": len(errors), "fell": walk.fell,
            "median_velocity_error": float(np.median(errors)), "worst_velocity_error": float(np.max(errors)),
            "last_period_s": walk.periods_s[-1], "orbit_period_s": zd.period_s,
            "last_period_gap": walk.periods_s[-1] / zd.period_s - 1.0, "grazes": walk.grazes}


def figures(model, gait, zd, orbit, walk) -> None:
    """rabbit_step.png: the designed step as stick figures, the joints and the torques along it;
    rabbit_mujoco.png: the MuJoCo walk's footstrike errors and step periods."""
    robot = model.robot
    fig, axs = plt.subplots(1, 3, figsize=(16, 4.6), gridspec_kw={"width_ratios": [1.3, 1, 1]})
    ax = axs[0]
    for i in range(0, len(orbit.s), 25):
        pts = model.points(orbit.q[i])
        shade = 0.25 + 0.6 * i / len(orbit.s)
        for k in robot.links:
            a, b = pts[f"{k.name}_proximal"], pts[f"{k.name}_tip"]
            color = "#c0392b" if k.name.endswith("_a") else "#2e6fd8" if k.name.endswith("_b") else "0.2"
            ax.plot([a[0], b[0]], [a[1], b[1]], color=color, alpha=shade, lw=2)
    ax.plot(orbit.swing_foot[:, 0], orbit.swing_foot[:, 1], "k:", lw=1, label="swing foot")
    ax.axhline(0.0, color="0.5", lw=0.8)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m] (from the stance foot)")
    ax.set_ylabel("y [m]")
    ax.set_title(f"RABBIT's step: {zd.speed_mps:.2f} m/s, {zd.step_length_m:.2f} m, {zd.period_s:.3f} s")
    ax.legend(loc="upper left", fontsize=8)
    ax = axs[1]
    for j, c in enumerate(robot.coordinates):
        ax.plot(orbit.t, orbit.q[:, j], label=c.name)
    ax.set_xlabel("time since the impact [s]")
    ax.set_ylabel("coordinate [rad]")
    ax.set_title("the orbit's coordinates (q1, q2 hips; q3, q4 knees; q5 torso)")
    ax.legend(fontsize=8, ncol=2)
    ax = axs[2]
    for j, joint in enumerate(robot.actuated):
        ax.plot(orbit.t, orbit.torque[:, j], label=joint.name + (" (stance)" if j in (0, 2) else " (swing)"))
    ax.set_xlabel("time since the impact [s]")
    ax.set_ylabel("motor torque [N m]")
    ax.set_title(f"torques on the orbit (limit {robot.actuated[0].torque_limit:g} N m)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(IMG / "rabbit_step.png", dpi=110)
    plt.close(fig)
    fig, axs = plt.subplots(1, 2, figsize=(11, 4))
    e = [100 * s.velocity_error for s in walk.footstrikes]
    axs[0].bar(range(1, len(e) + 1), e, color="#2e6fd8")
    axs[0].axhline(1.0, color="#c0392b", ls="--", lw=1, label="tolerance 1 %")
    axs[0].set_xlabel("footstrike")
    axs[0].xaxis.get_major_locator().set_params(integer=True)
    axs[0].set_ylabel("post-impact velocity error, KE metric [%]")
    axs[0].set_title(f"MuJoCo {mujoco.__version__} vs the rigid impact map (validation preset)")
    axs[0].legend(fontsize=8)
    if walk.periods_s:
        axs[1].plot(range(2, len(walk.periods_s) + 2), walk.periods_s, "o-", label="MuJoCo: footstrike to footstrike")
    axs[1].axhline(zd.period_s, color="k", ls="--", lw=1, label="HZD periodic orbit")
    axs[1].set_xlabel("step")
    axs[1].xaxis.get_major_locator().set_params(integer=True)
    axs[1].set_ylabel("step period [s]")
    axs[1].set_title("RABBIT's step period on MuJoCo")
    axs[1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(IMG / "rabbit_mujoco.png", dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    raise SystemExit(main())
