"""The gait-level budget across a sweep: the converged period gap of each point, what each
effect contributes to it, and the rigid limit — the gap fitted as the contact time constant and
the foot radius go to zero (``fit_rigid_limit``)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..report.document import Verdict
from ..figures.plots import BUDGET_LABELS, save_figure
from ...records.sweep import SweepRow
from ...tolerances import BUDGET_CLOSURE_TOL

__all__ = ["budget_figures", "CONTRIBUTIONS", "FIGURE_CAPTIONS", "fig_multirate", "MULTIRATE_TARGET", "multirate_against_fixed", "multirate_verdict", "FIT_TAU_MAX_S", "fig_budget_by_point", "fig_gap_by_point", "fig_rigid_limit", "fit_rigid_limit", "has_budget", "MOVED", "MultirateMove", "RigidLimitFit"]

CONTRIBUTIONS = ("impact_transient", "impact_ratio", "stance_contact", "control_sampling", "residual")


def has_budget(rows: list[SweepRow]) -> bool:
    """Whether any point of a sweep has a measured converged period gap (a float)."""
    return any(isinstance(r.period_gap_measured, float) for r in rows)


def _real(v) -> float | None:
    return v if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) else None


FIT_TAU_MAX_S = 0.5e-3
"""The rigid-limit fit uses the points with time constants up to this: the gap is close to
linear in tau below it; above, the footstrike's momentum and off-manifold terms bend it."""
FIGURE_CAPTIONS = {
    "rigid_limit.png": (
        "Y: the converged period gap of MuJoCo's limit cycle against the HZD orbit [%], 1 sigma error bars; x: the solref time "
        "constant tau [ms], the timestep scaled with it; one colour per foot radius rho, circles at the sweep's most common "
        "tau/h, squares at any other, crosses the gap the budget predicts. Left: every point. Right: the fitted range "
        f"(tau up to {1e3 * FIT_TAU_MAX_S:g} ms) with the fit a + b tau + c tau² + d rho + e h/tau (dashed lines) down to tau = 0, the rigid "
        "limit tau, rho -> 0 (black star, 1 sigma) and the zero-order hold's own gap (purple dash-dot: what an ideal contact "
        "leaves). Read: where the lines meet tau = 0 is the gap a rigid contact would leave; crosses on the circles mean the "
        "budget explains each point."),
    "gait_budget_by_point.png": (
        "Each point (x: its settings): its converged period gap [%] as measured (black dot) and the budget of that gap as "
        "stacked bars, one colour per contribution (legend: the soft footstrike's head start and momentum, the stance on soft "
        "contact, the controller's zero-order hold, and the residual the budget leaves unexplained). Read: the bars add up to "
        "the dot; a negative gap is a shorter (faster) step than the HZD orbit's, and a small grey bar is a budget that "
        "explains the gap."),
    "gap_by_point.png": (
        "Each point (x: its settings): its converged period gap [%], MuJoCo's (or the point's engine's) limit cycle against the "
        "HZD orbit, with the fit's 1 sigma uncertainty (a walk too short for the fit has no bar). A described robot's sweep has "
        "no gait-level budget to split it by. Read: 0 is the orbit's period; a negative gap is a shorter (faster) step."),
    "multirate.png": (
        "Multi-rate stepping against the sweep's fixed-step point, one panel each for the converged period gap and the median "
        "and worst footstrike velocity errors. Y: how far the number moved from the fixed step's [percentage points], log "
        "scale; x: how many fewer physics steps the walk took than at the fixed step (a count, which the machine's load "
        "does not move; the measured wall-time speed-up, at most this, is in the report's table); one line per fine window "
        "(how long before contact the fine step starts), points labelled by their coarse step. Dashed: the accuracy target. "
        "Read: a coarse step below the dashed line in all three panels keeps every number; the further right, the fewer steps."),
}
"""Captions of the budget figures: what is plotted, the axes, and how to read it (the sweep report's
``caption`` shows them)."""


def _fit_points(rows: list[SweepRow]) -> list[tuple[float, float, float, float]]:
    return [(tau, rho, h / tau, gap) for r in rows
            if (tau := _real(r.solref_0)) is not None and (rho := _real(r.foot_radius_m)) is not None
            and (h := _real(r.timestep_s)) is not None and (gap := _real(r.period_gap_measured)) is not None and tau > 0]


