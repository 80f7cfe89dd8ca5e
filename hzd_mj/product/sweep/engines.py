"""The engines sweep's own tables and figure: each point's walk on its contact family (MuJoCo,
Drake, DART) with its footstrike error, converged period gap, budget closure and cost, and each
family's rigid limit, extrapolated in its own parameter (MuJoCo's time constant at a fixed h/tau,
DART's timestep, Drake SAP's timestep at its largest stiffness). A walk sweep with an ``engine``
axis shows them in its report (``report``); ``scripts/engine_walks.py`` writes them for
docs/engines.md. Each family's limit is extrapolated linearly to 0 from the two points nearest
it; the spread to the line through the three nearest is its uncertainty.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...engine import registry
from ...records.base import Record, doc
from ...records.metrics import BudgetContributions
from ...records.sweep import SweepRow

__all__ = ["SETTLED", "EngineSummary", "EngineWalk", "RigidLimit", "engine_color", "family", "figure", "read_csv", "rigid_limit",
           "summarize", "table_rows", "tables", "walk_rows", "drake_label", "DRAKE_NAMES"]

PALETTE = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan")
"""The engines' colours, in the registry's order (MuJoCo blue, Drake orange, DART green)."""


def family(name: str) -> str:
    """An engine's contact model as the figure's legend names it ("DART: rigid boxed LCP"); an
    engine not registered here by its name."""
    if name not in registry.names():
        return name
    e = registry.get(name)
    return f"{e.label}: {e.family}"


def engine_color(name: str) -> str:
    """An engine's colour in the figure (by its place in the registry)."""
    names = registry.names()
    return PALETTE[(names.index(name) if name in names else len(names)) % len(PALETTE)]


SETTLED = 0.005
"""A converged gap whose uncertainty is under half a point is plotted and extrapolated; a walk that
converged by the budget's test but wanders more (DART at 1 ms) is in the table only."""


def _num(v) -> float | None:
    """A finite number, else None."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return None
    return float(v) if math.isfinite(v) else None


def read_csv(path: Path) -> list[SweepRow]:
    """A sweep's results.csv as its rows (``records.sweep.SweepRow``)."""
    with path.open(encoding="utf-8") as f:
        return [SweepRow.from_cells(r, f"{path}: point {r.get('point_id', '?')}: ") for r in csv.DictReader(f)]


@dataclass(frozen=True, kw_only=True)
class EngineWalk(Record):
    """One walk of the engines sweep as its tables and figure show it (docs/numbers/engine_walks.json)."""

    point_id: int = doc("the sweep's point")
    engine: str = doc("the registered engine's name")
    label: str = doc("the engine and its own parameter, as the tables name the walk")
    version: str = doc("the engine's name and version")
    timestep_s: float = doc("physics timestep", "s")
    timeconst_s: float | None = doc("MuJoCo's solref time constant (None on another engine)", "s")
    stiffness: float | None = doc("Drake's point stiffness (None on another engine)", "N/m")
    dissipation: float | None = doc("Drake's Hunt-Crossley dissipation (SAP ignores it)", "s/m")
    near_rigid_threshold: float | None = doc("Drake's sap_near_rigid_threshold", "-")
    relaxation_time: float | None = doc("Drake SAP's relaxation time (None: Drake's default)", "s")
    solver: str | None = doc("the engine's solver, where it has a choice")
    walked: bool = doc("the walk completed its footstrikes")
    steps_completed: int = doc("footstrikes completed")
    failure: str = doc("why it fell, or empty")
    old_foot_released: bool = doc("counterfactual: the old foot's contact off at the footstrike")
    median_velocity_error: float | None = doc("median footstrike velocity error against the rigid impact map", "-")
    worst_velocity_error: float | None = doc("worst one", "-")
    median_impact_duration_s: float | None = doc("median footstrike duration", "s")
    max_penetration_m: float | None = doc("deepest penetration", "m")
    period_gap: float | None = doc("converged period gap against the HZD orbit", "-")
    period_gap_uncertainty: float | None = doc("its uncertainty", "-")
    converged: bool = doc("the gap and its uncertainty exist")
    settled: bool = doc("and the uncertainty is under SETTLED")
    budget_closure: float | None = doc("measured - predicted gap", "-")
    budget: BudgetContributions = doc("the budget's shares of the gap", "-")
    head_start_s: float | None = doc("the footstrike's head start", "s")
    cost_s_per_sim_s: float | None = doc("wall time per simulated second on the machine that walked it", "s")
    physics_steps: int = doc("physics steps taken")


