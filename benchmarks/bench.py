"""hzd_mj speed benchmarks. Each figure is printed next to a baseline measured in the same run.

usage: python benchmarks/bench.py [--quick | --smoke] [--only NAME ...] [--json PATH]

Not a test: timings depend on the machine and its load; compare the ratios, not the seconds.
--quick uses fewer repeats and shorter walks; --smoke runs every benchmark at its smallest
size, once, only to show that it runs through (tests/test_bench.py; its figures mean nothing).
--json PATH also writes every printed figure as {benchmark: {figure: value}}, with a "machine"
section (CPU, core count, load average at the start and the end, versions, the size used);
scripts/regenerate_docs.py --only bench runs it for the figures the docs quote.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering: must precede the first mujoco import

import argparse  # noqa: E402
import functools  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import platform  # noqa: E402
import re  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from dataclasses import asdict, dataclass  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from hzd_mj.engine import api
from hzd_mj.hzd import simulate, zero_dynamics
from hzd_mj.hzd.controller import ControlLaw, ControllerParams, control
from hzd_mj.hzd.gait import from_seed_f
from hzd_mj.hzd.optimize import OptimizeSpec, _Problem, bounds, gait_from_vector, optimize_gait, vector_from_gait
from hzd_mj.model import dynamics, kinematics
from hzd_mj.model.params import BipedParams
from hzd_mj.product.input import sweep_file
from hzd_mj.product.input.gait_file import SEED_F


@dataclass(frozen=True)
class Size:
    """How much each benchmark does: repeats (best of), interleaved rounds, and problem sizes."""

    repeat: int
    rounds: int
    shooting_iter: int  # SLSQP iterations of the shooting baseline
    sim_steps: int  # analytic closed-loop steps
    mujoco_steps: int  # footstrikes per MuJoCo walk
    sweep_steps: int  # footstrikes per sweep point
    bare_ticks: int  # bare batch stepping: rounds of 40 physics steps
    frames: int  # rendered frames per contender
    e2e_steps: int  # steps of the end-to-end run (analytic and MuJoCo)


SIZES = {
    "full": Size(repeat=3, rounds=3, shooting_iter=60, sim_steps=10, mujoco_steps=10, sweep_steps=4, bare_ticks=200, frames=120, e2e_steps=10),
    "quick": Size(repeat=1, rounds=2, shooting_iter=15, sim_steps=3, mujoco_steps=4, sweep_steps=2, bare_ticks=50, frames=30, e2e_steps=10),
    "smoke": Size(repeat=1, rounds=1, shooting_iter=1, sim_steps=1, mujoco_steps=1, sweep_steps=1, bare_ticks=2, frames=2, e2e_steps=1),
}


RESULTS: dict[str, dict] = {}
"""Every figure the benchmarks print, {benchmark: {figure: value}}: what --json writes."""


def record(section: str, key: str, value):
    """Keep ``value`` as ``section.key`` of the --json record (a non-finite number as null) and
    return it, so that a figure is printed as it is recorded."""
    if isinstance(value, np.generic):
        value = value.item()
    RESULTS.setdefault(section, {})[key] = None if isinstance(value, float) and not math.isfinite(value) else value
    return value


def slug(label: str) -> str:
    """A label as a key of the record: ``coarse 50 us`` -> ``coarse_50_us``."""
    return re.sub(r"[^a-z0-9]+", "_", label.lower()).strip("_")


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
        from hzd_mj.model import impact

        det = impact.impact_details(q0, dq0, p)
        sim = simulate.SimulationParams(steps=1, guard="phase", max_step_time=5.0, sample_dt=2e-3)
        phase = simulate.swing_phase(gait, gains, p, sim, det.q_plus, det.dq_plus)
        ts, xs = phase.t, phase.x
        if phase.end != "guard" or len(ts) < 4:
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


def bench_optimization(size: Size) -> None:
    from scipy.optimize import minimize

    p = BipedParams()
    gait, dq1 = from_seed_f(np.array(SEED_F), p)
    t_colloc, res = timed(lambda: optimize_gait(gait, dq1, p), repeat=size.repeat)
    # baseline: the same SLSQP problem by shooting, from the same scanned start
    spec = OptimizeSpec()
    prob = ShootingProblem(gait.degree, p, spec)
    colloc = _Problem(gait.degree, p, spec)
    x0 = vector_from_gait(gait, dq1)
    from hzd_mj.hzd.optimize import _scan_speed

    x0 = _scan_speed(colloc, x0)
    lo, hi = np.array(bounds(gait.degree)).T
    max_iter = size.shooting_iter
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
    sec = "optimization"
    print("gait optimization from the seed's vector f")
    print(f"  collocated zero dynamics (hzd_mj): {record(sec, 'collocated_s', t_colloc):8.2f} s"
          f"   J = {record(sec, 'collocated_cost', res.cost_u2):.2f}, {record(sec, 'collocated_iterations', res.iterations)} iterations")
    record(sec, "shooting_converged", bool(shoot.success))
    status = "converged" if shoot.success else f"stopped: {shoot.message}"
    print(
        f"  naive full-order shooting (baseline): {record(sec, 'shooting_s', t_shoot):8.2f} s"
        f"   J = {record(sec, 'shooting_cost', prob.evaluate(shoot.x)['cost']):.2f}, "
        f"{record(sec, 'shooting_iterations', shoot.nit)} iterations ({record(sec, 'shooting_status', status)}),"
        f" {record(sec, 'shooting_simulations', prob.evaluations)} simulations"
    )
    print(f"  speed-up: {record(sec, 'speedup', t_shoot / t_colloc):.1f}x (target: collocated under 2 s)")


@functools.lru_cache(maxsize=1)
def _optimized():
    """The optimized example gait and its zero dynamics, computed once for all benchmarks."""
    p = BipedParams()
    gait, dq1 = from_seed_f(np.array(SEED_F), p)
    res = optimize_gait(gait, dq1, p)
    return p, res, zero_dynamics.analyze(res.gait, p)


def bench_simulation(size: Size) -> None:
    p, res, zd = _optimized()
    gains = ControllerParams()
    q0, dq0 = simulate.pre_impact_start(res.gait, zd.dtheta_minus)
    steps = size.sim_steps
    sim = simulate.SimulationParams(steps=steps)
    t_fast, _ = timed(lambda: simulate.simulate(res.gait, p, gains, sim, q0, dq0), repeat=size.repeat)

    # baseline: the same simulation with the vectorized numpy control law in the right-hand side
    # (no push in this benchmark; the signature is simulate.closed_loop_rhs's)
    def slow_rhs(law, push=None):
        assert push is None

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
    sec = "simulation"
    record(sec, "steps", steps)
    print("full-order closed-loop simulation")
    print(f"  scalar ControlLaw path (hzd_mj):  {record(sec, 'scalar_steps_per_s', steps / t_fast):8.1f} steps/s")
    print(f"  vectorized numpy path (baseline): {record(sec, 'numpy_steps_per_s', steps / t_slow):8.1f} steps/s")
    print(f"  speed-up: {record(sec, 'speedup', t_slow / t_fast):.1f}x")
    law = ControlLaw(res.gait, gains, p)
    x = np.concatenate([q0, dq0])
    n = 2000 if size.repeat > 1 or size.rounds > 1 else 20
    t_law, _ = timed(lambda: [law.evaluate(*x) for _ in range(n)])
    t_vec, _ = timed(lambda: [control(res.gait, gains, x[:3], x[3:], p) for _ in range(n)])
    print(f"  one control evaluation: {record(sec, 'control_scalar_us', t_law / n * 1e6):.1f} us (scalar)"
          f" vs {record(sec, 'control_numpy_us', t_vec / n * 1e6):.1f} us (numpy)")


def bench_robot_model(size: Size) -> None:
    """The analytic model derived from a robot's description (model/planar.py) against the seed
    biped's hand-derived closed form (model/dynamics.py, model/impact.py) on the same states: D
    with C dq + G (what the control law needs every tick) and the impact matrices; RABBIT's
    five-link model for scale. Interleaved rounds; each ratio is planar / closed form."""
    from hzd_mj.model import impact
    from hzd_mj.model import robot as rb
    from hzd_mj.model.planar import PlanarModel

    p = BipedParams()
    three, rabbit = PlanarModel(rb.biped3(p)), PlanarModel(rb.load_robot("rabbit"))
    n = 500 if size.repeat > 1 or size.rounds > 1 else 10
    rng = np.random.default_rng(0)
    s3 = [(rng.uniform(-1.0, 1.0, 3), rng.normal(size=3)) for _ in range(n)]
    s5 = [(rng.uniform(-1.0, 1.0, 5), rng.normal(size=5)) for _ in range(n)]
    times = interleaved({
        "closed": lambda: [(dynamics.mass_matrix(q, p), dynamics.bias(q, dq, p)) for q, dq in s3],
        "planar": lambda: [(three.mass_matrix(q), three.bias(q, dq)) for q, dq in s3],
        "rabbit": lambda: [(rabbit.mass_matrix(q), rabbit.bias(q, dq)) for q, dq in s5],
        "closed_impact": lambda: [impact.impact_matrices(q, p) for q, _ in s3],
        "planar_impact": lambda: [three.impact_matrices(q) for q, _ in s3],
    }, max(size.rounds, 1))
    sec = "robot_model"
    print("analytic model from a description (model/planar.py) against the closed form")
    for key, label in (("closed", "closed form D + bias, 3 links"), ("planar", "planar D + bias, 3 links"),
                       ("rabbit", "planar D + bias, RABBIT (5 links)"), ("closed_impact", "closed form impact, 3 links"),
                       ("planar_impact", "planar impact, 3 links")):
        print(f"  {label}: {min_median([t / n * 1e6 for t in times[key]], sec, f'{key}_us')} us per state")
    ratio = [a / b for a, b in zip(times["planar"], times["closed"])]
    print(f"  planar / closed form, D + bias: {min_median(ratio, sec, 'dynamics_ratio')}")
    ratio = [a / b for a, b in zip(times["planar_impact"], times["closed_impact"])]
    print(f"  planar / closed form, impact: {min_median(ratio, sec, 'impact_ratio')}")


def interleaved(contenders: dict, rounds: int) -> dict[str, list[float]]:
    """Wall times [s] of each contender over ``rounds`` interleaved rounds (a shared machine's
    load drifts over a run, so contenders alternate instead of running back to back)."""
    times = {k: [] for k in contenders}
    for _ in range(rounds):
        for k, fn in contenders.items():
            times[k].append(timed(fn)[0])
    return times


def min_median(values, section: str, key: str) -> str:
    """``min a, median b`` of the values, recorded as ``key_min`` and ``key_median`` of the section."""
    lo = record(section, f"{key}_min", min(values))
    med = record(section, f"{key}_median", float(np.median(values)))
    return f"min {lo:.3f}, median {med:.3f}"


def contact_rich_bare(model, log, n_sub: int):
    """The bare-stepping baseline of a logged walk: at every tick, the walk's logged state,
    torques and foot contacts are restored and MuJoCo steps the tick's ``n_sub`` physics steps
    with nothing else (no control law, no bookkeeping). So the baseline does the walk's own
    contact-rich physics, where replaying the torques open loop would let the biped fall through
    the floor. Returns (the stepping function, the fraction of ticks with a contact)."""
    import mujoco


    idx = api.Indices.of(model)
    data = mujoco.MjData(model)
    geoms = idx.foot_geom
    contype0 = model.geom_contype.copy()
    conaff0 = model.geom_conaffinity.copy()
    rows = list(zip(log["qpos"], log["qvel"], log["ctrl"], log["contact_a"], log["contact_b"]))
    seen = []

    def bare(count=False):
        try:
            for qpos, qvel, ctrl, ca, cb in rows:
                data.qpos[:], data.qvel[:], data.ctrl[:] = qpos, qvel, ctrl
                for g, on in zip(geoms, (ca, cb)):
                    model.geom_contype[g] = contype0[g] if on else 0
                    model.geom_conaffinity[g] = conaff0[g] if on else 0
                mujoco.mj_step(model, data, n_sub)
                if count:
                    seen.append(data.ncon > 0)  # contacts of the tick's (restored) state
        finally:
            model.geom_contype[:], model.geom_conaffinity[:] = contype0, conaff0

    bare(count=True)
    return bare, float(np.mean(seen)) if seen else 0.0


def bench_mujoco(size: Size) -> None:
    """The closed-loop MuJoCo walk against bare mj_step doing the same contact-rich physics."""
    from hzd_mj.engine.settings import PRESETS

    p, res, zd = _optimized()
    orb = zero_dynamics.orbit_at(zd, np.array([0.0]))
    steps = size.mujoco_steps
    for name in ("validation", "mujoco_default"):
        settings = PRESETS[name]
        model = api.build_model(p, settings)

        def closed_loop():
            return api.walk(model, res.gait, ControllerParams(), p, settings, orb.q[0], orb.dq[0], steps, zd.period_s)

        walk = closed_loop()
        bare, bare_contact = contact_rich_bare(model, walk.log, settings.substeps)
        walk_contact = float(np.mean(walk.log["contact_a"] | walk.log["contact_b"])) if len(walk.log["t"]) else 0.0
        times = interleaved({"walk": closed_loop, "bare": bare}, size.rounds * size.repeat)
        sim_s = walk.simulated_s
        ratios = [w / b for w, b in zip(times["walk"], times["bare"])]
        sec = "mujoco"
        print(f"MuJoCo closed loop, {name} preset ({record(sec, f'{name}_footstrikes', walk.steps_completed)} footstrikes,"
              f" {record(sec, f'{name}_simulated_s', sim_s):.2f} s simulated, {record(sec, f'{name}_rounds', len(ratios))} interleaved rounds)")
        print(f"  closed loop (hzd_mj twin):  {record(sec, f'{name}_walk_wall_per_sim_s', min(times['walk']) / sim_s):8.3f} s wall per simulated s"
              f" (ticks with contact: {record(sec, f'{name}_walk_contact_percent', 100 * walk_contact):.0f} %)")
        print(f"  bare mj_step, same states:  {record(sec, f'{name}_bare_wall_per_sim_s', min(times['bare']) / sim_s):8.3f} s wall per simulated s"
              f" (ticks with contact: {record(sec, f'{name}_bare_contact_percent', 100 * bare_contact):.0f} %;"
              " the logged state, torques and contacts restored each tick)")
        print(f"  ratio closed loop / bare: {min_median(ratios, sec, f'{name}_ratio')} (target: at most 1.15x)")


_ENGINE_PROBE = """
import json, sys, time
sys.path.insert(0, sys.argv[1])
import numpy as np
import mujoco
from bench import _optimized, contact_rich_bare
from hzd_mj.engine import api
from hzd_mj.engine.settings import PRESETS
from hzd_mj.hzd import zero_dynamics
from hzd_mj.hzd.controller import ControllerParams
p, res, zd = _optimized()
orb = zero_dynamics.orbit_at(zd, np.array([0.0]))
settings = PRESETS["validation"]
model = api.build_model(p, settings)
t0 = time.perf_counter()
walk = api.walk(model, res.gait, ControllerParams(), p, settings, orb.q[0], orb.dq[0], int(sys.argv[2]), zd.period_s)
t_walk = time.perf_counter() - t0
bare, _ = contact_rich_bare(model, walk.log, settings.substeps)
t0 = time.perf_counter()
bare()
t_bare = time.perf_counter() - t0
print(json.dumps({"mujoco": mujoco.__version__, "walk": t_walk / walk.simulated_s, "bare": t_bare / walk.simulated_s}))
"""


def bench_engines(size: Size, other_python: str | None) -> None:
    """The same closed-loop walk on two MuJoCo versions: this interpreter's and ``--other-python``'s
    (a venv with another MuJoCo; hzd_mj is imported from this checkout), in interleaved rounds."""
    import subprocess

    if not other_python:
        why = record("engines", "skipped", "give --other-python PATH, the python of a venv with another MuJoCo")
        print(f"engine versions: skipped ({why})")
        return
    root = Path(__file__).resolve().parents[1]
    env = {**os.environ, "PYTHONPATH": f"{root}{os.pathsep}{root / 'benchmarks'}"}
    steps = str(size.mujoco_steps)
    out: dict[str, dict[str, list[float]]] = {}
    for _ in range(max(2, size.rounds * size.repeat)):
        for py in (sys.executable, other_python):
            proc = subprocess.run([py, "-c", _ENGINE_PROBE, str(root / "benchmarks"), steps], env=env, cwd=root,
                                  capture_output=True, text=True, check=True)
            r = json.loads(proc.stdout.strip().splitlines()[-1])
            entry = out.setdefault(r["mujoco"], {"walk": [], "bare": []})
            entry["walk"].append(r["walk"])
            entry["bare"].append(r["bare"])
    sec = "engines"
    record(sec, "footstrikes", int(steps))
    record(sec, "versions", sorted(out))
    print(f"MuJoCo versions, validation preset ({steps} footstrikes per walk, interleaved subprocesses)")
    for version, t in out.items():
        v = slug(version)
        print(f"  MuJoCo {version}: closed loop {min_median(t['walk'], sec, f'{v}_walk_wall_per_sim_s')} s wall per simulated s;"
              f" bare contact-rich stepping {min_median(t['bare'], sec, f'{v}_bare_wall_per_sim_s')}")
    if len(out) == 2:
        (va, ta), (vb, tb) = sorted(out.items())
        print(f"  {vb} against {va}: closed loop {record(sec, 'newer_walk_speedup_min', min(ta['walk']) / min(tb['walk'])):.2f}x faster (min),"
              f" {record(sec, 'newer_walk_speedup_median', float(np.median(ta['walk'])) / float(np.median(tb['walk']))):.2f}x (median);"
              f" bare stepping {record(sec, 'newer_bare_speedup_min', min(ta['bare']) / min(tb['bare'])):.2f}x (min)")


def bench_sweep(size: Size) -> None:
    """Sweep throughput: the same walk points on mujoco.batch (2 threads, and 1) against the
    serial loop a user would write (walker.walk per point) and the fleet's own serial path."""
    from hzd_mj.engine.api import build_model
    from hzd_mj.product.input.sweep_file import parse_sweep
    from hzd_mj.study import experiments

    root = Path(__file__).resolve().parent.parent
    raw = {
        "name": "bench",
        "gait": str(root / "gaits" / "optimized_resolved.json"),
        "experiment": {"kind": "walk", "steps": size.sweep_steps},
        "base": {"preset": "validation"},
        "grid": {"timeconst": [0.001, 0.002], "dampratio": [5.0, 10.0], "friction": [0.8, 1.0]},
    }
    spec = parse_sweep(raw, root / "benchmarks" / "bench_sweep.json")
    ctx = sweep_file.sweep_context(spec)
    points = list(spec.points)

    def batch(threads):
        rows = experiments.evaluate(spec, points, "batch", threads, ctx)
        return sum(r["simulated_s"] for r in rows)

    def fleet_serial():
        rows = experiments.evaluate(spec, points, "serial", 1, ctx)
        return sum(r["simulated_s"] for r in rows)

    def twin_loop():  # one walker.walk per point, then the same comparison

        total = 0.0
        for p in points:
            model = build_model(ctx.params, p.settings)
            _, _, q_plus, dq_plus = experiments.perturbed_start(ctx, p)
            r = api.walk(model, ctx.gait, ctx.gains, ctx.params, p.settings, q_plus, dq_plus, spec.experiment.steps, ctx.zd.period_s)
            api.compare_walk(r, ctx.zd, ctx.gains, p.settings, model)
            total += r.simulated_s
        return total

    # interleaved rounds, best of each: a shared machine's load drifts over a run
    runs = {"batch2": lambda: batch(2), "batch1": lambda: batch(1), "twin": twin_loop, "serial": fleet_serial}
    best = {k: (math.inf, 0.0) for k in runs}
    for _ in range(size.rounds):
        for k, fn in runs.items():
            api.forget_costs()  # every run measures its settings' cost again
            t, sim = timed(fn)
            best[k] = min(best[k], (t, sim))
    (t2, sim2), (t1, sim1), (tt, simt), (ts, sims) = best["batch2"], best["batch1"], best["twin"], best["serial"]
    sec = "sweep"
    record(sec, "rounds", size.rounds)
    print(f"sweep throughput ({record(sec, 'points', len(points))} walk points x {record(sec, 'footstrikes', spec.experiment.steps)}"
          f" footstrikes, validation-like contacts, {record(sec, 'simulated_s', sim2):.1f} s simulated)")
    print(f"  mujoco.batch, 2 threads (hzd_mj):   {record(sec, 'batch_2_threads_sim_per_wall', sim2 / t2):8.2f} simulated s per wall s")
    print(f"  mujoco.batch, 1 thread:             {record(sec, 'batch_1_thread_sim_per_wall', sim1 / t1):8.2f} simulated s per wall s")
    print(f"  serial loop of walker.walk:           {record(sec, 'walker_loop_sim_per_wall', simt / tt):8.2f} simulated s per wall s (baseline)")
    print(f"  fleet's serial reference path:      {record(sec, 'fleet_serial_sim_per_wall', sims / ts):8.2f} simulated s per wall s")
    print(f"  ratio batch 2 threads / fleet serial path: {record(sec, 'batch_2_threads_over_fleet_serial', (sim2 / t2) / (sims / ts)):.2f}x"
          " (target: at least 1.8x on 2 cores)")
    print(f"  ratio batch 2 threads / loop of walker.walk: {record(sec, 'batch_2_threads_over_walker_loop', (sim2 / t2) / (simt / tt)):.2f}x")

    # the fleet alone (run_fleet on the same walks, without the sweep's per-point analysis)
    from hzd_mj.engine.api import Start
    from hzd_mj.engine.api import walk_fleet as run_fleet

    starts = []
    for p in points:
        _, _, q_plus, dq_plus = experiments.perturbed_start(ctx, p)
        starts.append(Start(tuple(q_plus), tuple(dq_plus), spec.experiment.steps))

    def fleet(executor, threads):
        models = [build_model(ctx.params, p.settings) for p in points]
        rs = run_fleet(models, [p.settings for p in points], starts, ctx.gait, ctx.gains, ctx.params, ctx.zd.period_s,
                       executor, threads)
        return sum(r.simulated_s for r in rs)

    ft = interleaved({"batch2": lambda: fleet("batch", 2), "batch1": lambda: fleet("batch", 1),
                      "serial": lambda: fleet("serial", 1)}, max(size.rounds * size.repeat, 1))
    fleet_ratio = [s / b for s, b in zip(ft["serial"], ft["batch2"])]
    print(f"  the fleet alone (run_fleet, the same walks; {record(sec, 'fleet_rounds', len(fleet_ratio))} interleaved rounds):"
          f" batch 2 threads / serial path {record(sec, 'fleet_batch_2_threads_over_serial', min(ft['serial']) / min(ft['batch2'])):.2f}x"
          f" (of the best rounds; per round {min_median(fleet_ratio, sec, 'fleet_batch_2_threads_over_serial_per_round')}),"
          f" batch 2 threads / 1 thread {record(sec, 'fleet_batch_2_threads_over_1_thread', min(ft['batch1']) / min(ft['batch2'])):.2f}x")

    # the physics alone: bare mj_step of the same model, 8 simulations, on 1 and 2 threads
    from mujoco import batch as mjbatch

    model = build_model(ctx.params, points[0].settings)

    def bare(threads):
        b = mjbatch.Batch(model, len(points), threads)
        b.reset()
        for _ in range(size.bare_ticks):
            b.step(nstep=40)

    tb1 = tb2 = math.inf
    for _ in range(max(size.rounds, 5 if size.repeat > 1 or size.rounds > 1 else 1)):  # interleaved, best of
        tb1 = min(tb1, timed(lambda: bare(1))[0])
        tb2 = min(tb2, timed(lambda: bare(2))[0])
    print(f"  bare mujoco.batch stepping, 2 threads against 1: {record(sec, 'bare_batch_2_threads_over_1_thread', tb1 / tb2):.2f}x"
          " (the most threads can give)")


