"""Figures and report of a sweep folder, from its results.csv (``python -m hzd_mj.sweep --report DIR``).

Each figure is drawn when the sweep varies what it needs: ``error_vs_timeconst.png`` and
``error_vs_timestep.png`` (post-impact velocity error, KE metric, log-log, one line per value of
the other settings; a ring where timeconst = 2 timestep, below which MuJoCo does not resolve
it); ``restitution_vs_dampratio.png``; ``penetration_vs_stiffness.png`` (mid-stance penetration
against the effective stiffness, with MuJoCo's documented steady-penetration formula);
``slip_vs_friction.png``; ``survival.png`` (steps walked over a 2-D grid, MuJoCo and analytic);
``cost_vs_accuracy.png`` (the error [%] against the cost, physics steps per simulated second,
points labelled by id, those within 1 % filled, the cheapest ringed); ``eigenvalues.png`` (the
MuJoCo walk's Poincaré eigenvalues against the analytic ones). Every figure gets a caption that
says what is plotted, the axes and how to read it (``caption``).

The "cheapest setting within 1 %" is ranked by physics steps per simulated second
(``steps_per_sim_s``), which is deterministic; wall time varies with the machine's load and is
shown beside it only.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ...errors import SpecError
from ...records import names
from ...records.sweep import SweepRow
from ...tolerances import IMPACT_TOLERANCE
from ..report.document import Doc, Verdict, render_html, render_md, write_text_atomic
from ..figures.plots import save_figure
from .budget import FIGURE_CAPTIONS as BUDGET_CAPTIONS, budget_figures, has_budget

__all__ = [
    "AXIS_COLUMNS", "COST_RULE", "COST_TIE", "FIGURE_CAPTIONS", "STEPS_COLUMN", "TABLE_COLUMNS", "best_within", "build",
    "caption", "ERROR_WORDS", "WORST_WORDS", "fig_cost", "steps_per_sim_s",
    "fig_eigenvalues", "fig_error_vs", "fig_penetration", "fig_restitution", "fig_slip", "fig_survival",
    "kind_of", "load", "write_sweep_report",
]

AXIS_COLUMNS = names.axis_columns()
"""Each setting axis's column in the results (``records.names``: one spelling per layer)."""


_COLUMNS = frozenset(SweepRow.keys())


def _column(r: SweepRow, name: str):
    """A row's column by name (a table's, an axis's: ``TABLE_COLUMNS``, ``AXIS_COLUMNS``); None
    for a name that is not one of ``SweepRow``'s columns (an axis that is no column, e.g. push)."""
    return getattr(r, name) if name in _COLUMNS and name != "values" else None


def load(folder: Path) -> tuple[dict, list[SweepRow]]:
    """A sweep folder's sweep.json and its result rows (``records.sweep.SweepRow``: the store's
    cells read by their columns' types; ``values``: each point's varied settings, from its
    ``key``). SpecError for a folder that is not a sweep's, or a row that does not fit."""
    from ...study.store import stored_rows

    meta_path = folder / "sweep.json"
    if not folder.is_dir() or not meta_path.is_file() or meta_path.is_symlink():
        raise SpecError(f"{folder}: not a sweep folder (no sweep.json); give a folder written by python -m hzd_mj.sweep")
    try:
        meta = json.loads(meta_path.read_text(encoding="utf-8"))
        meta["sweep"]["experiment"]["kind"]
    except (OSError, ValueError, KeyError, TypeError):
        raise SpecError(f"{meta_path}: unreadable or not a sweep folder's sweep.json; rerun the sweep into a new --out") from None
    return meta, [SweepRow.from_cells(r, f"{folder}: point {r.get('point_id', '?')}: ") for r in stored_rows(folder)]


def kind_of(meta) -> str:
    """The sweep's experiment kind (footstrike, walk, ladder, poincare, ablation) from its sweep.json."""
    return meta["sweep"]["experiment"]["kind"]


def _err_col(kind: str) -> str:
    return "velocity_error" if kind == "footstrike" else "median_velocity_error"


def _varied(rows: list[SweepRow]) -> list[str]:
    axes = []
    for r in rows:
        for a in r.values:
            if a not in axes:
                axes.append(a)
    return [a for a in axes if len({json.dumps(r.values.get(a)) for r in rows}) > 1]


def _label(values: dict, axes: list[str]) -> str:
    """``axis value, ...`` with floats to 6 significant digits (no round-off tails); an axis the
    point does not set (a ``points`` entry that leaves it at the base) is left out."""
    def fmt(v):
        return f"{v:.6g}" if isinstance(v, float) else str(v)
    return ", ".join(f"{a} {fmt(values[a])}" for a in axes if values.get(a) is not None) or "all points"


def _groups(rows: list[SweepRow], x_axis: str, axes: list[str]) -> dict[str, list[SweepRow]]:
    others = [a for a in axes if a != x_axis]
    out: dict[str, list[SweepRow]] = {}
    for r in rows:
        out.setdefault(_label(r.values, others), []).append(r)
    for g in out.values():
        g.sort(key=lambda r: v if isinstance(v := _column(r, AXIS_COLUMNS.get(x_axis, x_axis)), float) else 0)
    return out


def _positive(v):
    return v if isinstance(v, float) and v > 0 and math.isfinite(v) else None


