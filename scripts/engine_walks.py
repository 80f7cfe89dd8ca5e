"""The walks of docs/engines.md: the optimized gait walked in each contact family by the same
control law (hzd_mj.engine.contact_walk), from the zero dynamics' post-impact state.

    python scripts/engine_walks.py [--steps N] [--json PATH] [--figure PATH]     (about 3 min on 2 cores at N = 16)

Needs the Drake and DART extras for those engines (pip install -e ".[test,drake,dart]"); an
engine that is not installed is left out. For each setting: the footstrikes walked (and how
the walk ended), the median footstrike error against the rigid impact carried by the pinned
model, the footstrike's duration, and the converged period gap against the HZD orbit's period
(hzd.convergence.converged: its value and uncertainty, or the extrapolation of a walk that has
not converged), with the cost (wall time per simulated second on this machine).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

from hzd_mj.engine import api  # noqa: E402
from hzd_mj.engine.settings import PRESETS, DartSettings, DrakeSettings  # noqa: E402

MU = 0.6


def settings_list():
    """(label, settings) of each engine's walk."""
    v = dataclasses.replace(PRESETS["validation"], friction=MU)
    return [
        ("MuJoCo validation (solref 1 ms / 10, h 25 us)", v),
        ("DART, h 1 ms", DartSettings(friction=MU, timestep=1e-3)),
        ("DART, h 100 us", DartSettings(friction=MU)),
        ("DART, h 50 us", DartSettings(friction=MU, timestep=5e-5)),
        ("DART, h 25 us", DartSettings(friction=MU, timestep=2.5e-5)),
        ("Drake SAP, default stiffness, h 100 us", DrakeSettings(friction=MU)),
        ("Drake SAP, stiffness 1e9 N/m, h 100 us", DrakeSettings(friction=MU, stiffness=1e9)),
        ("Drake TAMSI, default stiffness, h 100 us", DrakeSettings(friction=MU, solver="tamsi")),
    ]


def run(steps: int) -> dict:
    """Every setting's walk: {"rows": [...], "missing": {...}, "hzd_period_s": ...}."""
    from hzd_mj.hzd import convergence, zero_dynamics
    from hzd_mj.product.input.gait_file import load_spec, resolve_gait

    spec = load_spec(ROOT / "gaits" / "optimized.json")
    p = spec.model
    gait = resolve_gait(spec.gait, p).gait
    zd = zero_dynamics.analyze(gait, p)
    orb = zero_dynamics.orbit_at(zd, np.array([0.0]))
    missing = {e: why for e in ("drake", "dart") if (why := api.engine_problem(e)) is not None}
    rows = []
    for label, st in settings_list():
        engine = {"MujocoSettings": "mujoco", "DrakeSettings": "drake", "DartSettings": "dart"}[type(st).__name__]
        if engine in missing:
            continue
        sim = api.contact_sim(p, st)
        try:
            w = api.walk_engine(sim, gait, spec.controller, p, orb.q[0], orb.dq[0], steps, control_dt=1e-3, period_s=zd.period_s)
        except RuntimeError as err:  # an engine's own solver failure ends its walk
            rows.append({"label": label, "family": engine, "version": sim.version, "error": str(err).splitlines()[0]})
            continue
        periods = w.periods()
        conv = convergence.converged(periods, zd.poincare_eigenvalue) if len(periods) >= 3 else None
        rows.append({
            "label": label, "family": engine, "version": w.version, "footstrikes": len(w.strikes), "fell": w.fell, "reason": w.reason,
            "median_velocity_error": float(np.median([s.velocity_error for s in w.strikes])) if w.strikes else None,
            "median_duration_s": float(np.median([s.t_end - s.t_contact for s in w.strikes])) if w.strikes else None,
            "period_gaps": [float((x - zd.period_s) / zd.period_s) for x in periods],
            "converged": None if conv is None else {k: (float(v) if isinstance(v, (int, float, np.floating)) else v)
                                                    for k, v in conv.items() if not isinstance(v, (list, np.ndarray))},
            "wall_s_per_simulated_s": w.wall_s / max(w.sim_time_s, 1e-9), "physics_steps": w.physics_steps,
        })
    return {"rows": rows, "missing": missing, "hzd_period_s": zd.period_s, "steps": steps, "mu": MU}


