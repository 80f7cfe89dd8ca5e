"""Put several run folders side by side in one report.

usage: python -m hzd_mj.compare RUN_DIR RUN_DIR [RUN_DIR ...] [--out DIR] [--force]

Each RUN_DIR is a folder written by python -m hzd_mj.run (it must hold metrics.json). The
output folder (default runs/compare_<name1>_<name2>...) gets compare.html (one
self-contained file, figures embedded), compare.md, and the figures:
velocity_errors.png (the post-impact velocity error of every MuJoCo footstrike of every run,
log scale) and penetration_sinking.png (MuJoCo penetration and analytic sinking per run).
The table has one column per run: preset, guard, walks or falls, steps, zero-dynamics
stability, period and speed (analytic, and MuJoCo's median over all its steps, transient
included), the headline: MuJoCo's converged period gap against the HZD orbit with its
uncertainty, its speed gap and how the walk converged, and the gait budget of that gap, one row
per contribution (n/a with the reason where the budget could not be formed), then velocity
errors, energy loss, restitution, penetration, hip drift and sinking per step.

When every RUN_DIR is a described robot's run (a gait file naming "robot", docs/robots.md),
the table is theirs (robot_compare: the engine, the footstrikes, the converged gap, the torques,
the checks) and the figure robot_compare.png; a mix of the two kinds is refused.

The folder is written under a temporary name and renamed at the end. An existing output
folder is refused unless --force.

Exit codes: 0 written, and every run compared passed all its checks and has no FAIL verdict; 1
written, but at least one run has a failed check in its metrics.json or a FAIL verdict in the
comparison's Verdicts (the same meaning as run's exit 1; stderr names the runs, the Verdicts and
the table's "checks" row say which checks); 2 bad input (fewer than two runs, a folder without
metrics.json, an existing output folder without --force, or one hzd_mj did not write), with a
one-line message and nothing written; 4 internal error; 5 output not writable; 130/143/129 interrupted (the
README's table). Never 3: a comparison reads folders and does not load MuJoCo.
"""

from __future__ import annotations

import os
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path

from ...errors import SpecError
from ...records.base import ABSENT, given
from ...records.metrics import Environment, Skipped, WalkSection
from ...tolerances import IMPACT_TOLERANCE
from .. import cli
from . import document as dm, verdicts as vd
from .reader import RunFolder, engine_label, engine_of, load_run, walk_section_raw
from ..outdir import OutputFolder, interrupted_line, writing

__all__ = [
    "ENVIRONMENT_KEYS", "FIGURES", "GroupChanges", "MAX_NAME", "MetricChanges", "NOT_COMPARED", "RUNS_DIR", "TIMING_WORDS", "TRANSIENT",
    "budget_rows", "build", "converged_gap_text", "default_out", "environment_changes", "failing", "flatten", "input_changes", "main",
    "metric_changes", "metric_groups", "section_what_moved",
]

RUNS_DIR = Path("runs")
MAX_NAME = 80
"""Longest default output folder name (characters after 'compare_')."""

FIGURES = {
    "velocity_errors.png": (
        "Post-impact velocity error of every MuJoCo footstrike",
        "Post-impact velocity error of every MuJoCo footstrike [%] (kinetic-energy metric, against the "
        "plastic impact map), one line per run, log scale; the dotted line is the impact tolerance.",
    ),
    "penetration_sinking.png": (
        "Penetration and sinking per run",
        "Per run [mm, log scale]: MuJoCo's deepest penetration of any foot, MuJoCo's median mid-stance "
        "stance penetration (s from 1/4 to 3/4), and the analytic stance-foot drop per step (the seed's sinking). A value "
        "that cannot be drawn on the log axis is named at the bottom: not measured (no MuJoCo walk, no footstrike) or zero.",
    ),
}


