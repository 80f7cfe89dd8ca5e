"""The ablation ladder's figure: what each ingredient does to MuJoCo's limit cycle, measured by
walking without it, beside the share the budget's model gives it; and the soft footstrike's
extrapolation to a rigid contact."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ...records.base import ABSENT
from ...records.metrics import Ablation, AblationTie
from ...records.sweep import SweepRow
from . import plots

__all__ = ["ABLATION_LABELS", "ablation_effects", "ladder_figure", "sweep_effects"]

plt = plots.plt

ABLATION_LABELS = {
    "control_every_step": "control law at\nevery physics step",
    "small_foot": "foot radius\n2 mm -> 0.1 mm",
    "rigid_impact": "rigid impact\n(tau -> 0, h/tau fixed)",
    "fine_timestep": "timestep / 4",
    "law_through_footstrike": "torque held through\nthe footstrike",
}
"""What each ablation changes, as the figure and the report label it."""


def _pm(value: float, sigma: float | None) -> str:
    """'+v ± s' in points of %, with a third decimal where the uncertainty needs it."""
    d = 3 if sigma is not None and math.isfinite(sigma) and sigma < 0.005 else 2
    return f"{value:+.{d}f}" + (f" ± {sigma:.{d}f}" if sigma is not None and math.isfinite(sigma) else "")


def _nan(v: float | None) -> float:
    """A number; NaN for a value not available (None: metrics.json's null)."""
    return math.nan if v is None else v


def _percent(v: float | None) -> float:
    """A fraction in percent; NaN for a value not available (None)."""
    return 100 * _nan(v)


def _sigma(v: float | None) -> float:
    """An effect's uncertainty in percent: 0 where the walk has none recorded (``ABSENT``), NaN
    where it is not available (None: no error bar)."""
    return 0.0 if v is ABSENT else _percent(v)


def _finite(*values) -> bool:
    return all(v is not None and math.isfinite(v) for v in values)


def ablation_effects(ablation: Ablation, ties: tuple[AblationTie, ...], path: Path) -> Path:
    """Left: each ablation's effect on the converged period gap [points] (base walk's gap minus
    the ablated walk's, with 1 sigma error bars), the whole (base minus ideal) and the sum of the
    single effects, with the budget's share beside the effect that tests it (open diamonds:
    confirmed within the tolerance; red crosses: by definition). Right: the converged gap
    against the solref time constant (fixed h/tau) of the base walk and of the walk with every
    other ablation on, each extrapolated linearly to tau = 0 (the rigid limit).

    Args:
      ablation: the ablation ladder's record (``records.metrics.Ablation``: effects and gaps as
        fractions of the analytic period).
      ties: each budget share beside the ablation that tests it (``AblationTie``: share, share_value, agrees).
      path: the PNG written.
    Returns:
      ``path``.
    """
    names = [n for n in ABLATION_LABELS if getattr(ablation, n, ABSENT) is not ABSENT]
    rows = names + ["sum", "whole"]
    labels = [ABLATION_LABELS[n] for n in names] + ["sum of the\nsingle effects", "all together\n(base - ideal)"]
    effects = [_percent(getattr(ablation, n).effect) for n in names] + [_percent(ablation.sum_of_single_effects), _percent(ablation.ideal.effect)]
    sig = [_sigma(getattr(ablation, n).effect_uncertainty) for n in names] + [math.nan, _sigma(ablation.ideal.effect_uncertainty)]
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(12.5, 5.2), gridspec_kw={"width_ratios": [1.6, 1.0]}, constrained_layout=True)
    y = np.arange(len(rows))[::-1]
    shown = [(yy, e, s) for yy, e, s in zip(y, effects, sig) if _finite(e)]
    for yy, e, s in shown:
        ax.barh(yy, e, color="#c0392b" if e < 0 else "#2e86c1", height=0.55, alpha=0.85,
                xerr=s if _finite(s) and s > 0 else None, capsize=3)
        ax.text(e, yy + 0.33, _pm(e, s if _finite(s) else None), ha="center", va="bottom", fontsize=8)
    row_of = dict(zip(rows, y))
    marked = {"confirmed": False, "definition": False}
    for t in ties:
        yy = row_of.get(t.ablation)
        if yy is None or not _finite(t.share_value):
            continue
        v = _percent(t.share_value)
        if t.agrees:
            ax.plot(v, yy, "D", mfc="none", mec="k", ms=8, label=None if marked["confirmed"] else "budget share: confirmed by the walk")
            marked["confirmed"] = True
        else:
            ax.plot(v, yy, "X", color="#8e44ad", ms=9, label=None if marked["definition"] else "budget share: by definition")
            marked["definition"] = True
        ax.annotate(t.share, (v, yy), xytext=(0, -11), textcoords="offset points", ha="center", va="top", fontsize=6.5, color="0.25")
    ax.axvline(0.0, color="k", lw=0.8)
    ax.set_yticks(y)
    ax.set_yticklabels(labels, fontsize=8)
    ax.set_xlabel("effect on the converged period gap [points of %]: base gap - ablated gap")
    values = [v for v in effects if _finite(v)] + [_percent(t.share_value) for t in ties if _finite(t.share_value)] + [0.0]
    lo, hi = min(values), max(values)
    pad = 0.12 * (hi - lo or 1.0)
    ax.set_xlim(lo - pad, hi + pad)
    ax.set_ylim(-0.7, len(rows) - 0.2)
    from matplotlib.patches import Patch

    handles = [Patch(color="#c0392b", alpha=0.85, label="makes the limit cycle faster (shorter period)"),
               Patch(color="#2e86c1", alpha=0.85, label="makes it slower")]
    handles += [h for h in ax.get_legend_handles_labels()[0]]
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2, fontsize=8, frameon=False)
    base = ablation.base
    ax.set_title(f"What each ingredient does, by experiment: base gap {_pm(_percent(base.gap), _percent(base.gap_uncertainty))} %, "
                 f"rigid limit {_pm(_percent(ablation.rigid_limit), _percent(ablation.rigid_limit_uncertainty))} %", fontsize=9)
    ax.grid(alpha=0.3, axis="x")
    # right: the extrapolation in tau
    for key, color, text in (("rigid_impact", "#c0392b", "base walk"), ("ideal", "k", "every other ablation on")):
        ex = getattr(ablation, key).extrapolation
        if ex is ABSENT:
            continue
        x, g = np.asarray(ex.tau_scales, dtype=float), 100 * np.asarray(ex.gaps, dtype=float)
        if not np.all(np.isfinite(g)):
            continue
        value, sigma = _percent(ex.value), _percent(ex.uncertainty)
        bx.plot(x, g, "o", color=color, label=f"{text}: {_pm(value, sigma)} % at tau = 0")
        xs = np.linspace(0.0, max(x), 20)
        bx.plot(xs, 100 * (_nan(ex.value) + _nan(ex.slope_per_tau_scale) * xs), "--", color=color, lw=1)
        bx.errorbar([0.0], [value], yerr=[sigma], fmt="s", color=color, mfc="none", capsize=3)
    bx.axhline(0.0, color="0.5", lw=0.8)
    bx.set_xlabel("solref time constant / the base walk's (h / tau fixed)")
    bx.set_ylabel("converged period gap, MuJoCo vs HZD orbit [%]")
    bx.set_xlim(-0.05, 1.08)
    bx.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.13), frameon=False)
    bx.set_title("The soft footstrike's duration, extrapolated to a rigid contact", fontsize=9)
    bx.grid(alpha=0.3)
    return plots.save_figure(fig, path)