def _panels(rows, axes, x_axis):
    """Split rows into panels by the varied axis (other than x) with the fewest values, when
    two or more others vary; one panel otherwise."""
    others = [a for a in axes if a != x_axis]
    if len(others) < 2:
        return [(None, rows, others)]
    key = min(others, key=lambda a: len({json.dumps(r.values.get(a)) for r in rows}))
    vals = []
    for r in rows:
        if r.values.get(key) not in vals:
            vals.append(r.values.get(key))
    return [(f"{key} {v}", [r for r in rows if r.values.get(key) == v], [a for a in others if a != key]) for v in vals]


def fig_error_vs(rows, axes, kind, x_axis, path: Path) -> Path | None:
    """``error_vs_<x_axis>.png``: the velocity error [%] against the time constant or the timestep
    [s], log-log, one line per value of the other varied settings (FIGURE_CAPTIONS).

    Args:
      rows: the sweep's results (``load``).
      axes: the axes the sweep varies.
      kind: the experiment ("footstrike" or "walk").
      x_axis: "timeconst" or "timestep".
      path: the PNG written.
    Returns:
      ``path``, or None when no point has a positive error and x.
    """
    col = AXIS_COLUMNS[x_axis]
    err = _err_col(kind)
    panels = _panels(rows, axes, x_axis)
    fig, axs = plt.subplots(1, len(panels), figsize=(max(7.5, 6.2 * len(panels)), 4.8), squeeze=False, sharey=True)
    drawn = False
    for ax, (title, prow, others) in zip(axs[0], panels):
        groups = _groups(prow, x_axis, [x_axis] + others)
        colors = plt.cm.viridis(np.linspace(0, 0.9, max(len(groups), 1)))
        for color, (label, g) in zip(colors, groups.items()):
            pts = [(_column(r, col), 100 * _positive(_column(r, err)), r) for r in g
                   if _positive(_column(r, err)) and _positive(_column(r, col))]
            if not pts:  # (the direct form of solref has no time constant)
                continue
            x, y, rs = zip(*pts)
            ax.loglog(x, y, "o-", label=label, ms=4, color=color)
            drawn = True
            for xi, yi, r in pts:  # ring where timeconst = 2 timestep
                ratio = r.solref_0 / r.timestep_s if r.solref_0 is not None and r.solref_0 > 0 and r.timestep_s else None
                if ratio is not None and abs(math.log(ratio / 2.0)) < 0.2:
                    ax.plot([xi], [yi], "o", ms=11, mfc="none", mec=color, mew=1.5)
            if x_axis == "timeconst":
                ax.axvline(2 * rs[0].timestep_s, color=color, ls=":", lw=1)
            elif (rs[0].solref_0 or 0) > 0:
                ax.axvline(rs[0].solref_0 / 2, color=color, ls=":", lw=1)
        ax.axhline(100 * IMPACT_TOLERANCE, color="k", ls="--", lw=1, label="1 %")
        ax.set_xlabel(names.get(x_axis).label)
        if title:
            ax.set_title(title, fontsize=10)
        ax.grid(alpha=0.3, which="both")
        lo, hi = ax.get_xlim()  # an axis of under two decades labels its 2x and 5x ticks too, or it shows one label
        ax.xaxis.set_minor_formatter(matplotlib.ticker.LogFormatterSciNotation(labelOnlyBase=False, minor_thresholds=(2, 2))
                                     if hi / lo < 100 else matplotlib.ticker.NullFormatter())
        if hi / lo < 100:
            ax.xaxis.set_minor_locator(matplotlib.ticker.LogLocator(subs=(2.0, 5.0)))
        ax.legend(fontsize=7)
    if not drawn:
        plt.close(fig)
        return None
    axs[0][0].set_ylabel("post-impact velocity error, KE metric [%]")
    fig.suptitle(f"Velocity error vs {x_axis}\n(dotted line and ring: timeconst = 2 timestep; below it MuJoCo uses 2 timestep)", fontsize=10)
    return save_figure(fig, path)


def fig_restitution(rows, axes, kind, path: Path) -> Path | None:
    """``restitution_vs_dampratio.png``: the footstrike's restitution against the damping ratio,
    with the linear soft contact's (FIGURE_CAPTIONS).

    Args:
      rows: the sweep's results (``load``).
      axes: the axes the sweep varies.
      kind: the experiment ("footstrike" or "walk").
      path: the PNG written.
    Returns:
      ``path``, or None when there is nothing to draw.
    """
    col = "restitution" if kind == "footstrike" else "median_restitution"
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    drawn = False
    for label, g in _groups(rows, "dampratio", axes).items():
        pts = [(r.solref_1, _column(r, col)) for r in g if isinstance(_column(r, col), float)]
        if pts:
            x, y = zip(*pts)
            ax.semilogx(x, y, "o-", label=label, ms=4)
            drawn = True
    if not drawn:
        plt.close(fig)
        return None
    from ...engine.api import restitution

    zs = np.geomspace(min(r.solref_1 for r in rows), max(r.solref_1 for r in rows), 60)
    ax.semilogx(zs, [restitution(z) for z in zs], "k--", lw=1, label="linear soft contact, force-free exit (contact_theory)")
    ax.set_xlabel(names.get("dampratio").label)
    ax.set_ylabel("restitution (rebound / approach speed)")
    ax.set_title("Footstrike rebound vs damping ratio")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    return save_figure(fig, path)


