"""The registry of engines (``hzd_mj.engine.registry``): one entry per engine, and everything
above the engine reads it.

The proof is a fourth engine, registered here and named nowhere in hzd_mj (tests/mirror_engine.py:
MuJoCo's own physics behind the one-step interface under the name "mirror", with a setting of
its own). Registered, it is in the gait file's parser and JSON Schema, the command line's
``--engine`` choices, the sweep's axes and their schema, the labels of the report; it walks
through the same walk loop; and a run on it goes end to end. Its walk at the validation preset's
values is MuJoCo's own walk (the independent answer: the fleet's serial path, its contact
sensors and energies), and its own setting reaches its physics (another time constant, another
footstrike).
"""

from __future__ import annotations

import copy
import json
import tomllib
from pathlib import Path

import numpy as np
import pytest

from hzd_mj.engine import api, registry
from hzd_mj.engine.walk import walker
from hzd_mj.engine.settings import PRESETS, DartSettings, DrakeSettings, MujocoSettings
from hzd_mj.errors import SpecError
from hzd_mj.product.input import gait_file
from hzd_mj.product.input.schema import gait_schema, sweep_schema
from hzd_mj.product.input.sweep_file import parse_sweep
from hzd_mj.study import plan

from mirror_engine import MIRROR, MirrorSettings

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def mirror():
    with registry.registered(MIRROR) as entry:
        yield entry
    assert "mirror" not in registry.names()


def test_the_shipped_engines_are_registered_with_their_settings_and_capabilities():
    assert registry.names() == ("mujoco", "drake", "dart")
    assert registry.engine_of(None) is registry.MUJOCO and registry.engine_of(MujocoSettings()) is registry.MUJOCO
    assert registry.engine_of(DrakeSettings()).name == "drake" and registry.engine_of(DartSettings()).label == "DART"
    assert registry.get("mujoco").capabilities.ablation and not registry.get("drake").capabilities.ablation
    assert registry.get("dart").capabilities.rigid and not registry.get("drake").capabilities.rigid
    assert set(registry.sweep_axes()) >= {"drake_stiffness", "drake_solver", "dart_restitution", "dart_split_impulse"}
    assert "drake_timestep" not in registry.sweep_axes()  # the timestep, friction and foot radius are every engine's own axes


def test_an_engine_section_reads_back_to_its_settings():
    """``Engine.section`` is ``parse_engine``'s inverse (gait_resolved.json writes it)."""
    mj = MujocoSettings(friction=0.7)
    for settings in (DrakeSettings(stiffness=1e8, solver="lagged", friction=0.7), DartSettings(timestep=5e-5, restitution=0.2, friction=0.7)):
        section = registry.section_of(settings)
        assert gait_file.parse_engine(json.loads(json.dumps(section)), mj) == settings
    assert registry.section_of(None) == {"name": "mujoco"}


def test_a_registration_is_checked():
    with pytest.raises(ValueError, match="registered already"):
        registry.register(registry.MUJOCO)
    with pytest.raises(ValueError, match="no field timeconst"):
        registry.Engine(name="bad", label="Bad", family="x", settings=DartSettings,
                        keys=(*registry.COMMON_KEYS, registry.Setting("timeconst", "positive")))
    with pytest.raises(ValueError, match="must include timestep"):
        registry.Engine(name="bad", label="Bad", family="x", settings=MirrorSettings, keys=(registry.Setting("timeconst", "positive"),))
    with pytest.raises(SpecError, match=r"^engine.name: one of mujoco, drake, dart, got a string \('nope'\)"):
        registry.get("nope")


