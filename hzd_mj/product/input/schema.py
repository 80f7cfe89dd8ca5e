"""JSON Schemas of gait files and sweep files, for editors (completion, hover docs, red squiggles).

usage: python -m hzd_mj.product.input.schema [--write]

The schemas are built here from the parsers' own key lists and choices (gait_file.*_KEYS,
sweep_file.TOP_KEYS and EXPERIMENT_KEYS, study.plan.axes(), engine.settings.PRESETS, and each
registered engine's keys from engine.registry), so a
key the parser reads is a key the schema names. What a JSON Schema cannot say (a Bézier q3 as
long as q2, solref in one form or the other, a gait with a periodic orbit) stays the parser's:
a file the schema accepts can still be refused with a one-line message, never the other way
round (tests/test_truth.py checks both on the shipped files and the bad-input catalogs).

The shipped copies are hzd_mj/schemas/gait.schema.json and sweep.schema.json, and the schema
of what a run writes, metrics.schema.json (from its records, hzd_mj/records/metrics.py), and
robot.schema.json (robot files, robots/*.json: hzd_mj/model/robot.py's keys); --write
regenerates them. Point a file at one with "$schema", e.g. in gaits/:
  {"$schema": "../hzd_mj/schemas/gait.schema.json", "name": ..., "gait": ...}
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from ... import limits
from ...engine import registry
from ...engine.settings import ABLATION_SUBSETS, CONES, INTEGRATORS, PRESETS
from ...jsonfile import NAME_PATTERN
from ...model import robot as rb
from ...study.plan import KINDS, axes
from . import gait_file as gf, robot_gait_file as rg, sweep_file as sf

__all__ = ["SCHEMA_DIR", "gait_schema", "main", "metrics_schema", "schema_text", "sweep_schema"]

SCHEMA_DIR = Path(__file__).resolve().parents[2] / "schemas"
DRAFT = "https://json-schema.org/draft/2020-12/schema"

NUMBER = {"type": "number"}
POSITIVE = {"type": "number", "exclusiveMinimum": 0}
NONNEG = {"type": "number", "minimum": 0}


def _int(minimum: int, maximum: int | None = None) -> dict:
    out = {"type": "integer", "minimum": minimum}
    if maximum is not None:
        out["maximum"] = maximum
    return out


def _numbers(n: int | None = None, min_items: int = 0, item: dict = NUMBER) -> dict:
    out: dict = {"type": "array", "items": item}
    if n is not None:
        out["minItems"] = out["maxItems"] = n
    elif min_items:
        out["minItems"] = min_items
    return out


def _section(keys: tuple[str, ...], props: dict, required: tuple[str, ...] = (), doc: str = "") -> dict:
    missing = [k for k in keys if k not in props] + [k for k in props if k not in keys]
    if missing:  # the schema's table and the parser's keys must name the same fields
        raise AssertionError(f"schema and parser disagree on {missing}")
    out = {"type": "object", "additionalProperties": False, "properties": {k: props[k] for k in keys}}
    if required:
        out["required"] = list(required)
    if doc:
        out["description"] = doc
    return out


def _doc(schema: dict, text: str) -> dict:
    return {**schema, "description": text}


def _gait_forms(allow_optimize: bool) -> dict:
    forms = {
        "bezier": _section(gf.BEZIER_KEYS, {
            "theta_plus": _doc(NUMBER, "q1 at s = 0 [rad]"),
            "theta_minus": _doc(NUMBER, "q1 at s = 1 [rad] (different from theta_plus)"),
            "q2": _doc(_numbers(min_items=4), "Bézier coefficients of q2 [rad], degree >= 3"),
            "q3": _doc(_numbers(min_items=4), "Bézier coefficients of q3 [rad], as many as q2"),
        }, required=("theta_plus", "theta_minus", "q2", "q3"), doc="explicit Bézier coefficients (seed section 3.1)"),
        "seed_f": _doc(_numbers(8), "the seed's vector f (section 4.1): q1-, dq1-, and six coefficients"),
        "step_length": _section(gf.STEP_LENGTH_KEYS, {
            "step_length": _doc(POSITIVE, "distance between the feet at impact [m]"),
            "q3_minus": _doc(NUMBER, "torso angle relative to the stance leg at impact [rad]"),
            "dq1_minus": _doc({**NUMBER, "not": {"const": 0}}, "stance-leg velocity at impact [rad/s], negative"),
            "dq2_minus": NUMBER, "dq3_minus": NUMBER,
            "q2_mid": _numbers(), "q3_mid": _numbers(),
        }, required=("step_length", "q3_minus", "dq1_minus"), doc="the seed's step-length parameterization (section 3.3.2)"),
    }
    if allow_optimize:
        forms["optimize"] = _section(gf.OPTIMIZE_KEYS, {
            "from": _doc({"$ref": "#/$defs/gait_start"}, "the starting gait, e.g. {\"seed_f\": [...]}"),
            "mu": POSITIVE, "clearance_m": NONNEG, "torque_limit_Nm": POSITIVE, "target_speed_mps": POSITIVE,
            "min_momentum_ratio": {"type": "number", "minimum": 0, "exclusiveMaximum": 1},
            "nodes": _int(6), "max_iter": _int(1),
        }, required=("from",), doc="minimize int ||u||^2 dt from a starting gait (seed section 3.3)")
    return {"type": "object", "minProperties": 1, "maxProperties": 1, "additionalProperties": False,
            "properties": forms, "description": "exactly one of: " + ", ".join(forms)}


def _mujoco() -> dict:
    return _section(gf.MUJOCO_KEYS, {
        "preset": _doc({"enum": list(PRESETS)}, "contact and integration preset (docs/mujoco.md)"),
        "steps": _doc(_int(1, limits.MAX_STEPS), "footstrikes to walk in MuJoCo"),
        "roundoff_walks": _doc(_int(0, limits.MAX_ROUNDOFF_WALKS), "the round-off ensemble's walks (0: none; at least 3 otherwise): "
                               "the gap's uncertainty is the larger of the fit's and their spread"),
        "timestep": _doc(POSITIVE, "physics timestep [s]"),
        "integrator": {"enum": list(INTEGRATORS)},
        "solref": _doc(_numbers(2), "(timeconst, dampratio) or (-stiffness, -damping)"),
        "solimp": _numbers(5),
        "cone": {"enum": list(CONES)},
        "impratio": POSITIVE,
        "friction": NONNEG,
        "foot_radius": _doc(POSITIVE, "sphere foot radius [m]"),
        "control_dt": _doc(POSITIVE, "control period [s], a whole number of timesteps"),
        "old_foot_frictionless": {"type": "boolean"},
        "old_foot_released": {"type": "boolean", "description": "counterfactual: the old stance foot's contact off from the new foot's first contact (any engine)"},
        "hold_torque_through_footstrike": _doc({"type": "boolean"}, "ablation: keep the pre-contact torque through the footstrike's transient"),
        "coarse_timestep": _doc({"oneOf": [POSITIVE, {"type": "null"}]},
                                "multi-rate: the physics step between footstrikes [s] (null: timestep throughout)"),
        "fine_before_s": _doc({"type": "number", "minimum": 0, "maximum": 1}, "multi-rate: fine steps from this long before contact [s]"),
        "fine_after_s": _doc({"type": "number", "minimum": 0, "maximum": 1}, "multi-rate: and this long after the footstrike [s]"),
    }, doc="the MuJoCo twin: a preset and any setting overridden beside it")


def _engine() -> dict:
    """The ``engine`` section: one form per registered engine, told apart by ``name``."""
    forms = []
    for name in registry.names():
        e = registry.get(name)
        forms.append(_section(e.section_keys, {"name": {"const": name}, **{s.key: s.schema() for s in e.keys}},
                              required=("name",), doc=e.doc or f"{e.label}: {e.family}"))
    return {"oneOf": forms, "description": "the engine of the physical walk (docs/engines.md); default MuJoCo"}


def gait_schema() -> dict:
    """The JSON Schema of a gait file (built from ``gait_file``'s key lists and choices)."""
    gains = {"oneOf": [NONNEG, _numbers(2, item=NONNEG)]}
    props = {
        "$schema": {"type": "string"},
        "name": _doc({"type": "string", "pattern": f"^{NAME_PATTERN.pattern}$"}, "names the run folder"),
        "description": {"type": "string"},
        "robot": _doc({"const": "biped3"}, "the seed's three-link biped (the default); another robot's gait file is "
                      "robot_gait.schema.json's"),
        "model": _section(gf.MODEL_KEYS, {k: POSITIVE for k in gf.MODEL_KEYS}, doc="the biped's parameters [m, kg, m/s²]"),
        "gait": _gait_forms(True),
        "controller": _section(gf.CONTROLLER_KEYS, {"kp": gains, "kd": gains}, doc="PD gains of the output dynamics"),
        "simulation": _section(gf.SIMULATION_KEYS, {
            "steps": _int(1, limits.MAX_STEPS), "guard": {"enum": list(gf.GUARDS)},
            "start": {"oneOf": [{"const": "fixed_point"}, _section(("dq1_minus",), {"dq1_minus": {**NUMBER, "not": {"const": 0}}},
                                                                     required=("dq1_minus",))]},
            "contact_violation": {"enum": list(gf.CONTACT_VIOLATIONS)},
            "mu": POSITIVE, "max_step_time": POSITIVE, "sample_dt": POSITIVE,
        }, doc="the analytic full-order walk"),
        "mujoco": _mujoco(),
        "engine": _engine(),
        "render": _section(gf.RENDER_KEYS, {
            "width": _int(64, 1280), "height": _int(64, 720), "fps": _int(1, 120), "duration_s": POSITIVE,
            "preset": {"enum": list(gf.RENDER_PRESETS)}, "slowmo": {"type": "boolean"},
            "slowmo_factor": {"type": "number", "minimum": 1}, "slowmo_strike": _int(1),
            "ghost": {"type": "boolean"}, "forces": {"type": "boolean"},
        }, doc="the videos"),
    }
    out = _section(gf.TOP_KEYS, props, required=("gait",))
    return {"$schema": DRAFT, "$id": "hzd_mj/gait.schema.json", "title": "hzd_mj gait file",
            "$defs": {"gait_start": _gait_forms(False)}, **out}


AXIS_SCHEMAS: dict[str, dict] = {
    "preset": {"enum": list(PRESETS)}, "integrator": {"enum": list(INTEGRATORS)}, "cone": {"enum": list(CONES)},
    "old_foot_frictionless": {"type": "boolean"}, "old_foot_released": {"type": "boolean"}, "solimp": _numbers(5),
    "start_torso_offset": {"type": "number", "minimum": -1, "maximum": 1}, "push_force": {"type": "number", "minimum": -1e5, "maximum": 1e5},
    "start_dq_scale": {"type": "number", "exclusiveMinimum": 0, "maximum": 10},
    "push_duration": {"type": "number", "exclusiveMinimum": 0, "maximum": 10},
    "push_phase": {"type": "number", "minimum": 0, "exclusiveMaximum": 1},
    "fine_before_s": {"type": "number", "minimum": 0, "maximum": 1}, "fine_after_s": {"type": "number", "minimum": 0, "maximum": 1},
}
"""MuJoCo's sweep axes whose values are not simply positive numbers (``engine`` and each
engine's own axes are the registry's: ``_axis_schema``)."""


def _axis_schema(axis: str) -> dict:
    if axis == "engine":
        return {"enum": list(registry.names())}
    if (setting := registry.sweep_axes().get(axis)) is not None:
        return setting.value_schema()
    return AXIS_SCHEMAS.get(axis, POSITIVE)


def sweep_schema() -> dict:
    """The JSON Schema of a sweep file (built from ``sweep_file``'s key lists and ``study.plan.axes()``)."""
    names = axes()
    axis = {a: _axis_schema(a) for a in names}
    props = {
        "$schema": {"type": "string"},
        "name": {"type": "string", "pattern": f"^{NAME_PATTERN.pattern}$"},
        "description": {"type": "string"},
        "gait": _doc({"type": "string"}, "path of a gait file, relative to the sweep file"),
        "experiment": _section(sf.EXPERIMENT_KEYS, {
            "kind": {"enum": list(KINDS)}, "steps": _int(1, limits.MAX_STEPS), "analytic": {"type": "boolean"},
            "random_states": _int(0, 10000), "seed": _int(0), "dq_spread": POSITIVE, "torso_spread": POSITIVE,
            "lead_s": POSITIVE, "eps": _numbers(item=POSITIVE), "samples": _int(2, 1000), "iterations": _int(0, 100),
            "subsets": _doc({"enum": list(ABLATION_SUBSETS)}, "ablation: each ablation alone and all together, or every subset"),
        }, required=("kind",)),
        "base": _mujoco(),
        "grid": _section(names, {a: {"type": "array", "minItems": 1, "items": s} for a, s in axis.items()},
                         doc="axis: [values]; the sweep is their product"),
        "points": {"type": "array", "items": _section(names, axis)},
        "chunk": _int(1),
    }
    out = _section(sf.TOP_KEYS, props, required=("gait", "experiment"))
    return {"$schema": DRAFT, "$id": "hzd_mj/sweep.schema.json", "title": "hzd_mj sweep file", **out}


def robot_schema() -> dict:
    """The JSON Schema of a robot file (built from ``model.robot``'s key lists). What a schema
    cannot say (the tree's parents listed first, the symmetry's pairs alike, the coordinates
    invertible, one degree of underactuation) stays ``model.robot.parse_robot``'s."""
    name = {"type": "string", "pattern": f"^{NAME_PATTERN.pattern}$"}
    joint = _section(rb.JOINT_KEYS, {
        "name": name, "actuated": {"type": "boolean"}, "armature": _doc(NONNEG, "reflected rotor inertia N^2 J_rotor [kg m^2]"),
        "torque_limit": _doc(POSITIVE, "peak motor torque [N m]"), "range": _doc(_numbers(2), "joint angle range [rad]"),
    }, required=("name", "actuated"), doc="the revolute joint to its parent; its angle is theta_link - theta_parent")
    point = _section(rb.POINT_KEYS, {"name": name, "at": _doc(NUMBER, "[m] along the link"), "mass": _doc(NONNEG, "[kg]")},
                     required=("name", "at", "mass"))
    link = _section(rb.LINK_KEYS, {
        "name": name, "parent": {"anyOf": [name, {"type": "null"}]},
        "attach": _doc(NUMBER, "where it joins its parent, along the parent's axis [m]"),
        "length": _doc(POSITIVE, "[m]"), "mass": _doc(NONNEG, "[kg]"),
        "com": _doc(NUMBER, "centre of mass along its axis from its proximal point [m]"),
        "inertia": _doc(NONNEG, "about its centre of mass [kg m^2]"), "points": {"type": "array", "items": point}, "joint": joint,
    }, required=("name", "parent", "length", "mass", "com", "inertia"))
    foot = _section(rb.FOOT_KEYS, {"name": name, "link": name, "at": _doc(NUMBER, "[m] along the link (default: its length)"),
                                   "radius": _doc(POSITIVE, "sphere foot radius [m]")}, required=("name", "link", "radius"))
    coordinate = _section(rb.COORDINATE_KEYS, {
        "name": name, "angle": _doc({"type": "object", "additionalProperties": NUMBER}, "{link: coefficient}: sum of link angles"),
        "offset": _doc(NUMBER, "[rad]"),
    }, required=("name", "angle"))
    props = {
        "$schema": {"type": "string"}, "name": name, "description": {"type": "string"}, "gravity": _doc(POSITIVE, "[m/s^2]"),
        "links": {"type": "array", "minItems": 1, "maxItems": rb.MAX_LINKS, "items": link},
        "feet": {"type": "array", "minItems": 2, "maxItems": 2, "items": foot},
        "stance": _doc(name, "the foot in stance in the description's labelling"),
        "symmetry": {"type": "array", "minItems": 1, "items": {"type": "array", "minItems": 2, "maxItems": 2, "items": name}},
        "coordinates": {"type": "array", "minItems": 1, "items": coordinate},
        "phase": _doc({"type": "object", "additionalProperties": NUMBER}, "{coordinate: coefficient}: the gait's phase variable"),
    }
    out = _section(rb.TOP_KEYS, props, required=("name", "links", "feet", "stance", "symmetry", "coordinates"))
    return {"$schema": DRAFT, "$id": "hzd_mj/robot.schema.json", "title": "hzd_mj robot file", **out}


def robot_gait_schema() -> dict:
    """The JSON Schema of a described robot's gait file (built from ``robot_gait_file``'s key
    lists; what depends on the robot, the coordinates' names and the number of outputs, stays
    ``robot_gait_file.parse_robot_spec``'s)."""
    gains = {"oneOf": [POSITIVE, _numbers(item=POSITIVE)]}
    angles = {"type": "object", "additionalProperties": NUMBER}
    forms = {
        "bezier": _section(rg.ROBOT_BEZIER_KEYS, {
            "theta_plus": _doc(NUMBER, "the phase variable at s = 0 [rad]"),
            "theta_minus": _doc(NUMBER, "the phase variable at s = 1 [rad]"),
            "alpha": _doc({"type": "array", "minItems": 1, "items": _numbers(min_items=3)},
                          "one row of Bézier coefficients [rad] per controlled coordinate, in coordinate order"),
        }, required=rg.ROBOT_BEZIER_KEYS, doc="explicit Bézier coefficients"),
        "optimize": _section(rg.ROBOT_OPTIMIZE_KEYS, {
            "start": _section(rg.ROBOT_START_KEYS, {
                "pose": _doc(angles, "the pre-impact pose guess by coordinate name [rad] (0 where not named)"),
                "free": _doc({"type": "array", "minItems": 2, "maxItems": 2, "items": {"type": "string"}},
                             "the two coordinates solved to put the swing foot on the ground"),
                "mid_step": _doc(angles, "bends added at mid-step by coordinate name [rad]"),
            }, required=("pose", "free")),
            "speed_mps": _doc(POSITIVE, "[m/s]"), "step_length_m": _doc(POSITIVE, "[m]"), "mu": POSITIVE,
            "min_normal_force_N": POSITIVE, "clearance_m": NUMBER, "degree": _int(3), "max_iter": _int(1),
        }, required=("start", "speed_mps"), doc="minimum int ||tau||^2 dt per metre (hzd.robot_optimize)"),
    }
    mujoco = _mujoco()
    for key in rg.UNSUPPORTED_MUJOCO:
        mujoco["properties"].pop(key)
    props = {
        "$schema": {"type": "string"},
        "name": _doc({"type": "string", "pattern": f"^{NAME_PATTERN.pattern}$"}, "names the run folder"),
        "description": {"type": "string"},
        "robot": _doc({"type": "string", "minLength": 1}, "a shipped robot's name (robots/<name>.json) or a robot file's path"),
        "gait": {"type": "object", "minProperties": 1, "maxProperties": 1, "additionalProperties": False, "properties": forms},
        "controller": _section(rg.ROBOT_CONTROLLER_KEYS, {"epsilon": _doc(POSITIVE, "[s] double poles at -1/epsilon"),
                                                          "kp": gains, "kd": gains}, doc="PD gains of the output dynamics"),
        "simulation": _section(rg.ROBOT_SIMULATION_KEYS, {
            "steps": _int(1, limits.MAX_STEPS), "max_step_time": POSITIVE,
            "poincare_epsilons": _doc(_numbers(min_items=1, item=POSITIVE), "[s] gains of the full-order Poincaré analysis"),
        }, doc="the analytic full-order walk"),
        "mujoco": mujoco,
        "engine": _doc(_engine(), "the engine of the physical walk: MuJoCo, Drake (its discrete plant) or DART (a robot without armature)"),
        "render": _section(gf.RENDER_KEYS, {
            "width": _int(64, 1280), "height": _int(64, 720), "fps": _int(1, 120), "duration_s": POSITIVE,
            "preset": {"enum": list(gf.RENDER_PRESETS)}, "slowmo": {"const": False},
            "slowmo_factor": {"not": {}}, "slowmo_strike": {"not": {}},
            "ghost": {"type": "boolean"}, "forces": {"const": False},
        }, doc="the video (the ghost: the HZD orbit at the same time into the step)"),
    }
    out = _section(rg.ROBOT_TOP_KEYS, props, required=("robot", "gait"))
    return {"$schema": DRAFT, "$id": "hzd_mj/robot_gait.schema.json", "title": "hzd_mj gait file of a described robot", **out}


def metrics_schema() -> dict:
    """The JSON Schema of a run folder's metrics.json, generated from its records
    (``records.metrics``), the walk of each registered engine other than MuJoCo under its name."""
    from ...records.metrics import metrics_schema as from_records

    return from_records(tuple(n for n in registry.names() if registry.get(n).settings is not None))


def robot_metrics_schema() -> dict:
    """The JSON Schema of a described robot's run folder's metrics.json (``records.robot_metrics``)."""
    from ...records.robot_metrics import robot_metrics_schema as from_records

    return from_records(tuple(n for n in registry.names() if registry.get(n).settings is not None))


def schema_text(schema: dict) -> str:
    """``schema`` as the text of a shipped schema file: JSON indented by one, UTF-8 as is, a final newline."""
    return json.dumps(schema, indent=1, ensure_ascii=False) + "\n"


def main(argv: list[str] | None = None) -> int:
    """The command line: print the gait-file schema, or with ``--write`` regenerate the shipped
    schema files (``SCHEMA_DIR``: gait, sweep and metrics.json); returns the exit status (2 for
    any other argument).

    Args:
      argv: the arguments, or None for ``sys.argv[1:]``.
    """
    argv = sys.argv[1:] if argv is None else argv
    texts = {"gait.schema.json": schema_text(gait_schema()), "sweep.schema.json": schema_text(sweep_schema()),
             "metrics.schema.json": schema_text(metrics_schema()), "robot.schema.json": schema_text(robot_schema()),
             "robot_gait.schema.json": schema_text(robot_gait_schema()),
             "robot_metrics.schema.json": schema_text(robot_metrics_schema())}
    if argv == ["--write"]:
        SCHEMA_DIR.mkdir(exist_ok=True)
        for name, text in texts.items():
            (SCHEMA_DIR / name).write_text(text, encoding="utf-8")
            print(SCHEMA_DIR / name)
        return 0
    if argv:
        print("usage: python -m hzd_mj.product.input.schema [--write]", file=sys.stderr)
        return 2
    print(texts["gait.schema.json"], end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