@dataclass(frozen=True, kw_only=True)
class RigidLimit(Record):
    """A family's converged gap extrapolated linearly to its rigid limit (``rigid_limit``)."""

    parameter: str = doc("the EngineWalk field extrapolated to 0 (timeconst_s, timestep_s)")
    points: tuple[tuple[float, float], ...] = doc("the nearest points, (parameter, gap)")
    limit: float = doc("the gap at 0 from the two nearest", "-")
    uncertainty: float = doc("its difference to the line through the three nearest", "-")


@dataclass(frozen=True, kw_only=True)
class EngineSummary(Record):
    """The engines sweep's walks and each family's rigid limit (docs/numbers/engine_walks.json)."""

    rows: tuple[EngineWalk, ...] = doc("one per point")
    rigid_limits: dict[str, RigidLimit | None] = doc("mujoco_timeconst, dart_timestep, drake_timestep_at_max_stiffness")


def walk_rows(results: list[SweepRow]) -> list[EngineWalk]:
    """A walk sweep's points, each with its engine, its own parameter and the numbers the tables
    and the figure show."""
    out = []
    for r in results:
        engine = r.engine or "mujoco"
        es = json.loads(r.engine_settings) if r.engine_settings else {}
        if engine == "mujoco":
            label = f"MuJoCo, tau {1e3 * float(r.solref_0 or math.nan):g} ms, h {1e6 * float(r.timestep_s or math.nan):g} us"
        elif engine == "drake":
            label = drake_label(es)
        else:
            label = (f"{registry.get(engine).label if engine in registry.names() else engine}, "
                     f"h {1e6 * float(es.get('timestep', r.timestep_s or math.nan)):g} us")
        unc = _num(r.period_gap_measured_uncertainty)
        gap = _num(r.period_gap_measured)
        out.append(EngineWalk(
            point_id=r.point, engine=engine, label=label, version=r.engine_version or f"mujoco {r.mujoco_version}",
            timestep_s=float(r.timestep_s or math.nan), timeconst_s=float(r.solref_0 or math.nan) if engine == "mujoco" else None,
            stiffness=es.get("stiffness"), dissipation=es.get("dissipation"), near_rigid_threshold=es.get("near_rigid_threshold"),
            relaxation_time=es.get("relaxation_time"), solver=es.get("solver"),
            walked=r.walked is True, steps_completed=int(r.steps_completed or 0), failure=r.failure or "",
            old_foot_released=r.old_foot_released is True,
            median_velocity_error=_num(r.median_velocity_error), worst_velocity_error=_num(r.worst_velocity_error),
            median_impact_duration_s=_num(r.median_impact_duration_s), max_penetration_m=_num(r.max_penetration_m),
            period_gap=gap, period_gap_uncertainty=unc,
            converged=unc is not None and gap is not None,
            settled=unc is not None and unc < SETTLED and gap is not None,
            budget_closure=_num(r.budget_closure),
            budget=BudgetContributions(impact_transient=_num(r.gap_impact_transient), impact_ratio=_num(r.gap_impact_ratio),
                                       stance_contact=_num(r.gap_stance_contact), control_sampling=_num(r.gap_control_sampling),
                                       residual=_num(r.gap_residual)),
            head_start_s=_num(r.head_start_s),
            cost_s_per_sim_s=_num(r.cost_s_per_sim_s), physics_steps=int(r.physics_steps or 0),
        ))
    return out


DRAKE_NAMES = {"sap": "SAP", "lagged": "kLagged", "similar": "kSimilar", "tamsi": "TAMSI", "continuous": "continuous"}
"""Drake's approximations as its documentation names them."""


