"""A described robot's gait budget: where its walk's zero-dynamics energy goes, step by step,
and the converged period gap that energy predicts against the one the walk measured.

E = sigma^2 / 2 + V_zero(theta) (``hzd.robot_zero_dynamics.energy``) is constant along the HZD
orbit; each footstrike of the walk (``engine.walk.robot_walker``, any engine) records it at four
states, the engine's with the stance foot's own velocity counted:

* ``e_pre``: the engine's pre-impact state;
* ``e_plus_rigid``: the rigid impact map of that same state;
* ``e_end_ideal``: that rigid state carried by the analytic closed loop to the end of the
  engine's footstrike transient, under the walk's own torques;
* ``e_end``: the engine's state at the end of the transient.

Per step they give four measured gains [kg^2 m^4/s^2], means over the walk's converged half:

* ``map``: ``e_plus_rigid - delta^2 (e_pre - V_zero(theta-))``, the rigid impact of the engine's
  own pre-impact state against the ideal's linear map (on the manifold it is 0);
* ``carry``: ``e_end_ideal - e_plus_rigid``, what the analytic closed loop itself does to E
  during the transient (off the manifold E is not conserved);
* ``footstrike``: ``e_end - e_end_ideal``, the engine's soft footstrike against the rigid one at
  the same instant under the same torques;
* ``stance``: the next ``e_pre`` minus this ``e_end``, the engine's stance against the zero
  dynamics' (which keeps E).

The step-to-step map of E at the transient's end is then ``E' = delta^2 (E + g_stance - V-) +
g_map + g_carry + g_footstrike``; its fixed point, and the zero dynamics' flow time at that
energy with the stance's gain spread over the step (``robot_zero_dynamics.flow_time``), is the
predicted period, less the transient's measured head start: at the transient's end the engine's
state is ahead of the ideal's in phase by ``s_end - s_end_ideal``, worth that times the orbit's
dt/ds there in time (``head_start_s``, at equal energy). The chain closes on E by construction
(the gains are differences of measured E), so what the budget tests is the period: ``closure`` =
measured - predicted is what the walk's timing does that neither its energy nor the head start
accounts for (a stance whose duration is not the zero dynamics' flow time at its energy). Each gain's ``alone`` is the gap that gain would cause on
its own in this model: an energy-equivalent, not a cause; the causes are tested by the ablation
ladder (``engine.experiments.robot_ablation``), which walks without each ingredient.

Each gain's uncertainty is the standard error of its mean over the converged half; the
predicted gap's is those propagated through the model (the gains' scatter assumed independent).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ...hzd.robot_zero_dynamics import RobotZeroDynamics, flow_time
from ..walk.robot_walker import RobotFootstrike
from .robot_ablation import converged_gap

__all__ = ["GAINS", "fixed_point_energy", "predicted_gap", "robot_gait_budget"]

GAINS = ("map", "carry", "footstrike", "stance")
"""The budget's per-step E gains, in the order the step meets them (module docstring)."""

MIN_STEPS = 4
"""Footstrikes a budget needs in its converged half (fewer: no budget)."""


def fixed_point_energy(zd: RobotZeroDynamics, gains: dict[str, float]) -> float:
    """E at the end of the footstrike transient at the fixed point of the step-to-step map of
    E (module docstring) [kg^2 m^4/s^2]; with every gain 0 it is the orbit's zeta+."""
    d2 = zd.delta_zero**2
    g = {k: gains.get(k, 0.0) for k in GAINS}
    return (d2 * (g["stance"] - zd.V_zero_minus) + g["map"] + g["carry"] + g["footstrike"]) / (1.0 - d2)


def predicted_gap(zd: RobotZeroDynamics, gains: dict[str, float]) -> float:
    """The period gap (dimensionless) the gains predict: the flow time from the fixed point's E
    to E + g_stance, against the orbit's period."""
    e = fixed_point_energy(zd, gains)
    return flow_time(zd, e, e + gains.get("stance", 0.0)) / zd.period_s - 1.0