def _effective_stiffness(r) -> float | None:
    a, b = r.solref_0, r.solref_1
    if not isinstance(a, float) or not isinstance(b, float):
        return None
    from ...engine.api import solref_stiffness

    return solref_stiffness(a, b)


def fig_penetration(rows, path: Path) -> Path | None:
    """``penetration_vs_stiffness.png``: mid-stance penetration [m] against the effective stiffness
    [1/s²], with MuJoCo's formula (FIGURE_CAPTIONS).

    Args:
      rows: the sweep's results (``load``).
      path: the PNG written.
    Returns:
      ``path``, or None when the stiffness does not vary.
    """
    found = [(_effective_stiffness(r), r.steady_penetration_m, r.steady_penetration_formula_m, r) for r in rows]
    pts = [(k, m, f, r) for k, m, f, r in found if k and _positive(m)]
    if len({p[0] for p in pts}) < 2:  # the stiffness does not vary
        return None
    pts.sort(key=lambda p: p[0])
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    k, meas, form, _ = zip(*pts)
    ax.loglog(k, meas, "o", label="MuJoCo: median stance penetration, mid-stance")
    fk = [(a, b) for a, b in zip(k, form) if _positive(b)]
    if fk:
        ax.loglog(*zip(*fk), "-", color="k", lw=1, label="MuJoCo's single-contact formula (1-d) a_u / stiffness")
    ax.set_xlabel("effective stiffness 1/(timeconst^2 dampratio^2), or -solref[0] [1/s^2]")
    ax.set_ylabel("steady penetration [m]")
    ax.set_title("Stance-foot sinking vs contact stiffness")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    return save_figure(fig, path)


def fig_slip(rows, axes, kind, path: Path) -> Path | None:
    """``slip_vs_friction.png``: the foot's slip [m] against the friction coefficient (FIGURE_CAPTIONS).

    Args:
      rows: the sweep's results (``load``).
      axes: the axes the sweep varies.
      kind: the experiment ("footstrike" or "walk").
      path: the PNG written.
    Returns:
      ``path``, or None when there is nothing to draw.
    """
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    drawn = False
    for label, g in _groups(rows, "friction", axes).items():
        if kind == "footstrike":
            pts = [(r.friction, abs(r.slip_transient_m)) for r in g if isinstance(r.slip_transient_m, float)]
            name = "|slip| during the impact transient"
        else:
            pts = [(r.friction, r.stance_slip_max_m) for r in g if isinstance(r.stance_slip_max_m, float)]
            name = "largest |stance-foot slip| over a step"
        if pts:
            x, y = zip(*pts)
            ax.semilogy(x, np.maximum(y, 1e-12), "o-", label=label, ms=4)
            drawn = True
    if not drawn:
        plt.close(fig)
        return None
    ax.set_xlabel(names.get("friction").label)
    ax.set_ylabel(f"{name} [m]")
    ax.set_title("Foot slip vs friction")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    return save_figure(fig, path)


def _tick(v) -> str:
    return f"{v:g}" if isinstance(v, (int, float)) and not isinstance(v, bool) else str(v)


def fig_survival(rows, axes, steps: int, path: Path) -> Path | None:
    """``survival.png``: steps walked over the grid of the first two varied settings, one panel per
    MuJoCo preset and one for the analytic model when the sweep ran it (FIGURE_CAPTIONS).

    Args:
      rows: the sweep's results (``load``).
      axes: the axes the sweep varies ("preset" aside, the first two are the grid's).
      steps: the steps each walk was asked for (the colour scale's top).
      path: the PNG written.
    Returns:
      ``path``, or None when the points are not a grid over two axes.
    """
    grid_axes = [a for a in axes if a != "preset"][:2]
    if len(grid_axes) != 2:
        return None
    ax_x, ax_y = grid_axes
    if not all(ax_x in r.values and ax_y in r.values for r in rows):
        return None  # not a grid over these two axes (extra points beside it)
    presets = list(dict.fromkeys(r.values.get("preset", r.preset) for r in rows))  # in sweep order
    panels = [("MuJoCo " + str(p), "steps_completed", p) for p in presets]
    if any(r.analytic_steps_completed is not None for r in rows):
        panels.insert(0, ("analytic model", "analytic_steps_completed", None))
    xs = sorted({r.values[ax_x] for r in rows})
    ys = sorted({r.values[ax_y] for r in rows})
    fig, axs = plt.subplots(1, len(panels), figsize=(4.0 * len(panels) + 1.0, 4.2), squeeze=False, layout="constrained")
    for ax, (title, col, preset) in zip(axs[0], panels):
        img = np.full((len(ys), len(xs)), np.nan)
        for r in rows:
            if preset is not None and r.values.get("preset", r.preset) != preset:
                continue
            v = _column(r, col)
            if isinstance(v, float):
                img[ys.index(r.values[ax_y]), xs.index(r.values[ax_x])] = v
        im = ax.imshow(img, origin="lower", cmap="RdYlGn", vmin=0, vmax=steps, aspect="auto")
        ax.set_xticks(range(len(xs)), [_tick(v) for v in xs], rotation=45, fontsize=7)
        ax.set_yticks(range(len(ys)), [_tick(v) for v in ys], fontsize=7)
        ax.set_xlabel(ax_x)
        ax.set_ylabel(ax_y)
        ax.set_title(f"{title}\nsteps walked (of {steps})", fontsize=9)
    fig.colorbar(im, ax=axs[0].tolist(), shrink=0.8, label="steps walked")
    return save_figure(fig, path, tight_box=True)