def ladder_figure(record: dict, path: Path) -> Path:
    """``ablation_effects`` of a ladder's record as metrics.json holds it (``mujoco.ablation``, a
    dict: parsed as ``records.metrics.Ablation``), with no budget shares beside it."""
    return ablation_effects(Ablation.from_dict(record, f"{path.name}: "), (), path)


def sweep_effects(rows: list[SweepRow], labels: list[str], path: Path) -> Path:
    """An ablation sweep: at every point (x), each ablation's effect on the converged period gap
    [points of %] with its 1 sigma error bar, and the point's base gap and rigid limit.

    Args:
      rows: the sweep's results, one per point (``SweepRow``: ``<ablation>_effect``, ``base_gap``,
        ``rigid_limit`` and their ``_uncertainty`` columns, fractions; a missing or non-finite one
        draws no bar).
      labels: the x tick label of each row.
      path: the PNG written.
    Returns:
      ``path``.
    """
    fig, ax = plt.subplots(figsize=(max(7.0, 0.9 * len(rows) + 4.0), 4.8), constrained_layout=True)
    x = np.arange(len(rows))
    names = list(ABLATION_LABELS)
    width = 0.8 / (len(names) + 2)
    colors = plt.cm.tab10(np.arange(len(names) + 2))

    def col(r: SweepRow, key: str) -> float:
        v = getattr(r, key)
        return 100 * float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) else math.nan

    series = [(f"{n}_effect", f"{n}_effect_uncertainty", ABLATION_LABELS[n].replace("\n", " ")) for n in names]
    series += [("base_gap", "base_gap_uncertainty", "base walk's gap"), ("rigid_limit", "rigid_limit_uncertainty", "rigid limit (all ablated)")]
    for k, (key, unc, label) in enumerate(series):
        y = np.array([col(r, key) for r in rows])
        e = np.array([col(r, unc) for r in rows])
        keep = np.isfinite(y)
        if not np.any(keep):
            continue
        ax.bar(x[keep] + (k - len(series) / 2 + 0.5) * width, y[keep], width, color=colors[k], label=label,
               yerr=np.where(np.isfinite(e), e, 0.0)[keep], capsize=2)
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_xticks(x)
    ax.set_xticklabels(labels, fontsize=8, rotation=20 if len(rows) > 4 else 0, ha="right" if len(rows) > 4 else "center")
    ax.set_ylabel("effect on the converged period gap [points of %]")
    ax.legend(fontsize=7, loc="lower left")
    ax.grid(alpha=0.3, axis="y")
    ax.set_title("The ablation ladder at every point of the sweep", fontsize=10)
    return plots.save_figure(fig, path)
