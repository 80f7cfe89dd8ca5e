"""metrics.json as records (``hzd_mj.records``): the contract of what a run writes.

* The machinery (``records.base``): a value that does not fit its type, a missing key or an
  unknown key is one ``RecordError`` naming the key's path; ``from_dict(x).as_dict() == x``.
* The records (``records.metrics``): every recorded run folder (tests/recorded/, written by
  earlier versions too) and every shipped one (docs/numbers/) reads back to the same JSON and
  validates against the shipped JSON Schema, which is the one the records generate.
* docs/metrics.md: each table's keys are its record's fields, and every field is documented
  (a field that has a section of its own, ``mujoco.impacts``, is documented there).

The run writes through the records (``product.run.metrics.recorded``), so every run folder a
test makes fits them too; the slow end-to-end tests validate fresh folders against the schema
(tests/test_examples.py).
"""

from __future__ import annotations

import copy
import json
import re
from dataclasses import dataclass
from pathlib import Path

import pytest

from hzd_mj.records import metrics as rm
from hzd_mj.records.base import ABSENT, Record, RecordError, doc

ROOT = Path(__file__).resolve().parents[1]
ROBOT_FOLDERS = sorted(p for p in (ROOT / "docs" / "numbers").glob("*.metrics.json") if "robot" in json.loads(p.read_text()))
"""Described robots' runs (records.robot_metrics)."""
FOLDERS = sorted((ROOT / "tests" / "recorded").glob("*.metrics.json")) + sorted(
    p for p in (ROOT / "docs" / "numbers").glob("*.metrics.json") if p not in ROBOT_FOLDERS)


@dataclass(frozen=True, kw_only=True)
class Inner(Record):
    x: float = doc("a length", "m")
    tag: str | None = doc("a name or null")


@dataclass(frozen=True, kw_only=True)
class Outer(Record):
    n: int = doc("a count")
    inner: Inner = doc("nested")
    items: tuple[Inner, ...] = doc("a list of them")
    by_name: dict[str, float] = doc("any keys")
    maybe: bool = doc("may be missing", optional=True)


GOOD = {"n": 2, "inner": {"x": 1.5, "tag": None}, "items": [{"x": 0, "tag": "a"}], "by_name": {"p": 1.0}}


def test_a_record_reads_and_writes_the_same_json():
    r = Outer.from_dict(GOOD)
    assert r.inner == Inner(x=1.5, tag=None) and r.items == (Inner(x=0, tag="a"),) and r.maybe is ABSENT
    assert r.as_dict() == GOOD and json.dumps(r.as_dict()) == json.dumps(GOOD)
    assert Outer.from_dict({**GOOD, "maybe": True}).as_dict()["maybe"] is True


@pytest.mark.parametrize("change, message", [
    (lambda d: d["inner"].update(x="1"), r"^m.json: inner.x: expected a number, got a string$"),
    (lambda d: d.update(n=2.5), r"^m.json: n: expected an integer, got a number$"),
    (lambda d: d.update(n=True), r"^m.json: n: expected an integer, got true or false$"),
    (lambda d: d["items"][0].pop("tag"), r"^m.json: items\[0\].tag: missing$"),
    (lambda d: d["items"].append(3), r"^m.json: items\[1\]: expected an object, got a number$"),
    (lambda d: d.update(extra=1), r"^m.json: extra: a key Outer does not have \(one of n, inner, items, by_name, maybe\)$"),
    (lambda d: d["by_name"].update(q=None), r"^m.json: by_name.q: expected a number, got null$"),
    (lambda d: d.update(inner=[1]), r"^m.json: inner: expected an object, got an array$"),
])
def test_a_document_that_does_not_fit_is_one_line_naming_the_key(change, message):
    d = copy.deepcopy(GOOD)
    change(d)
    with pytest.raises(RecordError, match=message):
        Outer.from_dict(d, "m.json: ")


def test_the_schema_follows_the_type_hints():
    jsonschema = pytest.importorskip("jsonschema")
    schema = {"$defs": {r.__name__: r.schema() for r in Outer.nested()}, "$ref": "#/$defs/Outer"}
    jsonschema.Draft202012Validator.check_schema(schema)
    jsonschema.validate(GOOD, schema)
    for bad in ({**GOOD, "n": "2"}, {**GOOD, "extra": 1}, {k: v for k, v in GOOD.items() if k != "n"}):
        with pytest.raises(jsonschema.ValidationError):
            jsonschema.validate(bad, schema)
    assert schema["$defs"]["Inner"]["properties"]["x"]["description"] == "a length [m]"