@dataclass(frozen=True)
class RigidLimitFit:
    """``fit_rigid_limit``'s fit of the converged period gap (fractions; tau [s], rho [m])."""

    rigid_limit: float
    """The gap as tau, rho -> 0 at the sweep's most common h/tau (``ratio``)."""
    rigid_limit_se: float
    intercept: float
    """a: h/tau -> 0 as well (rigid_limit without the h/tau term)."""
    intercept_se: float
    per_second_of_tau: float
    per_second2_of_tau: float
    per_metre_of_rho: float
    per_unit_h_over_tau: float
    ratio: float
    """The sweep's most common tau/h."""
    rms_residual: float
    points: int
    tau_max_fitted_s: float


def fit_rigid_limit(rows: list[SweepRow]) -> RigidLimitFit | None:
    """Least-squares fit of the measured converged period gap over the points that walked with
    tau <= ``FIT_TAU_MAX_S``: ``gap = a + b tau + c tau^2 + d rho + e h/tau`` (tau the solref
    time constant [s], rho the foot radius [m], h the timestep; the tau^2 term only with at
    least four time constants, the h/tau term only where h/tau takes two values or more).

    Returns ``rigid_limit`` (the gap as tau, rho -> 0 at the sweep's most common h/tau, with
    its standard error), ``intercept`` (a: h/tau -> 0 as well; the same as rigid_limit without
    the h/tau term), the coefficients, ``ratio`` (that common tau/h), the fit's rms residual,
    the number of points and the largest tau fitted; None if fewer than 5 points, or tau or
    rho does not vary."""
    pts = [p for p in _fit_points(rows) if p[0] <= FIT_TAU_MAX_S * (1 + 1e-9)]
    if len(pts) < 5:
        return None
    tau, rho, hr, gap = (np.array(c, dtype=float) for c in zip(*pts))
    if np.ptp(tau) == 0 or np.ptp(rho) == 0:
        return None
    ratios = np.round(1.0 / hr, 6)
    values, counts = np.unique(ratios, return_counts=True)
    common = float(values[np.argmax(counts)])
    quad = len(set(tau.tolist())) >= 4
    with_h = len(values) >= 2
    cols = [np.ones_like(tau), tau] + ([tau**2] if quad else []) + [rho] + ([hr] if with_h else [])
    design = np.column_stack(cols)
    coef, *_ = np.linalg.lstsq(design, gap, rcond=None)
    res = gap - design @ coef
    dof = max(len(gap) - design.shape[1], 1)
    cov = (res @ res / dof) * np.linalg.inv(design.T @ design)
    e = float(coef[-1]) if with_h else 0.0
    lim = np.zeros(len(coef))
    lim[0] = 1.0
    if with_h:
        lim[-1] = 1.0 / common
    return RigidLimitFit(rigid_limit=float(lim @ coef), rigid_limit_se=float(math.sqrt(max(lim @ cov @ lim, 0.0))),
                         intercept=float(coef[0]), intercept_se=float(math.sqrt(max(cov[0, 0], 0.0))),
                         per_second_of_tau=float(coef[1]), per_second2_of_tau=float(coef[2]) if quad else 0.0,
                         per_metre_of_rho=float(coef[2 + quad]), per_unit_h_over_tau=e, ratio=common,
                         rms_residual=float(math.sqrt(np.mean(res**2))), points=len(gap), tau_max_fitted_s=float(tau.max()))


def _fit_line(fit: RigidLimitFit, tau_s: np.ndarray, rho: float, ratio: float) -> np.ndarray:
    return 100 * (fit.intercept + fit.per_second_of_tau * tau_s + fit.per_second2_of_tau * tau_s**2
                  + fit.per_metre_of_rho * rho + fit.per_unit_h_over_tau / ratio)