def _worst(r, kind):
    """The error a setting is judged by: the worst footstrike of a walk, or the worse of the
    nominal footstrike and the random pre-impact states."""
    if kind == "walk":
        return r.worst_velocity_error if isinstance(r.worst_velocity_error, float) else None
    vals = [v for v in (r.velocity_error, r.random_velocity_error_max) if isinstance(v, float)]
    return max(vals) if isinstance(r.velocity_error, float) else None


COST_TIE = 1.01
"""Costs (``steps_per_sim_s``) within this factor of the cheapest count as equal: points at one
timestep differ only by the partial step that ends each simulation. Among them the most
accurate point is the 'cheapest within 1 %'."""
COST_RULE = ("ranked by physics steps (mj_step calls) per simulated second, which is deterministic, and among points "
             f"within {100 * (COST_TIE - 1):g} % of that cost (one timestep) by the smaller error; wall time per simulated "
             "second, which varies with the machine's load, is shown beside it only. A step is counted whatever it costs: "
             "an RK4 step evaluates the dynamics four times, so compare integrators by the wall column too")
"""How the report ranks cost, in its words."""


def steps_per_sim_s(r) -> float | None:
    """The cost a sweep ranks its settings by: physics steps per simulated second, the point's
    recorded ``physics_steps`` over its ``simulated_s`` (1/timestep for a fixed step, fewer with
    a coarse one), else 1/``timestep_s`` (a folder from before the count). The same on any
    machine and in any run, unlike ``cost_s_per_sim_s`` (wall time)."""
    steps, sim = r.physics_steps, r.simulated_s
    if _positive(steps) and _positive(sim):
        return steps / sim
    h = _positive(r.timestep_s)
    return 1.0 / h if h else None


def best_within(rows: list[SweepRow], kind: str) -> SweepRow | None:
    """The cheapest point (``steps_per_sim_s``) whose error (``_worst``) is within IMPACT_TOLERANCE
    (and, for walks, that walked); among points of equal cost (COST_TIE) the most accurate, then
    the lowest point id. Wall time plays no part.

    Args:
      rows: the sweep's results (``load``).
      kind: the experiment ("footstrike" or "walk").
    Returns:
      The point's row, or None when no point is within the tolerance.
    """
    ok = [(r, worst, cost) for r in rows if (worst := _worst(r, kind)) is not None and worst <= IMPACT_TOLERANCE
          and (cost := steps_per_sim_s(r)) is not None and (kind != "walk" or r.walked)]
    if not ok:
        return None
    cheapest = min(cost for _, _, cost in ok)
    return min(((r, worst) for r, worst, cost in ok if cost <= COST_TIE * cheapest),
               key=lambda rw: (rw[1], rw[0].point_id or 0))[0]


LABEL_IDS = 8
"""Most point ids a cost-figure label lists (a longer group says how many points it holds)."""


def fig_cost(rows, kind, path: Path) -> Path | None:
    """``cost_vs_accuracy.png``: each point's error (``_worst``) [%] against its cost
    (``steps_per_sim_s``) [1/s], log-log, the cheapest within 1 % ringed (FIGURE_CAPTIONS).

    Args:
      rows: the sweep's results (``load``).
      kind: the experiment ("footstrike" or "walk").
      path: the PNG written.
    Returns:
      ``path``, or None with fewer than two points that have both.
    """
    pts = [(c, e, r) for r in rows if (e := _positive(_worst(r, kind))) and (c := _positive(steps_per_sim_s(r)))]
    if len(pts) < 2:
        return None
    fig, ax = plt.subplots(figsize=(8.5, 5.2))
    best = best_within(rows, kind)
    axes = _varied(rows)
    near: dict[tuple, list] = {}  # points that would print their ids on top of each other share one label
    for c, e, r in pts:
        ok = e <= IMPACT_TOLERANCE and (kind != "walk" or r.walked)
        ax.loglog(c, 100 * e, "o", color="tab:green" if ok else "tab:gray", mfc="tab:green" if ok else "none", zorder=3)
        near.setdefault((round(math.log10(c) / 0.15), round(math.log10(e) / 0.15)), []).append((c, e, r))
    for group in near.values():
        ids = [str(r.point) for _, _, r in group if r.point_id is not None]
        text = ",".join(ids) if len(ids) <= LABEL_IDS else ",".join(ids[:LABEL_IDS - 1]) + f",… ({len(ids)} points)"
        ax.annotate(text, (group[0][0], 100 * group[0][1]), xytext=(4, 3), textcoords="offset points", fontsize=7)
    if best is not None:  # a ring around the point, so the point itself stays visible
        ax.loglog(steps_per_sim_s(best), 100 * _worst(best, kind), "o", ms=16, mfc="none", mec="tab:red", mew=2, zorder=4,
                  label=f"cheapest within 1 %: point {best.point} ({_label(best.values, axes or list(best.values))})")
    ax.axhline(100 * IMPACT_TOLERANCE, color="k", ls="--", lw=1, label="tolerance 1 %")
    ax.set_xlabel("cost: physics steps (mj_step calls) per simulated second")
    ax.set_ylabel("worst footstrike velocity error [%]" if kind == "walk" else "velocity error, worst of nominal and random states [%]")
    ax.set_title("Cost vs accuracy (filled: within 1 %; labels: point id, settings in the table)")
    ax.grid(alpha=0.3, which="both")
    for values, set_lim, margin in (([c for c, _, _ in pts], ax.set_xlim, "x"), ([100 * e for _, e, _ in pts], ax.set_ylim, "y")):
        if max(values) <= min(values) * (1 + 1e-6):  # every point at one cost (or one error; its sums may differ in the
            set_lim(min(values) / 3.0, max(values) * 3.0)  # last bits): a decade around it, not a singular log axis
        elif margin == "x":
            ax.margins(x=0.25)  # room for the labels right of the last column
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=1)
    return save_figure(fig, path, tight_box=True)