@pytest.mark.parametrize("path", FOLDERS, ids=[f"{p.parent.name}/{p.name}" for p in FOLDERS])
def test_every_recorded_and_shipped_run_folder_reads_back_and_validates(path, metrics_validator):
    data = json.loads(path.read_text())
    record = rm.Metrics.from_dict(data, f"{path.name}: ")
    assert record.as_dict() == data  # nothing lost, nothing added
    metrics_validator.validate(data)
    walk = record.walk
    assert walk is record.mujoco or ("engine" in data and walk is record.engine_walk)


@pytest.mark.parametrize("path", ROBOT_FOLDERS, ids=[p.name for p in ROBOT_FOLDERS])
def test_every_shipped_described_robot_run_reads_back_and_validates(path):
    jsonschema = pytest.importorskip("jsonschema")
    from hzd_mj.product.input import schema
    from hzd_mj.records.robot_metrics import RobotMetrics

    shipped = json.loads((schema.SCHEMA_DIR / "robot_metrics.schema.json").read_text())
    assert shipped == schema.robot_metrics_schema(), "regenerate: python -m hzd_mj.product.input.schema --write"
    data = json.loads(path.read_text())
    record = RobotMetrics.from_dict(data, f"{path.name}: ")
    assert record.as_dict() == data
    jsonschema.Draft202012Validator(shipped).validate(data)
    key = "mujoco" if data["mujoco"] is not None else data["engine"]["name"]  # the walk, under its engine's name
    assert record.walk is (record.mujoco if key == "mujoco" else record.engine_walk)
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.Draft202012Validator(shipped).validate({**data, key: {**data[key], "footstrikes": [{"index": "1"}]}})


def test_a_walk_on_another_engine_is_under_its_name():
    data = json.loads((ROOT / "tests" / "recorded" / "optimized.metrics.json").read_text())
    data["dart"], data["mujoco"] = data["mujoco"], None
    data["engine"] = {"name": "dart", "version": "dartpy 6.20.0", "settings": {"timestep": 1e-4}}
    record = rm.Metrics.from_dict(data)
    assert isinstance(record.walk, rm.WalkSection) and record.mujoco is None and record.engine.name == "dart"
    keys = list(record.as_dict())
    assert record.as_dict() == data and keys.index("dart") == keys.index("mujoco") + 1  # where the run writes it
    with pytest.raises(RecordError, match="engine.name: 'gait' cannot name the walk's section"):
        rm.Metrics.from_dict({**data, "engine": {**data["engine"], "name": "gait"}})


def test_a_folder_that_does_not_fit_is_one_line():
    data = json.loads((ROOT / "tests" / "recorded" / "optimized.metrics.json").read_text())
    data["mujoco"]["impacts"][1]["velocity_error"] = "small"
    with pytest.raises(RecordError, match=r"^metrics.json: mujoco.impacts\[1\].velocity_error: expected a number or null, got a string$"):
        rm.Metrics.from_dict(data, "metrics.json: ")


@pytest.fixture(scope="module")
def metrics_validator():
    jsonschema = pytest.importorskip("jsonschema")
    from hzd_mj.product.input import schema

    shipped = json.loads((schema.SCHEMA_DIR / "metrics.schema.json").read_text())
    assert shipped == schema.metrics_schema(), "regenerate: python -m hzd_mj.product.input.schema --write"
    jsonschema.Draft202012Validator.check_schema(shipped)
    return jsonschema.Draft202012Validator(shipped)


def test_the_schema_refuses_what_the_records_refuse(metrics_validator):
    data = json.loads((ROOT / "tests" / "recorded" / "optimized.metrics.json").read_text())
    data["mujoco"]["summary"]["rebounds"] = 0.5
    assert not metrics_validator.is_valid(data)
    data = json.loads((ROOT / "tests" / "recorded" / "optimized.metrics.json").read_text())
    data["zero_dynamics"]["unknown_key"] = 1
    assert not metrics_validator.is_valid(data)


DOC_SECTIONS = {
    "Top level": rm.Metrics, "`gait`": rm.Gait, "`optimization`": rm.Optimization, "`zero_dynamics`": rm.ZeroDynamics,
    "`analytic`": rm.Analytic, "`mujoco`": rm.WalkSection, "`mujoco.impacts`": rm.Impact, "`mujoco.stances`": rm.Stance,
    "`mujoco.gait_budget`": rm.GaitBudget, "`mujoco.ladder`": rm.Ladder, "`mujoco.ablation`": rm.Ablation,
    "`mujoco.summary`": rm.WalkSummary, "`mujoco.roundoff`": rm.RoundoffEnsemble,
}
"""docs/metrics.md's sections with a key table, by the start of their heading, and their records."""
OWN_SECTIONS = {rm.Metrics: {"gait", "optimization", "zero_dynamics", "analytic", "mujoco"},
                rm.WalkSection: {"impacts", "stances", "gait_budget", "ladder", "ablation", "ablation_ties", "summary", "roundoff"}}