def default_out(names: list[str]) -> Path:
    """runs/compare_<name1>_<name2>...: each name (the runs' folder names) cut to 24 characters;
    names that would make it longer than MAX_NAME characters are replaced by _and_<k>_more."""
    clean = [re.sub(r"[^A-Za-z0-9_-]+", "_", n)[:24].strip("_") or "run" for n in names]
    parts: list[str] = []
    for k, n in enumerate(clean):
        after = len(clean) - k - 1
        suffix = f"_and_{after}_more" if after else ""
        if parts and len("_".join(parts + [n])) + len(suffix) > MAX_NAME:
            return RUNS_DIR / ("compare_" + "_".join(parts) + f"_and_{len(clean) - k}_more")
        parts.append(n)
    return RUNS_DIR / ("compare_" + "_".join(parts))


def _labels(runs: list[RunFolder]) -> list[str]:
    names = [r.name for r in runs]
    return [f"{n} ({r.path.name})" if names.count(n) > 1 else n for n, r in zip(names, runs)]


ENVIRONMENT_KEYS = ("mujoco", "numpy", "scipy", "python", "platform", "cpu", "cpu_id", "cpu_flags", "blas", "hzd_mj")
"""Versions a comparison shows as fields of their own (``records.metrics.Environment``'s fields)."""
NOT_COMPARED = ("environment", "name")
"""metrics.json keys left out of the moved-metrics count: the versions are shown as fields of
their own, and a run's name is not a result."""
TIMING_WORDS = ("wall",)
"""A metric whose key holds one of these words is a timing: it moves between any two runs."""
_WALK_GROUPS = ("summary", "impacts", "stances", "grazes")
"""The walk section's fields whose numbers are reported apart (``WalkSection``'s)."""
assert set(_WALK_GROUPS) <= set(WalkSection.keys()) and set(ENVIRONMENT_KEYS) <= set(Environment.keys())


def metric_groups(walk: str = "mujoco") -> tuple[str, ...]:
    """Groups of metrics.json numbers reported apart, as path prefixes, most specific first:
    the analytic sections, then the physical walk's (under ``walk``, its engine's name: a
    section of its own, its summary, footstrikes, stances and grazes) and the video."""
    return ("gait", "optimization", "zero_dynamics", "analytic", *(f"{walk}.{g}" for g in _WALK_GROUPS), walk, "video")


@dataclass
class GroupChanges:
    """How many numbers of one group (``metric_groups``) two runs share, and how many moved."""

    compared: int = 0
    identical: int = 0
    moved: int = 0
    largest: tuple | None = None
    """(relative change or None, key, the reference's value, the other's) of the largest move."""


@dataclass
class MetricChanges:
    """Which numbers of two metrics.json moved (``metric_changes``)."""

    groups: dict[str, GroupChanges] = field(default_factory=dict)
    only_in_one: list[str] = field(default_factory=list)
    """Keys one run has and the other does not."""
    compared: int = 0
    identical: int = 0
    timings: int = 0
    """Timings (``TIMING_WORDS``), counted apart."""


def flatten(obj, prefix: str = "") -> dict[str, object]:
    """Leaves of a JSON value by path: ``{"a": {"b": [1, 2]}}`` -> ``{"a.b[0]": 1, "a.b[1]": 2}``.

    Args:
      obj: the JSON value (dicts, lists and leaves).
      prefix: the path of ``obj`` itself ("" at the top).
    """
    if isinstance(obj, dict):
        out = {}
        for k, v in obj.items():
            out.update(flatten(v, f"{prefix}.{k}" if prefix else str(k)))
        return out
    if isinstance(obj, list):
        out = {}
        for i, v in enumerate(obj):
            out.update(flatten(v, f"{prefix}[{i}]"))
        return out
    return {prefix: obj}


def _relative(a, b) -> float | None:
    if isinstance(a, bool) or isinstance(b, bool) or not isinstance(a, (int, float)) or not isinstance(b, (int, float)):
        return None
    scale = max(abs(a), abs(b))
    return abs(a - b) / scale if scale > 0 else 0.0


def _group(key: str, groups: tuple[str, ...]) -> str:
    for g in sorted(groups, key=len, reverse=True):
        if key == g or key.startswith(g + ".") or key.startswith(g + "["):
            return g
    return "inputs and checks"