def fig_eigenvalues(rows, path: Path) -> Path | None:
    """``eigenvalues.png``: |lambda_1| to |lambda_5| of each point's MuJoCo Poincaré map beside the
    analytic map's (FIGURE_CAPTIONS).

    Args:
      rows: the sweep's results (``load``).
      path: the PNG written.
    Returns:
      ``path``, or None without any row.
    """
    ok = [r for r in rows if isinstance(r.eig1_abs, float)]
    if not ok and not rows:
        return None
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    n = len(rows)
    width = 0.8 / (n + 1)
    x = np.arange(5)
    an = [_column(rows[0], f"analytic_eig{i + 1}_abs") for i in range(5)]
    ax.bar(x - 0.4 + width / 2, an, width, label="analytic full-order map", color="k")
    for k, r in enumerate(rows):
        vals = [_column(r, f"eig{i + 1}_abs") or 0.0 for i in range(5)]
        half = [(_column(r, f"eig{i + 1}_spread") or 0.0) / 2 for i in range(5)]  # the spread is max - min: bars of +- half of it
        err = [[min(h, 0.9 * v) for h, v in zip(half, vals)], half]  # the lower bar kept above 0 on the log axis
        label = f"MuJoCo {_label(r.values, list(r.values))}"
        if r.status != "ok":
            label += f": no map ({r.settle_failure or r.failure})"
        ax.bar(x - 0.4 + width * (k + 1.5), vals, width, yerr=err, label=label)
    ax.set_yscale("log")
    ax.set_xticks(x, [f"|lambda_{i + 1}|" for i in range(5)])
    ax.set_ylabel("eigenvalue magnitude")
    ax.set_title("Poincaré map at the pre-impact section: MuJoCo walk vs analytic")
    ax.grid(alpha=0.3, axis="y", which="both")
    ax.legend(fontsize=7)
    return save_figure(fig, path)


# ---------------------------------------------------------------------------------------


def _fmt(v, sig=3) -> str:
    if v is None or v == "":
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        if math.isnan(v):
            return "–"
        return f"{v:.{sig}g}"
    return str(v)