"""Fields documented by a section of their own rather than a row."""
AS_DOCUMENTED = {rm.Metrics: {"engine_walk": {"drake", "dart"}}}
"""Fields the page names otherwise: the engine's walk is documented under the engines' names."""


def _doc_tables() -> dict[type, set[str]]:
    text = (ROOT / "docs" / "metrics.md").read_text(encoding="utf-8")
    parts = re.split(r"^#{2,3} (.*)$", text, flags=re.M)
    out: dict[type, set[str]] = {}
    for head, body in zip(parts[1::2], parts[2::2]):
        record = next((r for start, r in DOC_SECTIONS.items() if head.strip() == start or head.strip().startswith(start + " ")), None)
        if record is None:
            continue
        keys = out.setdefault(record, set())
        for line in body.splitlines():
            if line.startswith("| `"):
                keys |= set(re.findall(r"`([^`]+)`", line.split("|")[1]))
    return out


def test_docs_metrics_tables_are_the_records_fields():
    tables = _doc_tables()
    assert set(tables) == set(DOC_SECTIONS.values())
    for record, keys in tables.items():
        fields = set(record.keys())
        for name, shown in AS_DOCUMENTED.get(record, {}).items():
            fields = (fields - {name}) | shown
        assert not keys - fields, f"docs/metrics.md documents keys {record.__name__} does not have: {sorted(keys - fields)}"
        missing = fields - keys - OWN_SECTIONS.get(record, set())
        assert not missing, f"docs/metrics.md does not document {record.__name__}'s {sorted(missing)}"


# ---------------------------------------------------------------------------------------------
# A sweep's rows (``records.sweep.SweepRow``)

SWEEP_EXTRAS = {"engine", "engine_settings", "engine_version", "old_foot_released"}
"""Columns a row carries beside its experiment's declared ones: an engine axis's, and the
counterfactual's flag (``study.experiments.settings_columns``)."""


def test_a_sweep_row_has_every_column_the_experiments_declare():
    from hzd_mj.records.sweep import SweepRow
    from hzd_mj.study.experiments import COLUMNS

    declared = {c for cols in COLUMNS.values() for c in cols}
    assert set(SweepRow.keys()) - {"values"} == declared | SWEEP_EXTRAS


@pytest.mark.parametrize("path", sorted((ROOT / "docs" / "numbers" / "sweeps").glob("*.csv")), ids=lambda p: p.stem)
def test_every_shipped_sweep_reads_as_rows_of_its_types(path):
    import csv

    from hzd_mj.records.sweep import SweepRow

    with path.open(encoding="utf-8") as f:
        cells = list(csv.DictReader(f))
    rows = [SweepRow.from_cells(c, f"{path.name}: ") for c in cells]
    for c, r in zip(cells, rows):
        assert r.values == json.loads(c["key"]) and r.point == int(c["point_id"])
        for name, text in c.items():  # each cell as its type: empty is None, a flag a bool, a number a float, text as written
            v = getattr(r, name)
            assert (v is None) if text == "" else (v == (text == "true") if text in ("true", "false") else
                                                    (v == float(text) or v != v) if isinstance(v, float) else v == text), (name, text)


def test_a_sweep_cell_that_does_not_fit_is_one_line_naming_the_column():
    from hzd_mj.records.sweep import SweepRow

    assert SweepRow.from_cells({"point_id": "3", "walked": "", "failure": "fell"}).walked is None
    with pytest.raises(RecordError, match=r"^p3: walked: expected true or false, got 'yes'$"):
        SweepRow.from_cells({"point_id": "3", "walked": "yes"}, "p3: ")
    with pytest.raises(RecordError, match=r"^p3: period_gap_measured: expected a number, got 'big'$"):
        SweepRow.from_cells({"period_gap_measured": "big"}, "p3: ")
    with pytest.raises(RecordError, match=r"^p3: flux: a column SweepRow does not have"):
        SweepRow.from_cells({"flux": "1"}, "p3: ")
    with pytest.raises(RecordError, match=r"^p3: key: expected a JSON object"):
        SweepRow.from_cells({"key": "[1, 2]"}, "p3: ")