def metric_changes(ref: dict, other: dict, groups: tuple[str, ...] = metric_groups()) -> MetricChanges:
    """Which numbers of two metrics.json moved, group by group. Identical means equal to the
    last bit (JSON round-trips floats exactly); timings (``TIMING_WORDS``) are counted apart.

    Args:
      ref: the reference run's metrics.json (its record's ``as_dict()``).
      other: the other run's.
      groups: the groups (``metric_groups`` of the walk's engine).
    """
    fa = {k: v for k, v in flatten(ref).items() if k.split(".")[0].split("[")[0] not in NOT_COMPARED}
    fb = {k: v for k, v in flatten(other).items() if k.split(".")[0].split("[")[0] not in NOT_COMPARED}
    found: dict[str, GroupChanges] = {}
    timings = 0
    for key in [k for k in fa if k in fb]:
        if any(w in key for w in TIMING_WORDS):
            timings += 1
            continue
        g = found.setdefault(_group(key, groups), GroupChanges())
        g.compared += 1
        a, b = fa[key], fb[key]
        if a == b or (a != a and b != b):  # NaN written as null: equal as None
            g.identical += 1
            continue
        g.moved += 1
        rel = _relative(a, b)
        if g.largest is None or (rel if rel is not None else float("inf")) > (g.largest[0] if g.largest[0] is not None else float("inf")):
            g.largest = (rel, key, a, b)
    return MetricChanges(
        groups=dict(sorted(found.items(), key=lambda kv: groups.index(kv[0]) if kv[0] in groups else -1)),
        only_in_one=sorted(set(fa) ^ set(fb)),
        compared=sum(g.compared for g in found.values()),
        identical=sum(g.identical for g in found.values()),
        timings=timings,
    )


def input_changes(ref: RunFolder, other: RunFolder) -> list[str]:
    """The fields of the explicit gait file (gait_resolved.json) that differ, name and
    description aside; the gait file as given when a run has no resolved file.

    Args:
      ref: the reference run.
      other: the run compared with it.
    Returns:
      The differing fields' paths (``flatten``'s), sorted.
    """
    a = ref.resolved or ref.gait_file
    b = other.resolved or other.gait_file
    fa = {k: v for k, v in flatten(a).items() if k not in ("name", "description")}
    fb = {k: v for k, v in flatten(b).items() if k not in ("name", "description")}
    return sorted(k for k in set(fa) | set(fb) if fa.get(k, "(absent)") != fb.get(k, "(absent)"))


def environment_changes(ref: RunFolder, other: RunFolder) -> list[tuple[str, str, str]]:
    """(key, ref's, other's) for each ENVIRONMENT_KEYS version that differs between two runs.

    Args:
      ref: the reference run.
      other: the run compared with it.
    """
    ea, eb = ref.record.environment, other.record.environment
    return [(k, str(given(getattr(ea, k), "n/a")), str(given(getattr(eb, k), "n/a"))) for k in ENVIRONMENT_KEYS
            if given(getattr(ea, k)) != given(getattr(eb, k))]


def _change_text(largest) -> str:
    if largest is None:
        return "none"
    rel, key, a, b = largest
    size = "not a number" if rel is None else f"{rel:.2g} relative"
    return f"{key}: {dm.num(a, sig=6) if rel is not None else a} → {dm.num(b, sig=6) if rel is not None else b} ({size})"


