"""A sweep of a described robot (``study.robot_experiments``; a sweep file whose gait file names
RABBIT): parsed with one-line refusals of what the described-robot walker lacks, and walked at
every point.

Oracles: the run's own walk (``engine.api.walk_robot`` at the point's settings gives the row's
footstrike errors and gap to the last bit), and the rigid impact map (every footstrike within
``IMPACT_TOLERANCE``).
"""

from __future__ import annotations

import csv
import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hzd_mj.errors import SpecError
from hzd_mj.product.input.sweep_file import parse_sweep
from hzd_mj.tolerances import IMPACT_TOLERANCE

ROOT = Path(__file__).resolve().parents[1]
STORED = json.loads((ROOT / "docs" / "numbers" / "rabbit.json").read_text())
COARSE = {"timestep": 2e-4, "solref": [0.008, 10], "control_dt": 2e-3}
"""The validation preset's h/tau at eight times its time constant: RABBIT walks a footstrike in
about half a second of wall time."""


def _files(folder: Path, experiment: dict, grid: dict, **extra) -> Path:
    gait = {"name": "rabbit_coarse", "robot": "rabbit", "gait": {"bezier": STORED["gait"]}, "mujoco": dict(COARSE)}
    (folder / "g.json").write_text(json.dumps(gait))
    sweep = folder / "s.json"
    sweep.write_text(json.dumps({"name": "rabbit_sweep", "gait": "g.json", "experiment": experiment, "grid": grid, **extra}))
    return sweep


REFUSED = [
    ({"kind": "footstrike"}, {"timeconst": [0.008]}, "experiment.kind: a described robot's sweep (rabbit) has walk only; footstrike"),
    ({"kind": "ablation"}, {"timeconst": [0.008]}, "experiment.kind: a described robot's sweep (rabbit) has walk only; ablation"),
    ({"kind": "walk", "analytic": True}, {"timeconst": [0.008]}, "experiment.analytic: a described robot's sweep walks the engine only"),
    ({"kind": "walk"}, {"push_force": [10.0]}, "point 0 (push_force=10.0): push_force is the three-link biped's"),
    ({"kind": "walk"}, {"start_dq_scale": [1.1]}, "point 0 (start_dq_scale=1.1): start_dq_scale is the three-link biped's"),
    ({"kind": "walk"}, {"engine": ["dart"]}, "binds no joint armature"),
]


@pytest.mark.parametrize("experiment, grid, message", REFUSED, ids=[m.split(":")[0][:40] for _, _, m in REFUSED])
def test_what_a_described_robots_walker_lacks_is_refused_when_the_sweep_is_planned(tmp_path, experiment, grid, message):
    sweep = _files(tmp_path, experiment, grid)
    with pytest.raises(SpecError) as err:
        parse_sweep(json.loads(sweep.read_text()), sweep)
    assert message in str(err.value)


def test_a_described_robots_sweep_plans_its_points_on_the_gait_files_settings(tmp_path):
    sweep = _files(tmp_path, {"kind": "walk", "steps": 3}, {"timeconst": [0.008, 0.004]})
    spec = parse_sweep(json.loads(sweep.read_text()), sweep)
    assert spec.robot == "rabbit" and len(spec.points) == 2
    assert [p.settings.solref for p in spec.points] == [(0.008, 10.0), (0.004, 10.0)]
    assert all(p.settings.timestep == 2e-4 and p.settings.control_dt == 2e-3 for p in spec.points)


@pytest.mark.slow
def test_a_described_robots_sweep_walks_every_point_as_the_run_does(tmp_path):
    """Two points of RABBIT on the coarse contact, 4 footstrikes each: every row's footstrike
    errors and converged period are the run's own walk's at the point's settings, to the bit."""
    from hzd_mj.engine import api
    from hzd_mj.engine.settings import PRESETS
    from hzd_mj.hzd import robot_gait as rg, robot_walk as rw, robot_zero_dynamics as rz
    from hzd_mj.model.planar import model_of
    from hzd_mj.model.robot import load_robot

    sweep = _files(tmp_path, {"kind": "walk", "steps": 4}, {"timeconst": [0.008, 0.004]})
    proc = subprocess.run([sys.executable, "-m", "hzd_mj.sweep", str(sweep), "--out", str(tmp_path / "out")],
                          cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    rows = list(csv.DictReader((tmp_path / "out" / "results.csv").open()))
    assert len(rows) == 2 and all(r["walked"] == "true" and r["steps_completed"] == "4" for r in rows)
    model = model_of(load_robot("rabbit"))
    g = STORED["gait"]
    gait = rg.RobotGait(rg.outputs_of(model), g["theta_plus"], g["theta_minus"], np.array(g["alpha"]))
    zd = rz.analyze(model, gait)
    base = dataclasses.replace(PRESETS["validation"], timestep=2e-4, control_dt=2e-3)
    for row, tau in zip(rows, (0.008, 0.004)):
        w = api.walk_robot(model, zd, rw.Gains.critically_damped(4, 0.05), 4, dataclasses.replace(base, solref=(tau, 10.0)))
        errors = [f.velocity_error for f in w.footstrikes]
        assert float(row["worst_velocity_error"]) == max(errors) and float(row["median_velocity_error"]) == float(np.median(errors))
        assert float(row["period_s"]) == float(np.median(w.periods_s))
        assert max(errors) < IMPACT_TOLERANCE
        assert float(row["period_gap_measured"]) == api.robot_converged_gap(w.periods_s, zd)["gap"]
    report = (tmp_path / "out" / "report.md").read_text()
    assert "| robot | rabbit" in report and "gap_by_point.png" in report and "gait_budget_by_point.png" not in report
