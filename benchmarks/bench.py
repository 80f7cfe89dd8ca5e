"""hzd_mj speed benchmarks. Each figure is printed next to a baseline measured in the same run.

usage: python benchmarks/bench.py [--quick] [--only NAME ...]

Not a test: timings depend on the machine and its load; compare the ratios, not the seconds.
"""

from __future__ import annotations

import argparse
import functools
import math
import time

import numpy as np

from hzd_mj import dynamics, kinematics, simulate, zero_dynamics
from hzd_mj.controller import ControllerParams, ControlLaw, control
from hzd_mj.gait import from_seed_f
from hzd_mj.optimize import OptimizeSpec, _Problem, bounds, gait_from_vector, optimize_gait, vector_from_gait
from hzd_mj.params import BipedParams
from hzd_mj.spec import SEED_F


def timed(fn, repeat=1):
    best = math.inf
    out = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


class ShootingProblem(_Problem):
    """The same optimization, but cost and constraints from the full-order closed-loop
    simulation of one step (ode45-style shooting, as the seed did) instead of the collocated
    zero dynamics. Same decision vector, same constraint list, sampled at the same phases."""

    def evaluate(self, x):
        if self._x is not None and np.array_equal(x, self._x):
            return self._val
        self.evaluations += 1
        p, spec = self.params, self.spec
        mg = p.total_mass * p.g
        gait = gait_from_vector(x, self.degree, p)
        gains = ControllerParams()
        q0, dq0 = simulate.pre_impact_start(gait, x[1])
        from hzd_mj import impact

        det = impact.impact_details(q0, dq0, p)
        sim = simulate.SimulationParams(steps=1, guard="phase", max_step_time=5.0, sample_dt=2e-3)
        phase = simulate.swing_phase(gait, gains, p, sim, det.q_plus, det.dq_plus)
        ts, xs = phase["t"], phase["x"]
        if phase["end"] != "guard" or len(ts) < 4:
            bad = -np.ones(len(self._val["ineq"])) if self._val else -np.ones(10)
            self._x, self._val = np.array(x), {"gait": gait, "cost": 1e6, "ineq": bad, "eq": np.ones(2)}
            return self._val
        out = control(gait, gains, xs[:, :3], xs[:, 3:], p)
        ddq = dynamics.forward_dynamics(xs[:, :3], xs[:, 3:], out.u, p)
        grf = dynamics.ground_reaction_force(xs[:, :3], xs[:, 3:], ddq, p)
        s_traj = gait.phase(xs[:, 0])
        order = np.argsort(s_traj)
        fn = np.interp(self.s_all, s_traj[order], grf[order, 1])
        ft = np.interp(self.s_all, s_traj[order], grf[order, 0])
        sigma = dynamics.angular_momentum_about_stance_foot(xs[:, :3], xs[:, 3:], p)
        sig = np.interp(self.s_all, s_traj[order], sigma[order])
        cost = float(np.trapezoid(np.sum(out.u**2, axis=1), ts))
        sigma_minus = sigma[-1]
        dz = float(dynamics.angular_momentum_about_stance_foot(det.q_plus, det.dq_plus, p)) / float(
            dynamics.angular_momentum_about_stance_foot(q0, dq0, p)
        )
        height = kinematics.swing_foot(xs[:, :3], p)[:, 1]
        h = np.interp(self.s_all[1:-1], s_traj[order], height[order])
        s_in = self.s_all[1:-1]
        profile = np.where(s_in >= 0.5, spec.clearance_m * np.sin(2 * np.pi * s_in) ** 2, 0.0)
        ineq = np.concatenate(
            [
                [1.0 - 0.05 - dz**2],
                (sig / sigma_minus) ** 2 - spec.min_momentum_ratio**2,
                fn / mg - 0.05,
                (spec.mu * fn - ft) / mg,
                (spec.mu * fn + ft) / mg,
                np.array([det.impulse[1], spec.mu * det.impulse[1] - det.impulse[0], spec.mu * det.impulse[1] + det.impulse[0]])
                / (p.total_mass * abs(x[1]) * p.r),
                [det.old_stance_foot_velocity[1] - 0.05],
                (h - profile) / p.r,
            ]
        )
        eq = np.array([(xs[-1, 3] - x[1]) / abs(x[1]), float(gait.desired(np.asarray(0.0))[0])])
        self._x, self._val = np.array(x), {"gait": gait, "cost": cost, "ineq": ineq, "eq": eq}
        return self._val


