"""What a reader of a run relies on: verdicts and exit codes agree, checks have tolerances, the
figures show what matters (stance force at its scale, breaks at footstrikes, no legend over
data), the slow motion resolves the footstrike, the schemas agree with the parsers, the replay
loads and steps, and the report has a table of contents and relative video links."""

from __future__ import annotations

import dataclasses

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hzd_mj.errors import SpecError
from hzd_mj.hzd.gait import IMPACT_INVARIANCE_TOL
from hzd_mj.product.figures import plots
from hzd_mj.product.input.gait_file import load_spec, parse_spec
from hzd_mj.product.report import document, verdicts
from hzd_mj.product.report.reader import RunFolder, load_run
from hzd_mj.records.metrics import BudgetContributions, GaitBudget, Metrics
from hzd_mj.tolerances import MUJOCO_SINK_TOL_M
from hzd_mj.product.run import pipeline

ROOT = Path(__file__).resolve().parents[1]
RECORDED = sorted((ROOT / "tests" / "recorded").glob("*.metrics.json"))


def _impact(**fields):
    """A recorded footstrike's record (the optimized gait's first) with ``fields`` changed."""
    m = Metrics.from_dict(json.loads((ROOT / "tests" / "recorded" / "optimized.metrics.json").read_text()))
    return dataclasses.replace(m.mujoco.impacts[0], **fields)


# ---------------------------------------------------------------------------------------------
# Verdicts and exit codes


@pytest.mark.parametrize("path", RECORDED, ids=[p.name.split(".")[0] for p in RECORDED])
def test_every_fail_verdict_is_a_failed_check(path):
    """On every shipped gait's recorded metrics: a FAIL verdict has a failed check behind it
    (so exit 1), and every WARN says why it is not a FAIL."""
    m = json.loads(path.read_text())
    found = verdicts.verdicts(Metrics.from_dict(m))
    failed = [c for c in m["checks"] if not c["passed"]]
    backed = {c.get("verdict") for c in failed}
    for v in found:
        if v.status == "bad" and v.label != "Check failed":
            assert v.label in backed, (v, failed)
        if v.status == "warn":
            assert "WARN, not FAIL" in v.text, v
    assert bool(failed) == any(v.status == "bad" for v in found)


def _with_summary(**summary) -> dict:
    m = json.loads((ROOT / "tests" / "recorded" / "optimized.metrics.json").read_text())
    m["mujoco"]["summary"].update(summary)
    return m


def test_mujoco_sinking_has_its_own_tolerance_and_names_a_drifting_hip_for_what_it_is():
    """A stance foot that ends each stance deeper sinks (FAIL); a hip that drifts while the
    penetration does not grow is a gait still changing (WARN); the shipped walk is OK."""
    tol = MUJOCO_SINK_TOL_M
    ok = verdicts.mujoco_sinking_verdict(Metrics.from_dict(_with_summary()))
    assert ok.status == "ok" and "no sinking" in ok.text
    sinks = verdicts.mujoco_sinking_verdict(Metrics.from_dict(_with_summary(end_penetration_growth_per_step_m=5 * tol)))
    assert sinks.status == "bad" and sinks.text.startswith("sinks")
    drifts = verdicts.mujoco_sinking_verdict(Metrics.from_dict(_with_summary(end_penetration_growth_per_step_m=0.0, hip_drift_per_step_m=-79.4e-6)))
    assert drifts.status == "warn" and "WARN, not FAIL" in drifts.text and "still converging" in drifts.text
    none = verdicts.mujoco_sinking_verdict(Metrics.from_dict(_with_summary(end_penetration_growth_per_step_m=None)))
    assert none.status == "na"
    default = json.loads((ROOT / "tests" / "recorded" / "optimized_mujoco_default.metrics.json").read_text())
    assert verdicts.mujoco_sinking_verdict(Metrics.from_dict(default)).status == "warn"  # its hip moves 79 µm per step before it falls


def test_a_budget_share_whose_sign_is_not_its_energy_gain_says_why():
    """The budget table splits each share into its part through E and its timing at equal E
    (engine/experiments/budget.py adds the two), so a share against its E gain's sign is explained."""
    from hzd_mj.product.report.report import budget_timing_parts

    b = GaitBudget(available=True, converged_period_s=0.705, period_gap_measured=-0.0461, head_start_s=0.00212,
                   stance_timing_s=-0.000245, sampling_time_s=-4.9e-5)
    parts = budget_timing_parts(b)
    t_star = 0.705 / (1 - 0.0461)
    assert parts["impact_transient"] == pytest.approx(-0.00212 / t_star)
    assert parts["stance_contact"] == pytest.approx(-0.000245 / t_star)
    assert parts["impact_ratio"] == 0.0
    assert budget_timing_parts(GaitBudget(available=False)) == {}