def robot_gait_budget(zd: RobotZeroDynamics, footstrikes: Sequence[RobotFootstrike], periods: Sequence[float]) -> dict:
    """The budget of one walk (module docstring), as ``records.robot_metrics.RobotBudget``'s keys.

    Args:
      zd: the gait's zero dynamics.
      footstrikes: the walk's footstrikes, each with its four energies.
      periods: its step periods [s].
    Returns:
      ``available`` false with a ``reason`` when the walk has not converged or has too few
      footstrikes; otherwise the gains, their uncertainties, the measured and predicted gaps,
      the closure, each gain alone, and the per-footstrike energies.
    """
    conv = converged_gap(periods, zd)
    per_strike = {key: [float(getattr(f, key)) for f in footstrikes]
                  for key in ("e_pre", "e_plus_rigid", "e_end_ideal", "e_end", "s_end", "s_end_ideal")}
    base = {"zeta_plus": zd.zeta_plus, "delta_squared": zd.delta_zero**2, "V_zero_minus": zd.V_zero_minus, **per_strike}
    half = list(footstrikes[len(footstrikes) // 2:])
    reason = None
    if not conv["converged"] or conv["gap"] is None:
        reason = "the walk's step periods have not converged"
    elif len(half) < MIN_STEPS:
        reason = f"{len(half)} footstrikes in the converged half (a budget needs {MIN_STEPS})"
    elif not all(math.isfinite(v) for f in half for v in (f.e_pre, f.e_plus_rigid, f.e_end_ideal, f.e_end, f.s_end, f.s_end_ideal)):
        reason = "a footstrike's energy is not finite"
    if reason is not None:
        return {"available": False, "reason": reason, **base}
    d2, v_minus = zd.delta_zero**2, zd.V_zero_minus
    samples = {
        "map": [f.e_plus_rigid - d2 * (f.e_pre - v_minus) for f in half],
        "carry": [f.e_end_ideal - f.e_plus_rigid for f in half],
        "footstrike": [f.e_end - f.e_end_ideal for f in half],
        "stance": [b.e_pre - a.e_end for a, b in zip(half, half[1:])],
    }
    gains = {k: float(np.mean(v)) for k, v in samples.items()}
    errors = {k: float(np.std(v, ddof=1) / math.sqrt(len(v))) for k, v in samples.items()}
    assert zd.time_series is not None  # a gait whose walk converged has an orbit
    rate = zd.time_series.deriv()
    heads = [(f.s_end - f.s_end_ideal) * float(rate(f.s_end)) for f in half]
    head_start = float(np.mean(heads))
    energy_gap = predicted_gap(zd, gains)
    predicted = energy_gap - head_start / zd.period_s
    spread = math.sqrt(sum((predicted_gap(zd, {**gains, k: gains[k] + errors[k]}) - energy_gap) ** 2 for k in GAINS)
                       + (float(np.std(heads, ddof=1)) / math.sqrt(len(heads)) / zd.period_s) ** 2)
    alone = {k: predicted_gap(zd, {k: gains[k]}) for k in GAINS}
    measured = float(conv["gap"])
    combined = math.hypot(conv["gap_uncertainty"] or 0.0, spread)
    return {
        "available": True, "reason": None, **base,
        "gains": gains, "gain_uncertainties": errors, "alone": alone,
        "interaction": energy_gap - sum(alone.values()),
        "head_start_s": head_start, "head_start_gap": -head_start / zd.period_s, "energy_gap": energy_gap,
        "fixed_point_energy": fixed_point_energy(zd, gains),
        "period_gap_measured": measured, "period_gap_measured_uncertainty": conv["gap_uncertainty"],
        "period_gap_predicted": predicted, "period_gap_predicted_uncertainty": spread,
        "closure": measured - predicted,
        "closure_sigmas": abs(measured - predicted) / combined if combined > 0 else math.inf,
        "steps_used": len(half),
    }
