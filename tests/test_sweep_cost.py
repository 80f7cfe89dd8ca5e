"""The sweep report's "cheapest within 1 %" and its figure captions.

The cost is physics steps per simulated second, which is deterministic: wall time, which moves
with the machine's load, must never decide the pick (the dampratio sweep once picked damping
ratio 20 over 10 at the same timestep by wall-clock noise). Oracles: 1/timestep for a fixed
step, and the same pick under any rewriting of the wall-time column.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import re
from pathlib import Path

import numpy as np
import pytest

from hzd_mj import sweep
from hzd_mj.product.sweep import report as sr
from hzd_mj.records.sweep import SweepRow
from hzd_mj.tolerances import IMPACT_TOLERANCE

ROOT = Path(__file__).resolve().parents[1]

COLUMNS = ("point_id", "key", "preset", "timestep_s", "solref_0", "solref_1", "status", "failure", "velocity_error",
           "restitution", "random_velocity_error_max", "cost_s_per_sim_s", "simulated_s", "physics_steps")


def _folder(tmp_path: Path, points: list[dict]) -> Path:
    """A footstrike sweep folder (sweep.json and results.csv, as a folder made before the result
    store) over dampratio and timestep; each point: dampratio, timestep, error, wall."""
    folder = tmp_path / "sweep"
    folder.mkdir()
    meta = {"sweep_file": "s.json", "gait_path": "g.json", "points": len(points),
            "sweep": {"name": "cost", "experiment": {"kind": "footstrike", "random_states": 1}, "base": {"preset": "validation"}}}
    (folder / "sweep.json").write_text(json.dumps(meta))
    with open(folder / "results.csv", "w", newline="") as f:
        w = csv.DictWriter(f, COLUMNS)
        w.writeheader()
        for i, p in enumerate(points):
            sim = 0.0625  # the simulated time of one footstrike and its random states [s]
            w.writerow({"point_id": i, "key": json.dumps({"dampratio": p["dampratio"], "timestep": p["timestep"]}), "preset": "validation",
                        "timestep_s": p["timestep"], "solref_0": 0.001, "solref_1": p["dampratio"], "status": "ok", "failure": "",
                        "velocity_error": p["error"], "restitution": 0.0, "random_velocity_error_max": p["error"] * 0.9,
                        "cost_s_per_sim_s": p["wall"], "simulated_s": sim, "physics_steps": round(sim / p["timestep"])})
    return folder


# damping ratio 20 is faster on the wall clock, 10 more accurate, at the same timestep
SAME_TIMESTEP = [{"dampratio": 10.0, "timestep": 2.5e-5, "error": 0.0071, "wall": 0.25},
                 {"dampratio": 20.0, "timestep": 2.5e-5, "error": 0.0074, "wall": 0.21},
                 {"dampratio": 10.0, "timestep": 5e-5, "error": 0.0145, "wall": 0.11},
                 {"dampratio": 1.0, "timestep": 2.5e-5, "error": 0.12, "wall": 0.20}]


def test_same_timestep_is_the_same_cost_and_the_more_accurate_wins(tmp_path):
    _, rows = sr.load(_folder(tmp_path, SAME_TIMESTEP))
    for r in rows:
        assert sr.steps_per_sim_s(r) == pytest.approx(1.0 / r.timestep_s, rel=1e-12)
    best = sr.best_within(rows, "footstrike")
    assert best.values == {"dampratio": 10.0, "timestep": 2.5e-5}  # not 20, the faster one by the wall clock
    rng = np.random.default_rng(0)
    for _ in range(20):  # any wall times: the same pick
        noisy = [dataclasses.replace(r, cost_s_per_sim_s=float(rng.uniform(0.01, 10.0))) for r in rows]
        assert sr.best_within(noisy, "footstrike").point_id == best.point_id


def test_fewer_steps_win_within_tolerance_whatever_the_wall_time(tmp_path):
    points = [{"dampratio": 10.0, "timestep": 2.5e-5, "error": 0.004, "wall": 0.1},
              {"dampratio": 10.0, "timestep": 1e-4, "error": 0.009, "wall": 0.9}]  # 4x fewer steps, slower on the wall clock
    _, rows = sr.load(_folder(tmp_path, points))
    assert sr.best_within(rows, "footstrike").values["timestep"] == 1e-4


def test_old_rows_without_a_step_count_use_the_timestep():
    assert sr.steps_per_sim_s(SweepRow(timestep_s=2e-3)) == pytest.approx(500.0)
    assert sr.steps_per_sim_s(SweepRow(timestep_s=2e-3, physics_steps=100.0, simulated_s=0.5)) == pytest.approx(200.0)  # a coarse step
    assert sr.steps_per_sim_s(SweepRow()) is None


def _figures(md: str) -> list[tuple[str, str, str]]:
    """(file, title, caption) of every figure in a report.md."""
    return re.findall(r"!\[([^\]]*)\]\(([^)]+\.png)\)\n\n\*`[^`]+`\*: (.*)\n", md)


@pytest.mark.slow  # a sweep report end to end
def test_every_figure_has_a_caption_with_its_axes_and_how_to_read_it(tmp_path):
    folder = _folder(tmp_path, SAME_TIMESTEP)
    sr.write_sweep_report(folder)
    md = (folder / "report.md").read_text()
    figs = _figures(md)
    assert {f for _, f, _ in figs} == {p.name for p in folder.glob("*.png")} == {
        "error_vs_timestep.png", "restitution_vs_dampratio.png", "cost_vs_accuracy.png"}
    for title, name, caption in figs:
        assert caption != title and len(caption.split()) >= 40, (name, caption)
        assert "x: " in caption.lower() and "Read: " in caption, (name, caption)
    cost = next(c for _, n, c in figs if n == "cost_vs_accuracy.png")
    assert "physics steps" in cost and "wall" in cost
    verdict = next(line for line in md.splitlines() if "cheapest setting within 1 %" in line)
    assert "dampratio 10, timestep 2.5e-05" in verdict and "40,000 physics steps per simulated second" in verdict
    assert "deterministic" in verdict
    header = next(line for line in md.splitlines() if line.startswith("| point |"))
    assert "cost [steps/s]" in header and "wall [s/s]" in header


def test_every_caption_the_report_knows_names_its_axes():
    """Also the figures of the other experiments and of the budget (sweep_budget.FIGURE_CAPTIONS)."""
    for name in [*sr.FIGURE_CAPTIONS, *sr.BUDGET_CAPTIONS]:
        for kind in ("footstrike", "walk"):
            text = sr.caption(name, kind)
            assert len(text.split()) >= 40 and "Read: " in text and "{" not in text, (name, kind, text)


@pytest.mark.slow
def test_a_real_sweep_picks_by_steps_and_accuracy(tmp_path):
    """Four isolated footstrikes (damping ratio 10 and 20, timestep 25 and 50 us): the pick is
    the most accurate of the fewest-step points within 1 %, from results.csv alone, and stays
    so however the measured wall times are rewritten."""
    spec = {"name": "dr", "gait": str(ROOT / "gaits" / "optimized_resolved.json"),
            "experiment": {"kind": "footstrike", "random_states": 1}, "base": {"preset": "validation"},
            "grid": {"dampratio": [10.0, 20.0], "timestep": [2.5e-5, 5e-5]}, "chunk": 4}
    path = tmp_path / "dr.json"
    path.write_text(json.dumps(spec))
    out = tmp_path / "out"
    assert sweep.main([str(path), "--out", str(out), "--quiet"]) == 0
    _, rows = sr.load(out)
    for r in rows:  # the recorded step count is the timestep's
        assert sr.steps_per_sim_s(r) == pytest.approx(1.0 / r.timestep_s, rel=1e-3)
    ok = [r for r in rows if max(r.velocity_error, r.random_velocity_error_max) <= IMPACT_TOLERANCE]
    assert ok, rows
    fewest = min(1.0 / r.timestep_s for r in ok)
    expect = min((r for r in ok if 1.0 / r.timestep_s <= 1.001 * fewest), key=lambda r: max(r.velocity_error, r.random_velocity_error_max))
    best = sr.best_within(rows, "footstrike")
    assert best.point_id == expect.point_id
    rng = np.random.default_rng(0)
    for _ in range(20):
        noisy = [dataclasses.replace(r, cost_s_per_sim_s=r.cost_s_per_sim_s * float(rng.uniform(0.5, 2.0))) for r in rows]
        assert sr.best_within(noisy, "footstrike").point_id == best.point_id
    md = (out / "report.md").read_text()
    label = ", ".join(f"{a} {v:.6g}" for a, v in best.values.items())
    assert f"cheapest setting within 1 %: {label}: error" in md