def section_what_moved(doc: dm.Doc, runs: list[RunFolder], labels: list[str]) -> None:
    """Against the first run: which inputs and versions differ, and which results moved.

    Args:
      doc: the comparison, appended to.
      runs: the runs, the reference first.
      labels: their labels, in the same order.
    """
    doc.h(2, "What differs, and what moved", "moved")
    ref, ref_label = runs[0], labels[0]
    for run, label in zip(runs[1:], labels[1:]):
        inputs = input_changes(ref, run)
        env = environment_changes(ref, run)
        walks = dict.fromkeys(("mujoco", engine_of(ref.record), engine_of(run.record)))  # mujoco: its null section too
        groups = tuple(dict.fromkeys(g for w in walks for g in metric_groups(w)))
        ch = metric_changes(ref.record.as_dict(), run.record.as_dict(), groups)
        moved = ch.compared - ch.identical
        env_text = "; ".join(f"{k} {a} → {b}" for k, a, b in env) or "none"
        input_text = "identical" if not inputs else f"{len(inputs)} fields differ: " + ", ".join(inputs[:12]) + (" ..." if len(inputs) > 12 else "")
        verdict = (f"no metric moved: all {ch.compared} numbers are identical to the last bit"
                   if moved == 0 else f"{moved} of {ch.compared} numbers moved")
        doc.p(f"{label} against {ref_label}. Inputs (gait_resolved.json): {input_text}. Versions: {env_text}. "
              f"Metrics (metrics.json, timings aside): {verdict}.")
        rows = [[g, str(v.compared), str(v.identical), str(v.moved), _change_text(v.largest)]
                for g, v in ch.groups.items()]
        doc.table(["metrics", "numbers", "identical", "moved", "largest change"], rows,
                  note=f"{ch.timings} timings not compared; {len(ch.only_in_one)} numbers in one run only.")


def _walk_label(runs: list[RunFolder]) -> str:
    """The physical walks' engine as rows and figures name it: its label when every run walked
    on the same engine ("MuJoCo", "DART"), else "engine"."""
    labels = {engine_label(r.record) for r in runs}
    return labels.pop() if len(labels) == 1 else "engine"


def _walk(v: dm.Verdict) -> str:
    return v.text if v.status != "ok" else v.text.split(" (")[0]


TRANSIENT = "(median of all steps, transient included)"
"""The label of MuJoCo's summary period and speed: the median over every step of the walk,
the transient from the analytic fixed point included, not the converged limit cycle."""


def _points(v) -> str:
    """A fraction in signed percentage points, as the run's summary prints them."""
    x = dm.real(v)
    return "n/a" if x is None else f"{100 * x:+.2f}"


def converged_gap_text(run: RunFolder) -> str:
    """MuJoCo's converged period gap against the HZD orbit with its uncertainty, "-4.61 ± 0.01 %",
    or "n/a: <why>" (the verdicts' text of a walk with no budget, or none formed)."""
    b = vd.budget_of(run.record)
    if b is None:
        return "n/a: " + vd.gait_level_verdict(run.record).text
    if not vd.budget_available(b):
        return "n/a: " + vd.budget_unavailable_text(b)
    unc = dm.real(b.period_gap_measured_uncertainty)
    return _points(b.period_gap_measured) + (f" ± {100 * unc:.2f}" if unc is not None else " (uncertainty n/a)") + " %"


def budget_rows(runs: list[RunFolder]) -> list[list[str]]:
    """The headline rows of the comparison, from each run's ``mujoco.gait_budget`` (the same
    fields and words as the run's summary and report, the verdicts' budget functions): MuJoCo's
    converged period gap against the HZD orbit with its uncertainty, the converged period and
    speed gap, how the walk converged, and one row per budget contribution (BUDGET_SHORT). A run
    without a budget gets "n/a: <why>" in the first row and "n/a" below it."""
    def available(fn):
        def cell(r) -> str:
            b = vd.budget_of(r.record)
            return fn(b) if vd.budget_available(b) else "n/a"
        return cell

    def period(b) -> str:
        unc = dm.real(b.converged_period_uncertainty_s)
        return dm.num(b.converged_period_s, "s", 6) + (f" ± {dm.msec(unc, 2)}" if unc is not None else "")

    def convergence(b) -> str:
        return vd.convergence_text(b) if b.converged is not ABSENT else f"converged after {dm.num(given(b.steps_to_converge))} footstrikes"

    rows = [["limit cycle: period gap vs HZD orbit (converged)"] + [converged_gap_text(r) for r in runs],
            ["limit cycle: period (converged)"] + [available(period)(r) for r in runs],
            ["limit cycle: speed gap (converged)"] + [available(lambda b: _points(b.speed_gap_measured) + " %")(r) for r in runs],
            ["limit cycle: convergence"] + [available(convergence)(r) for r in runs]]
    for key, name in vd.BUDGET_SHORT.items():
        rows.append([f"gait budget: {name} [points]"] + [available(lambda b, k=key: _points(getattr(b.contributions, k)))(r)
                                                         for r in runs])
    return rows