def bench_optimization(quick: bool) -> None:
    from scipy.optimize import minimize

    p = BipedParams()
    gait, dq1 = from_seed_f(np.array(SEED_F), p)
    t_colloc, res = timed(lambda: optimize_gait(gait, dq1, p), repeat=1 if quick else 3)
    # baseline: the same SLSQP problem by shooting, from the same scanned start
    spec = OptimizeSpec()
    prob = ShootingProblem(gait.degree, p, spec)
    colloc = _Problem(gait.degree, p, spec)
    x0 = vector_from_gait(gait, dq1)
    from hzd_mj.optimize import _scan_speed

    x0 = _scan_speed(colloc, x0)
    lo, hi = np.array(bounds(gait.degree)).T
    max_iter = 15 if quick else 60
    t0 = time.perf_counter()
    c0 = prob.evaluate(x0)["cost"]
    shoot = minimize(
        lambda x: prob.evaluate(x)["cost"] / c0,
        x0,
        method="SLSQP",
        bounds=list(zip(lo, hi)),
        constraints=[{"type": "ineq", "fun": lambda x: prob.evaluate(x)["ineq"]}, {"type": "eq", "fun": lambda x: prob.evaluate(x)["eq"]}],
        options={"maxiter": max_iter, "ftol": 1e-10},
    )
    t_shoot = time.perf_counter() - t0
    print("gait optimization from the seed's vector f")
    print(f"  collocated zero dynamics (hzd_mj): {t_colloc:8.2f} s   J = {res.cost_u2:.2f}, {res.iterations} iterations")
    status = "converged" if shoot.success else f"stopped: {shoot.message}"
    print(
        f"  naive full-order shooting (baseline): {t_shoot:8.2f} s   J = {prob.evaluate(shoot.x)['cost']:.2f}, "
        f"{shoot.nit} iterations ({status}), {prob.evaluations} simulations"
    )
    print(f"  speed-up: {t_shoot / t_colloc:.1f}x (target: collocated under 2 s)")


@functools.lru_cache(maxsize=1)
def _optimized():
    """The optimized example gait and its zero dynamics, computed once for all benchmarks."""
    p = BipedParams()
    gait, dq1 = from_seed_f(np.array(SEED_F), p)
    res = optimize_gait(gait, dq1, p)
    return p, res, zero_dynamics.analyze(res.gait, p)


def bench_simulation(quick: bool) -> None:
    p, res, zd = _optimized()
    gains = ControllerParams()
    q0, dq0 = simulate.pre_impact_start(res.gait, zd.dtheta_minus)
    steps = 3 if quick else 10
    sim = simulate.SimulationParams(steps=steps)
    t_fast, _ = timed(lambda: simulate.simulate(res.gait, p, gains, sim, q0, dq0), repeat=1 if quick else 3)

    # baseline: the same simulation with the vectorized numpy control law in the right-hand side
    def slow_rhs(law):
        def rhs(_t, x):
            out = control(law.gait, law.gains, x[:3], x[3:], law.params)
            return np.concatenate([x[3:], dynamics.forward_dynamics(x[:3], x[3:], out.u, law.params)])

        return rhs

    original = simulate.closed_loop_rhs
    simulate.closed_loop_rhs = slow_rhs
    try:
        t_slow, _ = timed(lambda: simulate.simulate(res.gait, p, gains, sim, q0, dq0))
    finally:
        simulate.closed_loop_rhs = original
    print("full-order closed-loop simulation")
    print(f"  scalar ControlLaw path (hzd_mj):  {steps / t_fast:8.1f} steps/s")
    print(f"  vectorized numpy path (baseline): {steps / t_slow:8.1f} steps/s")
    print(f"  speed-up: {t_slow / t_fast:.1f}x")
    law = ControlLaw(res.gait, gains, p)
    x = np.concatenate([q0, dq0])
    n = 2000
    t_law, _ = timed(lambda: [law.evaluate(*x) for _ in range(n)])
    t_vec, _ = timed(lambda: [control(res.gait, gains, x[:3], x[3:], p) for _ in range(n)])
    print(f"  one control evaluation: {t_law / n * 1e6:.1f} us (scalar) vs {t_vec / n * 1e6:.1f} us (numpy)")


