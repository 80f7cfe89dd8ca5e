"""The MuJoCo Warp executor (hzd_mj/engine/mujoco/warp_stepper.py) against the C fleet.

MuJoCo Warp computes in float32 and C MuJoCo in float64, so the two engines' walks differ: on
the validation contact (time constant 1 ms at 25 us) the resting stance contact's fast mode is
excited differently by round-off, and 20 ms of stance already leave the pre-impact rates 1e-3
rad/s apart. The footstrike metrics are each computed against the rigid impact of the engine's
own pre-impact state; the tolerances below are about three times the differences measured on
Warp's CPU device (mujoco-warp 4.0.0 with MuJoCo 4.1.0, and 4.2.0 with 4.2.0; warp-lang 1.20.1; README, Speed).

Tests that need mujoco_warp skip without it (pip install -e ".[warp]"); they run on Warp's CPU
device when there is no GPU, which compiles its kernels once (about a minute, cached in
~/.cache/warp) and steps about 300x slower than C MuJoCo: a correctness check, not a speed one.
"""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hzd_mj.engine.experiments import comparison
from hzd_mj.engine.mujoco import mjcf, warp_stepper
from hzd_mj.engine.walk import walker
from hzd_mj.engine.mujoco.mjcf import Indices
from hzd_mj.engine.settings import PRESETS
from hzd_mj.hzd import zero_dynamics
from hzd_mj.hzd.controller import ControllerParams

ROOT = Path(__file__).resolve().parents[1]
WARP = warp_stepper.available()
needs_warp = pytest.mark.skipif(WARP is not None, reason=f"{WARP}")

# metric: (absolute tolerance, relative tolerance); |warp - C| <= abs + rel * |C|
TOLERANCES = {
    "theta_offset_rad": (0.0, 0.05),  # measured 0.3 % and 1.7 %
    "head_start_s": (0.0, 0.02),  # 0.4 %, 0.2 %
    "peak_penetration_m": (0.0, 0.02),  # 0.5 %, 0.1 %
    "impact_duration_s": (1e-4, 0.01),  # equal, one 25 us step
    "momentum_ratio": (3e-3, 0.0),  # 4e-4, 9e-4
    "energy_loss_ratio": (2.5e-2, 0.0),  # 9e-4, 3e-3 on the earlier machine; 1.0e-3, 1.7e-2 on an AMD EPYC (the second, the
    # bouncing dampratio-1 contact, in float32: the same test on the commit before this session's work gives the same 1.7e-2)
    "velocity_error": (1.5e-2, 0.0),  # 5e-3, 3.5e-3 (the rates at the transient's end carry the stance's fast mode)
}


def _lead_start(zd, lead_s: float) -> walker.Start:
    s_a = float(zd.phase_at_time(np.array([zd.period_s - lead_s]))[0])
    orb = zero_dynamics.orbit_at(zd, np.array([s_a]))
    return walker.Start(tuple(orb.q[0]), tuple(orb.dq[0]), 1, swing_enabled=True)


def test_a_warp_fleet_varies_only_what_one_batched_model_can():
    """Contact parameters and the timestep may differ between a Warp fleet's simulations; a
    foot radius (geom size, body positions) or an integrator may not. Needs no mujoco_warp."""
    from hzd_mj.model.params import BipedParams

    p = BipedParams()
    base = PRESETS["validation"]
    same = [base, dataclasses.replace(base, solref=(0.004, 1.0)), dataclasses.replace(base, timestep=5e-5),
            dataclasses.replace(base, friction=0.5)]
    assert warp_stepper.first_difference([mjcf.build_model(p, s) for s in same]) is None
    for other in (dataclasses.replace(base, foot_radius=0.004), dataclasses.replace(base, integrator="RK4")):
        assert warp_stepper.first_difference([mjcf.build_model(p, base), mjcf.build_model(p, other)]) == 1


def test_warp_refuses_the_condim_switch_before_any_work(opt):
    _, zd, _, _ = opt
    p = zd.params
    settings = dataclasses.replace(PRESETS["validation"], old_foot_frictionless=True)
    model = mjcf.build_model(p, settings)
    with pytest.raises(ValueError, match="old_foot_frictionless"):
        walker.run_fleet([model], [settings], [_lead_start(zd, 0.02)], zd.gait, ControllerParams(), p, zd.period_s, "warp")