def fig_rigid_limit(rows: list[SweepRow], fit: RigidLimitFit, path: Path, floor: float | None = None) -> Path:
    """Converged period gap against the time constant, one colour per foot radius, circles at
    the sweep's common tau/h and squares at any other, with the budget's prediction; left all
    points, right the fitted range with the fit's lines down to the rigid limit. ``floor``: the
    zero-order hold's own period gap, drawn as a line (what is left when the contact is ideal).

    Args:
      rows: the sweep's results (solref_0 [s], timestep_s [s], foot_radius_m [m],
        period_gap_measured and its uncertainty, period_gap_predicted: fractions).
      fit: ``fit_rigid_limit``'s result.
      path: the PNG written.
      floor: the zero-order hold's gap (a fraction), or None.
    Returns:
      ``path``.
    """
    fig, axes = plt.subplots(1, 2, figsize=(13.0, 5.2), gridspec_kw={"width_ratios": [1.0, 1.15]})
    # (tau, rho, tau/h, gap, predicted gap, its uncertainty) of each point that walked to a measured gap
    walked = [(tau, rho, round(tau / h, 6), gap, r.period_gap_predicted, r.period_gap_measured_uncertainty) for r in rows
              if (gap := _real(r.period_gap_measured)) is not None and (tau := _real(r.solref_0)) is not None
              and (rho := _real(r.foot_radius_m)) is not None and (h := _real(r.timestep_s)) is not None]
    radii = sorted({w[1] for w in walked})
    colors = dict(zip(radii, plt.cm.viridis(np.linspace(0.1, 0.85, max(len(radii), 1)))))
    ratios = sorted({w[2] for w in walked})
    common, tau_fit = fit.ratio, fit.tau_max_fitted_s
    for ax, zoom in zip(axes, (False, True)):
        for rho in radii:
            for ratio in ratios:
                pts = sorted(((tau, gap, pred, unc) for tau, rh, rt, gap, pred, unc in walked
                              if rh == rho and rt == ratio and (not zoom or tau <= tau_fit * 1.0001)), key=lambda p: p[:2])
                if not pts:
                    continue
                main = ratio == common
                tau = np.array([p[0] for p in pts]) * 1e3
                ax.errorbar(tau, [100 * p[1] for p in pts], yerr=[100 * (p[3] or 0) for p in pts], fmt="o" if main else "s",
                            mfc=colors[rho] if main else "none", color=colors[rho], ms=6,
                            label=f"measured, rho {rho * 1e3:g} mm, h = tau/{ratio:g}")
                pred = [(t, 100 * v) for t, p in zip(tau, pts) if (v := _real(p[2])) is not None]
                if pred and main:
                    ax.plot(*zip(*pred), "x", color=colors[rho], ms=8, label=f"predicted by the budget, rho {rho * 1e3:g} mm")
                if zoom:
                    line = np.linspace(0.0, tau_fit, 50)
                    ax.plot(line * 1e3, _fit_line(fit, line, rho, ratio), "--" if main else ":", color=colors[rho], lw=1)
        ax.axhline(0.0, color="k", lw=0.8)
        ax.grid(alpha=0.3)
        ax.set_xlabel("solref time constant tau [ms] (timestep h scaled with it)")
    axes[0].set_ylabel("converged period gap, MuJoCo vs HZD [%]")
    axes[0].set_title("All points")
    axes[0].legend(fontsize=6.5, loc="lower left")
    ax = axes[1]
    ax.errorbar([0.0], [100 * fit.rigid_limit], yerr=[100 * fit.rigid_limit_se], fmt="*", color="k", ms=13, capsize=4,
                label=f"rigid limit tau, rho -> 0 at h = tau/{common:g}: {100 * fit.rigid_limit:+.2f} +/- "
                      f"{100 * fit.rigid_limit_se:.2f} %")
    if fit.per_unit_h_over_tau != 0.0:
        ax.errorbar([0.0], [100 * fit.intercept], yerr=[100 * fit.intercept_se], fmt="P", color="0.35", ms=10, capsize=4,
                    label=f"and h/tau -> 0: {100 * fit.intercept:+.2f} +/- {100 * fit.intercept_se:.2f} %")
    if floor is not None and math.isfinite(floor):
        ax.axhline(100 * floor, color="#8e44ad", lw=1.2, ls="-.", label=f"the zero-order hold alone (analytic): {100 * floor:+.2f} %")
    ax.set_xlim(-0.04 * tau_fit * 1e3, tau_fit * 1e3 * 1.05)
    ax.set_title(f"The fitted range, tau <= {tau_fit * 1e3:g} ms: a + b tau + c tau^2 + d rho + e h/tau", fontsize=10)
    ax.legend(fontsize=6.5, loc="lower left")
    fig.suptitle("The rigid limit: the gait-level gap as the contact stiffens and the foot shrinks")
    fig.tight_layout()
    return save_figure(fig, path)