def bench_render(size: Size) -> None:
    """Frames per second of the fast render preset against MuJoCo's default rendering."""
    import mujoco

    from hzd_mj.engine.settings import PRESETS
    from hzd_mj.product.figures import render
    from hzd_mj.product.figures.render_settings import RenderSettings

    p = BipedParams()
    model = api.build_model(p, PRESETS["validation"])
    data = mujoco.MjData(model)
    qpos = np.zeros(model.nq)
    n = size.frames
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
        t_full, _ = timed(lambda: [video.frame(qpos, qpos, [((0.0, 0.0), (0.0, 300.0), -1.0)], "t = 0 s") for _ in range(n)])
    sec = "render"
    record(sec, "frames", n)
    print("offscreen rendering, 640x480 (EGL)")
    print(f"  fast preset (hzd_mj):              {record(sec, 'fast_frames_per_s', n / t_fast):8.1f} frames/s")
    print(f"  MuJoCo default rendering:          {record(sec, 'default_frames_per_s', n / t_default):8.1f} frames/s")
    print(f"  ratio: {record(sec, 'fast_over_default', t_default / t_fast):.1f}x (target: at least 4x)")
    print(f"  a full video frame (ghost, arrows, readout): {record(sec, 'full_frames_per_s', n / t_full):.1f} frames/s")