def drake_label(es: dict) -> str:
    """A Drake walk's row label from its engine settings: the approximation, the stiffness, the
    dissipation where the approximation uses it (SAP: its relaxation time where set), the
    near-rigid threshold where it is not Drake's default 1, the timestep."""
    solver = str(es.get("solver"))
    k = es.get("stiffness")
    parts = [f"Drake {DRAKE_NAMES.get(solver, solver)}", "default stiffness" if k is None else f"k {k:.0e} N/m"]
    if solver == "sap":
        if es.get("relaxation_time") is not None:
            parts.append(f"relaxation {1e3 * es['relaxation_time']:g} ms")
    elif es.get("dissipation") is not None:
        parts.append(f"d {es['dissipation']:g} s/m")
    if solver in ("sap", "similar", "lagged") and es.get("near_rigid_threshold", 1.0) != 1.0:
        parts.append(f"threshold {es['near_rigid_threshold']:g}")
    parts.append(f"h {1e6 * es['timestep']:g} us")
    return ", ".join(parts)


def rigid_limit(rows: list[EngineWalk], key: str) -> RigidLimit | None:
    """The converged gap extrapolated linearly in ``key`` (an EngineWalk field: timeconst_s,
    timestep_s) to 0: from the two points nearest 0, and from the three nearest (their
    difference is the uncertainty)."""
    pts = sorted(((x, r.period_gap) for r in rows if r.settled and (x := getattr(r, key)) is not None and r.period_gap is not None),
                 key=lambda p: p[0])
    if len(pts) < 2:
        return None
    x, y = np.array(pts).T
    two = float(np.polyfit(x[:2], y[:2], 1)[1])
    three = float(np.polyfit(x[:3], y[:3], 1)[1]) if len(pts) >= 3 else two
    return RigidLimit(parameter=key, points=tuple((float(a), float(b)) for a, b in pts[:3]), limit=two, uncertainty=abs(two - three))


def summarize(rows: list[EngineWalk]) -> EngineSummary:
    """The rows with each family's rigid-limit extrapolation (from its walks as they are, not the
    counterfactual ones with the old foot released)."""
    plain = [r for r in rows if not r.old_foot_released]
    mj = [r for r in plain if r.engine == "mujoco"]
    dart = [r for r in plain if r.engine == "dart"]
    stiff = [r for r in plain if r.engine == "drake" and r.solver == "sap" and r.stiffness is not None
             and r.near_rigid_threshold in (None, 1.0) and r.relaxation_time is None]  # SAP as Drake configures it, but its stiffness
    k_max = max((r.stiffness for r in stiff if r.stiffness is not None), default=None)
    drake_h = [r for r in stiff if r.stiffness == k_max]
    return EngineSummary(rows=tuple(rows), rigid_limits={"mujoco_timeconst": rigid_limit(mj, "timeconst_s"),
                                                         "dart_timestep": rigid_limit(dart, "timestep_s"),
                                                         "drake_timestep_at_max_stiffness": rigid_limit(drake_h, "timestep_s")})


def _pct(v: float | None, digits: int = 2) -> str:
    return "n/a" if v is None else f"{100 * v:+.{digits}f} %"


def tables(out: EngineSummary) -> str:
    """The walks and the rigid limits as Markdown tables (``table_rows``' two tables)."""
    blocks = []
    for headers, body in table_rows(out):
        lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)] + ["| " + " | ".join(row) + " |" for row in body]
        blocks.append("\n".join(lines))
    return "\n\n".join(blocks)


