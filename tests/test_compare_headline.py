"""python -m hzd_mj.compare: the headline (MuJoCo's converged period gap and its budget) and the exit code.

The fast tests put recorded metrics.json files into run folders and change the one field a
test is about; the slow one compares two real runs, a converged walk and one too short for its
limit cycle.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from hzd_mj.product.report import compare
from hzd_mj.product.report import verdicts as vd
from hzd_mj.product.report.reader import RunFolder
from hzd_mj.records.metrics import GaitBudget

ROOT = Path(__file__).resolve().parents[1]
RECORDED = ROOT / "tests" / "recorded"

BUDGET = {  # the shape engine.experiments.budget.gait_budget writes for a converged walk (values of the optimized gait)
    "available": True, "converged": True, "steps_to_converge": 12, "convergence_rate": 0.714, "convergence_rate_uncertainty": 0.007,
    "convergence_rate_assumed": None, "footstrikes": 20, "footstrikes_needed": 15,
    "period_gap_measured": -0.046078, "period_gap_measured_uncertainty": 0.000116, "period_gap_predicted": -0.046362,
    "closure": 0.000284, "converged_period_s": 0.7050134, "converged_period_uncertainty_s": 8.56e-05,
    "speed_gap_measured": 0.045075, "transient_median_period_gap": -0.044507,
    "contributions": {"impact_transient": -0.033036, "impact_ratio": -0.010312, "stance_contact": -0.000993,
                      "control_sampling": -0.002022, "residual": 0.000284},
}
NOT_CONVERGED = {"available": False, "reason": "the walk has not converged to its limit cycle (walk at least 16 footstrikes)",
                 "converged": False, "steps_to_converge": None, "convergence_rate": None, "convergence_rate_uncertainty": None,
                 "convergence_rate_assumed": 0.69, "footstrikes_needed": 16, "footstrikes": 6, "period_gap_extrapolated": -0.041,
                 "period_gap_extrapolated_uncertainty": 0.009, "transient_median_period_gap": -0.03}


def _metrics(budget: dict | None, name: str = "optimized") -> dict:
    m = json.loads((RECORDED / f"{name}.metrics.json").read_text())
    m["mujoco"]["gait_budget"] = budget
    return m


def _folder(path: Path, metrics: dict) -> Path:
    path.mkdir(parents=True)
    (path / "metrics.json").write_text(json.dumps(metrics))
    return path


def _row(md: str, label: str) -> list[str]:
    line = next(line for line in md.splitlines() if line.startswith(f"| {label} |"))
    return [c.strip() for c in line.strip("|").split("|")][1:]


def test_the_table_shows_the_converged_gap_and_budget_and_names_the_transient_median(tmp_path):
    a = _folder(tmp_path / "converged", _metrics(BUDGET))
    b = _folder(tmp_path / "short", _metrics(NOT_CONVERGED))
    out = tmp_path / "cmp"
    assert compare.main([str(a), str(b), "--out", str(out)]) == 0
    md = (out / "compare.md").read_text()
    gap = _row(md, "limit cycle: period gap vs HZD orbit (converged)")
    assert gap[0] == "-4.61 ± 0.01 %"
    # the walk that has not converged: n/a, why, and what to do (the run's own words, verdicts.budget_unavailable_text)
    assert gap[1] == "n/a: " + vd.budget_unavailable_text(GaitBudget.from_dict(NOT_CONVERGED))
    assert "not converged after 6 footstrikes" in gap[1] and "walk at least 16 footstrikes" in gap[1]
    assert _row(md, "limit cycle: speed gap (converged)") == ["+4.51 %", "n/a"]
    assert _row(md, "limit cycle: convergence")[0] == vd.convergence_text(GaitBudget.from_dict(BUDGET))
    assert _row(md, "limit cycle: period (converged)")[0] == "0.705013 s ± 0.086 ms"
    for key, name in vd.BUDGET_SHORT.items():
        cells = _row(md, f"gait budget: {name} [points]")
        assert cells == [f"{100 * BUDGET['contributions'][key]:+.2f}", "n/a"], (key, cells)
    # the summary's period is the median over all steps: labelled so, never as the gait's period
    assert _row(md, f"period, analytic / MuJoCo {compare.TRANSIENT}")
    assert not any(line.startswith("| period, analytic / MuJoCo |") for line in md.splitlines())
    # the headline is in the verdicts too
    assert "MuJoCo's converged period gap vs the HZD orbit: -4.61 ± 0.01 %" in md


def test_a_run_without_a_budget_says_why(tmp_path):
    """A recorded folder with no gait_budget at all (a walk that fell or was too short)."""
    a = RunFolder(tmp_path, _metrics(None), {}, {}, [], [])
    assert compare.converged_gap_text(a) == "n/a: " + vd.gait_level_verdict(a.record).text
    assert "no converged walk" in compare.converged_gap_text(a)
    rows = compare.budget_rows([a])
    assert all(r[1] == "n/a" for r in rows[1:])


def test_exit_code_is_one_for_a_failed_check_or_a_fail_verdict_and_zero_otherwise(tmp_path, capsys):
    good = _folder(tmp_path / "good", _metrics(BUDGET))
    assert compare.main([str(good), str(_folder(tmp_path / "good2", _metrics(BUDGET))), "--out", str(tmp_path / "c0")]) == 0
    checked = _metrics(BUDGET)
    checked["checks"][0]["passed"] = False
    bad_check = _folder(tmp_path / "bad_check", checked)
    capsys.readouterr()
    assert compare.main([str(good), str(bad_check), "--out", str(tmp_path / "c1")]) == 1
    assert (tmp_path / "c1" / "compare.html").is_file()
    assert capsys.readouterr().err.strip().endswith(f": optimized ({bad_check})")  # the failing run named on stderr, with its folder
    # a FAIL verdict that no check of the (older) folder backs: still exit 1, as the docstring and README say
    unstable = _metrics(BUDGET)
    unstable["analytic"]["poincare_eigenvalues"][0] = 1.5
    assert all(c["passed"] for c in unstable["checks"])
    bad_verdict = _folder(tmp_path / "bad_verdict", unstable)
    assert compare.main([str(good), str(bad_verdict), "--out", str(tmp_path / "c2")]) == 1
    assert "Full-order Poincaré map" in (tmp_path / "c2" / "compare.md").read_text()


@pytest.mark.slow
def test_compare_of_two_real_runs_shows_each_runs_converged_gap(tmp_path):
    """The optimized gait walked 20 footstrikes (converged) and 6 (not): the table carries the
    first run's metrics.json gap and uncertainty, and n/a with the reason for the second."""
    short = json.loads((ROOT / "gaits" / "optimized.json").read_text())
    short.setdefault("mujoco", {})["steps"] = 6
    (tmp_path / "short.json").write_text(json.dumps(short))
    procs = [subprocess.Popen([sys.executable, "-m", "hzd_mj.run", str(g), "--out", str(tmp_path / n), "--no-video", "--quiet"],
                              cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for g, n in ((ROOT / "gaits" / "optimized.json", "full"), (tmp_path / "short.json", "short"))]
    for p in procs:
        _, err = p.communicate(timeout=600)
        assert p.returncode == 0, err
    proc = subprocess.run([sys.executable, "-m", "hzd_mj.compare", str(tmp_path / "full"), str(tmp_path / "short"), "--out",
                           str(tmp_path / "cmp")], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    md = (tmp_path / "cmp" / "compare.md").read_text()
    b = json.loads((tmp_path / "full" / "metrics.json").read_text())["mujoco"]["gait_budget"]
    assert b["available"] and b["converged"]
    gap = _row(md, "limit cycle: period gap vs HZD orbit (converged)")
    assert gap[0] == f"{100 * b['period_gap_measured']:+.2f} ± {100 * b['period_gap_measured_uncertainty']:.2f} %"
    assert gap[0] != f"{100 * b['transient_median_period_gap']:+.2f}"  # not the transient median
    s = json.loads((tmp_path / "short" / "metrics.json").read_text())["mujoco"]["gait_budget"]
    assert s["available"] is False and gap[1].startswith("n/a: not converged after 6 footstrikes")
    assert _row(md, f"gait budget: {vd.BUDGET_SHORT['impact_transient']} [points]") == [
        f"{100 * b['contributions']['impact_transient']:+.2f}", "n/a"]