def test_verdict_checks_add_a_failed_check_for_an_unbacked_fail():
    m = json.loads((ROOT / "tests" / "recorded" / "optimized.metrics.json").read_text())
    m["mujoco"]["summary"]["worst_velocity_error"] = 0.5  # as if a footstrike were 50 % off
    m["mujoco"]["impacts_within_tolerance"] = False
    checks = [c for c in Metrics.from_dict(m).checks if c.verdict != "MuJoCo vs ideal impact"]
    added = pipeline.verdict_checks(m, checks)
    assert [c.verdict for c in added] == ["MuJoCo vs ideal impact"] and not added[0].passed
    assert added[0].detail.startswith("outside tolerance: post-impact velocity error worst 50 %")
    assert pipeline.verdict_checks(m, checks + added) == []


def _non_invariant_gait() -> dict:
    raw = json.loads((ROOT / "gaits" / "optimized_resolved.json").read_text())
    raw["name"] = "not_invariant"
    raw["gait"]["bezier"]["q2"][1] += 0.2  # a1 no longer follows from the impact map
    return raw


@pytest.mark.slow
def test_non_invariant_bezier_gait_fails_and_its_zero_dynamics_are_not_verdicts(tmp_path):
    spec = parse_spec(_non_invariant_gait())
    outcome = pipeline.run(spec, tmp_path, pipeline.Options(steps=2, mujoco=False, video=False))
    m = outcome.metrics
    assert m["gait"]["impact_invariance_residual"] > IMPACT_INVARIANCE_TOL
    assert outcome.exit_code == 1
    by_label = {v.label: v for v in verdicts.verdicts(Metrics.from_dict(m))}
    assert by_label["Impact invariance"].status == "bad"
    assert by_label["Zero-dynamics fixed point"].status == "na"
    assert by_label["Physical gait"].status == "na"
    assert any(c.get("verdict") == "Impact invariance" and not c["passed"] for c in m["checks"])


def test_friction_check_has_a_tolerance():
    """An active friction constraint sits at mu to the optimizer's tolerance; that is not a failure,
    but a ratio clearly above mu is. (The optimized gait's peak |Ft|/Fn is 0.537, so mu is set just
    below it: by 1e-12 relative, inside FRICTION_TOL = 1e-9, and by 1e-6, outside.)"""
    from hzd_mj.hzd import zero_dynamics
    from hzd_mj.product.input.gait_file import resolve_gait
    from hzd_mj.product.run.metrics import FRICTION_TOL, zero_dynamics_metrics

    spec = load_spec(ROOT / "gaits" / "optimized.json")
    zd = zero_dynamics.analyze(resolve_gait(spec.gait, spec.model).gait, spec.model)
    peak = zero_dynamics_metrics(zd, 0.6)["max_friction_ratio"]
    assert 1e-12 < FRICTION_TOL < 1e-6
    inside = zero_dynamics_metrics(zd, peak / (1 + 1e-12))
    assert inside["physical"] and inside["physical_reasons"] == []
    outside = zero_dynamics_metrics(zd, peak / (1 + 1e-6))
    assert not outside["physical"] and "friction cone" in outside["physical_reasons"][0]


def test_the_physical_verdict_quotes_the_reasons_the_run_stored():
    """The verdict reads metrics.json's stored reasons (zero_dynamics.physical_reasons), word for
    word; it does not recompute them."""
    m = json.loads((ROOT / "tests" / "recorded" / "seed_phase_guard.metrics.json").read_text())
    v = verdicts.physical_verdict(Metrics.from_dict(m))
    assert v.status == "bad" and v.text == "no: " + "; ".join(m["zero_dynamics"]["physical_reasons"])
    m["zero_dynamics"]["physical_reasons"] = ["a stored reason"]
    assert verdicts.physical_verdict(Metrics.from_dict(m)).text == "no: a stored reason"


def test_optimized_gait_meets_its_physical_constraints_on_a_dense_grid():
    """Denser than the optimizer's dense grid (801) and the check's: 20001 phases."""
    from hzd_mj.hzd import zero_dynamics
    from hzd_mj.product.input.gait_file import resolve_gait
    from hzd_mj.product.run.metrics import GROUND_TOL_M

    spec = load_spec(ROOT / "gaits" / "optimized.json")
    gait = resolve_gait(spec.gait, spec.model).gait
    zd = zero_dynamics.analyze(gait, spec.model)
    orb = zero_dynamics.orbit_at(zd, np.linspace(0.0, 1.0, 20001))
    fn, ft = orb.ground_force[:, 1], orb.ground_force[:, 0]
    assert fn.min() > 0.05 * spec.model.total_mass * spec.model.g * (1 - 1e-6)
    assert np.max(np.abs(ft) / fn) <= 0.6 * (1 + 1e-9)
    assert orb.swing_foot[1:-1, 1].min() >= -GROUND_TOL_M