def test_a_fourth_engine_is_in_the_gait_file_and_its_schema(mirror):
    jsonschema = pytest.importorskip("jsonschema")
    mj = MujocoSettings(foot_radius=0.003)
    assert gait_file.parse_engine({"name": "mirror", "timeconst": 0.002}, mj) == MirrorSettings(timeconst=0.002, foot_radius=0.003)
    with pytest.raises(SpecError, match=r"^engine.timeconst: must be positive"):
        gait_file.parse_engine({"name": "mirror", "timeconst": -1}, mj)
    with pytest.raises(SpecError, match=r"^engine.timeconst: at least two timesteps"):  # the record's own rule, named as in the file
        gait_file.parse_engine({"name": "mirror", "timeconst": 1e-5}, mj)
    with pytest.raises(SpecError, match=r"^engine.restitution: a setting of dart, not of mirror \(mirror's keys: timestep, friction"):
        gait_file.parse_engine({"name": "mirror", "restitution": 0.1}, mj)
    schema = gait_schema()
    raw = json.loads((ROOT / "gaits" / "optimized.json").read_text())
    jsonschema.validate({**raw, "engine": {"name": "mirror", "timeconst": 0.002}}, schema)
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate({**raw, "engine": {"name": "mirror", "stiffness": 1e8}}, schema)
    spec = gait_file.parse_spec({**raw, "engine": {"name": "mirror"}})
    assert spec.engine_name == "mirror" and spec.engine_entry is mirror
    resolved = gait_file.resolved_gait_file(spec, gait_file.resolve_gait(spec.gait, spec.model).gait, None)
    assert gait_file.parse_spec(resolved).engine == spec.engine  # gait_resolved.json walks the same engine again


def _engine_choices() -> tuple[str, ...]:
    from hzd_mj.product.run.run import parser

    return tuple(next(a for a in parser()._actions if "--engine" in a.option_strings).choices)


def test_a_fourth_engine_is_a_choice_of_the_command_line(mirror):
    assert _engine_choices() == ("mujoco", "drake", "dart", "mirror")


def test_the_command_lines_choices_are_the_registered_engines():
    assert _engine_choices() == ("mujoco", "drake", "dart")


def test_a_fourth_engine_is_on_the_sweeps_axes(mirror):
    jsonschema = pytest.importorskip("jsonschema")
    assert "mirror_timeconst" in plan.axes() and "mirror_timestep" not in plan.axes()
    sweep = {"name": "t", "gait": str(ROOT / "gaits" / "optimized_resolved.json"), "experiment": {"kind": "walk", "steps": 2},
             "grid": {"engine": ["mirror"], "mirror_timeconst": [0.001, 0.002]}}
    jsonschema.validate(sweep, sweep_schema())
    spec = parse_sweep(sweep, ROOT / "sweeps" / "t.json")
    assert [p.engine for p in spec.points] == [MirrorSettings(timeconst=0.001), MirrorSettings(timeconst=0.002)]
    assert spec.varied() == ["mirror_timeconst"]
    with pytest.raises(SpecError, match="mirror_timeconst is a setting of mirror, and this point walks on dart"):
        parse_sweep({**sweep, "grid": {"engine": ["dart"], "mirror_timeconst": [0.001]}}, ROOT / "sweeps" / "t.json")
    with pytest.raises(SpecError, match="the engine axis applies to walk and footstrike experiments on mirror"):
        parse_sweep({**sweep, "experiment": {"kind": "poincare"}}, ROOT / "sweeps" / "t.json")


@pytest.fixture(scope="module")
def optimized():
    from hzd_mj.hzd import zero_dynamics

    spec = gait_file.load_spec(ROOT / "gaits" / "optimized.json")
    zd = zero_dynamics.analyze(gait_file.resolve_gait(spec.gait, spec.model).gait, spec.model)
    orb = zero_dynamics.orbit_at(zd, np.array([0.0]))
    return spec, zd, orb.q[0], orb.dq[0]