def bench_multirate(size: Size) -> None:
    """Multi-rate stepping (mujoco.coarse_timestep) against the fixed 25 us step: the walk's wall
    time per simulated second in interleaved rounds, and what each coarse step moves in the
    gait-level budget and the footstrike metrics (sweeps/multirate.json maps the whole grid)."""
    from dataclasses import replace

    from hzd_mj.engine.settings import PRESETS

    p, res, zd = _optimized()
    orb = zero_dynamics.orbit_at(zd, np.array([0.0]))
    steps = 20 if size.repeat > 1 or size.rounds > 1 else 6  # the budget needs a converged tail (20: as the sweep)
    base = PRESETS["validation"]
    variants = {"fixed 25 us": base, "coarse 50 us": replace(base, coarse_timestep=5e-5),
                "coarse 100 us": replace(base, coarse_timestep=1e-4),
                "coarse 250 us, fine 50 ms before": replace(base, coarse_timestep=2.5e-4, fine_before_s=0.05)}
    models = {k: api.build_model(p, s) for k, s in variants.items()}
    walks = {}

    def walk(k):
        r = api.walk(models[k], res.gait, ControllerParams(), p, variants[k], orb.q[0], orb.dq[0], steps, zd.period_s)
        walks[k] = r
        return r

    times = interleaved({k: functools.partial(walk, k) for k in variants}, max(size.rounds * size.repeat, 1))
    sec = "multirate"
    print(f"multi-rate stepping, validation preset ({record(sec, 'footstrikes', steps)} footstrikes per walk,"
          f" {record(sec, 'rounds', len(times['fixed 25 us']))} interleaved rounds)")
    ref = None
    for k, r in walks.items():
        cmp = api.compare_walk(r, zd, ControllerParams(), variants[k], models[k]).as_dict()
        b, sm = cmp.get("gait_budget"), cmp["summary"]
        gap = b["period_gap_measured"] if b and b.get("available") else math.nan
        nums = (gap, sm["median_velocity_error"] or math.nan, sm["worst_velocity_error"] or math.nan)
        ref = ref or (times[k], nums)
        ratios = [f / t for f, t in zip(ref[0], times[k])]
        v = slug(k)
        moved = ", ".join(f"{name} {record(sec, f'{v}_moved_{slug(name)}_points', 100 * (a - b0)):+.3f}"
                          for name, a, b0 in zip(("period gap", "median error", "worst error"), nums, ref[1]))
        print(f"  {k:34s} {record(sec, f'{v}_wall_per_sim_s', min(times[k]) / r.simulated_s):6.3f} s wall per simulated s;"
              f" speed-up {min_median(ratios, sec, f'{v}_speedup')}x; {record(sec, f'{v}_physics_steps', r.physics_steps)} physics steps;"
              f" moved [points]: {moved}")
    print("  target: at least 5x with every number within 0.05 points")


