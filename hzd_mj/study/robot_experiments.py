"""A described robot's sweep (a sweep file whose gait file names a robot other than the three-link
biped): the ``walk`` experiment at every point, walked by the described-robot walker
(``engine.walk.robot_walker``: every footstrike against the rigid impact map, the converged
period gap with the fit's uncertainty), on MuJoCo or on the point's engine.

Each point walks ``experiment.steps`` footstrikes from the zero dynamics' periodic orbit just
after an impact, the run's walk (``python -m hzd_mj.run GAIT``) at the point's settings: a
point at the gait file's own settings gives the run's footstrikes to the last bit. The row has
``experiments.COLUMNS["walk"]``'s columns that such a walk measures; the others (the three-link
walk's stance, contact work and budget) are left out. The points of a chunk walk one after
another (``--executor ray`` spreads the chunks).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..engine import api
from ..errors import SpecError
from ..hzd import robot_walk as rw, robot_zero_dynamics as rz
from ..model.planar import PlanarModel
from .plan import Point, SweepSpec, settings_columns

__all__ = ["RobotContext", "ROBOT_WALK_COLUMNS", "robot_context", "robot_walks"]

ROBOT_WALK_COLUMNS = ("median_velocity_error", "worst_velocity_error", "max_penetration_m", "period_s", "grazes",
                      "period_gap_measured", "period_gap_measured_uncertainty", "converged_period_s", "steps_to_converge")
"""The walk columns a described robot's point fills (the rest of ``COLUMNS["walk"]`` stays empty)."""


@dataclass(frozen=True)
class RobotContext:
    """What every point of a described robot's sweep shares (``robot_context``): the analytic
    model, the resolved gait's zero dynamics, the law's gains and the longest step."""

    model: PlanarModel
    zd: rz.RobotZeroDynamics
    gains: rw.Gains
    max_step_time: float


def robot_context(model: PlanarModel, gait, kp, kd, max_step_time: float) -> RobotContext:
    """The context of a described robot's sweep: the resolved gait's zero dynamics (``gait``: a
    ``hzd.robot_gait.RobotGait``, designed once for every worker where the gait file optimizes
    it), the law's gains ``kp``, ``kd`` (one per output) and the longest step [s]."""
    zd = rz.analyze(model, gait)
    if not zd.fixed_point_exists:
        raise SpecError("gait: the gait has no periodic orbit; a sweep needs a walking gait")
    return RobotContext(model, zd, rw.Gains(np.array(kp), np.array(kd)), max_step_time)


def robot_walks(spec: SweepSpec, ctx: RobotContext, points: list[Point]) -> list[dict]:
    """The ``walk`` experiment's rows of ``points`` (module docstring)."""
    steps = spec.experiment.steps
    rows = []
    for p in points:
        t0 = time.perf_counter()
        try:
            w = api.walk_robot(ctx.model, ctx.zd, ctx.gains, steps, p.settings, max_step_time=ctx.max_step_time, engine=p.engine)
        except ValueError as err:  # the control period not a whole number of the engine's timesteps
            raise SpecError(f"point {p.id}: {str(err).splitlines()[0]}") from None
        wall = time.perf_counter() - t0
        errors = [f.velocity_error for f in w.footstrikes]
        conv = api.robot_converged_gap(w.periods_s, ctx.zd)
        h = p.settings.timestep if p.engine is None else p.engine.timestep
        row = {"point_id": p.id, "key": p.key, **settings_columns(p), "status": "ok", "walked": not w.fell and len(errors) >= steps,
               "steps_completed": len(errors), "failure": w.fall_reason or "",
               "median_velocity_error": float(np.median(errors)) if errors else None,
               "worst_velocity_error": float(np.max(errors)) if errors else None,
               "max_penetration_m": max((f.peak_penetration_m for f in w.footstrikes), default=None),
               "period_s": float(np.median(w.periods_s)) if w.periods_s else None, "grazes": w.grazes,
               "period_gap_measured": conv["gap"], "period_gap_measured_uncertainty": conv["gap_uncertainty"],
               "converged_period_s": conv["period_s"], "steps_to_converge": conv["steps_to_converge"]}
        row.update(simulated_s=w.simulated_s, physics_steps=int(round(w.simulated_s / h)), wall_share_s=wall,
                   wall_per_sim_s=wall / w.simulated_s if w.simulated_s > 0 else None, mujoco_warnings="",
                   mujoco_version=api.engine_version("batch"))
        if p.engine is not None:
            row["engine_version"] = api.contact_engine_version(p.engine)
        rows.append(row)
    return rows
