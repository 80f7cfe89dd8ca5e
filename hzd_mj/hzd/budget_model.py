"""The gait budget's model: the zero dynamics' energy, its flow time and its fixed point, fed
with per-step gains in E (no engine: ``engine.experiments.budget`` measures the gains on a MuJoCo walk and
hands them to this model).

For a state with the stance leg at absolute angle ``theta`` (seed q1) and angular momentum
``sigma`` about the stance foot [kg m^2/s],

    E = sigma^2 / 2 + V_zero(theta)                                   [kg^2 m^4 / s^2]

is the zero dynamics' conserved energy: constant through a stance on the HZD orbit
(``zeta = E - V_zero``, ``hzd.zero_dynamics``), and the rigid impact maps it to
``delta_zero^2 (E - V_zero(theta-))``. With per-step gains in E from the footstrike
(``g_footstrike``, at the start of the stance), from the stance (``g_stance``, spread linearly
in theta over it) and from the impact map (``g_map``), the restricted Poincaré map is

    E+ = delta^2 (E+ + g_footstrike + g_stance - V-) + g_map

whose fixed point (``fixed_point_energy``) is shifted from the orbit's by
``(delta^2 (g_footstrike + g_stance) + g_map) / (1 - delta^2)``; the step period follows from
the zero dynamics' flow time at the shifted energy (``stance_time``, ``fixed_point_period``).
The flow time is convex in E, so effects taken alone do not add up: ``shapley_shares`` splits
the gap of all of them together into shares that do.

``stance_end_energy`` and ``control_sampling_gain`` run the analytic closed loop (continuous
control, or the control law held between ticks) to the end of a stance: the common section at
which the budget compares two post-impact states, and the zero-order hold's own gain.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Collection, Mapping
from typing import Any

import numpy as np

from ..model import dynamics
from . import zero_dynamics
from .controller import ControlLaw, ControllerParams
from .simulate import SimulationParams, propagate_zoh, swing_phase

__all__ = [
    "FLOW_POINTS", "Gains", "control_sampling_gain", "energy_amplification", "fixed_point_energy", "fixed_point_period",
    "orbit_energy", "period_gap", "shapley_shares", "stance_end_energy", "stance_energy_time", "stance_time",
    "unavailable_reason",
]

FLOW_POINTS = 4001
"""Trapezoid points of the flow-time integral over a stance (converged to 1e-7 relative)."""

Gains = tuple[float, float, float]
"""Per-step gains in E [kg^2 m^4/s^2]: (footstrike, stance, map)."""


def orbit_energy(zd: zero_dynamics.ZeroDynamics, theta, sigma) -> np.ndarray:
    """E = sigma^2 / 2 + V_zero(theta) [kg^2 m^4/s^2]: constant through a stance on the HZD orbit.

    Args:
      zd: the gait's zero dynamics.
      theta: the stance leg's absolute angle [rad], any shape (...).
      sigma: the angular momentum about the stance foot [kg m^2/s], broadcasting with ``theta``.
    Returns:
      E, of the broadcast shape [kg^2 m^4/s^2].
    """
    theta, sigma = np.asarray(theta, dtype=float), np.asarray(sigma, dtype=float)
    return 0.5 * sigma**2 + zd.V(zd.gait.phase(theta))


def stance_end_energy(zd: zero_dynamics.ZeroDynamics, gains: ControllerParams, q0, dq0) -> tuple[float, float]:
    """Where the analytic closed loop (continuous control, pinned foot) started at (q0, dq0)
    reaches the guard: the common section at which two post-impact states are compared (the
    controller's response to an off-manifold state included).

    Args:
      zd: the gait's zero dynamics (its gait, biped and period).
      gains: the controller's PD gains.
      q0, dq0: (3,) seed state [rad, rad/s] after the impact.
    Returns:
      (E at the guard [kg^2 m^4/s^2], the stance's duration [s]); NaNs if it falls or does not
      reach the guard within three analytic periods.
    """
    sim = SimulationParams(steps=1, max_step_time=3.0 * zd.period_s)
    phase = swing_phase(zd.gait, gains, zd.params, sim, np.asarray(q0, dtype=float), np.asarray(dq0, dtype=float), sample_dt=10.0)
    if phase.end != "guard":
        return math.nan, math.nan
    x = phase.x[-1]
    sigma = dynamics.angular_momentum_about_stance_foot(x[:3], x[3:], zd.params)
    return float(orbit_energy(zd, x[0], sigma)), float(phase.t[-1] - phase.t[0])


def stance_time(zd: zero_dynamics.ZeroDynamics, e_start: float, e_end: float | None = None) -> float:
    """Flow time [s] of the zero dynamics from theta+ to theta- with E going linearly in theta
    from ``e_start`` to ``e_end`` [kg^2 m^4/s^2] (default: constant; ``FLOW_POINTS`` trapezoid
    points). ``stance_time(zd, zd.zeta_plus)`` is the analytic period. ``inf`` when E falls to
    V_zero somewhere in the step (the walk stops before its end)."""
    gait = zd.gait
    e_end = e_start if e_end is None else e_end
    s = np.linspace(0.0, 1.0, FLOW_POINTS)
    theta = gait.theta(s)
    zeta = e_start + (e_end - e_start) * s - zd.V(s)
    if np.any(zeta <= 0):
        return math.inf  # the walk stops before the end of the step
    dt_ds = abs(gait.delta_theta) * np.abs(zero_dynamics.inertia(gait, theta, zd.params)) / np.sqrt(2.0 * zeta)
    return float(np.trapezoid(dt_ds, s))


def control_sampling_gain(zd: zero_dynamics.ZeroDynamics, gains: ControllerParams, control_dt: float) -> float:
    """The E gain [kg^2 m^4/s^2] of one stance that the zero-order hold causes by itself: the
    analytic model from the orbit's post-impact state, the control law evaluated every
    ``control_dt`` [s] and held, no contact (``hzd.simulate.propagate_zoh``); E where theta
    crosses theta- minus E+. NaN when theta does not cross theta- within 1.05 periods."""
    params, gait = zd.params, zd.gait
    orb = zero_dynamics.orbit_at(zd, np.array([0.0]))
    law = ControlLaw(gait, gains, params)
    t_end = 1.05 * zd.period_s
    ticks = np.arange(control_dt, t_end, control_dt)
    first = law.evaluate(*orb.q[0], *orb.dq[0])
    u0 = (first.u2, first.u3)
    out = propagate_zoh(law, orb.q[0], orb.dq[0], 0.0, t_end, ticks, u0)
    theta = out.q[:, 0]
    sigma = dynamics.angular_momentum_about_stance_foot(out.q, out.dq, params)
    e = orbit_energy(zd, theta, sigma)
    past = np.flatnonzero((theta - gait.theta_minus) * math.copysign(1.0, gait.delta_theta) >= 0)
    if not len(past) or past[0] == 0:
        return math.nan
    k = past[0]
    lam = (gait.theta_minus - theta[k - 1]) / (theta[k] - theta[k - 1])
    return float(e[k - 1] + lam * (e[k] - e[k - 1]) - zd.zeta_plus)


def energy_amplification(zd: zero_dynamics.ZeroDynamics) -> float:
    """1 / (1 - delta_zero^2) (dimensionless): how much a per-step gain in E shifts the fixed point's E+."""
    return 1.0 / (1.0 - zd.delta_zero**2)


def fixed_point_energy(zd: zero_dynamics.ZeroDynamics, g_footstrike: float, g_stance: float, g_map: float) -> float:
    """E+ [kg^2 m^4/s^2] at the fixed point of ``E+ = delta^2 (E+ + g_footstrike + g_stance - V-) + g_map``
    (the gains per step, [kg^2 m^4/s^2])."""
    d2 = zd.delta_zero**2
    return (d2 * (g_footstrike + g_stance - zd.V_zero_minus) + g_map) / (1.0 - d2)


def fixed_point_period(zd: zero_dynamics.ZeroDynamics, g_footstrike: float, g_stance: float, g_map: float) -> float:
    """The period [s] of the zero dynamics' walk with these per-step E gains [kg^2 m^4/s^2]: the
    flow time from the fixed point's E+ plus the footstrike's gain, with the stance's gain
    spread over the step."""
    start = fixed_point_energy(zd, g_footstrike, g_stance, g_map) + g_footstrike
    return stance_time(zd, start, start + g_stance)


def period_gap(zd: zero_dynamics.ZeroDynamics, g_footstrike: float = 0.0, g_stance: float = 0.0, g_map: float = 0.0) -> float:
    """``fixed_point_period`` relative to the analytic period, minus 1 (dimensionless; gains in
    [kg^2 m^4/s^2])."""
    return fixed_point_period(zd, g_footstrike, g_stance, g_map) / zd.period_s - 1.0


def stance_energy_time(zd: zero_dynamics.ZeroDynamics, g_footstrike: float, g_stance: float, g_map: float) -> float:
    """The part of the fixed point's stance time [s] that the stance's own E gain accounts for:
    its flow time with ``g_stance`` spread over the step less that at the stance's starting E
    alone (gains in [kg^2 m^4/s^2])."""
    start = fixed_point_energy(zd, g_footstrike, g_stance, g_map) + g_footstrike
    return stance_time(zd, start, start + g_stance) - stance_time(zd, start)


def shapley_shares(effects: Mapping[str, Gains], gap: Callable[..., float]) -> dict[str, float]:
    """Each effect's share of the predicted gap: its marginal gap averaged over every order in
    which the effects can be added (Shapley values). The period is not linear in the gains (the
    flow time is convex in E), so effects taken alone do not add up; these shares add up to the
    gap of all effects together, whatever the order.

    Args:
      effects: per effect, its per-step gains in E (footstrike, stance, map) [kg^2 m^4/s^2].
      gap: the gap of the summed gains, ``gap(g_footstrike, g_stance, g_map)`` (e.g. ``period_gap``
        of one gait, dimensionless).
    Returns:
      Each effect's share, in the unit of ``gap``, in the order of ``effects``.
    """
    names = list(effects)
    memo: dict[frozenset, float] = {}

    def value(subset: frozenset) -> float:
        if subset not in memo:
            g = [sum(effects[n][i] for n in subset) for i in range(3)]
            memo[subset] = gap(*g)
        return memo[subset]

    share = dict.fromkeys(names, 0.0)
    orders = list(itertools.permutations(names))
    for order in orders:
        have: frozenset = frozenset()
        for n in order:
            share[n] += value(have | {n}) - value(have)
            have = have | {n}
    return {n: v / len(orders) for n, v in share.items()}


def unavailable_reason(t_conv: Mapping[str, Any], not_finite: Collection[str] = ()) -> str | None:
    """Why a walk's budget cannot be formed (one line), or None: a limit cycle that the walk did
    not reach, or per-step terms that are not finite (the analytic closed loop from MuJoCo's
    post-footstrike state fell: a bouncing or falling walk).

    Args:
      t_conv: ``hzd.convergence.converged`` of the walk's step periods.
      not_finite: the names of the per-step terms that are not finite over the steps the budget
        would use (named in the reason, sorted).
    """
    if not t_conv["converged"]:
        need = t_conv["footstrikes_needed"]
        return ("the walk has not converged to its limit cycle"
                + (f" (walk at least {need} footstrikes)" if need is not None else ""))
    bad = sorted(not_finite)
    if bad:
        return ("the analytic closed loop does not reach the end of the step from MuJoCo's post-footstrike states "
                f"({', '.join(bad)} not finite): the walk bounces or falls off the orbit")
    return None