def table_rows(out: EngineSummary) -> list[tuple[list[str], list[list[str]]]]:
    """(headers, rows) of the walks' table and of the rigid limits' table."""
    walks: list[list[str]] = []
    for r in out.rows:
        walked = f"{r.steps_completed}" + ("" if r.walked else f" (fell: {r.failure})")
        err = ("n/a" if r.median_velocity_error is None or r.worst_velocity_error is None
               else f"{100 * r.median_velocity_error:.2f} / {100 * r.worst_velocity_error:.2f} %")
        dur = "n/a" if r.median_impact_duration_s is None else f"{1e3 * r.median_impact_duration_s:.2f} ms"
        gap = f"{_pct(r.period_gap)} ± {100 * (r.period_gap_uncertainty or math.nan):.2f}" if r.converged else "not converged"
        clo = "n/a" if r.budget_closure is None else f"{100 * r.budget_closure:+.2f} points"
        cost = "n/a" if r.cost_s_per_sim_s is None else f"{r.cost_s_per_sim_s:.2f} s/s"
        walks.append([r.label, walked, err, dur, gap, clo, cost])
    limits: list[list[str]] = []
    names = {"mujoco_timeconst": ("MuJoCo, tau -> 0 (h/tau = 1/40)", 1e3, "ms"), "dart_timestep": ("DART, h -> 0", 1e6, "us"),
             "drake_timestep_at_max_stiffness": ("Drake SAP at its largest stiffness, h -> 0", 1e6, "us")}
    for key, (name, scale, unit) in names.items():
        lim = out.rigid_limits.get(key)
        if lim is None:
            limits.append([name, "fewer than two converged points", "n/a"])
            continue
        pts = ", ".join(f"({scale * a:g} {unit}, {100 * b:+.2f} %)" for a, b in lim.points)
        limits.append([name, pts, f"{100 * lim.limit:+.2f} % ± {100 * lim.uncertainty:.2f}"])
    return [(["engine and setting", "footstrikes", "footstrike error, median / worst", "footstrike duration", "converged period gap",
              "budget closes to", "cost"], walks),
            (["family, toward its rigid limit", "the nearest points (parameter, gap)", "extrapolated to 0"], limits)]


MARKERS = {"lagged": "o", "similar": "s", "sap": "^", "tamsi": "D", "continuous": "v"}
"""Drake's approximations' markers in the figure (every other engine: a circle)."""
CLUSTERED = ("sap", "similar")
"""Drake's approximations whose walks the figure labels as one cluster."""


def _group(r: EngineWalk) -> str:
    return r.solver if r.engine == "drake" and r.solver else ""


def _marker_groups(rows: list[EngineWalk]) -> list[tuple[str, str]]:
    """(marker, group) for each approximation among ``rows`` (one group, a circle, off Drake)."""
    groups = list(dict.fromkeys(_group(r) for r in rows))
    return [(MARKERS.get(g, "o"), g) for g in groups]