def bench_ablation(size: Size) -> None:
    """The ablation ladder's cost (engine/experiments/ablation.py): each of its walks alone, as a ratio of its
    wall time to the base walk's in interleaved rounds, beside the cost model that --ablation
    prints before it starts; then the whole ladder (one fleet) against one base walk."""
    from hzd_mj.engine.settings import PRESETS

    p, res, zd = _optimized()
    orb = zero_dynamics.orbit_at(zd, np.array([0.0]))
    steps = size.mujoco_steps
    base = PRESETS["validation"]
    walks = api.ablation_walks("singles")
    variants = {w.label: api.ablation_variant_settings(base, w) for w in walks}
    models = {k: api.build_model(p, s) for k, s in variants.items()}
    start = api.Start(tuple(orb.q[0]), tuple(orb.dq[0]), steps, tick_log=False)

    def walk(k):
        return api.walk_fleet([models[k]], [variants[k]], [start], res.gait, ControllerParams(), p, zd.period_s, "serial", 1)

    times = interleaved({k: functools.partial(walk, k) for k in variants}, max(size.rounds, 1))
    ref = times["base"]
    sec = "ablation"
    print(f"ablation ladder walks, validation preset ({record(sec, 'footstrikes', steps)} footstrikes each,"
          f" {record(sec, 'rounds', len(ref))} interleaved rounds, serial)")
    per_s = steps * zd.period_s
    for k, v in variants.items():
        est_s = (per_s / v.timestep) * api.ABLATION_COST_PER_PHYSICS_STEP_S + (per_s / v.control_dt) * api.ABLATION_COST_PER_TICK_S
        ratios = [t / b for t, b in zip(times[k], ref)]
        w = slug(k)
        print(f"  {k:78s} {record(sec, f'{w}_s', min(times[k])):7.2f} s; cost {min_median(ratios, sec, f'{w}_cost')}x the base walk;"
              f" cost model {record(sec, f'{w}_cost_model_s', est_s):6.1f} s")
    t0 = time.perf_counter()
    out = api.ablation_ladder(zd, ControllerParams(), p, base, footstrikes=steps)
    whole = time.perf_counter() - t0
    estimated = api.ablation_cost(base, zd.period_s, steps)["estimated_wall_s"]
    print(f"  the whole ladder (10 walks, one fleet, batch on 2 threads): {record(sec, 'ladder_s', whole):.1f} s"
          f" = {record(sec, 'ladder_over_base_walk', whole / min(ref)):.1f}x one base walk;"
          f" estimated before it started: {record(sec, 'ladder_estimated_s', estimated):.1f} s;"
          f" {record(sec, 'ladder_physics_steps', out['cost']['physics_steps']):.3g} physics steps")


