"""Described robots' run folders side by side (``python -m hzd_mj.compare`` when every folder
given is a described robot's run): one column per run, the robot, the engine that walked and
its settings, the orbit, the footstrikes against the rigid impact map, the converged gap with
its uncertainty, the torques and the checks; and robot_compare.png, each run's footstrike errors
and step periods against its orbit's. Written by ``compare``'s command into its folder
(compare.html, compare.md)."""

from __future__ import annotations

from pathlib import Path

from ...records.base import ABSENT
from ...records.metrics import AblationWalk, Skipped
from ...records.robot_metrics import RobotMetrics, RobotWalkSection
from ...tolerances import IMPACT_TOLERANCE
from .document import Doc, Verdict, num, pct, vec
from .reader import RunFolder
from ..figures.ablation import ABLATION_LABELS
from .robot_report import engine_of_run, finite_or_none as _number, gap_text

__all__ = ["FIGURE", "build", "failing", "records"]

FIGURE = "robot_compare.png"


def records(runs: list[RunFolder]) -> list[RobotMetrics]:
    """Each folder's metrics.json as its record (one line naming the key that does not fit)."""
    return [RobotMetrics.from_dict(r.metrics, f"{r.path / 'metrics.json'}: ") for r in runs]


def failing(m: RobotMetrics) -> bool:
    """Whether a run has a failed check (the comparison then exits 1, as the run did)."""
    return any(not c.passed for c in m.checks)


def _labels(runs: list[RunFolder], ms: list[RobotMetrics]) -> list[str]:
    names = [m.name for m in ms]
    return [f"{n} ({r.path.name})" if names.count(n) > 1 else n for n, r in zip(names, runs)]


def _figure(path: Path, labels: list[str], ms: list[RobotMetrics]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 4.2))
    for label, m in zip(labels, ms):
        w = m.walk
        if not isinstance(w, RobotWalkSection) or not w.footstrikes:
            continue
        name = f"{label}: {engine_of_run(m)[1]}"
        a1.plot([f.index for f in w.footstrikes], [100 * f.velocity_error for f in w.footstrikes], "o-", ms=3, label=name)
        if m.zero_dynamics.period_s:
            a2.plot(range(1, len(w.periods_s) + 1), [100 * (p / m.zero_dynamics.period_s - 1) for p in w.periods_s], "o-", ms=3, label=name)
    a1.axhline(100 * IMPACT_TOLERANCE, color="gray", ls="--", lw=0.8, label=f"tolerance {100 * IMPACT_TOLERANCE:g} %")
    a1.set_xlabel("footstrike")
    a1.set_ylabel("velocity error against the impact map [%]")
    a1.set_ylim(bottom=0)
    a2.axhline(0.0, color="black", lw=1.5, label="each run's HZD orbit")
    a2.set_xlabel("step")
    a2.set_ylabel("step period against the orbit's [%]")
    for ax in (a1, a2):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle("Described robots' runs: footstrikes against the rigid impact map, and periods against each run's orbit", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _column(m: RobotMetrics) -> dict[str, str]:
    zd, w = m.zero_dynamics, m.walk
    name, label = engine_of_run(m)
    col = {
        "robot": f"{m.robot.name} ({m.robot.links} links, {m.robot.total_mass_kg:g} kg)",
        "gait": f"{m.gait_form}, degree {m.gait.degree}",
        "orbit": f"period {num(zd.period_s, 's')}, speed {num(zd.speed_mps, 'm/s')}, delta² {zd.delta_zero_squared:.4g}",
        "engine": f"{label}" + ("" if m.engine is ABSENT else f" ({m.engine.version})") + f"; MuJoCo {m.environment.mujoco or 'n/a'}",
    }
    if isinstance(w, RobotWalkSection):
        s = w.settings
        col |= {
            "contact, step, control": (f"timestep {s.timestep:g} s, control {s.control_dt:g} s" +
                                       (f", solref {vec(s.solref)}" if name == "mujoco" else ", " + ", ".join(
                                           f"{k} {v}" for k, v in m.engine.settings.items() if k not in ("friction", "foot_radius", "timestep", "accuracy") and v is not None))),
            "footstrikes": f"{w.footstrikes_completed} of {w.footstrikes_requested}" + (f" (fell: {w.fall_reason})" if w.fell else ""),
            "velocity error: median, worst": f"{pct(w.median_velocity_error)}, {pct(w.worst_velocity_error)}",
            "peak penetration": f"{1e3 * (w.peak_penetration_m or 0.0):.3g} mm",
            "converged gap (the fit's ±)": gap_text(w.converged_period.gap, w.converged_period.gap_uncertainty)
                                            + ("" if w.converged_period.converged else " (not converged)"),
            "peak torques outside / inside the transients": f"{max(w.max_abs_torque_Nm, default=0):.1f} / "
                                                            f"{max(w.max_abs_torque_transient_Nm, default=0):.0f} N m",
        }
        if w.ablation is not ABSENT:
            a = w.ablation
            col["by experiment (points)"] = "; ".join(
                f"{k} {gap_text(_number(e.effect), _number(e.effect_uncertainty), points=True)}"
                for k in (*ABLATION_LABELS, "ideal") if isinstance(e := getattr(a, k, None), AblationWalk)) + (
                f"; rigid limit {gap_text(_number(a.rigid_limit), _number(a.rigid_limit_uncertainty))}")
    else:
        col["footstrikes"] = w.skipped if isinstance(w, Skipped) else "no walk (--no-mujoco)"
    failed = [c.name for c in m.checks if not c.passed]
    col["checks"] = f"{len(m.checks) - len(failed)} of {len(m.checks)} passed" + (f"; failed: {', '.join(failed)}" if failed else "")
    return col


def build(runs: list[RunFolder], out_dir: Path, tmp: Path) -> Doc:
    """The comparison of described robots' runs; robot_compare.png is drawn into ``tmp``."""
    ms = records(runs)
    labels = _labels(runs, ms)
    _figure(tmp / FIGURE, labels, ms)
    doc = Doc(title=f"hzd_mj comparison: {', '.join(labels)}")
    doc.h(1, "hzd_mj comparison of described robots' runs")
    doc.p(f"Folder {out_dir.name}: " + ", ".join(f"{label} ({r.path})" for label, r in zip(labels, runs)))
    doc.h(2, "Verdicts", "verdicts")
    doc.verdicts([Verdict("bad" if failing(m) else "ok", label, _column(m)["checks"]) for label, m in zip(labels, ms)])
    doc.h(2, "Side by side")
    cols = [_column(m) for m in ms]
    rows = list(dict.fromkeys(k for c in cols for k in c))
    doc.table(["quantity", *labels], [[k, *(c.get(k, "n/a") for c in cols)] for k in rows],
              note="The converged gap is each walk's converged step period against its own HZD orbit's, with the fit's uncertainty only "
                   "(no round-off ensemble); runs of different robots or gaits compare their own gaps, not one number.")
    doc.h(2, "Figures")
    doc.figure(tmp / FIGURE, FIGURE, "Left: each run's footstrikes against the rigid impact map. Right: each step's period against "
                                     "that run's HZD orbit.")
    return doc