def figure(out: EngineSummary, path: Path) -> Path:
    """Accuracy against cost, the three families on one pair of axes: the converged period gap
    against the HZD orbit (left) and the footstrike's error against the rigid impact map (right),
    each against the wall time per simulated second, with each family's rigid limit marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..figures.plots import save_figure

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(13, 6.2), layout="constrained")
    placed: list[tuple[float, float]] = []
    walked = dict.fromkeys(r.engine for r in out.rows)
    for fam in [n for n in registry.names() if n in walked] + [n for n in walked if n not in registry.names()]:
        rows = sorted((r for r in out.rows if r.engine == fam and r.cost_s_per_sim_s), key=lambda r: r.cost_s_per_sim_s or 0.0)
        if not rows:
            continue
        version = rows[0].version
        conv = [r for r in rows if r.settled]
        for marker, group in _marker_groups(rows):  # Drake: one marker per approximation
            tag = f" {DRAKE_NAMES.get(group, group)}" if fam == "drake" else ""
            for released in (False, True):  # the counterfactual walks (old foot released) as open markers
                pts = [r for r in conv if r.old_foot_released == released and _group(r) == group]
                if pts:
                    ax1.errorbar([r.cost_s_per_sim_s for r in pts], [100 * (r.period_gap or math.nan) for r in pts],
                                 yerr=[100 * (r.period_gap_uncertainty or math.nan) for r in pts], fmt=marker, color=engine_color(fam),
                                 capsize=3, mfc="white" if released else engine_color(fam),
                                 label=None if released else f"{family(fam)}{tag} ({version})", zorder=3)
                pts = [r for r in rows if r.old_foot_released == released and _group(r) == group]
                ax2.plot([r.cost_s_per_sim_s for r in pts], [100 * (r.median_velocity_error or math.nan) for r in pts], marker,
                         color=engine_color(fam), mfc="white" if released else engine_color(fam),
                         label=None if released or not pts else f"{family(fam)}{tag}")
        for r in conv:
            if fam == "drake" and (r.old_foot_released or r.solver in CLUSTERED):
                continue  # SAP's and kSimilar's walks sit together (one label for the cluster, below); released: the open markers
            short = r.label.split(" ", 1)[1] if fam == "drake" else r.label.split(", ", 1)[1]
            short = short.replace("default stiffness", "default k").replace(" N/m", "").replace(" s/m", "")
            short += ", old foot released" if r.old_foot_released else ""
            xy = (r.cost_s_per_sim_s or math.nan, 100 * (r.period_gap or math.nan))
            near = sum(1 for p in placed if abs(math.log(p[0] / xy[0])) < 0.15 and abs(p[1] - xy[1]) < 0.15)  # stack the labels of coinciding points
            placed.append(xy)
            ax1.annotate(short, xy, fontsize=6.5, xytext=(5, 3 - 8 * near), textcoords="offset points", color=engine_color(fam))
        cluster = [r for r in conv if fam == "drake" and r.solver in CLUSTERED and not r.old_foot_released]
        if cluster:
            x = max(r.cost_s_per_sim_s or 0.0 for r in cluster)
            y = min(100 * (r.period_gap or 0.0) for r in cluster)
            ax1.annotate(f"Drake SAP and kSimilar: {len(cluster)} walks (every stiffness, timestep, threshold, relaxation time)",
                         (x, y), fontsize=6.5, xytext=(-5, -12), textcoords="offset points", ha="right", color=engine_color(fam))
    styles = {"mujoco_timeconst": (engine_color("mujoco"), "MuJoCo tau -> 0"), "dart_timestep": (engine_color("dart"), "DART h -> 0"),
              "drake_timestep_at_max_stiffness": (engine_color("drake"), "Drake SAP h -> 0 at its largest k")}
    for key, (color, name) in styles.items():
        lim = out.rigid_limits.get(key)
        if lim is not None:
            ax1.axhspan(100 * (lim.limit - lim.uncertainty), 100 * (lim.limit + lim.uncertainty), color=color, alpha=0.12)
            ax1.axhline(100 * lim.limit, color=color, lw=0.8, ls="--", label=f"{name}: {100 * lim.limit:+.2f} % (extrapolated)")
    ax1.axhline(0.0, color="k", lw=1, label="the HZD orbit")
    if any(r.old_foot_released for r in out.rows):
        for ax in (ax1, ax2):
            ax.plot([], [], "o", color="0.4", mfc="white", label="open: old foot released (counterfactual)")
    ax1.set_xlabel("cost: wall time per simulated second [s/s] (this machine)")
    ax1.set_ylabel("converged step period against the HZD orbit's [%]")
    ax1.set_title("The limit cycle: how far from the HZD orbit, at what cost", fontsize=10)
    ax1.grid(True, which="both", alpha=0.3)
    ax1.legend(loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2, fontsize=7)
    from matplotlib.ticker import FixedLocator, NullLocator, ScalarFormatter

    for ax in (ax1, ax2):  # a log axis over under two decades: label 0.2, 0.5, 1, 2, 5 (not every minor tick)
        ax.set_xscale("log")
        ax.xaxis.set_major_locator(FixedLocator([0.1, 0.2, 0.5, 1, 2, 5, 10, 20]))
        ax.xaxis.set_minor_locator(NullLocator())
        ax.xaxis.set_major_formatter(ScalarFormatter())
    ax2.axhline(1.0, color="r", ls=":", lw=1, label="the run's tolerance (1 %)")
    ax2.set_yscale("log")
    ax2.set_xlabel("cost: wall time per simulated second [s/s] (this machine)")
    ax2.set_ylabel("footstrike velocity error against the rigid impact map, median [%]")
    ax2.set_title("The footstrike: how far from the ideal impact map", fontsize=10)
    ax2.grid(True, which="both", alpha=0.3)
    ax2.legend(loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2, fontsize=7)
    n = out.rows[0].steps_completed if out.rows else 0
    fig.suptitle(f"The optimized gait walked {n} footstrikes on three contact families by the same control law (sweeps/engines.json)", fontsize=11)
    return save_figure(fig, path)
