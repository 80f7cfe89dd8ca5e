"""The naming table (hzd_mj/records/names.py) against the layers it speaks for.

Each spelling the table gives is held to its layer by reading a real value through it: a gait
file's setting read back under its gait-file key, a sweep point's setting under its axis and
its results' column, a recorded run's metrics under its metrics.json path, each equal to what
the gait file asked for; and docs/metrics.md's naming table is the table's.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from hzd_mj.product.input import gait_file, sweep_file
from hzd_mj.records import names
from hzd_mj.records.sweep import SweepRow
from hzd_mj.study import plan
from hzd_mj.study.experiments import settings_columns
from test_examples import RECORDED, STEPS

ROOT = Path(__file__).resolve().parents[1]

# a non-default value for each setting the table names, as a gait file and a sweep give it
VALUES = {"timestep": 5e-5, "control_dt": 2e-4, "timeconst": 0.003, "dampratio": 0.7, "solimp": [0.8, 0.9, 0.002, 0.4, 3.0],
          "integrator": "RK4", "cone": "elliptic", "impratio": 3.0, "friction": 0.7, "foot_radius": 0.02, "preset": "mujoco_default",
          "coarse_timestep": 1e-4}


def _at(value, path: str):
    """``value`` at a dotted path with ``[i]`` indices (``mujoco.solref[0]``)."""
    for part in path.split("."):
        m = re.fullmatch(r"([^\[]+)(?:\[(\d+)\])?", part)
        assert m, part
        value = value[m.group(1)] if isinstance(value, dict) else getattr(value, m.group(1))
        if m.group(2) is not None:
            value = value[int(m.group(2))]
    return value


def _settings(q: names.Quantity) -> bool:
    return q.name in VALUES


def test_docs_metrics_naming_table_is_the_table():
    text = (ROOT / "docs" / "metrics.md").read_text(encoding="utf-8")
    assert names.TABLE.search(text), "docs/metrics.md has no naming table (<!-- names: begin ... --> ... <!-- names: end -->)"
    assert names.with_table(text) == text, \
        "docs/metrics.md's naming table is not hzd_mj.records.names'; run python -m hzd_mj.records.names --write docs/metrics.md"


def test_names_are_unique_and_every_setting_has_a_value_here():
    assert len({q.name for q in names.QUANTITIES}) == len(names.QUANTITIES)
    assert {q.name for q in names.QUANTITIES if q.sweep_axis is not None} == set(VALUES)
    with pytest.raises(KeyError, match="no quantity 'h'"):
        names.get("h")


@pytest.mark.parametrize("name", sorted(VALUES))
def test_a_setting_reads_back_under_its_gait_file_key(name):
    q = names.get(name)
    assert q.gait_file is not None
    key = q.gait_file.removeprefix("mujoco.").split("[")[0]
    raw = json.loads((ROOT / "gaits" / "optimized_resolved.json").read_text())
    mj = dict(raw.get("mujoco", {}))
    if name == "preset":
        mj = {"preset": VALUES[name]}
    elif name in ("timeconst", "dampratio"):
        solref = [0.001, 1.0]
        solref[int(q.gait_file[-2])] = VALUES[name]
        mj["solref"] = solref
    elif name == "coarse_timestep":
        mj.update(timestep=2.5e-5, coarse_timestep=VALUES[name])
    else:
        mj[key] = VALUES[name]
    raw["mujoco"] = mj
    spec = gait_file.parse_spec(raw)
    got = _at(spec, q.gait_file)
    assert (list(got) if isinstance(got, tuple) else got) == VALUES[name]


@pytest.mark.parametrize("name", sorted(VALUES))
def test_a_setting_is_its_sweep_axis_and_its_results_column(name):
    q = names.get(name)
    assert q.sweep_axis in plan.axes()
    assert q.sweep_column in SweepRow.keys()
    point = {q.sweep_axis: VALUES[name]}
    if name == "coarse_timestep":
        point["timestep"] = 2.5e-5
    raw = {"gait": str(ROOT / "gaits" / "optimized_resolved.json"), "experiment": {"kind": "footstrike"}, "points": [point]}
    spec = sweep_file.parse_sweep(raw, ROOT / "sweeps" / "naming.json")
    cell = settings_columns(spec.points[0])[q.sweep_column]
    want = VALUES[name]
    assert cell == (" ".join(f"{v:g}" for v in want) if isinstance(want, list) else want)


@pytest.mark.parametrize("path", sorted(RECORDED.glob("*.metrics.json")), ids=lambda p: p.name.split(".")[0])
def test_a_recorded_run_holds_each_quantity_at_its_metrics_path(path):
    m = json.loads(path.read_text())
    spec = gait_file.load_spec(ROOT / "gaits" / (path.name.split(".")[0] + ".json")).with_steps(STEPS)  # as recorded
    walk = m.get("mujoco")
    for q in names.QUANTITIES:
        assert q.metrics is not None
        try:
            if q.metrics.startswith(names.WALK):
                if walk is None:
                    continue
                got = _at(walk, q.metrics.removeprefix(names.WALK + "."))
            else:
                got = _at(m, q.metrics)
        except KeyError:
            assert q.name == "coarse_timestep", f"{q.metrics} is not in {path.name}"
            got = None  # an optional setting a walk without it leaves out
        if q.name == "footstrikes_requested":
            assert got == spec.footstrikes, q.name
        elif q.name == "footstrikes_completed":
            assert 0 <= got <= spec.footstrikes
        elif q.name == "steps_completed":
            assert 0 <= got <= spec.simulation.steps
        elif q.name == "coarse_timestep":
            assert got == spec.mujoco.coarse_timestep
        elif q.gait_file is not None:
            want = _at(spec, q.gait_file)
            assert (tuple(got) if isinstance(got, list) else got) == want, q.name
