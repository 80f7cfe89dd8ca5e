"""Print the figures of docs/validation.md, section 1, that come from neither a run nor a sweep:
MuJoCo's soft footstrike against the analytic soft-impact oracle, what the seed-coordinate
hand-off drops, and the Poincaré stride map's bias with and without the stance foot's state.

    python scripts/budget_figures.py [--json PATH]     (about 2 min on 2 cores)

``--json PATH`` also writes every printed figure, unrounded, as {section: {figure: value}}
(scripts/regenerate_docs.py quotes them from docs/numbers/budget_figures.json).

tests/test_budget.py asserts the same quantities within its tolerances; this prints them.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))  # the tests' helpers and oracle

import test_budget as tb  # noqa: E402

from hzd_mj.engine.mujoco import mjcf
from hzd_mj.engine.walk import walker  # noqa: E402
from hzd_mj.engine.mujoco.coordinates import seed_state, stopped_state  # noqa: E402
from hzd_mj.engine.settings import settings_from  # noqa: E402
from hzd_mj.hzd import zero_dynamics  # noqa: E402
from hzd_mj.hzd.budget_model import orbit_energy  # noqa: E402
from hzd_mj.model import dynamics  # noqa: E402


FIGURES: dict[str, dict[str, float]] = {}
"""Every printed figure, unrounded, by section (written by --json)."""


def record(section: str, key: str, value) -> None:
    FIGURES.setdefault(section, {})[key] = float(value)


def oracle(case) -> None:
    spec, _, zd = case
    print("The soft footstrike against the analytic soft-impact oracle (isolated footstrike, validation contact):")
    for tau in (0.0005, 0.001):
        settings = settings_from("validation", solref=(tau, 10.0), timestep=tau / 40)
        for exact in (False, True):
            model, idx, strike, imp = tb._isolated(zd, spec, settings, diagexact=exact)
            dth, pen = tb._oracle(zd, spec, settings, model, idx, strike, imp)
            tag = f"tau_{tau * 1e6:g}us" + ("_diagexact" if exact else "")
            record("oracle", f"{tag}_theta_mujoco_rad", imp["theta_offset_rad"])
            record("oracle", f"{tag}_theta_oracle_rad", dth)
            record("oracle", f"{tag}_penetration_mujoco_m", imp["peak_penetration_m"])
            record("oracle", f"{tag}_penetration_oracle_m", pen)
            record("oracle", f"{tag}_theta_rel_diff", imp["theta_offset_rad"] / dth - 1)
            record("oracle", f"{tag}_penetration_rel_diff", imp["peak_penetration_m"] / pen - 1)
            print(f"  tau {tau * 1e3:g} ms, diagexact {exact!s:5}: head start MuJoCo {imp['theta_offset_rad'] * 1e3:.3f} mrad, "
                  f"oracle {dth * 1e3:.3f} ({imp['theta_offset_rad'] / dth - 1:+.1%}); penetration MuJoCo "
                  f"{imp['peak_penetration_m'] * 1e6:.1f} um, oracle {pen * 1e6:.1f} ({imp['peak_penetration_m'] / pen - 1:+.1%})")


def hand_off(case) -> None:
    spec, gait, zd = case
    p, settings = spec.model, spec.mujoco
    model = mjcf.build_model(p, settings)
    idx = mjcf.Indices.of(model)
    orb = zero_dynamics.orbit_at(zd, np.array([0.0]))
    walk = walker.walk(model, gait, spec.controller, p, settings, orb.q[0], orb.dq[0], 20, zd.period_s)
    done = [s for s in walk.strikes if s.done][10:]
    h = model.opt.timestep

    def shift(qpos, qvel, leg) -> float:  # E of the seed-coordinate hand-off less E of the stopped one
        energies = []
        for q, dq in (seed_state(qpos, qvel, idx, leg), stopped_state(qpos, qvel, idx, p, leg)):
            energies.append(float(orbit_energy(zd, q[0], dynamics.angular_momentum_about_stance_foot(q, dq, p))))
        return energies[0] - energies[1]

    ends, pres, v_end, v_pre = [], [], [], []
    for s in done:
        fine = s.fine.arrays()
        i = min(int(np.searchsorted(fine["t"], s.t_transient_end - 0.5 * h)), len(fine["t"]) - 1)
        ends.append(shift(fine["qpos"][i], fine["qvel"][i], s.new_leg))
        pres.append(shift(s.qpos_pre, s.qvel_pre, 1 - s.new_leg))
        v_end.append(np.hypot(*tb.tip_state(fine["qpos"][i], fine["qvel"][i], idx, p, s.new_leg)[1]))
        v_pre.append(np.hypot(*tb.tip_state(s.qpos_pre, s.qvel_pre, idx, p, 1 - s.new_leg)[1]))
    for key, values in (("end", ends), ("pre", pres)):
        for stat in ("mean", "min", "max"):
            record("hand_off", f"{key}_energy_shift_{stat}", getattr(np, stat)(values))
    record("hand_off", "end_foot_speed_mps", np.mean(v_end))
    record("hand_off", "pre_foot_speed_mps", np.mean(v_pre))
    print("What seed coordinates drop at a hand-off (optimized gait, validation preset, footstrikes 10-19):")
    print(f"  end of the footstrike: the new foot moves at {1e3 * np.mean(v_end):.1f} mm/s; seed coordinates shift E by "
          f"{np.mean(ends):+.2f} (range {np.min(ends):+.2f} to {np.max(ends):+.2f})")
    print(f"  pre-contact state: the old foot creeps at {1e3 * np.mean(v_pre):.1f} mm/s; seed coordinates shift E by "
          f"{np.mean(pres):+.2f} (range {np.min(pres):+.2f} to {np.max(pres):+.2f})")


def poincare_bias(case) -> None:
    bias = tb.poincare_section_bias(case)
    print("The engine-in-the-loop stride map: E at the next section against the walk's own (36 strides):")
    for keep, label in ((False, "lifted from seed coordinates (foot resting, unsunk, still)"), (True, "the stance foot's height and creep kept")):
        mean, sem = bias[keep]
        record("poincare_bias", f"{'kept' if keep else 'seed'}_mean", mean)
        record("poincare_bias", f"{'kept' if keep else 'seed'}_sem", sem)
        print(f"  {label}: {mean:+.2%} +/- {sem:.2%} (mean +/- standard error)")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--json", type=Path, help="also write the figures, unrounded, to this file")
    args = parser.parse_args()
    case = tb._case()
    oracle(case)
    hand_off(case)
    poincare_bias(case)
    if args.json:
        import mujoco

        FIGURES["environment"] = {"mujoco": mujoco.__version__, "numpy": np.__version__}
        tmp = args.json.with_name(f".{args.json.name}.tmp")
        tmp.write_text(json.dumps(FIGURES, indent=1) + "\n")
        os.replace(tmp, args.json)
