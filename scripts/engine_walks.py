"""The walks of docs/engines.md: the optimized gait walked in each contact family by the same
control law (hzd_mj.engine.contact_walk), from the zero dynamics' post-impact state.

    python scripts/engine_walks.py [--steps N] [--json PATH]     (about 1 min per engine on 2 cores at N = 16)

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


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=16, help="footstrikes per walk (default 16)")
    parser.add_argument("--json", type=Path, help="write the rows here")
    args = parser.parse_args(argv)
    out = run(args.steps)
    for why in out["missing"].values():
        print(f"left out: {why}", file=sys.stderr)
    print(f"HZD orbit period {out['hzd_period_s']:.6f} s; {args.steps} footstrikes per walk")
    print(table(out))
    if args.json:
        args.json.write_text(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