ERROR_WORDS = {
    "footstrike": "the post-impact velocity error of the nominal footstrike [%] (kinetic-energy metric, against the plastic impact map)",
    "walk": "the median post-impact velocity error over the walk's footstrikes [%] (kinetic-energy metric, against the plastic impact map)",
}
"""What the error figures plot, by experiment (``_err_col``)."""
WORST_WORDS = {
    "footstrike": "the worse of the nominal footstrike's and the random pre-impact states' velocity errors [%]",
    "walk": "the worst footstrike velocity error of the walk [%]",
}
"""What the cost figure's error is, by experiment (``_worst``)."""
FIGURE_CAPTIONS = {
    "engines.png": (
        "Left: each walk's converged step period against the HZD orbit's [%] (1 sigma error bars), against its cost, the wall "
        "time per simulated second on this machine (log scale); one colour per contact family, each point labelled with its "
        "settings; the dashed lines are each family's rigid limit extrapolated in its own parameter (MuJoCo's time constant at a "
        "fixed h/tau, DART's timestep, Drake SAP's timestep at its largest stiffness), the band its uncertainty. Right: the "
        "median footstrike velocity error against the rigid impact map [%] against the same cost, with the 1 % tolerance. Walks "
        "that do not settle (uncertainty over half a point) are in the table only. Read: the closer to 0 on the left and the "
        "lower on the right, the nearer the theory; the further right, the dearer."),
    "error_vs_timeconst.png": (
        "Y: {error}, log scale; x: the solref time constant [s], log scale; one line per value of the other varied settings "
        "(legend), a panel per value of one of them when two or more others vary. The dashed line is the 1 % tolerance; the "
        "dotted line of each colour (and a ring on a point) is where the time constant is 2 timesteps: below it MuJoCo's "
        "refsafe clamps the time constant to 2 timesteps, so the line flattens there. Read: points below the dashed line "
        "reproduce the impact map; the slope says how the error scales with the contact's time constant."),
    "error_vs_timestep.png": (
        "Y: {error}, log scale; x: the timestep [s], log scale; one line per value of the other varied settings (legend), a "
        "panel per value of one of them when two or more others vary. The dashed line is the 1 % tolerance; the dotted line "
        "of each colour (and a ring on a point) is where the timestep is half the time constant: above it MuJoCo's refsafe "
        "clamps the time constant to 2 timesteps. Read: points below the dashed line reproduce the impact map; where a line "
        "stops falling as the timestep shrinks, the timestep no longer limits the error."),
    "restitution_vs_dampratio.png": (
        "Y: the footstrike's restitution, the new stance foot's rebound over its approach speed ({which}); x: the solref "
        "damping ratio, log scale; one line per value of the other varied settings (legend). The black dashed line is the "
        "linear soft contact's restitution with a force-free exit (engine/mujoco/contact_theory.py), a function of the damping ratio "
        "alone. Read: 0 is the plastic impact the HZD model assumes; points on the dashed line rebound as the linear "
        "spring-damper does, points above it more."),
    "penetration_vs_stiffness.png": (
        "Y: MuJoCo's median stance-foot penetration at mid-stance [m] (dots), log scale; x: the contact's effective stiffness "
        "1/(timeconst² dampratio²) [1/s²] (or -solref[0] in the direct form), log scale. The black line is MuJoCo's documented "
        "single-contact steady penetration (1 - d) a_u / stiffness at each point. Read: dots on the line sink as MuJoCo's "
        "contact model says they should; a slope of -1 is a penetration inversely proportional to the stiffness."),
    "survival.png": (
        "Steps walked (colour: red 0 to green all {steps}) over the grid of the sweep's first two varied settings (x and y, "
        "their values as ticks), one panel per MuJoCo preset, and one for the analytic model when the sweep ran it from the "
        "same starts. Read: green cells walked every step, red ones fell at once; a blank cell has no result."),
    "slip_vs_friction.png": (
        "Y: {slip} [m], log scale (values floored at 1e-12 m); x: the foot's friction coefficient; one line per value of the "
        "other varied settings (legend). Read: the slip falls to round-off once the friction cone holds the contact force; a "
        "line that stays high slides."),
    "cost_vs_accuracy.png": (
        "Y: {worst}, log scale; x: the cost, physics steps (mj_step calls) per simulated second, log scale (1/timestep for a "
        "fixed step, fewer with a coarse one); one dot per point, labelled by its id (its settings are in the Results table). "
        "Filled green: within the 1 % tolerance (dashed line){walked}; hollow grey: not. The red ring is the cheapest point "
        "within 1 %: {rule}. Read: the best settings are at the bottom left; the points in one vertical column share a "
        "timestep and so cost the same."),
    "eigenvalues.png": (
        "The magnitudes |lambda_1| to |lambda_5| of the Poincaré map's eigenvalues at the pre-impact section, log scale: the "
        "analytic full-order map (black) and the MuJoCo walk of each point (colours, error bars: half the spread, max - min, of MuJoCo's "
        "estimate over its spans of strides, each way, the lower bar cut at 90 % of the value on the log axis; a point without a map says why in the legend). Read: the dominant |lambda_1| below 1 is a stable walk, and "
        "MuJoCo's should match the analytic one; the small ones are near the estimate's noise floor."),
    "ablation_effects.png": (
        "What each ingredient does at every point, by experiment: the effect of each ablation on the converged period gap "
        "(the base walk's gap minus the ablated walk's) [points of %], with 1 sigma error bars, and the rigid limit, one group "
        "per point (x: its settings). Read: a large bar is an ingredient that moves the gap; bars near zero do not matter at "
        "that point."),
}
"""Every figure the sweep report writes: what is plotted, the axes, and how to read it (``caption``
fills the experiment's words in)."""


def caption(name: str, kind: str, *, steps: int = 10) -> str:
    """The caption of a sweep figure ``name`` for an experiment ``kind`` (footstrike or walk for
    the error figures), from FIGURE_CAPTIONS and sweep/budget.py's; a figure without one raises
    KeyError (every figure has one).

    Args:
      name: the figure's file name.
      kind: the experiment.
      steps: the steps each walk was asked for (the survival map's caption).
    """
    walk = kind == "walk"
    text = {**FIGURE_CAPTIONS, **BUDGET_CAPTIONS}[name]
    return text.format(
        error=ERROR_WORDS.get(kind, ERROR_WORDS["footstrike"]), worst=WORST_WORDS.get(kind, WORST_WORDS["footstrike"]),
        which="the median over the walk's footstrikes" if walk else "the nominal footstrike",
        slip="the largest |stance-foot slip| over a step" if walk else "the new stance foot's |slip| during the impact transient",
        walked=" and walked every step" if walk else "", rule=COST_RULE, steps=steps)


PERCENT_COLUMNS = {"velocity_error", "velocity_error_two_contact", "random_velocity_error_max", "median_velocity_error",
                   "worst_velocity_error", "speed_error", "period_gap_measured", "period_gap_predicted", "gap_impact_transient",
                   "gap_stance_contact", "pinned_stance_gap", "contact_stance_gap", "base_gap", "rigid_limit", "interaction",
                   *(f"{n}_effect" for n in ("control_every_step", "small_foot", "rigid_impact", "fine_timestep", "law_through_footstrike"))}
"""Columns that hold a fraction: the table shows them in % (results.csv keeps the fraction)."""


def _steps(v) -> str:
    """A count per second to the unit (40,000): the steps of two timesteps are never rounded together."""
    return f"{v:,.0f}" if _positive(v) else _fmt(v)


def _cell(column: str, v) -> str:
    if column == STEPS_COLUMN:
        return _steps(v)
    return f"{100 * v:.3g} %" if column in PERCENT_COLUMNS and isinstance(v, float) and not math.isnan(v) else _fmt(v)