def table(out: dict) -> str:
    """The rows as a Markdown table."""
    T = out["hzd_period_s"]
    lines = ["| engine and setting | footstrikes | footstrike error (median) | footstrike duration | converged period gap | cost |",
             "|---|---|---|---|---|---|"]
    for r in out["rows"]:
        if "error" in r:
            lines.append(f"| {r['label']} | stopped: {r['error'][:90]} | | | | |")
            continue
        walked = f"{r['footstrikes']}" + (f" (fell: {r['reason']})" if r["fell"] else "")
        c = r["converged"]
        if c is None:
            gap = "n/a (fewer than 4 footstrikes)"
        elif c.get("converged"):
            gap = f"{100 * (c['value'] - T) / T:+.2f} % ± {100 * c['uncertainty'] / T:.2f}"
        else:
            gap = f"not converged: {100 * (c['value'] - T) / T:+.2f} % ± {100 * c['uncertainty'] / T:.2f} extrapolated"
        err = "n/a" if r["median_velocity_error"] is None else f"{100 * r['median_velocity_error']:.3f} %"
        dur = "n/a" if r["median_duration_s"] is None else f"{1e3 * r['median_duration_s']:.2f} ms"
        lines.append(f"| {r['label']} | {walked} | {err} | {dur} | {gap} | {r['wall_s_per_simulated_s']:.2f} s/s |")
    return "\n".join(lines)


def figure(out: dict, path: Path) -> None:
    """The converged period gap of each converged walk against its cost, one colour per family,
    with the HZD orbit (0) and MuJoCo's rigid-limit ablation marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    T = out["hzd_period_s"]
    colors = {"mujoco": "tab:blue", "drake": "tab:orange", "dart": "tab:green"}
    names = {"mujoco": "MuJoCo: soft convex constraint", "drake": "Drake: compliant point contact", "dart": "DART: rigid boxed LCP"}
    fig, ax = plt.subplots(figsize=(9, 5), layout="constrained")
    seen = set()
    for r in out["rows"]:
        c = r.get("converged")
        if not c or not c.get("converged"):
            continue
        gap, dgap = 100 * (c["value"] - T) / T, 100 * c["uncertainty"] / T
        label = None if r["family"] in seen else f"{names[r['family']]} ({r['version']})"
        seen.add(r["family"])
        ax.errorbar(r["wall_s_per_simulated_s"], gap, yerr=dgap, fmt="o", color=colors[r["family"]], capsize=3, label=label, zorder=3)
        short = r["label"].replace("MuJoCo ", "").replace("Drake ", "").replace("DART, ", "").replace(", default stiffness", "")
        ax.annotate(short.replace(", h 100 us", "").replace("stiffness ", ""), (r["wall_s_per_simulated_s"], gap), fontsize=7,
                    xytext=(6, -3), textcoords="offset points")
    ax.axhline(0.0, color="k", lw=1, label="the HZD orbit")
    ax.set_xlim(0.0, 1.15 * max((r["wall_s_per_simulated_s"] for r in out["rows"] if "wall_s_per_simulated_s" in r), default=1.0))
    ax.set_ylim(top=0.6)
    ax.set_xlabel("cost: wall time per simulated second [s/s] (this machine, stepped one step at a time from Python)")
    ax.set_ylabel("converged step period against the HZD orbit's [%]")
    ax.set_title(f"The optimized gait walked {out['steps']} footstrikes in three contact families by the same control law", fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=16, help="footstrikes per walk (default 16)")
    parser.add_argument("--json", type=Path, help="write the rows here")
    parser.add_argument("--figure", type=Path, help="draw the converged gaps against cost here (PNG)")
    args = parser.parse_args(argv)
    out = run(args.steps)
    for why in out["missing"].values():
        print(f"left out: {why}", file=sys.stderr)
    print(f"HZD orbit period {out['hzd_period_s']:.6f} s; {args.steps} footstrikes per walk")
    print(table(out))
    if args.json:
        args.json.write_text(json.dumps(out, indent=1) + "\n")
    if args.figure:
        figure(out, args.figure)
    return 0


if __name__ == "__main__":
    sys.exit(main())