# ---------------------------------------------------------------------------------------------
# Figures: what a reader relies on


def test_ground_force_axis_shows_the_stance_force(captured, tmp_path):
    t = np.arange(0.0, 3.0, 1e-3)
    fn = 300 + 40 * np.sin(2 * np.pi * t)
    strike = np.zeros(len(t), bool)
    for ts in (0.7, 1.4, 2.1):
        k = np.flatnonzero((t >= ts) & (t <= ts + 4e-3))
        fn[k[1]] = 16600.0  # a 1 ms sample inside the transient
        strike[k] = True
    force = np.column_stack([0.2 * fn, fn])
    plots.ground_force(t, force, 0.6, tmp_path / "f.png", clip=strike)
    ax = captured[0].axes[0]
    lo, hi = ax.get_ylim()
    assert 340 < hi < 1000, (lo, hi)  # the stance force fills the axis; 16.6 kN does not set it
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert any("clipped" in s for s in labels), labels


def test_phase_portrait_breaks_at_footstrikes(captured, tmp_path):
    from hzd_mj.hzd import zero_dynamics
    from hzd_mj.product.input.gait_file import resolve_gait

    spec = load_spec(ROOT / "gaits" / "optimized_resolved.json")
    zd = zero_dynamics.analyze(resolve_gait(spec.gait, spec.model).gait, spec.model)
    s = np.linspace(0, 1, 200)
    segments = [(zd.gait.theta(s), zd.dtheta(s) * (1 + 0.01 * k)) for k in range(3)]
    plots.phase_portrait(np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, int), zd, tmp_path / "p.png",
                         others=[("MuJoCo", segments)])
    ax = captured[0].axes[0]
    dashed = [ln for ln in ax.get_lines() if ln.get_linestyle() == "--"]
    assert len(dashed) == 3  # one line per stance
    for ln in dashed:  # and none jumps from one stance's end to the next one's start
        x, y = ln.get_xdata(), ln.get_ydata()
        assert np.max(np.hypot(np.diff(x), np.diff(y))) < 0.05


def test_impact_comparison_legend_covers_no_point_and_ticks_are_whole(captured, tmp_path):
    rng = np.random.default_rng(0)
    impacts = [_impact(index=k, velocity_error=0.007 + 0.001 * rng.random(), velocity_error_two_contact=0.007,
                       velocity_error_closed_loop=0.15, energy_loss_ratio=0.9968) for k in range(1, 21)]
    plots.impact_comparison(impacts, tmp_path / "i.png")
    ax1, ax2 = captured[0].axes[0], captured[0].axes[2]  # the middle panel is the closed loop's (tests/test_plots.py)
    markers = [ln for ln in ax1.get_lines() if ln.get_marker() not in ("None", None, "")]
    leg = ax1.get_legend().get_window_extent()
    for ln in markers:
        xy = ax1.transData.transform(np.column_stack([ln.get_xdata(), ln.get_ydata()]))
        inside = (xy[:, 0] >= leg.x0) & (xy[:, 0] <= leg.x1) & (xy[:, 1] >= leg.y0) & (xy[:, 1] <= leg.y1)
        assert not np.any(inside)
    ticks = [t for t in ax1.get_xticks() if ax1.get_xlim()[0] <= t <= ax1.get_xlim()[1]]
    assert all(float(t).is_integer() for t in ticks), ticks
    lo, hi = ax2.get_ylim()  # the energy-ratio bars: deviation from 1 in %, at their own scale
    assert hi - lo < 5


@pytest.mark.slow
def test_step_overlay_scales_torques_to_the_stance(captured, tmp_path):
    t = np.linspace(0, 0.7, 701)
    def step(k, spike):
        torque = np.column_stack([50 * np.sin(6 * t), 20 * np.cos(6 * t)])
        torque[1] = spike
        return {"index": k, "t": t, "q": np.column_stack([t, t, t]), "torque": torque, "force": np.column_stack([0 * t, 300 + 0 * t])}
    plots.step_overlay([step(1, -900.0), step(2, -300.0)], None, tmp_path / "s.png", "test")
    stance_torque_ax = captured[0].axes[3]
    lo, hi = stance_torque_ax.get_ylim()
    assert -80 < lo < -50 and 50 < hi < 80, (lo, hi)
    assert "clipped" in captured[0]._suptitle.get_text()