def _table(runs: list[RunFolder], labels: list[str]) -> tuple[list[str], list[list[str]]]:
    def s(run):
        """The walk's summary (``WalkSummary``); None without a walk."""
        return run.walk.summary if run.walk is not None else None

    def sv(run, name):
        return getattr(s(run), name) if run.walk is not None else None

    def row(label, fn):
        return [label] + [fn(r) for r in runs]

    def zd_text(r):
        zd = r.record.zero_dynamics
        if not zd.fixed_point_exists:
            return "no fixed point"
        return f"{'stable' if zd.stable else 'unstable'}, delta_zero² = {dm.num(zd.poincare_eigenvalue)}"

    def preset(r):
        mj = walk_section_raw(r.record)
        if mj is None:
            return "not run"
        if isinstance(mj, Skipped):
            return "skipped"
        if engine_of(r.record) != "mujoco":
            return str(given(r.record.engine).version or engine_of(r.record))
        return str(given(mj.preset, "n/a"))

    def failed(r):
        bad = [c.name for c in r.record.checks if not c.passed]
        return "all passed" if not bad else f"{len(bad)} failed: " + "; ".join(bad)

    def env(key):
        return lambda r: str(v if (v := given(getattr(r.record.environment, key))) is not None else "n/a")

    walk = _walk_label(runs)

    rows = [
        row("run folder", lambda r: str(r.path)),
        row("MuJoCo version", env("mujoco")),
        row("hzd_mj / numpy / scipy", lambda r: " / ".join(env(k)(r) for k in ("hzd_mj", "numpy", "scipy"))),
        row("gait form", lambda r: r.record.gait_form),
        row("physical walk: engine", lambda r: engine_label(r.record)),
        row("MuJoCo preset (another engine: its version)", preset),
        row("guard", lambda r: r.record.analytic.guard),
        row("analytic walk", lambda r: _walk(vd.analytic_walk_verdict(r.record))),
        row("physical walk", lambda r: _walk(vd.mujoco_walk_verdict(r.record))),
        row("analytic steps", lambda r: f"{dm.num(r.record.analytic.steps_completed)} of {dm.num(r.steps_requested)}"),
        row(f"{walk} footstrikes", lambda r: f"{dm.num(r.walk.steps_completed)} of {dm.num(r.walk.steps_requested)}" if r.walk else "n/a"),
        row("zero dynamics", zd_text),
        row("full-order Poincaré, largest |eigenvalue|", lambda r: dm.num(vd.largest_eigenvalue(r.record))),
        row("physical gait", lambda r: dm.num(given(r.record.zero_dynamics.physical))),
        row(f"period, analytic / {walk} {TRANSIENT}", lambda r: f"{dm.num(r.record.zero_dynamics.period_s, 's')} / {dm.num(sv(r, 'period_s'), 's')}"),
        row(f"speed, analytic / {walk} {TRANSIENT}", lambda r: f"{dm.num(r.record.zero_dynamics.speed_mps, 'm/s')} / {dm.num(sv(r, 'speed_mps'), 'm/s')}"),
        *budget_rows(runs),
        row("velocity error, median / worst", lambda r: f"{dm.pct(sv(r, 'median_velocity_error'))} / {dm.pct(sv(r, 'worst_velocity_error'))}"),
        row("impacts within tolerance", lambda r: f"{dm.num(r.walk.impacts_within_tolerance)} ({dm.pct(r.walk.impact_tolerance)})" if r.walk else "n/a"),
        row(f"energy loss {walk} / ideal", lambda r: dm.num(sv(r, "energy_loss_ratio"))),
        row("restitution, median", lambda r: dm.num(sv(r, "median_restitution"), sig=3)),
        row("impact duration, median", lambda r: dm.msec(sv(r, "median_impact_duration_s"))),
        row("max penetration", lambda r: dm.mm(sv(r, "max_penetration_m"))),
        row("mid-stance penetration", lambda r: dm.mm(sv(r, "steady_penetration_m"))),
        row("hip drift per step", lambda r: dm.mm(sv(r, "hip_drift_per_step_m"))),
        row("sinking per step (analytic, mean)", lambda r: dm.mm(dm.mean(r.record.analytic.stance_foot_drop_per_step_m), 4)),
        row("checks", failed),
    ]
    return ["quantity"] + labels, rows


