"""How a walk converges to its limit cycle: the limit of a geometrically converging sequence
(step periods, step lengths), its uncertainty, and whether the walk got there.

A hybrid walk started off its limit cycle approaches it at the rate of its dominant Poincaré
eigenvalue (for the zero dynamics, delta_zero^2 a step), so a per-step quantity goes as
``v_k = v_inf + A rate^k``. Fitting that, with the rate free, gives the limit cycle's value
from a walk that has not quite reached it, and says when a walk is too short to say anything.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["CONVERGED_TOL", "FIT_WINDOWS", "MIN_FREE_FIT", "MIN_TAIL", "RATE_ASSUMED_SPREAD", "RATE_MAX", "RATE_MIN", "converged"]

CONVERGED_TOL = 5e-4
"""A walk has converged once every later step period is within this fraction of the limit
(or within three times the step-to-step jitter, when that is larger)."""


def converged(values, rate: float | None = None) -> dict:
    """The limit of a geometrically converging sequence (step periods, step lengths) and how
    well the walk pins it down.

    ``values``: (n,) the sequence, one value per step (step k's period is the time between
    footstrikes k + 1 and k + 2). The first value is left out (the walk's first step starts
    from the analytic post-impact state, not from a footstrike of its own). The rest is fitted
    by nonlinear least squares to ``v_k = v_inf + A rate^k`` with ``rate`` free and continuous
    in [RATE_MIN, RATE_MAX] (a grid scan for the basin, then a bounded scalar minimization of
    the variable-projection residual); ``rate`` (e.g. the zero dynamics' delta_zero^2) is only
    used, as an assumed rate, when fewer than MIN_FREE_FIT values are left to fit.

    Args:
      values: (n,) the sequence, in its own unit (e.g. [s] for periods, [m] for step lengths).
      rate: the assumed rate per step (dimensionless, clipped to [RATE_MIN, RATE_MAX]; 0.7 when
        None), used only when the rate cannot be fitted freely.

    Returns a dict (value, uncertainty, jitter and band in the unit of ``values``):
      value, uncertainty: v_inf and its uncertainty, the fit's standard error (from the
        Jacobian of the three-parameter model, so the rate's freedom is in it) combined with
        half the spread of v_inf over the fit windows that start 0 .. FIT_WINDOWS - 1 values
        later (each at the fitted rate);
      rate, rate_uncertainty: the fitted rate (None when it was assumed: ``rate_assumed``);
      jitter: the residual's standard deviation (step-to-step noise);
      band: max(CONVERGED_TOL |v_inf|, 3 jitter), the tolerance of "converged";
      steps_to_converge: the number of footstrikes after which every later value is within
        ``band`` of v_inf (None if the last one is not);
      converged: at least MIN_TAIL values at the end are within ``band`` and the fitted
        transient left at the last step is inside it too;
      footstrikes_needed: how many footstrikes a walk needs for that (None: no estimate);
      rate_assumed: the assumed rate used (None when the rate was fitted);
      values_fitted: how many values the fit used.
    With nothing to fit (no value left, or one not finite) value and uncertainty are nan; with
    one value left, value is that value; the other keys then keep their defaults (None, False, 0).
    """
    v = np.asarray(values, dtype=float)
    n = len(v)
    out = {"value": math.nan, "uncertainty": math.nan, "rate": None, "rate_uncertainty": None, "rate_assumed": None,
           "jitter": None, "band": None, "steps_to_converge": None, "converged": False, "footstrikes_needed": None,
           "values_fitted": 0}
    first = 1 if n > 2 else 0
    y = v[first:]
    m = len(y)
    if m == 0 or not np.all(np.isfinite(y)):
        return out
    if m < 2:
        out["value"] = float(y[0])
        return out
    k = np.arange(first, n, dtype=float)
    free = m >= MIN_FREE_FIT
    if free:
        lam, (v_inf, amp), sse = _fit_rate(k, y)
    else:
        lam = float(min(max(rate if rate is not None else 0.7, RATE_MIN), RATE_MAX))
        (v_inf, amp), sse = _linear_fit(k, y, lam)
        out["rate_assumed"] = lam
    n_par = 3 if free else 2
    dof = m - n_par
    s2 = sse / dof if dof > 0 else math.nan
    jitter = math.sqrt(s2) if math.isfinite(s2) else math.nan
    # the model's Jacobian at the fit: d/d(v_inf, A, rate)
    cols = [np.ones(m), lam**k] + ([amp * k * lam ** (k - 1)] if free else [])
    jac = np.column_stack(cols)
    cov = s2 * np.linalg.pinv(jac.T @ jac) if math.isfinite(s2) else np.full((n_par, n_par), math.nan)
    se = math.sqrt(max(cov[0, 0], 0.0)) if math.isfinite(cov[0, 0]) else math.nan
    windows = []
    for shift in range(1, FIT_WINDOWS):  # at the fitted rate (its own uncertainty is in the Jacobian's)
        if m - shift >= 3:
            windows.append(_linear_fit(k[shift:], y[shift:], lam)[0][0])
    spread = 0.5 * (max(windows + [v_inf]) - min(windows + [v_inf])) if windows else math.nan
    uncertainty = math.hypot(se, spread) if math.isfinite(spread) else se
    if not free:  # the assumed rate's own uncertainty: v_inf at the rate +- RATE_ASSUMED_SPREAD
        shifted = [_linear_fit(k, y, min(max(lam + d, RATE_MIN), RATE_MAX))[0][0] for d in (-RATE_ASSUMED_SPREAD, RATE_ASSUMED_SPREAD)]
        extra = 0.5 * abs(shifted[1] - shifted[0])
        uncertainty = math.hypot(uncertainty, extra)  # NaN stays NaN: two values fitted by two parameters say nothing of noise
    band = max(CONVERGED_TOL * abs(v_inf), 3.0 * jitter) if math.isfinite(jitter) else CONVERGED_TOL * abs(v_inf)
    inside = np.abs(v - v_inf) <= band
    outside = np.flatnonzero(~inside)
    steps = int(outside[-1] + 2) if len(outside) else 1  # value j spans footstrikes j + 1 .. j + 2
    left = abs(amp) * lam ** (n - 1)
    tail_in = len(outside) == 0 or n - 1 - outside[-1] >= MIN_TAIL
    needed = None
    if abs(amp) > 0 and 0 < lam < 1:
        j = max(0.0, math.log(band / abs(amp)) / math.log(lam)) if abs(amp) > band else 0.0
        needed = int(math.ceil(j)) + MIN_TAIL + 1
    out.update(value=float(v_inf), uncertainty=float(uncertainty), jitter=float(jitter) if math.isfinite(jitter) else None,
               band=float(band), rate=float(lam) if free else None,
               rate_uncertainty=float(math.sqrt(max(cov[2, 2], 0.0))) if free and math.isfinite(cov[2, 2]) else None,
               steps_to_converge=steps if inside[-1] else None, converged=bool(inside[-1] and tail_in and left <= band),
               footstrikes_needed=needed, values_fitted=m)
    return out


RATE_MIN, RATE_MAX = 0.02, 0.98
"""The range of the fitted convergence rate (a rate outside it is not a converging walk)."""
MIN_FREE_FIT = 5
"""Values needed to fit the rate freely (three parameters and two degrees of freedom)."""
RATE_ASSUMED_SPREAD = 0.1
"""How far an assumed rate (delta_zero^2, when too few values fit it freely) may be from the
walk's own: MuJoCo's walks here converge at 0.69-0.74 a step where delta_zero^2 is 0.69-0.75."""
MIN_TAIL = 3
"""Values at the end of a walk that must lie within the band for it to count as converged."""
FIT_WINDOWS = 4
"""Fit windows whose spread enters the uncertainty: the fit from the first value, and from
the next three (each one value shorter)."""


def _linear_fit(k, y, lam: float) -> tuple[np.ndarray, float]:
    """(v_inf, A) and the residual sum of squares of y = v_inf + A lam^k at a given rate."""
    design = np.column_stack([np.ones(len(k)), lam**k])
    coef, *_ = np.linalg.lstsq(design, y, rcond=None)
    res = y - design @ coef
    return coef, float(res @ res)


def _fit_rate(k, y) -> tuple[float, np.ndarray, float]:
    """(rate, (v_inf, A), SSE) of the least-squares fit with the rate free: a scan of the
    variable-projection residual for its basin, then a bounded Brent refinement."""
    from scipy.optimize import minimize_scalar

    grid = np.linspace(RATE_MIN, RATE_MAX, 97)
    sse = np.array([_linear_fit(k, y, lam)[1] for lam in grid])
    i = int(np.argmin(sse))
    lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
    res = minimize_scalar(lambda lam: _linear_fit(k, y, lam)[1], bounds=(lo, hi), method="bounded",
                          options={"xatol": 1e-10})
    lam = float(res.x) if res.fun <= sse[i] else float(grid[i])
    coef, s = _linear_fit(k, y, lam)
    return lam, coef, s