STEPS_COLUMN = "physics_steps_per_sim_s"
"""The table's cost column (``steps_per_sim_s``, computed by the report; not in results.csv)."""
TABLE_COLUMNS = {
    "footstrike": [("velocity_error", "velocity error"), ("velocity_error_two_contact", "vs two-contact LCP"), ("restitution", "restitution"),
                   ("peak_penetration_m", "peak penetration [m]"), ("impact_duration_s", "impact duration [s]"),
                   ("random_velocity_error_max", "worst random state"), (STEPS_COLUMN, "cost [steps/s]"), ("cost_s_per_sim_s", "wall [s/s]")],
    "walk": [("walked", "walked"), ("steps_completed", "steps"), ("median_velocity_error", "median error"), ("worst_velocity_error", "worst error"),
             ("median_restitution", "restitution"), ("steady_penetration_m", "mid-stance penetration [m]"), ("speed_error", "speed error"),
             ("analytic_steps_completed", "analytic steps"), (STEPS_COLUMN, "cost [steps/s]"), ("cost_s_per_sim_s", "wall [s/s]")],
    "ablation": [("base_gap", "base gap"), *((f"{n}_effect", n) for n in ("control_every_step", "small_foot", "rigid_impact", "fine_timestep",
                                                                        "law_through_footstrike")),
                 ("rigid_limit", "rigid limit"), ("interaction", "interaction"), ("all_converged", "converged")],
    "poincare": [("eig1_abs", "|lambda1| MuJoCo"), ("eig1_spread", "spread"), ("dominant_eigenvalue_settling_walk", "|lambda1| settling walk"),
                 ("analytic_eig1_abs", "|lambda1| analytic"), ("eig2_abs", "|lambda2| MuJoCo"), ("analytic_eig2_abs", "|lambda2| analytic"),
                 ("fixed_point_residual", "fixed-point residual"), ("fixed_point_offset_from_analytic", "offset from analytic z*")],
}


BUDGET_TABLE = [("period_gap_measured", "period gap (converged)"), ("period_gap_predicted", "predicted"),
                ("gap_impact_transient", "impact transient"), ("gap_stance_contact", "stance contact"),
                ("theta_offset_rad", "head start [rad]")]
LADDER_TABLE = [("pinned_stance_gap", "pinned stance gap"), ("contact_stance_gap", "contact stance gap"),
                ("footstrike_zeta_gain", "footstrike E gain")]


