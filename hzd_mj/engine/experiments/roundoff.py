"""The round-off ensemble: how far round-off alone moves a walk's converged period gap.

The walk is chaotic enough that the last bits of its state, which another machine's BLAS kernel,
compiler or CPU changes, move its converged gap by several times the convergence fit's
uncertainty (issue 31: the optimized gait's gap read -4.58 % on another machine against -4.61 ±
0.01 % here). So the run walks the same gait ``walks`` times from the orbit's post-impact state
with its velocities scaled by ``1 + LEVEL * PERTURBATIONS[k]`` (the first walk unperturbed), as one
fleet on MuJoCo, and reports the spread of their converged gaps beside the fit's uncertainty. The
gap's uncertainty is the larger of the two, and says which.

A perturbation of 1e-12 is far above one ulp (2e-16) and far below anything physical: a walk that
the ensemble moves by more than its fit's ± is one whose quoted digits would not survive another
machine.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from ...hzd import zero_dynamics
from ...limits import MIN_ROUNDOFF_WALKS
from ...hzd.controller import ControllerParams
from ...model.params import BipedParams
from ..mujoco.mjcf import build_model
from ..settings import MujocoSettings
from ..walk.walker import Start, run_fleet, state3
from .ablation import walk_gap

__all__ = ["LEVEL", "MIN_WALKS", "combined_uncertainty", "robot_roundoff_ensemble", "roundoff_ensemble"]

LEVEL = 1e-12
"""The relative size of each walk's perturbation of the starting velocities."""
MIN_WALKS = MIN_ROUNDOFF_WALKS
"""The fewest walks whose spread is reported (fewer: the gait file is refused)."""


def _scale(k: int) -> float:
    """Walk k's velocity scale: 1, then 1 + 1e-12, 1 - 1e-12, 1 + 2e-12, 1 - 2e-12, ..."""
    if k == 0:
        return 1.0
    n = (k + 1) // 2
    return 1.0 + LEVEL * n * (1 if k % 2 else -1)


def roundoff_ensemble(zd: zero_dynamics.ZeroDynamics, gains: ControllerParams, params: BipedParams, settings: MujocoSettings,
                      walks: int, footstrikes: int, *, executor: str = "batch", nthread: int = 2,
                      progress: Callable[[int, int], None] | None = None) -> dict:
    """Walk the ensemble and measure the spread of its converged gaps.

    Args:
      zd: the gait's zero dynamics (the walks start at its orbit's post-impact state).
      gains, params, settings: the PD gains, the biped and the run's MuJoCo settings.
      walks: the ensemble's size (at least ``MIN_WALKS``).
      footstrikes: each walk's footstrikes.
      progress: ``progress(done, total)`` in footstrikes over the whole fleet.
    Returns:
      ``walks``, ``level``, ``scales`` (each walk's velocity scale), ``gaps`` and
      ``gap_uncertainties`` (each walk's converged gap and its fit's uncertainty, fractions;
      nan for a walk that fell), ``converged`` (each: its periods had settled), ``mean``,
      ``spread`` (the sample standard deviation of the finished walks' gaps; nan with fewer than
      two), ``range`` (max - min) and ``wall_s``.
    """
    if walks < MIN_WALKS:
        raise ValueError(f"roundoff_ensemble: at least {MIN_WALKS} walks, got {walks}")
    orb = zero_dynamics.orbit_at(zd, np.array([0.0]))
    scales = [_scale(k) for k in range(walks)]
    starts = [Start(state3(orb.q[0]), state3(np.asarray(orb.dq[0]) * s), footstrikes, tick_log=False) for s in scales]
    models = [build_model(params, settings) for _ in starts]
    done = [0] * walks

    def report(i: int, k: int, _n: int) -> None:
        done[i] = k
        if progress is not None:
            progress(sum(done), footstrikes * walks)

    t0 = time.perf_counter()
    results = run_fleet(models, [settings] * walks, starts, zd.gait, gains, params, zd.period_s, executor, nthread, progress=report)
    wall = time.perf_counter() - t0
    gaps, uncs, conv = [], [], []
    for r in results:
        t_contact = np.array([s.t_contact for s in r.strikes if s.done])
        if r.fell or len(t_contact) < 4:
            gaps.append(math.nan)
            uncs.append(math.nan)
            conv.append(False)
            continue
        g = walk_gap(np.diff(t_contact), zd)
        gaps.append(float(g["gap"]))
        uncs.append(float(g["gap_uncertainty"]))
        conv.append(bool(g["converged"]))
    return _ensemble(scales, gaps, uncs, conv, wall)


