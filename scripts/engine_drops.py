"""The drop tests of docs/engines.md: each contact family's footstrike against the rigid impact
of the same state, over each engine's own contact parameters, with its cost.

    python scripts/engine_drops.py [--json PATH] [--figure PATH]     (about 1 min on 2 cores)

Needs the Drake and DART extras in the same venv (pip install -e ".[test,drake,dart]"); an
engine that is not installed is left out, and the output says so. Prints one Markdown table
per case (hzd_mj.engine.contact.drop explains the reference and the comparison instant); --figure
draws the error of every setting against its cost (wall time per simulated second, this
machine), one colour per family.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

from hzd_mj.engine import api  # noqa: E402
from hzd_mj.engine.settings import PRESETS, DartSettings, DrakeSettings  # noqa: E402

MU = 0.6
"""The friction coefficient of every engine and of the two-contact reference (the shipped
gaits' optimizer constraint)."""


def settings_list():
    """(label, short label, settings) of each engine's contact parameters tried, MuJoCo's first."""
    v = dataclasses.replace(PRESETS["validation"], friction=MU)
    return [
        ("MuJoCo validation (solref 1 ms / 10, h 25 us)", "validation", v),
        ("MuJoCo solref 0.25 ms, h 6.25 us", "solref 0.25 ms", dataclasses.replace(v, solref=(0.00025, 10.0), timestep=6.25e-6)),
        ("MuJoCo mujoco_default preset (solref 20 ms / 1, h 2 ms)", "mujoco_default preset",
         dataclasses.replace(PRESETS["mujoco_default"], friction=MU)),
        ("Drake kLagged (the default), 1e8 N/m, 500 s/m, h 100 us", "kLagged", DrakeSettings(friction=MU)),
        ("Drake kLagged, 1e9 N/m, 500 s/m, h 100 us", "kLagged 1e9 N/m", DrakeSettings(friction=MU, stiffness=1e9)),
        ("Drake kSimilar, 1e8 N/m, 500 s/m, h 100 us", "kSimilar", DrakeSettings(friction=MU, solver="similar")),
        ("Drake SAP, 1e8 N/m, h 100 us", "SAP", DrakeSettings(friction=MU, solver="sap")),
        ("Drake SAP, 1e9 N/m, h 100 us", "SAP 1e9 N/m", DrakeSettings(friction=MU, solver="sap", stiffness=1e9)),
        ("Drake SAP, 1e9 N/m, h 10 us", "SAP 1e9 N/m, 10 us", DrakeSettings(friction=MU, solver="sap", stiffness=1e9, timestep=1e-5)),
        ("Drake SAP, 1e8 N/m, near-rigid threshold 0, h 100 us", "SAP threshold 0",
         DrakeSettings(friction=MU, solver="sap", near_rigid_threshold=0.0)),
        ("Drake TAMSI, 1e8 N/m, 500 s/m, h 100 us", "TAMSI", DrakeSettings(friction=MU, solver="tamsi")),
        ("Drake TAMSI, 1e9 N/m, 500 s/m, h 100 us", "TAMSI 1e9 N/m", DrakeSettings(friction=MU, solver="tamsi", stiffness=1e9)),
        ("Drake continuous (Radau3, accuracy 1e-3), 1e8 N/m, 500 s/m, sampled every 100 us", "continuous",
         DrakeSettings(friction=MU, solver="continuous", accuracy=1e-3)),
        ("DART, h 1 ms", "1 ms", DartSettings(friction=MU, timestep=1e-3)),
        ("DART, h 100 us", "100 us", DartSettings(friction=MU)),
        ("DART, h 10 us", "10 us", DartSettings(friction=MU, timestep=1e-5)),
        ("DART, h 100 us, without split impulse", "no split impulse", DartSettings(friction=MU, split_impulse=False)),
    ]


COUNTERFACTUALS = [
    # each one setting away from the validation preset or DART's 100 us: tables only, not the figure
    ("MuJoCo validation, solimp 0.9999 (not 0.99)", lambda v: dataclasses.replace(v, solimp=(0.9999, 0.9999, *v.solimp[2:]))),
    ("MuJoCo validation, impratio 100 (not 1)", lambda v: dataclasses.replace(v, impratio=100.0)),
    ("MuJoCo validation, foot 0.1 mm (not 2 mm)", lambda v: dataclasses.replace(v, foot_radius=1e-4)),
    ("MuJoCo validation, h 6.25 us (not 25)", lambda v: dataclasses.replace(v, timestep=6.25e-6)),
    ("MuJoCo validation, h 100 us (not 25)", lambda v: dataclasses.replace(v, timestep=1e-4)),
    ("Drake continuous, dissipation 50 s/m (not 500)", lambda k: dataclasses.replace(k, solver="continuous", accuracy=1e-3, dissipation=50.0)),
    ("Drake SAP, dissipation 50 s/m (not 500: SAP ignores it)", lambda k: dataclasses.replace(k, solver="sap", dissipation=50.0)),
    ("Drake kLagged, dissipation 50 s/m (not 500)", lambda k: dataclasses.replace(k, dissipation=50.0)),
    ("Drake TAMSI, dissipation 50 s/m (not 500)", lambda k: dataclasses.replace(k, solver="tamsi", dissipation=50.0)),
    ("DART, h 100 us, foot 0.1 mm (not 2 mm)", lambda d: dataclasses.replace(d, foot_radius=1e-4)),
    ("DART, h 100 us, mu 1 (not 0.6)", lambda d: dataclasses.replace(d, friction=1.0)),
]
"""(label, change) of the counterfactual settings the docs' prose cites."""


def counterfactual_list():
    """(label, None, settings) of each counterfactual."""
    base = {"MuJoCo": dataclasses.replace(PRESETS["validation"], friction=MU), "Drake": DrakeSettings(friction=MU),
            "DART": DartSettings(friction=MU)}
    return [(label, None, change(base[label.split(" ", 1)[0].rstrip(",")])) for label, change in COUNTERFACTUALS]


def run() -> dict:
    """Every setting on both cases: {"rows": [...], "missing": {engine: why}, "versions": {...}}."""
    from hzd_mj.hzd import zero_dynamics
    from hzd_mj.product.input.gait_file import load_spec, resolve_gait

    spec = load_spec(ROOT / "gaits" / "optimized.json")
    p = spec.model
    zd = zero_dynamics.analyze(resolve_gait(spec.gait, p).gait, p)
    missing = {e: why for e in ("drake", "dart") if (why := api.engine_problem(e)) is not None}
    rows, versions = [], {}
    for label, short, st in [*settings_list(), *counterfactual_list()]:
        engine = {"MujocoSettings": "mujoco", "DrakeSettings": "drake", "DartSettings": "dart"}[type(st).__name__]
        if engine in missing:
            continue
        sim = api.contact_sim(p, st)
        versions[engine] = sim.version
        for kind in ("single", "two_contact"):
            case = api.drop_case(kind, p, st.foot_radius, zd, mu=MU)
            r = api.drop_test(sim, case, p)
            rows.append({"label": label, "short": short, "family": engine, **r.as_dict(), "wall_s_per_simulated_s": r.wall_s_per_step / r.timestep})
    return {"rows": rows, "missing": missing, "versions": versions, "mu": MU}


def table(out: dict, case: str) -> str:
    """One case's rows as a Markdown table."""
    lines = ["| engine and setting | velocity error | impulse error (10 ms) | duration | max penetration | old foot 5 ms on (vx, vz), reference | cost |",
             "|---|---|---|---|---|---|---|"]
    for r in out["rows"]:
        if r["case"] != case:
            continue
        old, ref = r["old_foot_velocity"], r["reference_old_foot_velocity"]
        lines.append(f"| {r['label']} | {100 * r['velocity_error']:.3f} % | {100 * r['impulse_error']:.2f} % | "
                     f"{1e3 * r['duration_s']:.2f} ms{'' if r['settled'] else ' (not settled)'} | {1e3 * r['max_penetration_m']:.3f} mm | "
                     f"({old[0]:+.3f}, {old[1]:+.3f}), ({ref[0]:+.3f}, {ref[1]:+.3f}) m/s | {r['wall_s_per_simulated_s']:.2f} s/s |")
    return "\n".join(lines)


def figure(out: dict, path: Path) -> None:
    """Velocity error against cost, both cases, one colour per family."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colors = {"mujoco": "tab:blue", "drake": "tab:orange", "dart": "tab:green"}
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.8), sharey=True, layout="constrained")
    for ax, case, title in zip(axes, ("single", "two_contact"), ("one foot strikes, the other in the air",
                                                                  "the optimized gait's footstrike (old foot resting)")):
        for r in out["rows"]:
            if r["case"] != case or r["short"] is None:
                continue
            ax.scatter(r["wall_s_per_simulated_s"], 100 * r["velocity_error"], color=colors[r["family"]], s=36, zorder=3)
            left = r["short"] == "no split impulse" and case == "single"  # beside MuJoCo's validation point
            ax.annotate(r["short"], (r["wall_s_per_simulated_s"], 100 * r["velocity_error"]), fontsize=7, xytext=(-5 if left else 5, -3),
                        textcoords="offset points", ha="right" if left else "left")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_title(title, fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("velocity error 5 ms after touchdown [%]")
    fig.supxlabel("cost: wall time per simulated second [s/s] (this machine, stepped one step at a time from Python)", fontsize=9)
    for fam, c in colors.items():
        if fam in out["versions"] or fam == "mujoco":
            axes[1].scatter([], [], color=c, label={"mujoco": "MuJoCo: soft convex constraint", "drake": "Drake: compliant point contact",
                                                    "dart": "DART: rigid boxed LCP"}[fam] + f" ({out['versions'].get(fam, 'n/a')})")
    axes[1].legend(loc="upper right", fontsize=8, title="family (version)", title_fontsize=8)
    fig.suptitle("Three contact families against the same rigid impact map: accuracy and cost of one footstrike", fontsize=11)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, help="write the rows here")
    parser.add_argument("--figure", type=Path, help="draw the accuracy-cost figure here (PNG)")
    args = parser.parse_args(argv)
    out = run()
    for why in out["missing"].values():
        print(f"left out: {why}", file=sys.stderr)
    print("versions: " + ", ".join(out["versions"].values()))
    for case, title in (("single", "One foot strikes, the other in the air"), ("two_contact", "The optimized gait's footstrike")):
        print(f"\n{title}\n")
        print(table(out, case))
    if args.json:
        args.json.write_text(json.dumps(out, indent=1) + "\n")
    if args.figure:
        figure(out, args.figure)
    return 0


if __name__ == "__main__":
    sys.exit(main())