def bench_mujoco(quick: bool) -> None:
    """The closed-loop MuJoCo walk against bare mj_step on the same model and torques."""
    import mujoco

    from hzd_mj import mjcf, twin
    from hzd_mj.mujoco_settings import PRESETS

    p, res, zd = _optimized()
    orb = zero_dynamics.orbit_at(zd, np.array([0.0]))
    steps = 4 if quick else 10
    for name in ("validation", "mujoco_default"):
        settings = PRESETS[name]
        model = mjcf.build_model(p, settings)
        t_walk, walk = timed(
            lambda: twin.walk(model, res.gait, ControllerParams(), p, settings, orb.q[0], orb.dq[0], steps, zd.period_s),
            repeat=1 if quick else 3,
        )
        # baseline: the same model from the same state, the same recorded torques, bare mj_step per tick
        idx = mjcf.Indices.of(model)
        data = mujoco.MjData(model)
        qpos0, qvel0 = twin.mujoco_state(orb.q[0], orb.dq[0], 0, np.zeros(2), idx, p)
        ctrl = walk.log["ctrl"]
        n_sub = settings.substeps

        def bare():
            data.qpos[:], data.qvel[:] = qpos0, qvel0
            data.time = 0.0
            for c in ctrl:
                data.ctrl[:] = c
                mujoco.mj_step(model, data, n_sub)

        t_bare, _ = timed(bare, repeat=1 if quick else 3)
        sim_s = walk.simulated_s
        print(f"MuJoCo closed loop, {name} preset ({steps} footstrikes, {sim_s:.2f} s simulated)")
        print(f"  closed loop (hzd_mj twin): {t_walk / sim_s:8.3f} s wall per simulated s")
        print(f"  bare mj_step, same torques:  {t_bare / sim_s:8.3f} s wall per simulated s")
        print(f"  ratio: {t_walk / t_bare:.2f}x (target: at most 2x at the default settings)")


def bench_sweep(quick: bool) -> None:
    """Sweep throughput: the same walk points on mujoco.batch (2 threads, and 1) against the
    serial loop a user would write (twin.walk per point) and the fleet's own serial path."""
    from pathlib import Path

    from hzd_mj import experiments, twin
    from hzd_mj.mjcf import build_model
    from hzd_mj.sweep_spec import parse_sweep

    root = Path(__file__).resolve().parent.parent
    raw = {
        "name": "bench",
        "gait": str(root / "gaits" / "optimized_resolved.json"),
        "experiment": {"kind": "walk", "steps": 2 if quick else 4},
        "base": {"preset": "validation"},
        "grid": {"timeconst": [0.001, 0.002], "dampratio": [5.0, 10.0], "friction": [0.8, 1.0]},
    }
    spec = parse_sweep(raw, root / "benchmarks" / "bench_sweep.json")
    ctx = experiments.context(spec)
    points = list(spec.points)

    def batch(threads):
        rows = experiments.evaluate(spec, points, "batch", threads, ctx)
        return sum(r["simulated_s"] for r in rows)

    def fleet_serial():
        rows = experiments.evaluate(spec, points, "serial", 1, ctx)
        return sum(r["simulated_s"] for r in rows)

    def twin_loop():  # one twin.walk per point, then the same comparison
        from hzd_mj import comparison
        from hzd_mj.mjcf import Indices

        total = 0.0
        for p in points:
            model = build_model(ctx.run.model, p.settings)
            _, _, q_plus, dq_plus = experiments._perturbed_start(ctx, p)
            r = twin.walk(model, ctx.gait, ctx.run.controller, ctx.run.model, p.settings, q_plus, dq_plus, spec.experiment.steps, ctx.zd.period_s)
            comparison.compare(r, ctx.zd, ctx.run.controller, p.settings, Indices.of(model), model.opt.timestep)
            total += r.simulated_s
        return total

    # interleaved rounds, best of each: a shared machine's load drifts over a run
    runs = {"batch2": lambda: batch(2), "batch1": lambda: batch(1), "twin": twin_loop, "serial": fleet_serial}
    best = {k: (math.inf, 0.0) for k in runs}
    for _ in range(2 if quick else 3):
        for k, fn in runs.items():
            experiments._COSTS.clear()  # every run measures its settings' cost again
            t, sim = timed(fn)
            best[k] = min(best[k], (t, sim))
    (t2, sim2), (t1, sim1), (tt, simt), (ts, sims) = best["batch2"], best["batch1"], best["twin"], best["serial"]
    print(f"sweep throughput ({len(points)} walk points x {spec.experiment.steps} footstrikes, validation-like contacts, "
          f"{sim2:.1f} s simulated)")
    print(f"  mujoco.batch, 2 threads (hzd_mj):   {sim2 / t2:8.2f} simulated s per wall s")
    print(f"  mujoco.batch, 1 thread:             {sim1 / t1:8.2f} simulated s per wall s")
    print(f"  serial loop of twin.walk:           {simt / tt:8.2f} simulated s per wall s (baseline)")
    print(f"  fleet's serial reference path:      {sims / ts:8.2f} simulated s per wall s")
    print(f"  ratio batch 2 threads / fleet serial path: {(sim2 / t2) / (sims / ts):.2f}x (target: at least 1.7x on 2 cores)")
    print(f"  ratio batch 2 threads / loop of twin.walk: {(sim2 / t2) / (simt / tt):.2f}x")

    # the physics alone: bare mj_step of the same model, 8 simulations, on 1 and 2 threads
    from mujoco import batch as mjbatch

    model = build_model(ctx.run.model, points[0].settings)

    def bare(threads):
        b = mjbatch.Batch(model, len(points), threads)
        b.reset()
        for _ in range(50 if quick else 200):
            b.step(nstep=40)

    tb1 = tb2 = math.inf
    for _ in range(5):  # interleaved, best of five
        tb1 = min(tb1, timed(lambda: bare(1))[0])
        tb2 = min(tb2, timed(lambda: bare(2))[0])
    print(f"  bare mujoco.batch stepping, 2 threads against 1: {tb1 / tb2:.2f}x (the most threads can give)")