def bench_ray(size: Size) -> None:
    """Ray's overhead per chunk against local execution, the same sweep of isolated footstrikes
    split into one-point chunks, on a local Ray cluster of 2 CPUs (its start-up included once)."""
    import subprocess
    import tempfile

    try:
        import ray  # noqa: F401
    except ImportError:
        why = record("ray", "skipped", "Ray is not installed; pip install -e '.[ray]'")
        print(f"Ray overhead: skipped ({why})")
        return
    root = Path(__file__).resolve().parents[1]
    n = 4 if size.repeat > 1 or size.rounds > 1 else 2
    with tempfile.TemporaryDirectory() as tmp:
        sweep = Path(tmp) / "ray_bench.json"
        sweep.write_text(json.dumps({"name": "ray_bench", "gait": str(root / "gaits" / "optimized_resolved.json"),
                                     "experiment": {"kind": "footstrike"}, "grid": {"dampratio": [5.0 + k for k in range(n)]}, "chunk": 1}))

        def run(executor, k):
            t0 = time.perf_counter()
            proc = subprocess.run([sys.executable, "-m", "hzd_mj.sweep", str(sweep), "--out", str(Path(tmp) / f"{executor}{k}"),
                                   "--executor", executor, "--threads", "2", "--quiet"], cwd=root, capture_output=True, text=True)
            assert proc.returncode == 0, proc.stderr
            return time.perf_counter() - t0

        t = {"local": [], "ray": []}
        for k in range(max(size.rounds, 1)):  # interleaved
            for ex in t:
                t[ex].append(run(ex, k))
    over = [(r - loc) / n for r, loc in zip(t["ray"], t["local"])]
    sec = "ray"
    print(f"Ray against local execution ({record(sec, 'chunks', n)} one-point chunks of an isolated footstrike, 2 CPUs,"
          f" {record(sec, 'rounds', len(over))} interleaved rounds)")
    print(f"  local: {min_median(t['local'], sec, 'local_s')} s; ray: {min_median(t['ray'], sec, 'ray_s')} s (a fresh local cluster each time)")
    print(f"  overhead per chunk, cluster start-up spread over the chunks: {min_median(over, sec, 'overhead_per_chunk_s')} s")