def fig_budget_by_point(rows: list[SweepRow], label, path: Path) -> Path:
    """Each point's budget as stacked bars (contributions) and its measured gap (black dot).

    Args:
      rows: the sweep's results (period_gap_measured and gap_<contribution>: fractions; points
        without a measured gap are left out).
      label: ``label(row)``, the x tick label of a point.
      path: the PNG written.
    Returns:
      ``path``.
    """
    pts = [r for r in rows if _real(r.period_gap_measured) is not None]
    fig, ax = plt.subplots(figsize=(max(7.0, 0.42 * len(pts) + 3), 6.2))
    x = np.arange(len(pts))
    colors = {"impact_transient": "#c0392b", "impact_ratio": "#e67e22", "stance_contact": "#2e86c1",
              "control_sampling": "#8e44ad", "residual": "0.6"}
    pos, neg = np.zeros(len(pts)), np.zeros(len(pts))
    for name in CONTRIBUTIONS:
        v = np.array([100 * (_real(getattr(r, f"gap_{name}")) or 0.0) for r in pts])
        bottom = np.where(v >= 0, pos, neg)
        ax.bar(x, v, bottom=bottom, color=colors[name], width=0.7, label=BUDGET_LABELS[name].replace("\n", " "))
        pos, neg = pos + np.maximum(v, 0), neg + np.minimum(v, 0)
    ax.plot(x, [100 * (_real(r.period_gap_measured) or math.nan) for r in pts], "ko", ms=5, label="measured (converged)")
    _by_point(ax, pts, label, "period gap [%]", "The gait-level budget of each point")
    ax.legend(fontsize=7, ncol=2)
    return save_figure(fig, path, tight_box=True)  # long point labels below the axes: crop to what is drawn, never clip them


def _by_point(ax, pts: list[SweepRow], label, ylabel: str, title: str) -> None:
    """A by-point figure's axes: the zero line, each point's label below it, the title."""
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_xticks(np.arange(len(pts)))
    ax.set_xticklabels([label(r) for r in pts], rotation=60, ha="right", rotation_mode="anchor", fontsize=7)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3, axis="y")


def fig_gap_by_point(rows: list[SweepRow], label, path: Path) -> Path:
    """Each point's measured converged period gap with the fit's uncertainty (points without a
    measured gap are left out): the budget figure of a sweep whose rows have no budget."""
    pts = [r for r in rows if _real(r.period_gap_measured) is not None]
    fig, ax = plt.subplots(figsize=(max(7.0, 0.42 * len(pts) + 3), 5.6))
    x = np.arange(len(pts))
    ax.errorbar(x, [100 * (_real(r.period_gap_measured) or math.nan) for r in pts],
                yerr=[100 * (_real(r.period_gap_measured_uncertainty) or 0.0) for r in pts], fmt="ko", ms=5, capsize=3)
    _by_point(ax, pts, label, "converged period gap against the HZD orbit [%]", "The converged period gap of each point")
    return save_figure(fig, path, tight_box=True)


def _has_contributions(rows: list[SweepRow]) -> bool:
    return any(_real(getattr(r, f"gap_{name}", None)) is not None for r in rows for name in CONTRIBUTIONS)