def bench_render(quick: bool) -> None:
    """Frames per second of the fast render preset against MuJoCo's default rendering."""
    import os

    os.environ.setdefault("MUJOCO_GL", "egl")
    import mujoco

    from hzd_mj import mjcf, render
    from hzd_mj.mujoco_settings import PRESETS, RenderSettings

    p = BipedParams()
    model = mjcf.build_model(p, PRESETS["validation"])
    data = mujoco.MjData(model)
    qpos = np.zeros(model.nq)
    n = 30 if quick else 120
    renderer = mujoco.Renderer(model, 480, 640)  # MuJoCo's defaults: shadows, reflections, 4x MSAA
    data.qpos[:] = qpos
    mujoco.mj_forward(model, data)

    def default():
        for _ in range(n):
            renderer.update_scene(data, camera="track")
            renderer.render()

    default()  # warm up
    t_default, _ = timed(default)
    renderer.close()
    with render.VideoRenderer(model, RenderSettings(preset="fast")) as video:
        video.frame(qpos)
        t_fast, _ = timed(lambda: [video.frame(qpos) for _ in range(n)])
        t_full, _ = timed(lambda: [video.frame(qpos, qpos, [((0.0, 0.0), (0.0, 300.0))], "t = 0 s") for _ in range(n)])
    print("offscreen rendering, 640x480 (EGL)")
    print(f"  fast preset (hzd_mj):              {n / t_fast:8.1f} frames/s")
    print(f"  MuJoCo default rendering:          {n / t_default:8.1f} frames/s")
    print(f"  ratio: {t_default / t_fast:.1f}x (target: at least 4x)")
    print(f"  a full video frame (ghost, arrows, readout): {n / t_full:.1f} frames/s")


def bench_end_to_end(quick: bool) -> None:
    """The whole product on the default example, 10 steps analytic and MuJoCo, video, report."""
    import json
    import subprocess
    import sys
    import tempfile
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    spec = json.loads((root / "gaits" / "optimized.json").read_text())
    spec["simulation"]["steps"] = 10
    spec["mujoco"]["steps"] = 10
    with tempfile.TemporaryDirectory() as tmp:
        gait = Path(tmp) / "bench.json"
        gait.write_text(json.dumps(spec))

        def run(*extra):
            t0 = time.perf_counter()
            proc = subprocess.run([sys.executable, "-m", "hzd_mj.run", str(gait), "--out", str(Path(tmp) / f"r{len(extra)}"), "--force", "--quiet", *extra], cwd=root)
            return time.perf_counter() - t0, proc.returncode

        t_full, rc = run()
        t_analytic, _ = run("--no-mujoco", "--no-video")
    print("end to end: python -m hzd_mj.run (optimized example, 10 steps analytic and MuJoCo, 640x480 video, report)")
    print(f"  whole product:            {t_full:8.1f} s (exit code {rc}; target: within 60 s)")
    print(f"  analytic stages only:     {t_analytic:8.1f} s")
    print(f"  ratio: {t_full / t_analytic:.1f}x")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="fewer repeats and iterations")
    parser.add_argument("--only", nargs="+", choices=["optimization", "simulation", "mujoco", "sweep", "render", "end_to_end"],
                        help="run only these benchmarks")
    args = parser.parse_args()
    benches = {
        "optimization": bench_optimization,
        "simulation": bench_simulation,
        "mujoco": bench_mujoco,
        "sweep": bench_sweep,
        "render": bench_render,
        "end_to_end": bench_end_to_end,
    }
    for name in args.only or benches:
        benches[name](args.quick)


if __name__ == "__main__":
    main()
