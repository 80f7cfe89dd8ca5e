"""What is left in the ablation ladder's rigid limit: the ideal walks (every ablation on) again
with a foot four times smaller (0.025 mm), at the three time constants, extrapolated to tau = 0
as the ladder does; and with the timestep halved (h = tau/320) at tau x 1 and 0.5 (at tau x 0.25
that step would be under the 1 us limit).

usage: python scripts/rigid_remainder.py GAIT.json [FOOTSTRIKES]

Each printed gap is the converged period gap of one walk [%], to compare with the ladder's
ideal walks (`mujoco.ablation.walks` of `python -m hzd_mj.run GAIT.json --ablation`), which it
walks again beside them (8 walks of 24 footstrikes; about half an hour for the optimized gait on
2 cores). docs/validation.md, section 1, quotes its numbers.
"""

from __future__ import annotations

import sys
from dataclasses import replace

import numpy as np

from hzd_mj.engine.experiments import ablation
from hzd_mj.engine.mujoco.mjcf import build_model
from hzd_mj.engine.walk.walker import Start, run_fleet
from hzd_mj.hzd import zero_dynamics
from hzd_mj.product.input.gait_file import load_spec, resolve_gait


def main(argv: list[str]) -> int:
    spec = load_spec(argv[0])
    footstrikes = int(argv[1]) if len(argv) > 1 else ablation.DEFAULT_FOOTSTRIKES
    gait = resolve_gait(spec.gait, spec.model).gait
    zd = zero_dynamics.analyze(gait, spec.model)
    orb = zero_dynamics.orbit_at(zd, np.array([0.0]))
    rest = frozenset(a for a in ablation.ABLATIONS if a != "rigid_impact")
    variants = {}
    for s in ablation.RIGID_TAU_SCALES:
        ideal = ablation.variant_settings(spec.mujoco, ablation.Walk(rest, s))
        variants[("ideal", s)] = ideal
        variants[("foot / 4", s)] = replace(ideal, foot_radius=ideal.foot_radius / 4)
        if s >= 0.5:
            variants[("timestep / 2", s)] = replace(ideal, timestep=ideal.timestep / 2)
    keys = list(variants)
    models = [build_model(spec.model, variants[k]) for k in keys]
    start = Start(tuple(orb.q[0]), tuple(orb.dq[0]), footstrikes, tick_log=False)
    results = run_fleet(models, [variants[k] for k in keys], [start] * len(keys), gait, spec.controller, spec.model,
                        zd.period_s, "batch", 2)
    gaps = {k: ablation.walk_gap(np.diff([s.t_contact for s in r.strikes if s.done]), zd) for k, r in zip(keys, results)}
    for k in keys:
        g = gaps[k]
        print(f"{k[0]:13s} tau x {k[1]:<5g} gap {100 * g['gap']:+.4f} ± {100 * g['gap_uncertainty']:.4f} %"
              f" (converged: {g['converged']})")
    for name in ("ideal", "foot / 4"):
        pts = [gaps[(name, s)] for s in ablation.RIGID_TAU_SCALES]
        ex = ablation.extrapolate(ablation.RIGID_TAU_SCALES, [p["gap"] for p in pts], [p["gap_uncertainty"] for p in pts])
        print(f"{name:13s} tau -> 0   gap {100 * ex['value']:+.4f} ± {100 * ex['uncertainty']:.4f} %")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
