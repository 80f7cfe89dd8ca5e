"""The ablation ladder (engine.experiments.ablation): counterfactual walks, each with one ingredient turned
toward the HZD ideal, and what it measures.

Oracles: the settings each ablation must change (and nothing else); an exact linear law for
the tau extrapolation; Shapley's efficiency (shares add up to the whole) on a value function
with a known answer; the hold of the torque in MuJoCo's own tick log; the footstrikes of a walk
that keeps no tick log are those of the same walk that keeps it (bit for bit); the ladder on a
short walk: the soft footstrike dominates, and the ideal comes close to the HZD orbit.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from hzd_mj.engine.experiments import ablation
from hzd_mj.engine.mujoco import mjcf
from hzd_mj.engine.walk import walker
from hzd_mj.engine.settings import settings_from
from hzd_mj.errors import SpecError

BASE = settings_from("validation")


def test_each_ablation_changes_only_its_ingredient():
    w = ablation.Walk
    assert ablation.changed(BASE, ablation.variant_settings(BASE, w(frozenset()))) == {}
    assert ablation.changed(BASE, ablation.variant_settings(BASE, w(frozenset({"control_every_step"})))) == {"control_dt": BASE.timestep}
    assert ablation.changed(BASE, ablation.variant_settings(BASE, w(frozenset({"small_foot"})))) == {"foot_radius": ablation.SMALL_FOOT_RADIUS}
    assert ablation.changed(BASE, ablation.variant_settings(BASE, w(frozenset({"fine_timestep"})))) == {"timestep": BASE.timestep / 4}
    assert ablation.changed(BASE, ablation.variant_settings(BASE, w(frozenset({"law_through_footstrike"})))) == {
        "hold_torque_through_footstrike": True}
    rigid = ablation.variant_settings(BASE, w(frozenset(), 0.25))
    assert rigid.solref[0] / rigid.timestep == pytest.approx(BASE.solref[0] / BASE.timestep, rel=1e-12)  # h / tau fixed
    assert rigid.solref[1] == BASE.solref[1] and rigid.control_dt == BASE.control_dt
    ideal = ablation.variant_settings(BASE, w(frozenset(n for n in ablation.ABLATIONS if n != "rigid_impact"), 0.25))
    assert ideal.control_dt == BASE.timestep  # every physics step of the base walk, a whole number of the finer steps
    assert ideal.substeps == 16 and ideal.timestep == pytest.approx(BASE.timestep / 16)


def test_the_walks_of_a_ladder():
    singles = ablation.ablation_walks("singles")
    assert len(singles) == 10 and singles[0] == ablation.Walk(frozenset())
    assert len(set(singles)) == len(singles)
    every = ablation.ablation_walks("all")
    assert len(every) == 16 * len(ablation.RIGID_TAU_SCALES) and set(singles) <= set(every)
    cost = ablation.estimate_cost(BASE, 0.739, 24, "singles")
    assert cost["walks"] == 10 and cost["physics_steps"] > 10 * 24 * 0.739 / BASE.timestep


def test_the_ladder_refuses_what_it_cannot_ablate():
    assert "solref" in ablation.problem(settings_from("validation", solref=(-1e6, -1e3)))
    assert "coarse_timestep" in ablation.problem(settings_from("validation", coarse_timestep=1e-4))
    assert ablation.problem(settings_from("validation", control_dt=BASE.timestep)) is not None
    assert ablation.problem(BASE) is None


def test_the_rigid_extrapolation_recovers_an_exact_linear_law():
    rng = np.random.default_rng(0)
    x = np.array(ablation.RIGID_TAU_SCALES)
    exact = ablation.extrapolate(x, -0.001 - 0.037 * x, [1e-4] * 3)
    assert exact["value"] == pytest.approx(-0.001, abs=1e-12) and exact["max_residual"] < 1e-12
    hits = 0
    for _ in range(200):
        ex = ablation.extrapolate(x, -0.001 - 0.037 * x + 1e-4 * rng.normal(size=3), [1e-4] * 3)
        hits += abs(ex["value"] + 0.001) <= 2 * ex["uncertainty"]
    assert hits >= 170  # about 95 % within 2 sigma
    scattered = ablation.extrapolate(x, -0.001 - 0.037 * x + np.array([0.0, 2e-3, 0.0]), [1e-5] * 3)
    assert scattered["uncertainty"] > 1e-4  # inflated by the residual, not the stated sigmas


def test_shapley_shares_add_up_and_split_an_interaction_evenly():
    names = ablation.ABLATIONS
    weights = dict(zip(names, (1.0, 2.0, 3.0, 4.0, 5.0)))

    def value(on):  # gap: additive effects, plus an interaction between the first two
        g = 20.0 - sum(weights[n] for n in on)
        if {names[0], names[1]} <= on:
            g -= 0.6
        return g, 0.0, None

    share = ablation._shapley(value)
    assert sum(share.values()) == pytest.approx(value(frozenset())[0] - value(frozenset(names))[0], abs=1e-12)
    assert share[names[0]] == pytest.approx(1.3) and share[names[1]] == pytest.approx(2.3) and share[names[4]] == pytest.approx(5.0)


def test_shares_are_confirmed_only_within_the_tolerance():
    abl = {"control_every_step": {"effect": -0.0009, "effect_uncertainty": 0.0001},
           "rigid_impact": {"effect": -0.037, "effect_uncertainty": 0.0002},
           "small_foot": {"effect": -0.004, "effect_uncertainty": 0.0001}}
    budget = {"available": True, "contributions": {"control_sampling": -0.0023, "impact_transient": -0.033, "impact_ratio": -0.0035,
                                                   "stance_contact": -0.0037}}
    ties = {t["share"]: t for t in ablation.tie_to_budget(abl, budget)}
    assert ties["control_sampling"]["status"] == "by definition"  # 0.14 points apart
    assert ties["soft_footstrike"]["status"] == "confirmed by experiment"  # -3.65 vs -3.7
    assert ties["stance_contact"]["agrees"] and ties["stance_contact"]["tolerance"] == ablation.AGREEMENT_PP
    assert ablation.tie_to_budget(abl, {"available": False}) == []


@pytest.fixture(scope="module")
def short_walks(opt):
    """Two footstrikes of the optimized gait with and without the hold, tick logs kept."""
    g, zd, q, dq = opt
    from hzd_mj.hzd.controller import ControllerParams
    from hzd_mj.model.params import BipedParams

    params, gains = BipedParams(), ControllerParams()
    out = {}
    for hold in (False, True):
        st = settings_from("validation", hold_torque_through_footstrike=hold)
        model = mjcf.build_model(params, st)
        out[hold] = walker.walk(model, g, gains, params, st, q, dq, 2, zd.period_s)
    return out


@pytest.mark.slow
def test_the_held_torque_is_the_last_one_before_contact(short_walks):
    result = short_walks[True]
    assert not result.fell and result.steps_completed == 2
    t, ctrl = result.log["t"], result.log["ctrl"]
    for s in result.strikes:
        during = (t > s.t_contact) & (t <= s.t_transient_end)
        before = np.flatnonzero(t <= s.t_contact)[-1]
        assert np.count_nonzero(during) >= 1
        assert np.all(ctrl[during] == ctrl[before])  # held, bit for bit
        if s is not result.strikes[-1]:  # the walk ends with its last footstrike
            after = np.flatnonzero(t > s.t_transient_end)[0]
            assert np.any(ctrl[after] != ctrl[before])  # the law runs again after the transient
    plain = short_walks[False]
    s = plain.strikes[0]
    t, ctrl = plain.log["t"], plain.log["ctrl"]
    during = (t > s.t_contact) & (t <= s.t_transient_end)
    assert np.any(ctrl[during] != ctrl[np.flatnonzero(t <= s.t_contact)[-1]])  # the law reacts when not held


@pytest.mark.slow
def test_a_walk_without_its_tick_log_has_the_same_footstrikes(opt):
    g, zd, q, dq = opt
    from hzd_mj.hzd.controller import ControllerParams
    from hzd_mj.model.params import BipedParams

    params, gains = BipedParams(), ControllerParams()
    models = [mjcf.build_model(params, BASE) for _ in range(2)]
    starts = [walker.Start(tuple(q), tuple(dq), 2, tick_log=keep) for keep in (True, False)]
    kept, bare = walker.run_fleet(models, [BASE, BASE], starts, g, gains, params, zd.period_s, "batch", 2)
    assert len(bare.log["t"]) == 0 and len(kept.log["t"]) > 100
    assert [s.t_contact for s in bare.strikes] == [s.t_contact for s in kept.strikes]
    assert np.array_equal(bare.strikes[-1].qvel_pre, kept.strikes[-1].qvel_pre)


def test_run_ablation_refuses_in_one_line(opt):
    g, zd, q, dq = opt
    from hzd_mj.hzd.controller import ControllerParams
    from hzd_mj.model.params import BipedParams

    with pytest.raises(SpecError, match="coarse_timestep"):
        ablation.run_ablation(zd, ControllerParams(), BipedParams(), settings_from("validation", coarse_timestep=1e-4), footstrikes=2)


@pytest.mark.slow
def test_the_ladder_on_a_short_walk(opt):
    """Six footstrikes (not converged: the effects are the transient's, and flagged so): the
    soft footstrike's duration is most of the gap, and with every ingredient ablated the walk
    is within half a point of the HZD orbit."""
    g, zd, q, dq = opt
    from hzd_mj.hzd.controller import ControllerParams
    from hzd_mj.model.params import BipedParams

    out = ablation.run_ablation(zd, ControllerParams(), BipedParams(), BASE, footstrikes=6)
    assert out["base"]["gap"] < -0.03 and not out["base"]["converged"]
    assert out["rigid_impact"]["effect"] < -0.02 and abs(out["rigid_impact"]["effect"]) > 0.6 * abs(out["base"]["gap"])
    assert abs(out["rigid_limit"]) < 0.005
    assert out["ideal"]["effect"] == pytest.approx(out["base"]["gap"] - out["rigid_limit"], abs=1e-15)
    assert out["interaction"] == pytest.approx(out["ideal"]["effect"] - out["sum_of_single_effects"], abs=1e-15)
    for name in ablation.ABLATIONS:
        e = out[name]
        assert math.isfinite(e["effect"]) and e["effect_uncertainty"] > 0
    assert len(out["walks"]) == 10 and out["cost"]["physics_steps"] > 0


@pytest.mark.slow
def test_run_with_ablation_writes_its_section(tmp_path):
    """``python -m hzd_mj.run GAIT --ablation``: the cost printed before the ladder starts, the
    metrics keys the issue names, the figure, and the report's section before the budget's."""
    import json
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    out = tmp_path / "r"
    proc = subprocess.run([sys.executable, "-m", "hzd_mj.run", str(root / "gaits" / "optimized.json"), "--ablation", "--steps", "4",
                           "--no-video", "--out", str(out)], capture_output=True, text=True, timeout=900, cwd=tmp_path)
    assert proc.returncode in (0, 1), proc.stderr[-2000:]
    assert "ablation ladder (singles): 10 MuJoCo walks of 4 footstrikes" in proc.stderr and "estimated" in proc.stderr
    m = json.loads((out / "metrics.json").read_text(), parse_constant=lambda c: pytest.fail(f"{c} in metrics.json"))
    a = m["mujoco"]["ablation"]
    for name in ("base", *ablation.ABLATIONS, "ideal"):
        assert {"gap", "gap_uncertainty", "effect", "effect_uncertainty", "footstrikes", "converged", "settings"} <= set(a[name]), name
    assert a["shapley"] is None and "rigid_limit" in a and "rigid_limit_uncertainty" in a
    assert a["control_every_step"]["settings"] == {"control_dt": 2.5e-5}
    assert not a["base"]["converged"]  # four footstrikes: the transient, and said so
    assert (out / "ablation.png").is_file()
    report = (out / "report.md").read_text()
    assert report.index("What each ingredient does, by experiment") < report.index("Gait-level budget")
    assert "by experiment [points]" in proc.stdout


@pytest.mark.slow
@pytest.mark.parametrize("mujoco, field", [({"coarse_timestep": 1e-4}, "mujoco.coarse_timestep"),
                                            ({"solref": [-1e6, -1e3]}, "mujoco.solref")])
def test_run_refuses_an_ablation_it_cannot_walk_before_any_work(tmp_path, mujoco, field):
    import json
    import subprocess
    import sys

    gait = tmp_path / "g.json"
    gait.write_text(json.dumps({"name": "g", "gait": {"bezier": {"theta_plus": 0.3, "theta_minus": -0.3, "q2": [0.6, 0.6, 0.6, 0.6],
                                                                  "q3": [3.2, 3.2, 3.2, 3.2]}}, "mujoco": mujoco}))
    proc = subprocess.run([sys.executable, "-m", "hzd_mj.run", str(gait), "--ablation", "--out", str(tmp_path / "r")],
                          capture_output=True, text=True, timeout=120, cwd=tmp_path)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1 and lines[0].startswith(f"error: {field}"), proc.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["g.json"]