def budget_figures(rows: list[SweepRow], folder: Path, label) -> tuple[list[tuple[Path, str]], list[Verdict]]:
    """A sweep report's budget figures (with their titles; their captions are FIGURE_CAPTIONS) and verdicts: the rigid limit where
    the points allow the fit, and each point's budget with how well it closes.

    Args:
      rows: the sweep's results.
      folder: the sweep folder the figures are written into.
      label: ``label(row)``, a point's label on the figures.
    Returns:
      ``([(figure path, title)], [Verdict])``.
    """
    figs, verdicts = [], []
    fit = fit_rigid_limit(rows)
    if fit is not None:
        zoh = [v for r in rows if (v := _real(r.gap_control_sampling_alone)) is not None]
        floor = float(np.median(zoh)) if zoh else None
        figs.append((fig_rigid_limit(rows, fit, folder / "rigid_limit.png", floor), "The rigid limit of the gait-level gap"))
        text = (f"the converged period gap extrapolates to {100 * fit.rigid_limit:+.2f} ± {100 * fit.rigid_limit_se:.2f} % "
                f"as tau, rho -> 0 at h = tau/{fit.ratio:g}")
        if fit.per_unit_h_over_tau != 0.0:
            text += f", and to {100 * fit.intercept:+.2f} ± {100 * fit.intercept_se:.2f} % as h/tau -> 0 too"
        if floor is not None:
            text += f" (the zero-order hold alone: {100 * floor:+.2f} %)"
        verdicts.append(Verdict("ok", "rigid limit", text + f"; fit over the {fit.points} points with tau <= "
                                f"{1e3 * fit.tau_max_fitted_s:g} ms, rms residual {100 * fit.rms_residual:.3f} points"))
    if _has_contributions(rows):
        figs.append((fig_budget_by_point(rows, label, folder / "gait_budget_by_point.png"), "The gait-level budget of each point"))
    else:  # a described robot's walks: the measured gaps, no budget to split them by
        figs.append((fig_gap_by_point(rows, label, folder / "gap_by_point.png"), "The converged period gap of each point"))
    multi = multirate_against_fixed(rows)
    if multi is not None:
        figs.append((fig_multirate(multi, folder / "multirate.png"), "Multi-rate stepping against the fixed step"))
        verdicts.append(multirate_verdict(multi))
    closures = [abs(v) for r in rows if (v := _real(r.budget_closure)) is not None]
    if closures:
        verdicts.append(Verdict("ok" if max(closures) <= BUDGET_CLOSURE_TOL else "warn", "gait-level budget",
                                f"predicted and measured converged period gaps agree within {100 * max(closures):.2f} points "
                                f"at every point (tolerance {100 * BUDGET_CLOSURE_TOL:.1f})"))
    return figs, verdicts


MULTIRATE_TARGET = (5.0, 0.0005)
"""Multi-rate stepping's target (the sweeps issue): at least this speed-up of the walk's wall
time per simulated second, with the gait-level and footstrike numbers within this of the fixed
step (0.05 percentage points)."""


MOVED = ("period_gap_measured", "median_velocity_error", "worst_velocity_error", "gap_impact_transient", "gap_stance_contact")
"""The columns whose move a multi-rate point is judged by (the first three) and shown with."""


@dataclass(frozen=True)
class MultirateMove:
    """A multi-rate point against the fixed step (``multirate_against_fixed``)."""

    point: int
    coarse: float
    """Its coarse timestep [s]."""
    before: float
    """How long before contact its fine step starts [s]."""
    speedup: float
    """Wall time per simulated second, fixed over multi-rate (the load moves it)."""
    physics_ratio: float
    """Physics steps, fixed over multi-rate (a count)."""
    moved: dict[str, float | None]
    """Each of MOVED: multi-rate minus fixed (fractions), None where either is missing."""


def multirate_against_fixed(rows: list[SweepRow]) -> list[MultirateMove] | None:
    """Each multi-rate point against the sweep's fixed-step point (no coarse_timestep): its
    speed-up and how far its converged period gap, budget terms and footstrike errors moved."""
    fixed = [r for r in rows if "coarse_timestep" not in r.values and _real(r.wall_per_sim_s)
             and _real(r.period_gap_measured) is not None]
    multi = [r for r in rows if "coarse_timestep" in r.values and _real(r.wall_per_sim_s)]
    if not fixed or not multi:
        return None
    f = fixed[0]
    out = []
    for r in multi:
        moved = {}
        for key in MOVED:
            a, b = _real(getattr(r, key)), _real(getattr(f, key))
            moved[key] = None if a is None or b is None else a - b
        out.append(MultirateMove(point=r.point, coarse=r.values["coarse_timestep"], before=r.values.get("fine_before_s", 0.003),
                                 speedup=(f.wall_per_sim_s or math.nan) / (r.wall_per_sim_s or math.nan),
                                 physics_ratio=(f.physics_steps or math.nan) / max(r.physics_steps or 0, 1), moved=moved))
    return out


