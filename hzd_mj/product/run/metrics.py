"""metrics.json sections, built from result objects (documented key by key in docs/metrics.md)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ...hzd import zero_dynamics
from ...hzd.gait import IMPACT_INVARIANCE_TOL, BezierGait, impact_invariance_residual
from ...hzd.simulate import HybridResult
from ...model import impact, kinematics
from ...model.params import BipedParams

__all__ = [
    "DENSE_GRID", "FOOT_AT_S1_TOL_M", "FRICTION_TOL", "GROUND_TOL_M", "NORMAL_FORCE_TOL_N",
    "analytic_metrics", "as_record", "gait_metrics", "json_safe", "recorded", "zero_dynamics_metrics"]


def json_safe(value: Any) -> Any:
    """Numbers, arrays and nested containers as strict JSON (nan and inf become null)."""
    if isinstance(value, dict):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return json_safe(value.tolist())
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        value = float(value)
        return value if math.isfinite(value) else None
    if isinstance(value, complex):
        return [json_safe(value.real), json_safe(value.imag)]
    return value


def as_record(out: dict):
    """The run's metrics (JSON-safe) as their record (``records.metrics.Metrics``, or
    ``records.robot_metrics.RobotMetrics`` for a described robot's run). A key that
    does not fit is this program's bug, not the user's: a RuntimeError naming it (an internal
    error, its traceback saved), never a half-written metrics.json.

    Args:
      out: the run's metrics as JSON-safe data (``json_safe``).
    """
    from ...records.base import RecordError
    from ...records.metrics import Metrics
    from ...records.robot_metrics import RobotMetrics, is_robot_metrics

    try:
        if is_robot_metrics(out):  # a described robot's run (records.robot_metrics)
            return RobotMetrics.from_dict(out, "metrics.json as the run made it: ")
        return Metrics.from_dict(out, "metrics.json as the run made it: ")
    except RecordError as err:
        raise RuntimeError(f"{err} (records/metrics.py does not describe what the run writes)") from None


def recorded(out: dict) -> dict:
    """metrics.json's content (JSON-safe) through its records (``as_record``): the same JSON,
    written by the records, so that no key leaves a run that the contract (and
    hzd_mj/schemas/metrics.schema.json) does not have.

    Args:
      out: the run's metrics as JSON-safe data (``json_safe``).
    Returns:
      ``as_record(out).as_dict()``, equal to ``out``.
    """
    return as_record(out).as_dict()


def gait_metrics(gait: BezierGait, params: BipedParams) -> dict:
    """metrics.json's ``gait`` section (docs/metrics.md), without ``dq1_minus_nominal`` (the pipeline's).

    Args:
      gait: the designed gait.
      params: the biped.
    Returns:
      theta_plus, theta_minus [rad], degree, the coefficients q2, q3 (M + 1,) [rad], the swing foot
      at s = 1 (x, y) [m] relative to the stance foot, impact_invariant (residual below
      IMPACT_INVARIANCE_TOL) and impact_invariance_residual [rad, -].
    """
    q_minus = gait.configuration(np.asarray(gait.theta_minus))
    foot = kinematics.swing_foot(q_minus, params)
    residual = impact_invariance_residual(gait, params)
    return {
        "theta_plus": gait.theta_plus,
        "theta_minus": gait.theta_minus,
        "degree": gait.degree,
        "q2": gait.alpha[0],
        "q3": gait.alpha[1],
        "swing_foot_at_s1_m": foot,
        "impact_invariant": bool(residual < IMPACT_INVARIANCE_TOL),
        "impact_invariance_residual": residual,
    }


DENSE_GRID = 801
"""Phases s at which the physical checks evaluate the orbit (the optimizer meets its physical
constraints on the same grid, hzd/optimize.DENSE_NODES)."""
FRICTION_TOL = 1e-9
"""|Ft|/Fn may exceed mu by this relative slack (an active friction constraint sits at mu to
the optimizer's tolerance, e.g. 0.6000000000014)."""
NORMAL_FORCE_TOL_N = 0.0
"""The normal force must stay above this [N]: strictly pushing."""
GROUND_TOL_M = 1e-6
"""The swing foot may dip this far below the ground [m] before the check calls it a scuff."""
FOOT_AT_S1_TOL_M = 1e-9
"""|swing-foot height at s = 1| below this [m] is 'on the ground'."""


def zero_dynamics_metrics(zd: zero_dynamics.ZeroDynamics, mu: float) -> dict:
    """metrics.json's ``zero_dynamics`` section (docs/metrics.md): the fixed point, period [s],
    step length [m], speed [m/s] and eigenvalue; with a fixed point also the orbit's cost, ground
    force (on DENSE_GRID phases), impact and the physical check (``physical``, with the reasons
    it fails in ``physical_reasons``).

    Args:
      zd: the gait's zero dynamics.
      mu: the friction coefficient the ground force and impulse are checked against.
    """
    out = {
        "delta_zero": zd.delta_zero,
        "V_zero_minus": zd.V_zero_minus,
        "K": zd.K,
        "fixed_point_exists": zd.fixed_point_exists,
        "stable": zd.stable,
        "dtheta_minus": zd.dtheta_minus,
        "dtheta_plus": zd.dtheta_plus,
        "period_s": zd.period_s,
        "step_length_m": zd.step_length_m,
        "speed_mps": zd.speed_mps,
        "poincare_eigenvalue": zd.poincare_eigenvalue,
        "swing_foot_at_s1_m": zd.swing_foot_at_s1_m,
    }
    if zd.fixed_point_exists:
        orb = zero_dynamics.orbit_at(zd, np.linspace(0.0, 1.0, DENSE_GRID))
        cost = zero_dynamics.step_cost(zd)
        q_minus = orb.q[-1]
        det = impact.impact_details(q_minus, orb.dq[-1], zd.params)
        fn, ft = orb.ground_force[:, 1], orb.ground_force[:, 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.abs(ft) / fn
        height = orb.swing_foot[:, 1]
        after = orb.swing_foot[:, 0] > 0
        out.update(
            {
                "cost_u2_per_step": cost["u2_integral"],
                "mechanical_cot": cost["mechanical_cot"],
                "min_normal_force_N": float(np.min(fn)),
                "max_friction_ratio": float(np.max(np.where(fn > 0, ratio, np.inf))),
                "friction_mu": mu,
                "impact_impulse_Ns": det.impulse,
                "impact_energy_loss_J": det.energy_loss,
                "trailing_foot_lift_velocity_mps": det.old_stance_foot_velocity[1],
                "peak_hip_torque_Nm": {
                    "stance": float(np.max(np.abs(orb.motor_torque[:, 0]))),
                    "swing": float(np.max(np.abs(orb.motor_torque[:, 1]))),
                },
                "min_swing_height_after_midstance_m": float(np.min(height[after])) if np.any(after) else None,
                "max_swing_penetration_before_midstance_m": float(max(0.0, -np.min(height[~after]))) if np.any(~after) else None,
            }
        )
        reasons = []
        if np.min(fn) <= NORMAL_FORCE_TOL_N:
            reasons.append(f"the normal force falls to {np.min(fn):.1f} N (the stance foot would pull on the ground)")
        elif np.max(ratio) > mu * (1.0 + FRICTION_TOL):
            reasons.append(f"the ground force leaves the friction cone (|Ft|/Fn up to {np.max(ratio):.4g} > mu = {mu:g})")
        if not (det.impulse[1] > 0 and abs(det.impulse[0]) <= mu * (1.0 + FRICTION_TOL) * det.impulse[1]):
            reasons.append("the impact impulse is outside the friction cone")
        if det.old_stance_foot_velocity[1] <= 0:
            reasons.append("the trailing foot does not lift off after the impact")
        if abs(zd.swing_foot_at_s1_m[1]) >= FOOT_AT_S1_TOL_M:
            reasons.append(f"the swing foot is {100 * zd.swing_foot_at_s1_m[1]:+.2f} cm off the ground at s = 1")
        out["physical"] = not reasons
        out["physical_reasons"] = reasons
    return out


def analytic_metrics(result: HybridResult, guard: str, poincare=None, perturbation=None, *, steps_requested: int) -> dict:
    """metrics.json's ``analytic`` section (docs/metrics.md): the full-order walk, step by step.

    Args:
      result: the analytic full-order walk.
      guard: the impact guard it used (simulation.guard).
      poincare: its full-order Poincaré fixed point (``hzd.poincare.PoincareResult``), or None
        (the walk fell, or no fixed point: the poincare_* keys are then null).
      perturbation: (k + 1,) distances |z_k - z*| of the perturbation test, k = 10 in a run (mixed units
        [rad, rad/s]), or None.
      steps_requested: the steps the walk was asked for.
    """
    steps = result.steps
    return {
        "guard": guard,
        "steps_requested": steps_requested,
        "steps_completed": result.steps_completed,
        "fell": result.fell,
        "fall_reason": result.fall_reason,
        "contact_violations": result.violations,
        "poincare_eigenvalues": None if poincare is None else poincare.magnitudes,
        "poincare_stable": None if poincare is None else poincare.stable,
        "poincare_eigenvalues_complex": None if poincare is None else [[e.real, e.imag] for e in poincare.eigenvalues],
        "poincare_fixed_point_residual": None if poincare is None else poincare.residual,
        "poincare_fixed_point": None
        if poincare is None
        else {"q_minus": poincare.q_minus, "dq_minus": poincare.dq_minus},
        "perturbation_distances": perturbation,
        "energy_loss_per_impact_J": [s.energy_loss_J for s in steps],
        "impulse_per_impact_Ns": [s.impulse for s in steps],
        "peak_hip_torque_Nm": {
            "stance": float(np.max(np.abs(result.motor_torque[:, 0]))),
            "swing": float(np.max(np.abs(result.motor_torque[:, 1]))),
        },
        "cost_u2_per_step": [s.cost_u2 for s in steps],
        "step_duration_s": [s.duration for s in steps],
        "stance_foot_drop_per_step_m": [s.stance_foot_drop_m for s in steps],
        "stance_foot_world_m": [s.stance_foot_world for s in steps],
        "min_normal_force_N": float(np.min(result.ground_force[:, 1])),
        "max_output_error_rad": float(np.max(np.abs(result.y))),
        "scuff_depth_per_step_m": [s.scuff_depth_m for s in steps],
    }