def build(folder: Path) -> Doc:
    """The sweep's report from its folder: verdicts, what was run, the figures (drawn into the
    folder), and the results table."""
    meta, rows = load(folder)
    kind = kind_of(meta)
    ladder = kind == "ladder"
    kind = "walk" if ladder else kind  # a ladder's rows are walks with their rungs beside them
    sweep = meta["sweep"]
    axes = _varied(rows)
    doc = Doc(f"hzd_mj sweep: {sweep.get('name', folder.name)}")
    doc.h(1, f"hzd_mj sweep: {sweep.get('name', folder.name)}")
    engines = sorted({r.mujoco_version or "unknown" for r in rows})
    others = sorted({str(r.engine_version) for r in rows if r.engine_version})  # points walked on Drake or DART
    doc.p(f"MuJoCo {', '.join(engines) or 'n/a'}" + (f" (and the points' other engines: {', '.join(others)})" if others else "")
          + f" · {len(rows)} points · sweep folder: {folder.name}")
    doc.p(sweep.get("description", ""))
    total = meta.get("points", len(rows))
    verdicts = []
    verdicts.append(Verdict("ok" if len(rows) == total else "warn", "points", f"{len(rows)} of {total} points finished"))
    failed = [r for r in rows if r.status != "ok"]
    if failed:
        verdicts.append(Verdict("warn", "failures", f"{len(failed)} points failed: " + "; ".join(
            f"point {r.point}: {r.failure}" for r in failed[:5])))
    from ...study.plan import SETTING_AXES

    settings_vary = any(a in SETTING_AXES for a in axes)
    if kind in ("footstrike", "walk") and settings_vary:
        best = best_within(rows, kind)
        if best is not None:
            verdicts.append(Verdict("ok", "cheapest setting within 1 %", f"{_label(best.values, list(best.values))}: error "
                                    f"{_cell('velocity_error', _worst(best, kind))} (worst), cost {_steps(steps_per_sim_s(best))} physics "
                                    f"steps per simulated second (wall {_fmt(best.cost_s_per_sim_s)} s per simulated s); {COST_RULE}"))
        else:
            verdicts.append(Verdict("bad", "within 1 %", "no point reproduces the impact map within 1 %"))
    if kind == "walk":
        groups: dict[str | None, list[SweepRow]] = {None: rows} if "preset" not in axes else {p: [r for r in rows if r.preset == p] for p in dict.fromkeys(r.preset for r in rows)}
        for preset, rs in groups.items():
            walked = sum(1 for r in rs if r.walked)
            label = ("walks" if others else "MuJoCo walks") + ("" if preset is None else f" ({preset})")
            verdicts.append(Verdict("ok" if walked == len(rs) else "warn", label, f"{walked} of {len(rs)} points walked all steps"))
        if any(r.analytic_walked is not None for r in rows):
            rs = groups[next(iter(groups))]  # the analytic model does not depend on MuJoCo's settings
            aw = sum(1 for r in rs if r.analytic_walked)
            verdicts.append(Verdict("na", "analytic walks", f"{aw} of {len(rs)} starts walked all steps in the analytic model"))
    doc.verdicts(verdicts)  # the list is drawn when the document is rendered: verdicts added below appear too
    doc.h(2, "What was run")
    ex = sweep["experiment"]
    doc.kv([("sweep file", str(meta.get("sweep_file"))), ("gait file", str(meta.get("gait_path"))),
            *([("robot", f"{meta['robot']} (a described robot: the walk experiment, by engine.walk.robot_walker)")]
              if isinstance(meta.get("robot"), str) else []),
            ("experiment", json.dumps(ex)), ("varied", ", ".join(axes) or "nothing"), ("base settings", json.dumps(sweep.get("base", "the gait file's")))],
           note="Rerun: python -m hzd_mj.sweep " + str(meta.get("sweep_file")))
    figs: list[tuple[Path | None, str]] = []
    if kind == "walk" and "engine" in axes:  # the contact families side by side: their own figure and tables first
        from . import engines as families

        fam = families.summarize(families.walk_rows(rows))
        figs.append((families.figure(fam, folder / "engines.png"), "Three contact families: accuracy against cost"))
        for headers, body in families.table_rows(fam):
            doc.table(headers, body)
    if kind in ("footstrike", "walk"):
        # MuJoCo's contact parameters (solref, its stiffness formula) are a MuJoCo point's only: a point walked on
        # Drake or DART keeps its bookkeeping's solref, which its contact never used
        mujoco_rows = [r for r in rows if (r.engine or "mujoco") == "mujoco"]
        for axis in ("timeconst", "timestep"):
            if axis in axes and (axis == "timestep" and "engine" not in axes or axis == "timeconst" and mujoco_rows):
                figs.append((fig_error_vs(rows if axis == "timestep" else mujoco_rows, axes, kind, axis, folder / f"error_vs_{axis}.png"),
                             f"Velocity error vs {axis}"))
        if "dampratio" in axes and mujoco_rows:
            figs.append((fig_restitution(mujoco_rows, axes, kind, folder / "restitution_vs_dampratio.png"), "Restitution vs damping ratio"))
        if kind == "walk" and mujoco_rows:
            figs.append((fig_penetration(mujoco_rows, folder / "penetration_vs_stiffness.png"), "Penetration vs stiffness"))
            figs.append((fig_survival(rows, axes, int(ex.get("steps", 10)), folder / "survival.png"), "Survival map"))
        if "friction" in axes:
            figs.append((fig_slip(rows, axes, kind, folder / "slip_vs_friction.png"), "Slip vs friction"))
        if settings_vary:  # the settings (not just the start) vary
            figs.append((fig_cost(rows, kind, folder / "cost_vs_accuracy.png"), "Cost vs accuracy"))
    elif kind == "ablation":
        from ..figures.ablation import sweep_effects

        figs.append((sweep_effects(rows, [_label(r.values, axes) if axes else "base" for r in rows], folder / "ablation_effects.png"),
                     "Ablation effects at every point"))
        unconverged = [r for r in rows if r.status == "ok" and not r.all_converged]
        verdicts.append(Verdict("ok" if not unconverged else "warn", "ablation walks converged",
                                f"{len(rows) - len(unconverged)} of {len(rows)} points: every walk of their ladder converged"))
    else:
        figs.append((fig_eigenvalues(rows, folder / "eigenvalues.png"), "Poincaré eigenvalues"))
    if kind == "walk" and has_budget(rows):
        b_figs, b_verdicts = budget_figures(rows, folder, lambda r: _label(r.values, axes) if axes else "base")
        figs[:0] = b_figs
        verdicts.extend(b_verdicts)
    doc.h(2, "Figures")
    for path, title in figs:
        if path is not None:
            doc.figure(path, path.name, caption(path.name, kind, steps=int(ex.get("steps", 10))), title)
    doc.h(2, "Results")
    cols = TABLE_COLUMNS[kind] + (BUDGET_TABLE if has_budget(rows) else []) + (LADDER_TABLE if ladder else [])
    table = []
    for r in rows:
        cells = [_cell(c, steps_per_sim_s(r) if c == STEPS_COLUMN else _column(r, c)) for c, _ in cols]
        table.append([str(r.point), _label(r.values, axes) if axes else "base"] + cells + [_fmt(r.failure or "")])
    cost_note = (" Cost [steps/s]: physics steps per simulated second; wall [s/s]: wall seconds of bare mj_step per simulated "
                 "second on one thread (the load of the machine moves it)." if any(c == STEPS_COLUMN for c, _ in cols) else "")
    doc.table(["point", "settings"] + [h for _, h in cols] + ["failure"], table,
              note="Errors, gaps and speed errors in %; every column of every point is in results.csv, fractions there as fractions "
                   "(the cost in steps/s is computed from its physics_steps and simulated_s)." + cost_note)
    doc.link("results.csv", "results.csv")
    return doc


def write_sweep_report(folder: Path | str) -> Path:
    """Draw a sweep folder's figures and write its report.html and report.md; return report.html's path."""
    folder = Path(folder)
    doc = build(folder)
    write_text_atomic(folder / "report.html", render_html(doc))
    write_text_atomic(folder / "report.md", render_md(doc))
    return folder / "report.html"