def _velocity_figure(runs: list[RunFolder], labels: list[str], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    walk = _walk_label(runs)
    fig, ax = plt.subplots(figsize=(10, 4.5))
    tols, plotted = set(), False
    markers = "osd^v<>PX*"
    for k, (run, label) in enumerate(zip(runs, labels)):
        impacts = run.walk.impacts if run.walk is not None else ()
        raw = [(i.index, i.velocity_error) for i in impacts]
        pts = [(x, 100 * y) for xi, yi in raw if (x := dm.real(xi)) is not None and (y := dm.real(yi)) is not None and y > 0]
        if run.walk is not None and dm.real(run.walk.impact_tolerance):
            tols.add(run.walk.impact_tolerance)
        if pts:
            ax.plot([p[0] for p in pts], [p[1] for p in pts], marker=markers[k % len(markers)], ls="-", lw=1, ms=5, label=label)
            plotted = True
        else:
            ax.plot([], [], ls="none", marker="x", color="0.5", label=f"{label} (no footstrike)")
    for tol in sorted(tols or {IMPACT_TOLERANCE}):
        ax.axhline(100 * tol, color="r", ls=":", lw=1, label=f"tolerance {100 * tol:g} %")
    ax.set_yscale("log")
    if not plotted:
        ax.set_ylim(0.1, 100)
        ax.text(0.5, 0.5, f"no {walk} footstrike in any run", ha="center", va="center", transform=ax.transAxes)
    ax.xaxis.set_major_locator(matplotlib.ticker.MaxNLocator(integer=True))
    ax.set_xlabel("footstrike")
    ax.set_ylabel("post-impact velocity error [%]")
    ax.set_title(f"{walk} vs ideal impact map, every footstrike")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _sinking_figure(runs: list[RunFolder], labels: list[str], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    walk = _walk_label(runs)
    series = [
        (f"{walk} max penetration", lambda r: r.walk.summary.max_penetration_m if r.walk is not None else None),
        (f"{walk} mid-stance penetration (median)", lambda r: r.walk.summary.steady_penetration_m if r.walk is not None else None),
        ("analytic sinking per step", lambda r: dm.mean(r.record.analytic.stance_foot_drop_per_step_m)),
    ]
    fig, ax = plt.subplots(figsize=(max(6.0, 1.9 * len(runs) + 3), 4.5))
    x = np.arange(len(runs))
    width = 0.8 / len(series)
    values_all = []
    for j, (name, fn) in enumerate(series):
        vals = [dm.real(fn(r)) for r in runs]
        mmv = [v * 1e3 if v is not None and v > dm.TINY_M else np.nan for v in vals]
        values_all += [v for v in mmv if np.isfinite(v)]
        pos = x + (j - (len(series) - 1) / 2) * width
        ax.bar(pos, mmv, width, label=name)
        for p, v, raw in zip(pos, mmv, vals):
            if np.isfinite(v):
                ax.annotate(f"{v:.3g}", (p, v), xytext=(0, 2), textcoords="offset points",
                            ha="center", va="bottom", fontsize=7, rotation=90)
            else:  # nothing to draw on a log axis: say which nothing it is, inside the axes
                ax.annotate("not measured" if raw is None else "zero", (p, 0.0), xycoords=("data", "axes fraction"),
                            xytext=(0, 3), textcoords="offset points", ha="center", va="bottom", fontsize=7,
                            rotation=90, color="0.35", style="italic")
    ax.set_yscale("log")
    lo = min(values_all) if values_all else 1e-3
    hi = max(values_all) if values_all else 1.0
    ax.set_ylim(lo / 10, hi * 30)
    ax.set_xlim(-0.6, len(runs) - 0.4)
    ax.set_xticks(x)
    ax.set_xticklabels(labels, rotation=15 if len(runs) > 3 else 0, ha="right" if len(runs) > 3 else "center", fontsize=8)
    ax.set_ylabel("depth [mm]")
    ax.set_title(f"Penetration ({walk}) and sinking per step (analytic)")
    ax.grid(alpha=0.3, which="both", axis="y")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _physics(run: RunFolder) -> str:
    """What walked a run, with its version: "MuJoCo 4.2.0", or "drake 1.51.1 (MuJoCo 4.2.0 keeps
    the books)" for another engine."""
    mj = f"MuJoCo {run.record.environment.mujoco or 'n/a'}"
    eng = given(run.record.engine)
    if eng is None:
        return mj
    return f"{eng.version or eng.name} ({mj} keeps the books)"


def build(runs: list[RunFolder], out_dir: Path, fig_dir: Path) -> dm.Doc:
    """The comparison document; figures are read from ``fig_dir``, links are relative to ``out_dir``.

    Args:
      runs: the runs compared, the reference first.
      out_dir: the comparison folder's final path.
      fig_dir: where its figures are now (the temporary folder while it is written).
    """
    labels = _labels(runs)
    doc = dm.Doc(title="hzd_mj comparison: " + ", ".join(labels))
    doc.h(1, "hzd_mj comparison: " + ", ".join(labels))
    engines = ", ".join(dict.fromkeys(_physics(r) for r in runs))
    walk = _walk_label(runs)
    doc.p(f"{len(runs)} runs side by side · walked on {engines}. Velocity errors are post-impact errors in the kinetic-energy "
          "metric; lengths in mm.")
    doc.h(2, "Verdicts", "verdicts")
    items = []
    for label, run in zip(labels, runs):
        vs = vd.verdicts(run.record)
        worst = "bad" if any(v.status == "bad" for v in vs) else "warn" if any(v.status == "warn" for v in vs) else "ok"
        bad = [v.label for v in vs if v.status == "bad"]
        engine = engine_label(run.record)
        text = "; ".join([_walk(vd.analytic_walk_verdict(run.record)).replace("walks", "analytic walks").replace("falls", "analytic falls", 1),
                          _walk(vd.mujoco_walk_verdict(run.record)).replace("walks", f"{engine} walks", 1).replace("falls", f"{engine} falls", 1)])
        text += f"; {engine}'s converged period gap vs the HZD orbit: " + converged_gap_text(run)
        if bad:
            text += "; failing: " + ", ".join(dict.fromkeys(bad))
        items.append(dm.Verdict(worst, label, text))
    doc.verdicts(items)
    section_what_moved(doc, runs, labels)
    doc.h(2, "Side by side", "table")
    headers, rows = _table(runs, labels)
    doc.table(headers, rows)
    doc.h(2, "Figures", "figures")
    for name, (title, caption) in FIGURES.items():
        doc.figure(fig_dir / name, name, caption.replace("MuJoCo", walk), title.replace("MuJoCo", walk))
    doc.h(2, "Run reports", "runs")
    for label, run in zip(labels, runs):
        target = run.path / ("report.html" if (run.path / "report.html").exists() else "metrics.json")
        rel = Path(os.path.relpath(target.resolve(), out_dir.resolve())).as_posix()
        doc.link(rel, f"{label}: {rel}")
    return doc


def failing(run: RunFolder) -> bool:
    """Whether a compared run makes the comparison exit 1: a failed check in its metrics.json, or a
    FAIL verdict as the comparison's Verdicts draw it (the run's own exit 1, for a folder of
    this hzd_mj; also for an older folder whose checks do not yet back every verdict)."""
    return any(not c.passed for c in run.record.checks) or any(v.status == "bad" for v in vd.verdicts(run.record))


def main(argv: list[str] | None = None) -> int:
    """``python -m hzd_mj.compare``: ``argv`` (None: sys.argv[1:]) to the exit code (the module's
    docstring lists them)."""
    parser = cli.OneLineParser(prog="python -m hzd_mj.compare", description=__doc__, usage=cli.SUPPRESS_USAGE,
                               formatter_class=cli.RawDescription)
    parser.add_argument("runs", nargs="*", metavar="RUN_DIR", help="run folders written by python -m hzd_mj.run (at least two)")
    parser.add_argument("--out", help="output folder (default runs/compare_<name1>_<name2>...)")
    parser.add_argument("--force", action="store_true", help="replace an existing comparison folder (only one hzd_mj wrote)")
    args = parser.parse_args(argv)
    return cli.guarded("compare", lambda stage: _main(args, stage), interrupted_line("interrupted: no comparison folder written"))


def _main(args, stage: cli.Stage) -> int:
    stage("run folders")
    if len(args.runs) < 2:
        raise SpecError(f"compare: give at least two run folders, got {len(args.runs)}")
    runs = [load_run(Path(d), what="compare", robots=True) for d in args.runs]
    from ...records.robot_metrics import is_robot_metrics

    kinds = [is_robot_metrics(r.metrics) for r in runs]
    if any(kinds) and not all(kinds):
        mixed = ", ".join(str(r.path) for r, k in zip(runs, kinds) if k)
        raise SpecError(f"compare: {mixed} is a described robot's run and the others are the three-link biped's; compare runs of one kind")
    out_dir = Path(args.out) if args.out else default_out([r.path.name for r in runs])  # by folder: two runs of one gait differ
    for r in runs:
        real, out_real = r.path.resolve(), out_dir.resolve()
        if out_real == real or real in out_real.parents or out_real in real.parents:
            raise SpecError(f"--out: {out_dir} is, holds or lies inside the run folder {r.path}; choose another folder")
    folder = OutputFolder.claim(out_dir, "compare", args.force)
    if all(kinds):
        return _robots(runs, out_dir, folder, stage)
    stage("figures")
    with writing(folder) as tmp:
        for r in runs:  # each folder read as its record before anything is drawn: one line naming the key that does not fit
            r.record  # noqa: B018
        labels = _labels(runs)
        _velocity_figure(runs, labels, tmp / "velocity_errors.png")
        _sinking_figure(runs, labels, tmp / "penetration_sinking.png")
        stage("report")
        doc = build(runs, out_dir, tmp)
        (tmp / "compare.html").write_text(dm.render_html(doc), encoding="utf-8")
        (tmp / "compare.md").write_text(dm.render_md(doc), encoding="utf-8")
    print(f"{out_dir / 'compare.html'}\n{out_dir / 'compare.md'}")
    failed = [f"{r.name} ({r.path})" for r in runs if failing(r)]
    if failed:
        print(f"compared runs with a failed check or FAIL verdict: {', '.join(failed)}", file=sys.stderr)
        return cli.EXIT_CHECK_FAILED
    return 0


def _robots(runs: list[RunFolder], out_dir: Path, folder, stage: cli.Stage) -> int:
    """Described robots' runs side by side (``robot_compare``), with the same files and exit codes."""
    from . import robot_compare

    stage("report")
    with writing(folder) as tmp:
        doc = robot_compare.build(runs, out_dir, tmp)
        (tmp / "compare.html").write_text(dm.render_html(doc), encoding="utf-8")
        (tmp / "compare.md").write_text(dm.render_md(doc), encoding="utf-8")
    print(f"{out_dir / 'compare.html'}\n{out_dir / 'compare.md'}")
    failed = [f"{r.name} ({r.path})" for r, m in zip(runs, robot_compare.records(runs)) if robot_compare.failing(m)]
    if failed:
        print(f"compared runs with a failed check: {', '.join(failed)}", file=sys.stderr)
        return cli.EXIT_CHECK_FAILED
    return 0


if __name__ == "__main__":
    sys.exit(main())