def test_a_fourth_engine_walks_and_at_the_presets_values_it_is_mujocos_own_walk(mirror, optimized):
    """The mirror through ``walk_twin`` against MuJoCo's own walk (the fleet's serial path) of the
    validation preset: the same footstrikes at the same physics steps, to round-off; with twice
    the time constant the footstrikes move (its own setting reaches the physics)."""
    spec, zd, q0, dq0 = optimized
    settings = PRESETS["validation"]
    model = api.build_model(spec.model, settings)
    own = walker.walk(copy.copy(model), zd.gait, spec.controller, spec.model, settings, q0, dq0, 2, zd.period_s)
    twin = api.walk_twin(spec.model, settings, zd.gait, spec.controller, zd, q0, dq0, 2, engine=MirrorSettings())
    assert twin.engine == "mirror" and twin.engine_version.startswith("mirror over mujoco")
    assert twin.effective_contact["engine"] == "mirror"
    assert own.steps_completed == twin.walk.steps_completed == 2 and own.physics_steps == twin.walk.physics_steps
    for a, b in zip(own.strikes, twin.walk.strikes):
        assert b.t_contact == pytest.approx(a.t_contact, abs=1e-3 * settings.timestep)
        np.testing.assert_allclose(b.qvel_pre, a.qvel_pre, rtol=0, atol=1e-9)
    ca = api.compare_walk(own, zd, spec.controller, settings, model).as_dict()["impacts"]
    cb = twin.comparison.as_dict()["impacts"]
    for i, j in zip(ca, cb):
        assert j["velocity_error"] == pytest.approx(i["velocity_error"], rel=1e-6)
    softer = api.walk_twin(spec.model, settings, zd.gait, spec.controller, zd, q0, dq0, 1, engine=MirrorSettings(timeconst=0.002))
    first = softer.comparison.as_dict()["impacts"][0]
    assert first["impact_duration_s"] > 1.5 * cb[0]["impact_duration_s"]  # a softer contact: a longer footstrike


@pytest.mark.slow
def test_a_fourth_engine_runs_end_to_end(mirror, tmp_path):
    """``python -m hzd_mj.run gaits/optimized.json --engine mirror``, in process: the same run
    folder as an engine run's, every section and figure, the engine named as registered."""
    from hzd_mj.product.run.run import main

    out = tmp_path / "run"
    code = main([str(ROOT / "gaits" / "optimized.json"), "--engine", "mirror", "--steps", "4", "--no-video", "--quiet", "--out", str(out)])
    assert code == 0, (out / "metrics.json").read_text() if (out / "metrics.json").exists() else "no metrics"
    m = json.loads((out / "metrics.json").read_text())
    assert m["engine"]["name"] == "mirror" and m["engine"]["version"] == "mirror over mujoco " + m["environment"]["mujoco"]
    assert m["mujoco"] is None and m["mirror"]["steps_completed"] == 4
    assert m["engine"]["settings"] == {"timestep": 2.5e-5, "friction": 1.0, "foot_radius": 0.002, "timeconst": 0.001}
    assert all(c["passed"] for c in m["checks"]), [c for c in m["checks"] if not c["passed"]]
    assert any(c["name"].startswith("Mirror footstrikes match the ideal impact") for c in m["checks"])
    text = (out / "report.md").read_text()
    assert "physical walk on mirror over mujoco" in text and "### Mirror summary" in text
    resolved = json.loads((out / "gait_resolved.json").read_text())
    assert resolved["engine"] == {"name": "mirror", "timestep": 2.5e-5, "friction": 1.0, "foot_radius": 0.002, "timeconst": 0.001}
    for name in ("impact_comparison.png", "impact_forces.png", "phase_portrait_q1.png", "report.html"):
        assert (out / name).is_file(), name


def test_every_engine_extra_is_a_pip_extra_that_ci_tests():
    """Each registered engine's pip extra is in pyproject.toml, and .ci/run reads the registry
    for the venvs it builds (one per extra)."""
    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    for name in registry.names():
        e = registry.get(name)
        if e.extra is not None:
            assert e.extra in extras, e.extra
    assert "registry" in (ROOT / ".ci" / "run").read_text()