def _ensemble(scales: list[float], gaps: list[float], uncs: list[float], conv: list[bool], wall_s: float) -> dict:
    """The ensemble's record from each walk's gap: the mean, spread and range over every walk that
    finished (``converged`` says whether its periods had settled)."""
    good = [g for g in gaps if math.isfinite(g)]
    return {"walks": len(scales), "level": LEVEL, "scales": scales, "gaps": gaps, "gap_uncertainties": uncs, "converged": conv,
            "mean": float(np.mean(good)) if good else math.nan,
            "spread": float(np.std(good, ddof=1)) if len(good) >= 2 else math.nan,
            "range": float(max(good) - min(good)) if len(good) >= 2 else math.nan, "wall_s": wall_s}


def combined_uncertainty(fit: float | None, spread: float | None) -> tuple[float | None, str]:
    """The larger of the fit's uncertainty and the ensemble's spread, and which it is ("fit",
    "round-off ensemble"); the fit's alone where there is no spread."""
    f = fit if fit is not None and math.isfinite(fit) else None
    s = spread if spread is not None and math.isfinite(spread) else None
    if s is None:
        return f, "fit"
    if f is None or s > f:
        return s, "round-off ensemble"
    return f, "fit"


def robot_roundoff_ensemble(model, zd, gains, settings: MujocoSettings, walks: int, footstrikes: int, *,
                            max_step_time: float = 3.0, base_walk: dict | None = None, workers: int = 2,
                            progress: Callable[[str], None] | None = None) -> dict:
    """The round-off ensemble of a described robot's MuJoCo walk (module docstring): ``walks``
    walks (the first, unperturbed, is ``base_walk`` when given: the run's own), one a process;
    ``roundoff_ensemble``'s keys."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    from .robot_ablation import converged_gap, walk_once

    if walks < MIN_WALKS:
        raise ValueError(f"robot_roundoff_ensemble: at least {MIN_WALKS} walks, got {walks}")
    scales = [_scale(k) for k in range(walks)]
    t0 = time.perf_counter()
    records: list[dict | None] = [base_walk] + [None] * (walks - 1) if base_walk is not None else [None] * walks
    todo = [k for k, r in enumerate(records) if r is None]
    with ProcessPoolExecutor(max_workers=max(1, min(workers, len(todo))), mp_context=multiprocessing.get_context("spawn")) as pool:
        futures = {k: pool.submit(walk_once, model, zd, gains, settings, footstrikes, max_step_time, scales[k]) for k in todo}
        for n, (k, f) in enumerate(futures.items(), 1):
            records[k] = f.result()
            if progress is not None:
                progress(f"round-off walk {n}/{len(todo)} done ({time.perf_counter() - t0:.0f} s)")
    gaps, uncs, conv = [], [], []
    for r in records:
        assert r is not None
        c = converged_gap(r["periods"], zd) if not r["fell"] else {}
        gap, unc = c.get("gap"), c.get("gap_uncertainty")
        gaps.append(float(gap) if gap is not None else math.nan)
        uncs.append(float(unc) if gap is not None and unc is not None else math.nan)
        conv.append(bool(gap is not None and c.get("converged")))
    return _ensemble(scales, gaps, uncs, conv, time.perf_counter() - t0)
