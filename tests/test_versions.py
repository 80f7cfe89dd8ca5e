"""The version policy: the supported MuJoCo range, the pins, the oldest-dependency constraints,
the one-line refusal of an unsupported MuJoCo, and the same model on MuJoCo 4.0, 4.1 and 4.2."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import mujoco
import pytest

from hzd_mj import run as run_mod, sweep as sweep_mod
from hzd_mj.engine.mujoco import mjcf
from hzd_mj.engine import versions
from hzd_mj.engine.settings import PRESETS
from hzd_mj.errors import UnsupportedEngineError
from hzd_mj.model.params import BipedParams

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())
REQUIREMENT = re.compile(r"^([A-Za-z0-9_.-]+)(\[[^\]]*\])?(.*)$")


def _requirements() -> dict[str, str]:
    """Every dependency of pyproject.toml (runtime and extras): name -> version specifier."""
    out = {}
    deps = list(PYPROJECT["project"]["dependencies"])
    for extra in PYPROJECT["project"]["optional-dependencies"].values():
        deps += extra
    for dep in deps:
        name, _, spec = REQUIREMENT.match(dep.replace(" ", "")).groups()
        out[name.lower()] = spec
    return out


def _pins(path: Path) -> dict[str, str]:
    pins = {}
    for line in path.read_text().splitlines():
        line = line.split("#")[0].strip()
        if line:
            name, version = line.split("==")
            pins[name.strip().lower()] = version.strip()
    return pins


def _same_release(a: str, b: str) -> bool:
    """'2.0' and '2.0.0' are the same release."""
    ra, rb = versions.release(a), versions.release(b)
    n = max(len(ra), len(rb))
    return ra + (0,) * (n - len(ra)) == rb + (0,) * (n - len(rb))


def test_pyproject_pins_the_supported_mujoco_range():
    assert _requirements()["mujoco"] == versions.supported_range()
    assert versions.MUJOCO_MIN in versions.MUJOCO_TESTED
    assert all(versions.supported(v) for v in versions.MUJOCO_TESTED)


def test_oldest_constraints_are_the_lower_bounds():
    """ci/oldest.txt pins each dependency at exactly its pyproject.toml lower bound."""
    reqs, pins = _requirements(), _pins(ROOT / "ci" / "oldest.txt")
    assert set(pins) == set(reqs)
    for name, spec in reqs.items():
        low = re.search(r">=([0-9][0-9.]*)", spec)
        assert low, f"{name}: no lower bound in pyproject.toml"
        assert _same_release(pins[name], low.group(1)), (name, pins[name], low.group(1))


def test_lock_file_pins_what_pyproject_allows():
    pins = _pins(ROOT / "ci" / "lock.txt")
    assert versions.supported(pins["mujoco"])
    for name in _requirements():
        assert name in pins, f"{name} is not in ci/lock.txt"


@pytest.mark.parametrize(
    "version, ok",
    [("4.0.1", True), ("4.1.0", True), ("4.1.7", True), ("4.1.0.dev3", True), ("4.2.0", True), ("4.2.3", True),
     ("4.0.0", False), ("3.17.0", False), ("4.3.0", False), ("4.3.0rc1", False), ("5.0", False), ("4", False)],
)
def test_supported_range(version, ok):
    assert versions.supported(version) is ok


def test_release_parsing():
    assert versions.release("4.1.0") == (4, 1, 0)
    assert versions.release("4.2.0rc1") == (4, 2, 0)
    assert versions.release("4.1.0.post2") == (4, 1, 0)


@pytest.mark.parametrize("installed", ["4.3.0", "3.17.0", None])
def test_unsupported_mujoco_is_one_line(monkeypatch, installed):
    monkeypatch.setattr(versions, "installed_mujoco", lambda: installed)
    with pytest.raises(UnsupportedEngineError) as err:
        versions.check_mujoco()
    message = str(err.value)
    assert "\n" not in message
    assert versions.supported_range() in message
    if installed:
        assert f"MuJoCo {installed} is installed" in message


@pytest.mark.parametrize("installed", ["4.3.0", "3.17.0"])
def test_run_refuses_an_unsupported_mujoco_before_any_work(monkeypatch, tmp_path, capsys, installed):
    monkeypatch.setattr(versions, "installed_mujoco", lambda: installed)
    out = tmp_path / "run"
    code = run_mod.main([str(ROOT / "gaits" / "optimized_resolved.json"), "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 3
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert f"MuJoCo {installed} is installed" in lines[0] and versions.supported_range() in lines[0]
    assert not out.exists() and list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_run_without_mujoco_stages_does_not_need_mujoco(monkeypatch, tmp_path):
    monkeypatch.setattr(versions, "installed_mujoco", lambda: "3.17.0")
    out = tmp_path / "run"
    code = run_mod.main([str(ROOT / "gaits" / "optimized_resolved.json"), "--out", str(out), "--no-mujoco", "--steps", "1", "--quiet"])
    assert code == 0 and (out / "metrics.json").is_file()


def test_sweep_refuses_an_unsupported_mujoco(monkeypatch, tmp_path, capsys):
    monkeypatch.setattr(versions, "installed_mujoco", lambda: "4.3.0")
    out = tmp_path / "sweep"
    code = sweep_mod.main([str(ROOT / "sweeps" / "dampratio.json"), "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 3 and len(err) == 1 and "MuJoCo 4.3.0 is installed" in err[0]
    assert not out.exists()


def test_installed_version_is_the_imported_one():
    assert versions.installed_mujoco() == mujoco.__version__
    assert versions.check_mujoco() == mujoco.__version__


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_same_mixing_rules_on_every_version(preset):
    """The model states its mixing rules explicitly, as each version spells them: on 4.1 the
    global option (plain average, friction max), on 4.0 the per-geom weights (1: plain average)."""
    model = mjcf.build_model(BipedParams(), PRESETS[preset])
    if hasattr(model.opt, "solmix"):
        assert model.opt.solmix == mujoco.mjtSolMix.mjSOLMIX_AVERAGE
        assert model.opt.fricmix == mujoco.mjtFricMix.mjFRICMIX_MAX
    else:
        for name in ("floor", "foot_a", "foot_b"):
            assert model.geom_solmix[model.geom(name).id] == 1.0


def test_sweep_resume_on_another_mujoco_is_refused(tmp_path, capsys):
    """Every row records the MuJoCo that computed it; a folder is never resumed on another."""
    import csv
    import json
    import sqlite3

    content = {"name": "engine", "gait": str(ROOT / "gaits" / "optimized_resolved.json"),
               "experiment": {"kind": "footstrike", "random_states": 0, "lead_s": 0.05},
               "points": [{"dampratio": 10.0}, {"dampratio": 5.0}], "chunk": 1}
    path = tmp_path / "engine.json"
    path.write_text(json.dumps(content))
    out = tmp_path / "out"
    assert sweep_mod.main([str(path), "--out", str(out), "--limit", "1", "--quiet"]) == 0
    rows = list(csv.DictReader(open(out / "results.csv", newline="")))
    assert [r["mujoco_version"] for r in rows] == [mujoco.__version__]
    db = sqlite3.connect(out / "results.sqlite")  # as if an older MuJoCo had computed it
    (row,) = db.execute("SELECT row FROM points").fetchone()
    db.execute("UPDATE points SET row = ?, mujoco_version = '4.0.0'", (json.dumps({**json.loads(row), "mujoco_version": "4.0.0"}),))
    db.commit()
    db.close()
    capsys.readouterr()
    assert sweep_mod.main([str(path), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "computed with MuJoCo 4.0.0" in err[0] and mujoco.__version__ in err[0]
    db = sqlite3.connect(out / "results.sqlite")
    assert db.execute("SELECT COUNT(*) FROM points").fetchone()[0] == 1  # nothing added