def test_slowmo_resolves_the_footstrike():
    from hzd_mj.product.figures.render import SLOWMO_FRAME_S, SLOWMO_WINDOW_S, slowmo_times

    tc, te = 1.0, 1.0034  # a 3.4 ms transient
    times = slowmo_times(tc, te, 20.0, 30.0)
    inside = times[(times >= tc) & (times <= te)]
    assert len(inside) >= 60  # the transient spans dozens of frames (it spanned two at 20x)
    assert np.allclose(np.diff(inside), SLOWMO_FRAME_S)
    assert times[0] == pytest.approx(tc - SLOWMO_WINDOW_S[0]) and times[-1] == pytest.approx(tc + SLOWMO_WINDOW_S[1], abs=2e-3)
    assert np.all(np.diff(times) > 0)


def test_slowmo_of_a_transient_that_never_settles_is_bounded():
    """A bouncing footstrike (a transient of 60 ms) shows at most SLOWMO_MAX_FINE_FRAMES fine
    frames, and nothing after the walk's last sample (a walk that falls just after it)."""
    from hzd_mj.product.figures.render import SLOWMO_FRAME_S, SLOWMO_MAX_FINE_FRAMES, slowmo_times

    tc = 1.0
    times = slowmo_times(tc, tc + 0.06, 20.0, 30.0)
    fine = np.count_nonzero(np.isclose(np.diff(times), SLOWMO_FRAME_S))
    assert SLOWMO_MAX_FINE_FRAMES - 2 <= fine <= SLOWMO_MAX_FINE_FRAMES
    assert len(times) < SLOWMO_MAX_FINE_FRAMES + 70  # the coarse part: 0.1 s at 20x and 30 fps is 60 frames
    short = slowmo_times(tc, tc + 0.06, 20.0, 30.0, t_last=tc + 0.004)
    assert short[-1] <= tc + 0.004 + 1e-12 and len(short) <= 0.03 * 20 * 30 + 0.005 / SLOWMO_FRAME_S + 2


def test_force_bars_grow_with_the_force_and_are_never_clipped():
    """One body weight draws BAR_PER_WEIGHT; 2.2 and 78.6 weights (the validation walk's stance
    peak and the default contact's footstrike) draw clearly different lengths, continuous at 1."""
    from hzd_mj.product.figures.render import BAR_PER_WEIGHT, bar_length

    w = 343.0
    assert bar_length(w, w) == pytest.approx(BAR_PER_WEIGHT)
    assert bar_length(0.5 * w, w) == pytest.approx(0.5 * BAR_PER_WEIGHT)
    assert bar_length(w * (1 + 1e-9), w) == pytest.approx(BAR_PER_WEIGHT)
    assert bar_length(10 * w, w) == pytest.approx(2 * BAR_PER_WEIGHT)
    a, b = bar_length(2.2 * w, w), bar_length(78.6 * w, w)
    assert b - a > 0.4 and b < 1.6  # both visible, the larger one still inside a 1.7 m frame
    forces = np.linspace(1.0, 200 * w, 500)
    assert np.all(np.diff([bar_length(f, w) for f in forces]) > 0)


# ---------------------------------------------------------------------------------------------
# Schemas: generated from the parsers' key lists, and in agreement with them


def _validator(name):
    jsonschema = pytest.importorskip("jsonschema")
    from hzd_mj.product.input import schema

    shipped = json.loads((schema.SCHEMA_DIR / name).read_text())
    generated = schema.gait_schema() if name.startswith("gait") else schema.sweep_schema()
    assert shipped == generated, "regenerate: python -m hzd_mj.product.input.schema --write"
    jsonschema.Draft202012Validator.check_schema(shipped)
    return jsonschema.Draft202012Validator(shipped)


def test_gait_schema_accepts_every_shipped_gait_and_every_file_the_parser_accepts():
    v = _validator("gait.schema.json")
    for path in sorted((ROOT / "gaits").glob("*.json")):
        raw = json.loads(path.read_text())
        if raw.get("robot", "biped3") != "biped3":  # a described robot's: robot_gait.schema.json (tests/test_robot_run.py)
            assert list(v.iter_errors(raw)), path.name
            continue
        assert not list(v.iter_errors(raw)), path.name
        assert not list(v.iter_errors({"$schema": "../hzd_mj/schemas/gait.schema.json", **raw}))
        parse_spec({"$schema": "../hzd_mj/schemas/gait.schema.json", **raw})  # the parser takes $schema too


