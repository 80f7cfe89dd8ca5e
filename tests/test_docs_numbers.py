"""The numbers README.md and docs/ quote are what the code produces (scripts/regenerate_docs.py).

Fast: every quote and summary in the docs is what the stored runs' metrics (docs/numbers/) give,
and every quoted figure is there. Slow: a fresh run of each tested manifest run gives the stored
metrics: to the last bit on the stored runs' CPU and versions, within each quote's tolerance
elsewhere (the last bits, and through the optimizer and the contact the printed digits, depend on
them: tests/test_examples.py VERSIONS)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))

import regenerate_docs as rd  # noqa: E402

from hzd_mj.product.run.summary import BIT_KEYS  # noqa: E402  (what the last bits depend on: held to the bit only where all agree)

ENVIRONMENT = ("mujoco", "numpy", "scipy", "python", "cpu")
"""What every stored run names (folders written before ``cpu_flags`` and ``blas`` existed lack them)."""


def _stored() -> dict[str, dict | list]:
    return rd.stored()


def test_every_quoted_number_is_what_the_stored_runs_give():
    bad = rd.problems(_stored())
    assert not bad, "\n".join(bad) + "\n(python scripts/regenerate_docs.py rewrites them)"


def test_every_quote_is_found_exactly_once_so_it_can_be_rewritten():
    m = rd.manifest()
    for q in m["quotes"]:
        text = (ROOT / q["doc"]).read_text()
        assert len(rd.quote_pattern(q).findall(text)) == 1, q["text"]
        assert set(q["values"]) == set(q["tolerance"]) | set(q.get("words", {})), q["text"]


def test_a_changed_number_is_caught():
    """The check is not vacuous: a doc whose number is moved by one in its last digit fails it."""
    runs = _stored()
    m = rd.manifest()
    q = m["quotes"][0]
    doc = (ROOT / q["doc"]).read_text()
    right = rd.render(q, runs)
    first = q["values"][next(iter(q["values"]))]
    name, path = first.split(":", 1)
    moved = json.loads(json.dumps(runs))
    parts = path.split("*")[0]
    holder = rd.lookup(moved[name], parts.rsplit(".", 1)[0])
    holder[parts.rsplit(".", 1)[1]] *= 1.5
    docs = {d["doc"]: (ROOT / d["doc"]).read_text() for d in m["quotes"] + m["summaries"]}
    assert right in doc and any(q["doc"] in p for p in rd.problems(moved, docs))


def test_every_run_the_docs_quote_is_a_shipped_gait():
    for name, spec in rd.manifest()["runs"].items():
        assert (ROOT / spec["args"][0]).is_file(), name
        env = rd.stored_metrics(name)["environment"]
        assert all(env.get(k) for k in ENVIRONMENT), (name, env)


@pytest.mark.slow
@pytest.mark.parametrize("name", [n for n, s in rd.manifest()["runs"].items() if s["tested"]])
def test_a_fresh_run_gives_the_quoted_numbers(name, tmp_path):
    spec = rd.manifest()["runs"][name]
    stored_env = rd.stored_metrics(name)["environment"]
    from hzd_mj.product.run.summary import environment

    here = environment()
    other = [f"{k} {here.get(k)} (stored: {stored_env.get(k)})" for k in ("mujoco", "numpy", "scipy", "python") if here.get(k) != stored_env.get(k)]
    if other:
        pytest.skip("the docs quote other versions (" + "; ".join(other) + "): ci/lock.txt has theirs, and CI's newest venv runs this")
    args = [a for a in spec["args"] if a != "--no-video"] + ["--no-video"]
    proc = subprocess.run([sys.executable, "-m", "hzd_mj.run", *args, "--out", str(tmp_path / name), "--quiet"],
                          cwd=ROOT, capture_output=True, text=True, timeout=1800)
    assert proc.returncode in (0, 1), proc.stderr
    fresh = json.loads((tmp_path / name / "metrics.json").read_text())
    stored = rd.stored_metrics(name)
    same = all(fresh["environment"].get(k) == stored["environment"].get(k) for k in BIT_KEYS)
    checked = 0
    for q in rd.manifest()["quotes"]:
        for field, source in q["values"].items():
            if rd.names_in(source) != {name}:
                continue
            try:
                got = rd.value_of(source, {name: fresh})
            except (KeyError, IndexError, TypeError):
                if source.split(":", 1)[1].startswith("video."):
                    continue  # the test walks without video
                raise
            want = rd.value_of(source, {name: stored})
            checked += 1
            if same:
                assert got == want, (q["text"], field, got, want)
            elif isinstance(want, str):
                continue  # a word (confirmed / by definition) may flip on another CPU; its numbers are checked
            else:
                assert abs(got - want) <= q["tolerance"][field], (q["text"], field, got, want, "tolerance", q["tolerance"][field])
    assert checked > 0


def test_every_sweep_the_docs_quote_is_a_shipped_sweep_with_its_rows_kept():
    for name, spec in rd.manifest()["sweeps"].items():
        assert (ROOT / spec["file"]).is_file(), name
        rows = rd.stored_rows(name)
        assert rows and all(r["mujoco_version"] for r in rows), name
        assert json.loads((ROOT / spec["file"]).read_text())["name"] == name


def test_a_sweep_value_reads_the_one_matching_row_or_an_aggregate():
    rows = [{"a": "1.0", "b": "x", "v": "0.5"}, {"a": "2", "b": "x", "v": "1.5"}, {"a": "2", "b": "y", "v": "4"}]
    runs = {"s": rows, "r": {"m": {"k": 2.0}}}
    assert rd.value_of("s{a=1}:v*100", runs) == 50.0
    assert rd.value_of("s{a=2,b=y}:v", runs) == 4.0
    assert rd.value_of("s{b=x}:max(v)", runs) == 1.5 and rd.value_of("s:count(v)", runs) == 3
    assert rd.value_of("s{b=x}:median(v)", runs) == 1.0
    assert rd.value_of("s{a=2,b=y}:v / r:m.k", runs) == 2.0
    assert rd.names_in("s{a=2,b=y}:v / r:m.k") == {"s", "r"}
    runs["r"]["list"] = [{"x": 1.0}, {"x": 5.0}, {"x": 2.0}]
    assert rd.value_of("r:median(list[*].x)*2", runs) == 4.0 and rd.value_of("r:count(list[*].x)", runs) == 3
    assert rd.value_of("s{a=3}:count(v)", runs) == 0
    for ambiguous in ("s{a=2}:v", "s{a=3}:v", "s{a=3}:min(v)", "s{c=1}:v"):
        with pytest.raises(KeyError):
            rd.value_of(ambiguous, runs)


def test_a_changed_sweep_number_is_caught():
    m = rd.manifest()
    q = next((q for q in m["quotes"] if any(isinstance(_stored()[n], list) for v in q["values"].values() for n in rd.names_in(v))), None)
    if q is None:
        pytest.skip("no quote reads a sweep")
    runs = _stored()
    moved = json.loads(json.dumps(runs))
    for name in {n for v in q["values"].values() for n in rd.names_in(v)}:
        if isinstance(moved[name], list):
            for row in moved[name]:
                for k, v in row.items():
                    try:
                        row[k] = repr(float(v) * 1.5 + 0.37) if k not in SETTINGS_COLUMNS else v
                    except ValueError:
                        pass
    docs = {d["doc"]: (ROOT / d["doc"]).read_text() for d in m["quotes"] + m["summaries"]}
    assert any(q["doc"] in p for p in rd.problems(moved, docs))


SETTINGS_COLUMNS = ("point_id", "timestep_s", "coarse_timestep_s", "solref_0", "solref_1", "friction", "foot_radius_m",
                    "control_dt_s", "impratio")
"""The columns sweep values select rows by (left as they are when the metrics are moved)."""


@pytest.mark.slow
@pytest.mark.parametrize("name", [n for n, s in rd.manifest()["sweeps"].items() if s.get("tested")])
def test_a_fresh_sweep_gives_the_quoted_numbers(name, tmp_path):
    """On the stored sweep's MuJoCo version: each quoted value within its tolerance (a wall-clock
    value, tolerance "timing", is not compared)."""
    import mujoco

    stored = rd.stored_rows(name)
    if stored[0]["mujoco_version"] != mujoco.__version__:
        pytest.skip(f"the docs quote MuJoCo {stored[0]['mujoco_version']} (here {mujoco.__version__})")
    spec = rd.manifest()["sweeps"][name]
    proc = subprocess.run([sys.executable, "-m", "hzd_mj.sweep", spec["file"], "--out", str(tmp_path / name), "--quiet"],
                          cwd=ROOT, capture_output=True, text=True, timeout=1800)
    assert proc.returncode == 0, proc.stderr
    fresh = rd.read_rows(tmp_path / name / "results.csv")
    checked = 0
    for q in rd.manifest()["quotes"]:
        for field, source in q["values"].items():
            if rd.names_in(source) != {name} or q["tolerance"].get(field) == "timing":
                continue
            got, want = rd.value_of(source, {name: fresh}), rd.value_of(source, {name: stored})
            checked += 1
            if isinstance(want, str):
                assert got == want, (q["text"], field)
            else:
                assert abs(got - want) <= q["tolerance"][field], (q["text"], field, got, want, q["tolerance"][field])
    assert checked > 0
