"""The round-off ensemble (engine/experiments/roundoff.py, ``mujoco.roundoff_walks``): the same
walk from starts perturbed at 1e-12, so that the converged gap's uncertainty covers what another
machine's round-off moves it by, not only the fit's."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from hzd_mj.engine.experiments import roundoff
from hzd_mj.errors import SpecError
from hzd_mj.product.input import gait_file as gf
from hzd_mj.product.input.robot_gait_file import parse_any

ROOT = Path(__file__).resolve().parents[1]


def test_the_larger_uncertainty_is_taken_and_named():
    assert roundoff.combined_uncertainty(1e-4, 3e-4) == (3e-4, "round-off ensemble")
    assert roundoff.combined_uncertainty(5e-4, 3e-4) == (5e-4, "fit")
    assert roundoff.combined_uncertainty(1e-4, math.nan) == (1e-4, "fit")
    assert roundoff.combined_uncertainty(None, 2e-4) == (2e-4, "round-off ensemble")


def test_the_walks_start_unperturbed_then_alternate_at_the_level():
    scales = [roundoff._scale(k) for k in range(5)]
    assert scales[0] == 1.0
    assert [round((s - 1.0) / roundoff.LEVEL) for s in scales[1:]] == [1, -1, 2, -2]


@pytest.mark.parametrize("value,message", [(1, "from 3 to 64"), (2, "from 3 to 64"), (65, "from 3 to 64"), (-1, "from 3 to 64"),
                                           (True, "got True"), (3.0, "got 3.0")])
def test_a_bad_ensemble_size_is_one_line_naming_the_field(value, message):
    raw = json.loads((ROOT / "gaits" / "optimized.json").read_text())
    raw["mujoco"]["roundoff_walks"] = value
    with pytest.raises(SpecError, match=r"^mujoco\.roundoff_walks: .*" + message):
        gf.parse_spec(raw)


def test_the_size_is_read_for_both_robots():
    raw = json.loads((ROOT / "gaits" / "optimized.json").read_text())
    raw["mujoco"]["roundoff_walks"] = 4
    spec = parse_any(json.dumps(raw), ROOT / "gaits" / "optimized.json")
    assert spec.roundoff_walks == 4
    rabbit = json.loads((ROOT / "gaits" / "rabbit.json").read_text())
    rabbit.setdefault("mujoco", {})["roundoff_walks"] = 4
    assert parse_any(json.dumps(rabbit), ROOT / "gaits" / "rabbit.json").roundoff_walks == 4
    rabbit["mujoco"]["roundoff_walks"] = 2
    with pytest.raises(SpecError, match=r"^mujoco\.roundoff_walks: 0 \(no round-off ensemble\) or a whole number from 3 to 64"):
        parse_any(json.dumps(rabbit), ROOT / "gaits" / "rabbit.json")


@pytest.mark.slow
def test_a_run_with_an_ensemble_reports_the_larger_uncertainty(tmp_path):
    """Three walks of 8 footstrikes beside the run's own: the ensemble moves the gap (round-off is
    not nothing on this walk) by far less than a point, and the verdict gives the ± it took and
    says which."""
    raw = json.loads((ROOT / "gaits" / "optimized.json").read_text())
    raw["mujoco"].update(steps=8, roundoff_walks=3)
    raw["simulation"]["steps"] = 2
    path = tmp_path / "g.json"
    path.write_text(json.dumps(raw))
    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "hzd_mj.run", str(path), "--out", str(out), "--quiet", "--no-video"],
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode in (0, 1), proc.stderr
    m = json.loads((out / "metrics.json").read_text())
    r = m["mujoco"]["roundoff"]
    assert r["walks"] == 3 and len(r["gaps"]) == 3 and all(math.isfinite(g) for g in r["gaps"])
    assert 0.0 < r["spread"] < 5e-3 and max(abs(g - r["gaps"][0]) for g in r["gaps"]) < 5e-3
    assert r["uncertainty"] == max(r["spread"], r["fit_uncertainty"])
    assert r["uncertainty_source"] == ("round-off ensemble" if r["spread"] > r["fit_uncertainty"] else "fit")
    report = (out / "report.md").read_text()
    assert f"the {r['uncertainty_source']}'s" in report
    resolved = json.loads((out / "gait_resolved.json").read_text())
    assert resolved["mujoco"]["roundoff_walks"] == 3


@pytest.mark.slow
def test_a_described_robots_ensemble_starts_from_its_own_walk(tmp_path):
    """RABBIT's run with three walks of 8 footstrikes: the first is the run's own walk (its gap is
    the run's converged gap to the bit), the others move it by round-off alone, and the verdict
    gives the ± it took."""
    stored = json.loads((ROOT / "docs" / "numbers" / "rabbit.json").read_text())
    gait = {"name": "rabbit_roundoff", "robot": "rabbit", "gait": {"bezier": stored["gait"]},
            "simulation": {"steps": 2, "poincare_epsilons": [0.05]}, "mujoco": {"steps": 8, "roundoff_walks": 3}}
    path = tmp_path / "g.json"
    path.write_text(json.dumps(gait))
    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "hzd_mj.run", str(path), "--out", str(out), "--quiet", "--no-video"],
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode in (0, 1), proc.stderr
    m = json.loads((out / "metrics.json").read_text())
    r, c = m["mujoco"]["roundoff"], m["mujoco"]["converged_period"]
    assert r["walks"] == 3 and r["gaps"][0] == c["gap"] and r["scales"][0] == 1.0
    assert 0.0 < r["spread"] < 5e-3
    assert "Round-off ensemble: 3 walks" in (out / "report.md").read_text()
    assert json.loads((out / "gait_resolved.json").read_text())["mujoco"]["roundoff_walks"] == 3