def test_gait_schema_is_never_stricter_than_the_parser_on_the_bad_input_catalog():
    """Every file the schema rejects, the parser rejects; the structural errors (unknown keys,
    wrong types, missing gait) both reject. The spec-cli catalog is the bad-input catalog."""
    sys.path.insert(0, str(ROOT / "tests"))
    from test_spec_cli import BAD_SPECS

    v = _validator("gait.schema.json")
    catalog = [raw for raw, _ in BAD_SPECS]
    assert len(catalog) >= 20
    structural = 0
    for raw in catalog:
        schema_rejects = bool(list(v.iter_errors(raw))) if not _has_nan(raw) else True
        if schema_rejects:
            structural += 1
            with pytest.raises(SpecError):
                from hzd_mj.product.input.gait_file import resolve_gait

                spec = parse_spec(raw)
                resolve_gait(spec.gait, spec.model)
    assert structural >= 15  # the schema catches most of the catalog


def _has_nan(raw) -> bool:
    return "nan" in json.dumps(raw).lower() or "infinity" in json.dumps(raw).lower()


def test_sweep_schema_accepts_every_shipped_sweep():
    v = _validator("sweep.schema.json")
    for path in sorted((ROOT / "sweeps").glob("*.json")):
        assert not list(v.iter_errors(json.loads(path.read_text()))), path.name
    assert list(v.iter_errors({"gait": "g.json", "experiment": {"kind": "crawl"}}))
    assert list(v.iter_errors({"gait": "g.json", "experiment": {"kind": "walk"}, "grid": {"timeconstant": [1e-3]}}))


# ---------------------------------------------------------------------------------------------
# The report: table of contents, videos linked relatively


def test_report_has_a_table_of_contents_and_relative_video_links(tmp_path):
    doc = document.Doc("t")
    doc.h(1, "Title")
    for name in ("Verdicts", "What was run", "Figures", "Videos"):
        doc.h(2, name)
    doc.video("mujoco.mp4", "the walk")
    html = document.render_html(doc)
    assert '<nav class="toc">' in html and 'href="#what-was-run"' in html and 'id="what-was-run"' in html
    assert 'src="mujoco.mp4"' in html  # relative: plays wherever the folder is moved
    md = document.render_md(doc)
    assert "1. [Verdicts](#verdicts)" in md


# ---------------------------------------------------------------------------------------------
# Replay: what can be tested headless


