"""A described robot's counterfactual walks on MuJoCo: each one ingredient of the walk turned
toward the HZD ideal, and what that does to the converged gap ("without X the converged gap
moves by Y", the walk without X beside the walk with it).

The ingredients, relative to the run's own settings (``MujocoSettings``, solref in its standard
form: a time constant and a damping ratio):

* ``control_every_step``: the law at every physics step, not every ``control_dt``;
* ``small_foot``: a 0.1 mm sphere foot, not the run's (the rolling foot's lever);
* ``fine_timestep``: the timestep / 4 (the integration);
* ``rigid_impact``: a rigid contact, the soft footstrike's duration taken to 0: the walks at the
  time constant tau, tau / 2 and tau / 4 at a fixed timestep / tau (``tau_half``,
  ``tau_quarter``), the gap fitted linearly in tau (weighted by each fit's uncertainty) and
  extrapolated to tau = 0.

Each walk's converged period is ``hzd.convergence.converged``'s fit of its step periods, with
the fit's uncertainty (none for a walk too short to fit it: fewer than six footstrikes); an
effect's uncertainty combines the two walks' in quadrature. What
no walk here measures: the ingredients' interaction (no walk removes them all at once), and
the round-off spread across machines (no ensemble).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np

from ...hzd.convergence import converged
from ...hzd.robot_walk import Gains
from ...hzd.robot_zero_dynamics import RobotZeroDynamics
from ...model.planar import PlanarModel
from ..settings import MujocoSettings
from ..walk.robot_walker import walk_on_mujoco

__all__ = ["EFFECTS", "SMALL_FOOT_M", "WALKS", "converged_gap", "robot_ablation", "variant"]

SMALL_FOOT_M = 1e-4
"""The counterfactual's foot radius [m]."""
WALKS = ("control_every_step", "small_foot", "fine_timestep", "tau_half", "tau_quarter")
"""The counterfactual walks, in the order they run."""
EFFECTS = ("control_every_step", "small_foot", "fine_timestep", "rigid_impact")
"""The ingredients whose effects are reported (``rigid_impact`` from ``tau_*``'s extrapolation)."""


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


def variant(settings: MujocoSettings, name: str) -> tuple[MujocoSettings, float]:
    """The settings and the control period [s] of counterfactual walk ``name`` (``WALKS``)."""
    h = settings.timestep
    tau, zeta = settings.solref
    if name == "control_every_step":
        return settings, h
    if name == "small_foot":
        return dataclasses.replace(settings, foot_radius=SMALL_FOOT_M), settings.control_dt
    if name == "fine_timestep":
        return dataclasses.replace(settings, timestep=h / 4), settings.control_dt
    if name in ("tau_half", "tau_quarter"):
        k = 2.0 if name == "tau_half" else 4.0
        return dataclasses.replace(settings, timestep=h / k, solref=(tau / k, zeta)), settings.control_dt
    raise ValueError(f"robot_ablation: no counterfactual walk {name!r} (one of {', '.join(WALKS)})")


def robot_ablation(model: PlanarModel, zd: RobotZeroDynamics, gains: Gains, settings: MujocoSettings, footstrikes: int,
                   baseline: dict, progress: Callable[[str], None] | None = None, max_step_time: float = 3.0) -> dict:
    """The counterfactual walks (module docstring) of ``footstrikes`` each, and each ingredient's
    effect on the converged gap against ``baseline`` (``converged_gap`` of the run's own walk).

    Returns:
      ``{"baseline", each walk of WALKS: its converged_gap, worst velocity error and fall,
      "rigid_impact": the extrapolated gap and its uncertainty and slope, "effects": for each of
      EFFECTS its effect (gap without it minus the baseline's) and uncertainty}``. Raises
      ``ValueError`` for solref in the direct (negative) form.
    """
    if settings.solref[0] <= 0:
        raise ValueError("robot_ablation: solref must be (time constant, damping ratio) to halve its time constant")
    out: dict = {"baseline": baseline}
    for name in WALKS:
        s, control_dt = variant(settings, name)
        if progress is not None:
            progress(name)
        w = walk_on_mujoco(model, zd, gains, footstrikes, control_dt, max_step_time,
                           settings=dataclasses.replace(s, control_dt=control_dt) if control_dt != s.control_dt else s)
        c = converged_gap(w.periods_s, zd)
        c["worst_velocity_error"] = float(max(f.velocity_error for f in w.footstrikes)) if w.footstrikes else None
        c["fell"] = w.fell
        out[name] = c
    tau = settings.solref[0]
    taus = np.array([tau, tau / 2, tau / 4])
    runs = [baseline, out["tau_half"], out["tau_quarter"]]
    if any(r["gap"] is None for r in runs):
        out["rigid_impact"] = {"gap": None, "gap_uncertainty": None, "slope_per_s_of_tau": None}
    else:  # weighted by the fits' uncertainties where every walk has one, else an unweighted line without one
        gaps = np.array([r["gap"] for r in runs])
        known = all(r["gap_uncertainty"] is not None for r in runs)
        w8 = 1.0 / np.maximum(np.array([r["gap_uncertainty"] for r in runs]), 1e-12) if known else np.ones(3)
        A = np.column_stack([np.ones(3), taus])
        coef, *_ = np.linalg.lstsq(A * w8[:, None], gaps * w8, rcond=None)
        cov = np.linalg.inv((A * w8[:, None]).T @ (A * w8[:, None]))
        out["rigid_impact"] = {"gap": float(coef[0]), "gap_uncertainty": float(math.sqrt(cov[0, 0])) if known else None,
                               "slope_per_s_of_tau": float(coef[1])}
    effects: dict[str, dict[str, float | None]] = {}
    for name in EFFECTS:
        e = out[name]
        if e["gap"] is None or baseline["gap"] is None:
            effects[name] = {"effect": None, "uncertainty": None}
            continue
        u = (math.hypot(e["gap_uncertainty"], baseline["gap_uncertainty"])
             if e["gap_uncertainty"] is not None and baseline["gap_uncertainty"] is not None else None)
        effects[name] = {"effect": e["gap"] - baseline["gap"], "uncertainty": u}
    out["effects"] = effects
    return out