@needs_warp
def test_warp_footstrikes_match_the_c_fleet(opt):
    """Two isolated footstrikes (two contacts, one Warp model with per-world solref) from 20 ms
    before the impact: every footstrike metric within TOLERANCES of the C fleet's."""
    _, zd, _, _ = opt
    p, gains = zd.params, ControllerParams()
    sets = [PRESETS["validation"], dataclasses.replace(PRESETS["validation"], solref=(0.004, 1.0))]
    start = _lead_start(zd, 0.02)
    scored = {}
    for executor in ("serial", "warp"):
        models = [mjcf.build_model(p, s) for s in sets]
        results = walker.run_fleet(models, sets, [start] * len(sets), zd.gait, gains, p, zd.period_s, executor)
        scored[executor] = []
        for r, m, s in zip(results, models, sets):
            assert not r.fell, r.fall_reason
            assert r.steps_completed == 1
            scored[executor].append(comparison.compare_strike(r.strikes[0], zd.gait, gains, p, s, Indices.of(m),
                                                              m.opt.timestep, zd).as_dict())
    for c, w in zip(scored["serial"], scored["warp"]):
        for key, (abs_tol, rel_tol) in TOLERANCES.items():
            assert math.isfinite(w[key]), key
            assert abs(w[key] - c[key]) <= abs_tol + rel_tol * abs(c[key]), (key, c[key], w[key])


@pytest.mark.slow
@needs_warp
def test_a_footstrike_sweep_on_warp_matches_the_local_executor(tmp_path):
    """The same two-point footstrike sweep (two contact time constants, the orbit's state and one
    random one each) with --executor warp and --executor local: each point's metrics agree."""
    sweep = {
        "name": "warp_check", "gait": str(ROOT / "gaits" / "optimized_resolved.json"),
        "experiment": {"kind": "footstrike", "random_states": 1, "lead_s": 0.02},
        "base": {"preset": "validation"}, "grid": {"timeconst": [0.001, 0.002]},
    }
    path = tmp_path / "warp_check.json"
    path.write_text(json.dumps(sweep))
    rows = {}
    for executor in ("local", "warp"):
        out = tmp_path / executor
        proc = subprocess.run([sys.executable, "-m", "hzd_mj.sweep", str(path), "--out", str(out), "--executor", executor,
                               "--quiet"], cwd=tmp_path, capture_output=True, text=True, timeout=1800)
        assert proc.returncode == 0, proc.stderr
        import csv

        with open(out / "results.csv", newline="") as f:
            rows[executor] = {r["point_id"]: r for r in csv.DictReader(f)}
    assert rows["local"].keys() == rows["warp"].keys() and len(rows["local"]) == 2
    tolerances = {**TOLERANCES, "random_velocity_error_median": TOLERANCES["velocity_error"]}
    for pid, c in rows["local"].items():
        w = rows["warp"][pid]
        assert w["status"] == c["status"] == "ok"
        assert w["mujoco_version"].endswith(("on cpu", "on cuda:0")) and "mujoco_warp" in w["mujoco_version"]
        compared = [key for key in tolerances if c.get(key) not in ("", None)]
        assert len(compared) >= 5, compared
        for key in compared:
            (abs_tol, rel_tol), a, b = tolerances[key], float(c[key]), float(w[key])
            assert abs(b - a) <= abs_tol + rel_tol * abs(a), (pid, key, a, b)


def test_sweep_executor_warp_is_refused_in_one_line_when_it_cannot_run(tmp_path):
    """Without mujoco_warp: one line naming the install; with it: a sweep over the foot radius
    (not a per-world setting) is refused before any point runs. Exit 2, nothing left behind."""
    sweep = {
        "name": "warp_refused", "gait": str(ROOT / "gaits" / "optimized_resolved.json"),
        "experiment": {"kind": "footstrike", "lead_s": 0.02},
        "base": {"preset": "validation"}, "grid": {"foot_radius": [0.002, 0.004]},
    }
    path = tmp_path / "warp_refused.json"
    path.write_text(json.dumps(sweep))
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "hzd_mj.sweep", str(path), "--out", str(out), "--executor", "warp", "--quiet"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: --executor warp:"), proc.stderr
    assert ("mujoco_warp is not usable" in lines[0]) == (WARP is not None), lines[0]
    assert not out.exists()