@pytest.mark.slow
def test_replay_loads_and_steps_a_run_and_survives_the_folder_moving(tmp_path):
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "hzd_mj.run", str(ROOT / "gaits" / "optimized.json"), "--out", str(out), "--steps", "3",
           "--no-video", "--quiet"]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=tmp_path, timeout=600)
    assert proc.returncode == 0, proc.stderr
    moved = tmp_path / "elsewhere" / "run"
    moved.parent.mkdir()
    shutil.move(str(out), str(moved))
    from hzd_mj.product.report.replay import load_replay

    replay = load_replay(moved)
    traj = np.load(moved / "trajectory_mujoco.npz")
    assert replay.frames == len(traj["t"]) and replay.strikes >= 3
    k = replay.frame_at(float(traj["t"][-1]) / 2)
    data = replay.show(k)
    assert np.array_equal(data.qpos, traj["qpos"][k])
    # the recorded stance foot is on the ground in the replayed kinematics (within its penetration)
    feet = [data.site_xpos[i][2] for i in range(replay.model.nsite) if "foot" in replay.model.site(i).name]
    assert feet and min(feet) > -2e-3
    check = subprocess.run([sys.executable, "-m", "hzd_mj.replay", str(moved), "--check"], capture_output=True, text=True, timeout=300)
    assert check.returncode == 0 and "load and step" in check.stdout, check.stderr
    html = (moved / "report.html").read_text()
    assert "<nav" in html
    no_display = subprocess.run([sys.executable, "-m", "hzd_mj.replay", str(moved)], capture_output=True, text=True, timeout=120,
                                env={k: v for k, v in __import__("os").environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")})
    assert no_display.returncode == 2 and "--web" in no_display.stderr and no_display.stderr.count("\n") == 1


@pytest.mark.slow
def test_replay_of_a_folder_without_a_mujoco_walk_is_one_line(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "hzd_mj.replay", str(tmp_path), "--check"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "biped3_run.xml" in proc.stderr


# ---------------------------------------------------------------------------------------------
# Convergence: a walk too short for its limit cycle says so, and no NaN reaches a figure or a verdict

NOT_CONVERGED = {"available": False, "reason": "the walk has not converged to its limit cycle (walk at least 16 footstrikes)",
                 "converged": False, "steps_to_converge": None, "convergence_rate": None, "convergence_rate_uncertainty": None,
                 "convergence_rate_assumed": 0.69, "footstrikes_needed": 16, "footstrikes": 6, "period_gap_extrapolated": -0.041,
                 "period_gap_extrapolated_uncertainty": 0.009, "transient_median_period_gap": -0.03}
BOUNCING = {**NOT_CONVERGED, "converged": True, "steps_to_converge": 9, "convergence_rate": 0.7, "convergence_rate_uncertainty": 0.01,
            "convergence_rate_assumed": None, "footstrikes": 20, "footstrikes_needed": 12,
            "reason": "the analytic closed loop does not reach the end of the step from MuJoCo's post-footstrike states "
                      "(zeta_end_analytic not finite): the walk bounces or falls off the orbit"}


def _with_budget(budget: dict | None) -> dict:
    m = json.loads((ROOT / "tests" / "recorded" / "optimized.metrics.json").read_text())
    m["mujoco"]["gait_budget"] = budget
    return m


def _no_nan(text: str) -> None:
    import re

    text = re.sub(r"data:[^\"')\s]+", "", text)  # embedded figures
    assert not re.search(r"\b(nan|inf)\b", text, re.IGNORECASE), [ln for ln in text.splitlines() if re.search(r"\b(nan|inf)\b", ln, re.I)]


@pytest.mark.parametrize("budget", [NOT_CONVERGED, BOUNCING], ids=["not_converged", "bouncing"])
def test_a_walk_without_a_budget_says_why_and_is_never_called_the_limit_cycle(tmp_path, budget):
    from hzd_mj.product.report import report
    from hzd_mj.product.run import summary

    m = _with_budget(budget)
    v = verdicts.gait_level_verdict(Metrics.from_dict(m))
    assert "limit cycle" not in v.label and "closure" not in v.text.replace("no closure verdict", "")
    if budget["converged"]:
        assert v.status == "na" and "budget n/a" in v.text and "bounces" in v.text
    else:
        assert v.status == "warn" and "WARN, not FAIL" in v.text
        assert "not converged after 6 footstrikes: period gap extrapolated -4.10 ± 0.90 %" in v.text and "walk at least 16" in v.text
    table = summary.summary_table(m)
    assert "MuJoCo limit cycle" not in table
    assert ("not converged after 6 footstrikes" in table) != budget["converged"]
    _no_nan(table)
    (tmp_path / "metrics.json").write_text(json.dumps(m, allow_nan=False))
    html, md = report.write_report(tmp_path)
    text = md.read_text()
    assert "n/a: " in text and "-4.10 ± 0.90 %" in text
    assert ("not converged after 6 footstrikes" in text) != budget["converged"]
    _no_nan(text)
    _no_nan(html.read_text())


def test_a_converged_budget_says_after_how_many_footstrikes_and_at_what_rate():
    from hzd_mj.product.run import summary

    b = {"available": True, "converged": True, "steps_to_converge": 12, "convergence_rate": 0.6912, "convergence_rate_uncertainty": 0.0042,
         "period_gap_measured": -0.0464, "period_gap_measured_uncertainty": 0.0001, "speed_gap_measured": 0.0454, "closure": 0.0001,
         "contributions": {"impact_transient": -0.0331, "impact_ratio": -0.0103, "stance_contact": -0.0005,
                           "control_sampling": -0.0026, "residual": 0.0001}}
    m = _with_budget(b)
    v = verdicts.gait_level_verdict(Metrics.from_dict(m))
    assert v.status == "ok" and "converged after 12 footstrikes (rate 0.691 ± 0.0042)" in v.text
    assert "converged after 12 footstrikes (rate 0.691 ± 0.0042)" in summary.summary_table(m)


def test_the_budget_figure_is_not_drawn_without_a_budget_and_never_gets_nan_limits(captured, tmp_path):
    assert plots.gait_budget(GaitBudget.from_dict(NOT_CONVERGED), tmp_path / "b.png") is None and not captured
    nan = float("nan")
    b = GaitBudget(available=True, period_gap_measured=-0.04, period_gap_measured_uncertainty=nan, period_gap_predicted=nan, closure=nan,
                   contributions=BudgetContributions(impact_transient=-0.03, impact_ratio=nan, stance_contact=None, control_sampling=None,
                                                     residual=float("inf")))
    plots.gait_budget(b, tmp_path / "b.png")
    ax = captured[0].axes[0]
    assert np.all(np.isfinite(ax.get_ylim())) and "n/a" in ax.get_title()
    _no_nan(" ".join(t.get_text() for t in ax.texts) + ax.get_title())
    assert plots.gait_budget(dataclasses.replace(b, period_gap_measured=nan), tmp_path / "c.png") is None


@pytest.mark.slow
def test_figures_of_nan_data_keep_finite_axis_limits(captured, tmp_path):
    t = np.arange(0.0, 1.0, 1e-3)
    force = np.full((len(t), 2), np.nan)
    clip = np.zeros(len(t), bool)
    clip[100:105] = True
    plots.ground_force(t, force, 0.6, tmp_path / "f.png", clip=clip)
    plots.ground_force(t, force, float("nan"), tmp_path / "g.png")
    st = {"index": 1, "t": t, "q": np.full((len(t), 3), np.nan), "torque": np.full((len(t), 2), np.nan), "force": force}
    plots.step_overlay([st], None, tmp_path / "s.png", "nan")
    plots.poincare(np.array([0.69 + 0j]), float("nan"), np.array([np.nan, np.nan]), tmp_path / "p.png")
    plots.impact_comparison([_impact(index=1, velocity_error=None, velocity_error_two_contact=None,
                                     velocity_error_closed_loop=None, energy_loss_ratio=None)], tmp_path / "i.png")
    for fig in captured:
        for ax in fig.axes:
            assert np.all(np.isfinite(ax.get_xlim())) and np.all(np.isfinite(ax.get_ylim())), ax


def _walk(tmp_path, gait: str, preset: str, steps: int, monkeypatch) -> tuple[int, Path, list]:
    """The run CLI in-process (python -m hzd_mj.run GAIT --no-video) on a copy of a shipped gait with
    the given MuJoCo preset and footstrikes; every figure's axis limits and texts are checked
    for NaN as it is saved. Returns (exit code, run folder, figures saved)."""
    from hzd_mj.product.run import run as run_cli

    raw = json.loads((ROOT / "gaits" / gait).read_text())
    raw["name"] = f"{Path(gait).stem}_{preset}_{steps}"
    raw["mujoco"] = {"preset": preset, "steps": steps}
    path = tmp_path / "gait.json"
    path.write_text(json.dumps(raw))
    saved = []
    save = plots.save_figure

    def checked(fig, out, tight_box=False):
        fig.canvas.draw()
        for ax in fig.axes:
            assert np.all(np.isfinite(ax.get_xlim())) and np.all(np.isfinite(ax.get_ylim())), (out, ax)
            _no_nan(" ".join([ax.get_title(), *(t.get_text() for t in ax.texts)]))
        if fig._suptitle is not None:
            _no_nan(fig._suptitle.get_text())
        saved.append(Path(out).name)
        return save(fig, out, tight_box)

    monkeypatch.setattr(plots, "save_figure", checked)
    out = tmp_path / "run"
    code = run_cli.main([str(path), "--out", str(out), "--no-video", "--quiet"])
    return code, out, saved


def _strict_json(path: Path):
    def refuse(name):
        raise ValueError(f"{path.name} holds {name}")

    return json.loads(path.read_text(), parse_constant=refuse)


@pytest.mark.slow
@pytest.mark.parametrize("gait", ["optimized.json", "step_length.json"])
def test_a_physical_gait_on_mujoco_default_exits_with_its_verdict_and_a_complete_run_folder(tmp_path, monkeypatch, gait):
    """The crash of a 6-footstrike walk on MuJoCo's default contact (an internal error, exit 4, in
    the budget figure's NaN axis limits, and no run folder): now exit 1 (its footstrikes are far
    off the impact map, a failed check), a complete run folder and no NaN anywhere."""
    code, out, saved = _walk(tmp_path, gait, "mujoco_default", 6, monkeypatch)
    assert code == 1
    for name in ("metrics.json", "report.html", "report.md", "gait_resolved.json", "trajectory_mujoco.npz"):
        assert (out / name).is_file(), name
    m = _strict_json(out / "metrics.json")
    assert any(not c["passed"] for c in m["checks"])
    b = m["mujoco"]["gait_budget"]
    if b is not None and not b["available"]:
        assert "gait_budget.png" not in saved and not (out / "gait_budget.png").exists()
        assert b["reason"] and "contributions" not in b
    md = (out / "report.md").read_text()
    _no_nan(md)
    _no_nan((out / "report.html").read_text())


@pytest.mark.slow
def test_a_short_walk_is_reported_not_converged_with_its_extrapolation(tmp_path, monkeypatch, capsys):
    code, out, saved = _walk(tmp_path, "optimized.json", "validation", 5, monkeypatch)
    assert code == 0, capsys.readouterr().err
    m = _strict_json(out / "metrics.json")
    b = m["mujoco"]["gait_budget"]
    assert b["available"] is False and b["converged"] is False and b["steps_to_converge"] is None
    assert b["footstrikes"] == 5 and b["footstrikes_needed"] > 5
    assert b["period_gap_extrapolated"] < 0 and b["period_gap_extrapolated_uncertainty"] > 0
    assert "gait_budget.png" not in saved and not (out / "gait_budget.png").exists()
    assert m["mujoco"]["ladder"]["walk"]["available"] is False
    from hzd_mj.product.run import summary

    table = summary.summary_table(m)
    assert "not converged after 5 footstrikes" in table and "extrapolated" in table and "MuJoCo limit cycle" not in table
    md = (out / "report.md").read_text()
    assert "not converged after 5 footstrikes" in md and "n/a: " in md
    v = verdicts.gait_level_verdict(load_run(out).record)
    assert v.status == "warn" and "not converged" in v.text
    _no_nan(md)


def test_a_solref_override_without_its_timestep_is_named_and_warned():
    """Changing solref's time constant alone leaves the timestep coarser against it than the
    preset's (tau / 40): the label says what was overridden, the warning gives the timestep."""
    from hzd_mj.engine.settings import preset_label, resolution_warning, settings_from

    assert preset_label(settings_from("validation")) == "validation preset"
    assert resolution_warning(settings_from("validation")) is None
    half = settings_from("validation", solref=(0.0005, 10.0))
    assert preset_label(half) == "validation preset, solref overridden"
    assert "tau / 20" in resolution_warning(half) and "1.25e-05 s" in resolution_warning(half)
    assert resolution_warning(settings_from("validation", solref=(0.0005, 10.0), timestep=1.25e-5)) is None
    assert resolution_warning(settings_from("validation", solref=(0.002, 10.0))) is None  # finer than the preset: fine


def test_the_video_readout_can_write_micro_and_tau():
    """The frame's banner font has µ and τ (PIL's built-in bitmap font has neither, and drew
    "um"): DejaVu Sans, which matplotlib ships."""
    from PIL import ImageFont

    from hzd_mj.product.figures import render

    font = render._font()
    assert isinstance(font, ImageFont.FreeTypeFont) and render._micro_unit() == "µm"
    for ch in "µτ":
        assert font.getmask(ch).getbbox() is not None and font.getmask(ch).getbbox() != font.getmask("\uffff").getbbox()


def test_the_budget_row_whose_sign_is_not_its_energy_gains_explains_itself():
    """The earlier machine's optimized walk booked the stance on soft contact at -0.05 % with an
    E gain of -0.0612 (a loss of E lengthens the period): its row must say that its timing at
    equal E wins, with both parts. A row whose sign follows its gain says nothing extra."""
    from hzd_mj.product.report import document, report

    m = json.loads((ROOT / "docs" / "numbers" / "optimized.metrics.json").read_text())
    b = m["mujoco"]["gait_budget"]
    note = "Its sign is not its E gain's"
    plain = document.render_md(report.build(RunFolder(Path("."), m, {}, {}, [], [])))
    assert note not in plain or b["per_step_zeta_gain"]["stance_contact"] + b["per_step_zeta_gain"]["impact_map"] < 0
    b["per_step_zeta_gain"]["stance_contact"] = -0.0612 - b["per_step_zeta_gain"]["impact_map"]
    b["contributions"]["stance_contact"] = -0.0005
    b["stance_timing_s"] = -0.0006 * m["zero_dynamics"]["period_s"]
    text = document.render_md(report.build(RunFolder(Path("."), m, {}, {}, [], [])))
    row = next(line for line in text.splitlines() if line.startswith("| stance on soft contact (the rolling foot"))
    assert note in row and "-0.06 %" in row and "+0.01 %" in row, row  # timing -0.06, through E +0.01, total -0.05


def test_the_stance_table_explains_step_1s_force_error_where_it_stands_out():
    """Step 1 (from the analytic fixed point, no footstrike behind it) has its contact drop out at
    some ticks: its normal-force RMS error is several times the other steps', and the stance
    table's note says why; a walk whose step 1 does not stand out gets no note."""
    from hzd_mj.product.report import document, report

    m = json.loads((ROOT / "docs" / "numbers" / "optimized.metrics.json").read_text())
    text = document.render_md(report.build(RunFolder(Path("."), m, {}, {}, [], [])))
    assert "Step 1's normal-force error" in text and "edge of contact" in text
    for st in m["mujoco"]["stances"]:
        st["normal_force_rms_error"] = 0.01
    assert "Step 1's normal-force error" not in document.render_md(report.build(RunFolder(Path("."), m, {}, {}, [], [])))