def bench_warp(size: Size) -> None:
    """The MuJoCo Warp executor against mujoco.batch (2 threads) on the same fleet: isolated
    footstrikes from 20 ms before the impact on the validation contact, one world each, with
    per-world time constants. On a GPU this is the throughput figure; on Warp's CPU device it
    only shows that the path runs (it steps about 300x slower than C MuJoCo there)."""
    from dataclasses import replace

    from hzd_mj.engine.api import engine_version
    from hzd_mj.engine.settings import PRESETS

    reason = api.warp_unavailable()
    if reason is not None:
        print(f"MuJoCo Warp executor: skipped ({record('warp', 'skipped', reason)})")
        return
    p, res, zd = _optimized()
    s_a = float(zd.phase_at_time(np.array([zd.period_s - 0.02]))[0])
    orb = zero_dynamics.orbit_at(zd, np.array([s_a]))
    on_gpu = api.warp_device() != "cpu"
    n = (1024 if on_gpu else 8) if size.repeat > 1 or size.rounds > 1 else 2
    sets = [replace(PRESETS["validation"], solref=(0.001 * (1 + k / n), 1.0)) for k in range(n)]
    start = api.Start(tuple(orb.q[0]), tuple(orb.dq[0]), 1, swing_enabled=True)

    def fleet(executor):
        models = [api.build_model(p, s) for s in sets]
        rs = api.walk_fleet(models, sets, [start] * n, res.gait, ControllerParams(), p, zd.period_s, executor, 2)
        return sum(r.simulated_s for r in rs)

    fleet("warp")  # compiles (or loads) Warp's kernels once
    sim = {}
    times = interleaved({ex: (lambda ex=ex: sim.setdefault(ex, fleet(ex))) for ex in ("batch", "warp")}, max(size.rounds, 1))
    sec = "warp"
    record(sec, "device", api.warp_device())
    print(f"MuJoCo Warp executor ({record(sec, 'version', engine_version('warp'))}) against mujoco.batch, {record(sec, 'worlds', n)}"
          f" isolated footstrikes, {record(sec, 'simulated_s', sim['batch']):.2f} s simulated, {record(sec, 'rounds', len(times['warp']))}"
          " interleaved rounds")
    for ex in ("batch", "warp"):
        print(f"  {ex:6s} {record(sec, f'{ex}_sim_per_wall', sim[ex] / min(times[ex])):10.3f} simulated s per wall s (best round)")
    print(f"  ratio warp / batch: {record(sec, 'warp_over_batch', min(times['batch']) / min(times['warp'])):.4f}x"
          + ("" if on_gpu else " (Warp's CPU device: a correctness path, not a speed one)"))