def _moved(d: MultirateMove) -> float:
    """The largest move of a multi-rate point's gait-level and footstrike numbers [fraction]."""
    vals = [abs(v) for k in MOVED[:3] if (v := d.moved[k]) is not None]
    return max(vals) if len(vals) == 3 else math.inf


def multirate_verdict(multi: list[MultirateMove]) -> Verdict:
    """OK when a multi-rate point (``multirate_against_fixed``) meets MULTIRATE_TARGET: the speed-up
    with every number within the tolerance; else WARN with the best and the fastest points."""
    speed, tol = MULTIRATE_TARGET
    ok = [d for d in multi if _moved(d) <= tol]
    best = max(ok, key=lambda d: d.speedup) if ok else None
    fastest = max(multi, key=lambda d: d.speedup)
    if best is not None and best.speedup >= speed:
        return Verdict("ok", "multi-rate stepping", f"{best.speedup:.1f}x faster within {100 * tol:.2f} points: coarse "
                       f"{1e6 * best.coarse:g} us, fine from {1e3 * best.before:g} ms before contact")
    within = (f"the fastest within {100 * tol:.2f} points is {best.speedup:.2f}x (coarse {1e6 * best.coarse:g} us)" if best is not None
              else f"no coarse step keeps the numbers within {100 * tol:.2f} points")
    return Verdict("warn", "multi-rate stepping", f"target ({speed:g}x within {100 * tol:.2f} points) not met: {within}; the fastest, "
                   f"{fastest.speedup:.2f}x (coarse {1e6 * fastest.coarse:g} us), moves them by up to {100 * _moved(fastest):.2f} points. "
                   "WARN, not FAIL: a measurement of what the contact allows")


def fig_multirate(multi: list[MultirateMove], path: Path) -> Path:
    """How far each number moved against the fixed step, per coarse step, over how many fewer
    physics steps it took (a count: the machine's load does not move it, as it moves a timing).

    Args:
      multi: ``multirate_against_fixed``'s rows (coarse [s], before [s], physics_ratio, and the
        moves as fractions).
      path: the PNG written.
    Returns:
      ``path``.
    """
    _, tol = MULTIRATE_TARGET
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.8), layout="constrained")
    befores = sorted({d.before for d in multi})
    for ax, key, title in zip(axes, ("period_gap_measured", "median_velocity_error", "worst_velocity_error"),
                              ("converged period gap", "median footstrike velocity error", "worst footstrike velocity error")):
        for j, b in enumerate(befores):
            pts = sorted((d.coarse, d.physics_ratio, 100 * abs(v)) for d in multi if d.before == b and (v := d.moved[key]) is not None)
            if pts:  # joined in the order of the coarse step
                _, x, y = zip(*pts)
                ax.semilogy(x, np.maximum(y, 1e-4), "o-", color=f"C{j}", label=f"fine from {1e3 * b:g} ms before contact")
        for d in multi:
            if (v := d.moved[key]) is not None and d.before == befores[0]:
                ax.annotate(f"{1e6 * d.coarse:g} us", (d.physics_ratio, max(100 * abs(v), 1e-4)), xytext=(4, -10),
                            textcoords="offset points", fontsize=7)
        ax.axhline(100 * tol, color="k", ls="--", lw=1, label=f"target: within {100 * tol:.2f} points")
        ax.set_xlabel("physics steps, fixed step / multi-rate [x]")
        ax.set_ylabel("|change| against the fixed step [points]")
        ax.set_title(title)
        ax.grid(alpha=0.3, which="both")
        ax.margins(y=0.15)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=len(labels), fontsize=8)
    fig.suptitle("Multi-rate stepping: the coarse step (labels) against the fixed 25 us step; below the dashed line in all "
                 "three panels keeps every number\n(x: how many fewer physics steps; the wall-time speed-up is at most this)")
    return save_figure(fig, path, tight_box=True)
