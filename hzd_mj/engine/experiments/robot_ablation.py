"""A described robot's ablation ladder on MuJoCo: the three-link biped's ladder
(``engine.experiments.ablation``: the same walks, the same variants of the settings, the same
extrapolation to a rigid contact, the same effects, interaction and Shapley shares), walked by
the described-robot walker (``engine.walk.robot_walker``).

The ingredients, each turned toward the HZD ideal by one counterfactual walk, relative to the
run's own settings (``MujocoSettings``, solref in its standard form: a time constant and a
damping ratio; ``ablation.variant_settings``):

* ``control_every_step``: the law at every physics step, not every ``control_dt``;
* ``small_foot``: a 0.1 mm sphere foot, not the run's (the rolling foot's lever);
* ``rigid_impact``: the soft footstrike's duration taken to 0: the walks at the time constant
  tau x 1, 1/2, 1/4 at a fixed timestep / tau, the gap fitted linearly in tau (weighted by each
  walk's fit uncertainty, inflated by the residual) and extrapolated to tau = 0;
* ``fine_timestep``: the timestep / 4 (the integration);
* ``law_through_footstrike``: every motor's torque held at its last pre-contact value from the
  new foot's first contact until the footstrike's transient ends (the law's reaction to the soft
  impact taken out).

``ideal`` is all of them together, its gap the testbed's rigid limit for this robot. An effect
is the run's gap minus the ablated walk's ("what the ingredient contributes": without it the gap
moves by minus the effect), its uncertainty the two fits' in quadrature. With
``subsets="all"`` every subset is walked and each ingredient gets its Shapley share of (base -
ideal).

Each walk's converged period gap is ``ablation.walk_gap``'s fit of its step periods (the rate
fitted freely); its uncertainty is the fit's, not a round-off spread across machines (no
ensemble here). The walks run in parallel processes, one a core (``workers``), the most
expensive first.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable
from typing import Any
from concurrent.futures import ProcessPoolExecutor, as_completed

import numpy as np

from ...hzd.convergence import converged
from ...hzd.robot_walk import Gains
from ...hzd.robot_zero_dynamics import RobotZeroDynamics
from ...model.planar import PlanarModel
from ..settings import MujocoSettings
from ..walk.robot_walker import RobotMujocoWalk, walk_on_mujoco
from .ablation import Walk, ablation_walks, changed, estimate_cost, problem, summarize, variant_settings, walk_gap

__all__ = ["COST_PER_PHYSICS_STEP_S", "COST_PER_TICK_S", "HEARTBEAT_S", "converged_gap", "estimate", "robot_ablation", "walk_once", "walk_record"]

HEARTBEAT_S = 30.0
"""While the walks run in processes, a progress line at least this often [s]."""
COST_PER_PHYSICS_STEP_S = 40e-6
COST_PER_TICK_S = 700e-6
"""``estimate``'s cost model [s]: one physics step of RABBIT in the described-robot walker (the
Python around mj_step included), and one control update (the law on the planar model), one
walk a core; measured here (MuJoCo 4.2.0, this project's 2-core machine): 63,157 steps and 1,579
updates of RABBIT's walk in about 3.5 s, the law 0.6 ms an update."""


def converged_gap(periods, zd: RobotZeroDynamics) -> dict:
    """A walk's converged step period (``hzd.convergence``: v_k = v_inf + A rate^k fitted) and its
    gap to the orbit's, each with the fit's uncertainty (None where too few steps to fit)."""
    if len(periods) < 3:
        return {"period_s": None, "uncertainty_s": None, "gap": None, "gap_uncertainty": None, "rate": None, "converged": False,
                "steps_to_converge": None}
    c = converged(list(periods), rate=zd.delta_zero**2)
    unc = c["uncertainty"] if c["uncertainty"] is not None and math.isfinite(c["uncertainty"]) else None
    return {"period_s": c["value"], "uncertainty_s": unc, "gap": c["value"] / zd.period_s - 1.0,
            "gap_uncertainty": None if unc is None else unc / zd.period_s, "rate": c["rate"], "converged": bool(c["converged"]),
            "steps_to_converge": c["steps_to_converge"]}


def estimate(settings: MujocoSettings, zd: RobotZeroDynamics, footstrikes: int, subsets: str = "singles") -> dict:
    """What the ladder will cost before it starts (``ablation.estimate_cost`` at this walker's
    ``COST_PER_*``, the walks shared over the workers)."""
    cost = estimate_cost(settings, zd.period_s, footstrikes, subsets, COST_PER_PHYSICS_STEP_S, COST_PER_TICK_S)
    cost["estimated_wall_s"] /= max(1, min(_workers(), cost["walks"]))
    return cost


def _workers() -> int:
    return max(1, min(2, os.cpu_count() or 1))


def walk_once(model: PlanarModel, zd: RobotZeroDynamics, gains: Gains, settings: MujocoSettings, footstrikes: int,
              max_step_time: float, start_dq_scale: float = 1.0) -> dict:
    """One walk of the ladder or of the round-off ensemble (a worker's job): ``walk_record``'s
    step periods, footstrikes and how it ended; ``start_dq_scale`` as ``walk_on_mujoco``'s."""
    t0 = time.perf_counter()
    w = walk_on_mujoco(model, zd, gains, footstrikes, settings.control_dt, max_step_time, settings=settings,
                       start_dq_scale=start_dq_scale)
    return walk_record(w, settings.timestep, time.perf_counter() - t0)


def walk_record(w: RobotMujocoWalk, timestep: float, wall_s: float) -> dict:
    """What the ladder keeps of a walk (``robot_ablation``'s ``base_walk``): its step periods,
    footstrikes, how it ended, its physics steps at ``timestep`` [s] and its wall time [s]."""
    return {"periods": list(w.periods_s), "footstrikes": len(w.footstrikes), "fell": w.fell, "fall_reason": w.fall_reason,
            "simulated_s": w.simulated_s, "physics_steps": int(round(w.simulated_s / timestep)),
            "worst_velocity_error": max((f.velocity_error for f in w.footstrikes), default=None), "wall_s": wall_s}


def _measured(walk: dict, zd: RobotZeroDynamics, base: MujocoSettings, variant: MujocoSettings) -> dict:
    """A walk's record for ``ablation.summarize``: ``walk_gap``'s keys (NaN for a walk that fell
    or is too short to fit), how it ended, what it changed."""
    periods = np.array(walk["periods"], dtype=float)
    m: dict[str, Any]
    if walk["fell"] or len(periods) < 3:
        m = {"gap": math.nan, "gap_uncertainty": math.nan, "converged": False, "steps_to_converge": None,
             "convergence_rate": None, "footstrikes_needed": None}
    else:
        m = walk_gap(periods, zd)
    m.update(footstrikes=walk["footstrikes"], fell=walk["fell"], fall_reason=walk["fall_reason"],
             physics_steps=walk["physics_steps"], wall_share_s=walk["wall_s"], settings=changed(base, variant),
             worst_velocity_error=walk["worst_velocity_error"])
    return m


def robot_ablation(model: PlanarModel, zd: RobotZeroDynamics, gains: Gains, settings: MujocoSettings, footstrikes: int,
                   subsets: str = "singles", progress: Callable[[str], None] | None = None, max_step_time: float = 3.0,
                   base_walk: dict | None = None, workers: int | None = None) -> dict:
    """The ladder (module docstring) of ``footstrikes`` each.

    Args:
      model, zd, gains: the robot, its gait's zero dynamics and the law's gains.
      settings: the run's MuJoCo settings (the base walk's).
      footstrikes: each walk's length.
      subsets: ``"singles"`` (each ingredient alone and all together) or ``"all"`` (every subset:
        the Shapley shares).
      progress: ``progress(line)`` as each walk ends, or None.
      max_step_time: a step longer than this [s] is a fall.
      base_walk: the run's own walk at ``settings`` (``walk_record``'s), not walked again; None
        walks it.
      workers: processes (one walk each at a time); None: one a core, at most two.
    Returns:
      ``ablation.summarize``'s record (``records.metrics.Ablation``'s keys) with ``cost`` (walks,
      wall time, physics steps, the estimate made before it started).
    Raises:
      ``SpecError`` for settings a ladder cannot start from (``ablation.problem``).
    """
    from ...errors import SpecError

    why = problem(settings)
    if why is not None:
        raise SpecError(why)
    walks = ablation_walks(subsets)
    variants = {w: variant_settings(settings, w) for w in walks}
    est = estimate(settings, zd, footstrikes, subsets)
    todo = [w for w in walks if not (base_walk is not None and w == Walk(frozenset()))]
    # the most expensive first (physics steps and control updates), so that the last to end is short
    todo.sort(key=lambda w: -(COST_PER_PHYSICS_STEP_S / variants[w].timestep + COST_PER_TICK_S / variants[w].control_dt))
    results: dict[Walk, dict] = {}
    if base_walk is not None:
        results[Walk(frozenset())] = base_walk
    t0 = time.perf_counter()
    n = workers if workers is not None else _workers()

    def done(w: Walk, r: dict) -> None:
        results[w] = r
        if progress is not None:
            gap = walk_gap(np.array(r["periods"]), zd)["gap"] if not r["fell"] and len(r["periods"]) >= 3 else math.nan
            progress(f"ablation walk {len(results)}/{len(walks)}: {w.label}: gap {100 * gap:+.3f} % "
                     f"({r['wall_s']:.0f} s, {time.perf_counter() - t0:.0f} s of an estimated {est['estimated_wall_s']:.0f} s)")

    if n <= 1 or len(todo) <= 1:
        for w in todo:
            done(w, walk_once(model, zd, gains, variants[w], footstrikes, max_step_time))
    else:
        import multiprocessing
        import threading

        quiet = threading.Event()

        def heartbeat() -> None:  # the first walk to end is the longest: a line every HEARTBEAT_S until then and after
            while progress is not None and not quiet.wait(HEARTBEAT_S):
                progress(f"ablation: {len(results)}/{len(walks)} walks done, {time.perf_counter() - t0:.0f} s of an estimated "
                         f"{est['estimated_wall_s']:.0f} s")

        beat = threading.Thread(target=heartbeat, name="hzd_mj-ablation-heartbeat", daemon=True)
        beat.start()
        try:
            with ProcessPoolExecutor(max_workers=min(n, len(todo)), mp_context=multiprocessing.get_context("spawn")) as pool:
                futures = {pool.submit(walk_once, model, zd, gains, variants[w], footstrikes, max_step_time): w for w in todo}
                for f in as_completed(futures):
                    done(futures[f], f.result())
        finally:
            quiet.set()
            beat.join()
    wall = time.perf_counter() - t0
    measured = {w: _measured(results[w], zd, settings, variants[w]) for w in walks}
    out = summarize(measured, footstrikes, subsets)
    out["cost"] = {"walks": len(todo), "wall_s": wall, "physics_steps": int(sum(results[w]["physics_steps"] for w in todo)),
                   "simulated_s": float(sum(results[w]["simulated_s"] for w in todo)), "executor": "processes",
                   "nthread": min(n, max(1, len(todo))), "estimated": est}
    return out