def bench_end_to_end(size: Size) -> None:
    """The README's main command, python -m hzd_mj.run gaits/optimized.json (10 analytic steps,
    20 MuJoCo footstrikes, both videos, the report), against its analytic stages alone, in
    interleaved rounds; and where its time goes (metrics.json's stage_wall_time_s)."""
    import subprocess
    import tempfile

    root = Path(__file__).resolve().parents[1]
    spec = json.loads((root / "gaits" / "optimized.json").read_text())
    if size.e2e_steps < 10:  # --smoke only: the shipped file as it is otherwise
        spec["simulation"]["steps"] = spec["mujoco"]["steps"] = size.e2e_steps
    stages = []
    with tempfile.TemporaryDirectory() as tmp:
        gait = Path(tmp) / "optimized.json"
        gait.write_text(json.dumps(spec))

        def run(*extra):
            out = Path(tmp) / f"r{len(extra)}"
            t0 = time.perf_counter()
            proc = subprocess.run([sys.executable, "-m", "hzd_mj.run", str(gait), "--out", str(out), "--force", "--quiet", *extra], cwd=root)
            wall = time.perf_counter() - t0
            if not extra:
                stages.append(json.loads((out / "metrics.json").read_text()).get("stage_wall_time_s") or {})
            return wall, proc.returncode

        times = {"full": [], "analytic": []}
        codes = []
        for _ in range(max(size.rounds, 1)):
            for k, extra in (("full", ()), ("analytic", ("--no-mujoco", "--no-video"))):
                w, rc = run(*extra)
                times[k].append(w)
                codes.append(rc)
    sec = "end_to_end"
    print(f"end to end: python -m hzd_mj.run gaits/optimized.json ({record(sec, 'analytic_steps', spec['simulation']['steps'])} analytic steps, "
          f"{record(sec, 'mujoco_footstrikes', spec['mujoco']['steps'])} MuJoCo footstrikes, both videos, report;"
          f" {record(sec, 'rounds', len(times['full']))} interleaved rounds)")
    print(f"  whole product:        {min_median(times['full'], sec, 'full_s')} s (exit codes {record(sec, 'exit_codes', sorted(set(codes)))};"
          " target: under 20 s)")
    print(f"  analytic stages only: {min_median(times['analytic'], sec, 'analytic_s')} s")
    best = record(sec, "stages_s", stages[int(np.argmin(times["full"]))] if stages else {})
    print("  where the time goes (fastest run, metrics.json stage_wall_time_s; the video overlaps the stages after the walk):")
    for name, sec in best.items():
        print(f"    {name:32s} {sec:6.2f} s")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument("--quick", action="store_true", help="fewer repeats and iterations")
    mode.add_argument("--smoke", action="store_true", help="every benchmark at its smallest size, once (a test that it runs)")
    parser.add_argument("--only", nargs="+", choices=["optimization", "simulation", "robot_model", "mujoco", "multirate", "engines", "sweep",
                                                      "ray", "warp", "render", "end_to_end", "ablation"],
                        help="run only these benchmarks")
    parser.add_argument("--other-python", metavar="PATH",
                        help="engines: the python of a venv with another MuJoCo version to time against this one")
    parser.add_argument("--json", metavar="PATH", type=Path, help="also write every figure to PATH, {benchmark: {figure: value}}")
    args = parser.parse_args()
    benches = {
        "optimization": bench_optimization,
        "simulation": bench_simulation,
        "robot_model": bench_robot_model,
        "mujoco": bench_mujoco,
        "multirate": bench_multirate,
        "engines": lambda size: bench_engines(size, args.other_python),
        "sweep": bench_sweep,
        "ray": bench_ray,
        "warp": bench_warp,
        "render": bench_render,
        "end_to_end": bench_end_to_end,
        "ablation": bench_ablation,
    }
    size_name = "smoke" if args.smoke else "quick" if args.quick else "full"
    size = SIZES[size_name]
    record_machine(size_name, size)
    t0 = time.perf_counter()
    for name in args.only or benches:
        benches[name](size)
    record("machine", "loadavg_end", list(os.getloadavg()))
    record("machine", "wall_s", time.perf_counter() - t0)
    if args.json:
        tmp = args.json.with_name(args.json.name + ".tmp")
        tmp.write_text(json.dumps(RESULTS, indent=1) + "\n")
        tmp.replace(args.json)


def record_machine(size_name: str, size: Size) -> None:
    """The "machine" section of the record: where and how the bench ran (its load at the start;
    main adds the load at the end)."""
    import mujoco

    from hzd_mj.product.run.summary import environment

    facts = {**environment(), "mujoco": mujoco.__version__,
             "mujoco_version_numbers": [int(n) for n in re.findall(r"\d+", mujoco.__version__)[:3]],  # a doc quotes numbers
             "processor": platform.processor(), "cpu_count": os.cpu_count(),
             "loadavg_start": list(os.getloadavg()), "started_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
             "argv": sys.argv[1:], "size": size_name, "size_figures": asdict(size)}
    for key, value in facts.items():
        record("machine", key, value)


if __name__ == "__main__":
    main()
