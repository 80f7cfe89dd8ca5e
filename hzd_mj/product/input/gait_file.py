"""Gait files: JSON -> validated frozen dataclasses (the only place user input is parsed).

Every error is a ``SpecError`` whose one-line message names the field (``gait.bezier.q2``)
and says how to fix it; unknown keys get the nearest valid key suggested. The model and theory
objects validate their own parameters and name them as they know them (``ParameterError``:
``steps``, ``bezier.q2``); each is built here inside ``at_section``, which names the parameter
by its path in the file (``simulation.steps``, ``gait.bezier.q2``).
"""

from __future__ import annotations

import dataclasses
import difflib
import re
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ... import __version__, limits
from ...engine import registry
from ...engine.settings import CONES, INTEGRATORS, PRESETS, EngineSettings, MujocoSettings, settings_from, walk_settings
from ...errors import ParameterError, SpecError
from ...hzd.controller import ControllerParams
from ...hzd.gait import BezierGait, from_seed_f, from_step_length
from ...hzd.optimize import OptimizeSpec
from ...hzd.simulate import CONTACT_VIOLATIONS, GUARDS, SimulationParams
from ...jsonfile import NAME_PATTERN, Section, decode, kind_of, number, numbers, read_json_file
from ...model.params import BipedParams
from ..figures.render_settings import RenderSettings

__all__ = ["resolved_gait_file", "EngineChoice", 
    "BEZIER_KEYS", "CONTACT_VIOLATIONS", "CONTROLLER_KEYS", "GAIT_FORMS", "GUARDS", "MODEL_KEYS",
    "MUJOCO_KEYS", "OPTIMIZE_KEYS", "RENDER_KEYS", "RENDER_PRESETS", "SEED_F", "SIMULATION_KEYS", "STEP_LENGTH_KEYS", "TOP_KEYS", "GaitSource",
    "at_section", "engine_keys", "engine_override", "load_spec", "parse_engine", "parse_controller", "parse_gait", "parse_model", "parse_mujoco", "parse_render", "parse_roundoff", "parse_simulation",
    "parse_spec", "parse_text", "read_gait_file", "resolve_gait", "ResolvedGait", "RunSpec",
]

GAIT_FORMS = ("bezier", "seed_f", "step_length", "optimize")
MODEL_KEYS = ("r", "l", "m", "Mh", "Mt", "g")
BEZIER_KEYS = ("theta_plus", "theta_minus", "q2", "q3")
STEP_LENGTH_KEYS = ("step_length", "q3_minus", "dq1_minus", "dq2_minus", "dq3_minus", "q2_mid", "q3_mid")
OPTIMIZE_KEYS = ("from", "mu", "clearance_m", "torque_limit_Nm", "target_speed_mps", "min_momentum_ratio", "nodes", "max_iter")
CONTROLLER_KEYS = ("kp", "kd")
SIMULATION_KEYS = ("steps", "guard", "start", "contact_violation", "mu", "max_step_time", "sample_dt")
RENDER_PRESETS = ("fast", "quality")
"""The keys and choices of every section: the parser below reads them, and so does the JSON
Schema (product/input/schema.py), so the two cannot disagree on a name. The simulation's
choices, ``GUARDS`` and ``CONTACT_VIOLATIONS``, are the theory's own (``hzd.simulate``),
imported here."""
SEED_F = (-0.3478, -3.0765, 0.1520, 0.3604, 0.5711, 2.8535, 2.8806, 3.2398)
"""The seed's provided parameter vector f (seed section 4.1)."""


@contextmanager
def at_section(section: str) -> Iterator[None]:
    """Build model or theory objects from the file's ``section``: a ``ParameterError`` they
    raise (naming their own parameter, ``steps``) becomes a ``SpecError`` naming its path in the
    file (``simulation.steps``), from None. Other errors pass unchanged, among them the
    ``SpecError`` an inner ``at_section`` has already made of one.

    Args:
      section: the dotted path of the section the objects' parameters come from
        (``"simulation"``, ``"gait.optimize"``).
    """
    try:
        yield
    except ParameterError as err:
        raise err.at(section) from None


@dataclass(frozen=True)
class GaitSource:
    """The ``gait`` section as given: its form and validated content.

    Attributes:
      form: one of ``GAIT_FORMS``.
      data: ``bezier``: the ``BezierGait``; ``seed_f``: the vector f as a tuple (radians, rad/s);
        ``step_length``: the form's fields by name (SI units); ``optimize``: ``(GaitSource of
        the start, OptimizeSpec)``.
    """

    form: str
    data: Any  # BezierGait | tuple (seed_f) | dict (step_length) | (GaitSource, OptimizeSpec)


class EngineChoice:
    """The engine a parsed gait file's physical walk runs on, from its ``engine`` field (the
    engine's settings record, or None for MuJoCo): the three-link biped's ``RunSpec`` and a
    described robot's ``robot_gait_file.RobotRunSpec`` alike."""

    engine: EngineSettings | None

    @property
    def engine_entry(self) -> registry.Engine:
        """The registered engine the physical walk runs on (``engine.registry``)."""
        return registry.engine_of(self.engine)

    @property
    def engine_name(self) -> str:
        """The engine the physical walk runs on: "mujoco", "drake", "dart", or another registered one."""
        return self.engine_entry.name


@dataclass(frozen=True)
class RunSpec(EngineChoice):
    """A whole gait file, validated (``parse_spec``).

    Attributes:
      name: the run's name (it names the run folder).
      description: free text.
      model: the biped (``model`` section).
      gait: the ``gait`` section, not yet resolved (``resolve_gait``).
      controller: the PD gains (``controller``).
      simulation: the analytic walk's settings (``simulation``).
      mujoco: the MuJoCo twin's settings (``mujoco``, a preset and its overrides).
      mujoco_steps: footstrikes to walk in MuJoCo (``mujoco.steps``), or None for ``simulation.steps``.
      roundoff_walks: the round-off ensemble's size (``mujoco.roundoff_walks``,
        ``engine.experiments.roundoff``); 0 for none.
      render: the videos' settings (``render``).
      raw: the decoded file, as read.
      engine: the engine of the physical walk (``engine``): a registered engine's settings
        record (``DrakeSettings``, ``DartSettings``, ...), or None for MuJoCo (whose settings
        are ``mujoco``).
    """

    name: str
    description: str
    model: BipedParams
    gait: GaitSource
    controller: ControllerParams
    simulation: SimulationParams
    mujoco: MujocoSettings = field(default_factory=MujocoSettings)
    mujoco_steps: int | None = None  # footstrikes to walk in MuJoCo (default: simulation.steps)
    roundoff_walks: int = 0  # the round-off ensemble's walks (mujoco.roundoff_walks; 0: none)
    render: RenderSettings = field(default_factory=RenderSettings)
    raw: dict = field(repr=False, default_factory=dict)
    engine: EngineSettings | None = None  # the walk on another registered engine (``engine``), or None: MuJoCo

    @property
    def footstrikes(self) -> int:
        """Footstrikes the physical walk is asked for: ``mujoco.steps``, else ``simulation.steps``
        (the one place this default is resolved)."""
        return self.mujoco_steps or self.simulation.steps

    def with_steps(self, steps: int | None) -> RunSpec:
        """The spec with ``--steps`` applied: both walks capped at ``steps`` (None: unchanged)."""
        if steps is None:
            return self
        return dataclasses.replace(self, simulation=dataclasses.replace(self.simulation, steps=steps), mujoco_steps=steps)


def parse_model(value: Any) -> BipedParams:
    """The ``model`` section: the biped's lengths [m], masses [kg] and gravity [m/s^2]; a missing
    key takes ``BipedParams``' default.

    Args:
      value: the decoded section (an object).
    """
    sec = Section(value, "model", MODEL_KEYS)
    defaults = BipedParams()
    kwargs = {k: sec.number(k, getattr(defaults, k), positive=True) for k in MODEL_KEYS}
    with at_section("model"):
        return BipedParams(**kwargs)


def parse_gait(value: Any, path: str = "gait", allow_optimize: bool = True) -> GaitSource:
    """The ``gait`` section: exactly one of the forms ``GAIT_FORMS``, checked but not resolved
    (angles [rad], rates [rad/s], lengths [m]; ``resolve_gait`` turns it into a ``BezierGait``).

    Args:
      value: the decoded section (an object with one key, the form).
      path: its dotted path, for the messages (``"gait.optimize.from"`` for the start of an
        optimization).
      allow_optimize: whether the ``optimize`` form is accepted (not inside ``optimize.from``).
    """
    forms = GAIT_FORMS if allow_optimize else GAIT_FORMS[:-1]
    if not isinstance(value, dict) or len(value) != 1:
        raise SpecError(f"{path}: must be an object with exactly one of the keys {', '.join(forms)}")
    (form, body), = value.items()
    if form not in forms:
        near = difflib.get_close_matches(form, forms, n=1)
        hint = f"did you mean '{near[0]}'?" if near else f"use one of {', '.join(forms)}"
        if form == "optimize":
            hint = "'optimize' cannot be nested inside optimize.from"
        raise SpecError(f"{path}.{form}: unknown gait form; {hint}")
    p = f"{path}.{form}"
    if form == "bezier":
        sec = Section(body, p, BEZIER_KEYS)
        tp = number(sec.require("theta_plus", "q1 at s = 0 [rad]"), f"{p}.theta_plus")
        tm = number(sec.require("theta_minus", "q1 at s = 1 [rad]"), f"{p}.theta_minus")
        a2 = sec.numbers("q2", min_length=1)
        a3 = sec.numbers("q3", min_length=1)
        if len(a2) < 4:
            raise SpecError(f"{p}.q2: Bézier degree must be at least 3 (4 coefficients), got {len(a2)} coefficients")
        if len(a2) > limits.MAX_BEZIER_DEGREE + 1:
            raise SpecError(f"{p}.q2: Bézier degree {len(a2) - 1}; the limit is {limits.MAX_BEZIER_DEGREE}"
                            f" ({limits.MAX_BEZIER_DEGREE + 1} coefficients: the control law's round-off grows like 3^degree)")
        if len(a3) != len(a2):
            raise SpecError(f"{p}.q3: needs as many coefficients as q2 ({len(a2)}), got {len(a3)}")
        limits.check(tp, "stance_angle", f"{p}.theta_plus")
        limits.check(tm, "stance_angle", f"{p}.theta_minus")
        for key, coeffs in (("q2", a2), ("q3", a3)):
            for i, c in enumerate(coeffs):
                limits.check(c, "angle", f"{p}.{key}[{i}]")
        if abs(tm - tp) < 1e-6:
            raise SpecError(f"{p}.theta_minus: must differ from theta_plus (s divides by their difference)")
        with at_section(path):
            return GaitSource(form, BezierGait(tp, tm, np.array([a2, a3])))
    if form == "seed_f":
        f = numbers(body, p, length=8)
        limits.check(f[0], "stance_angle", f"{p}[0] (q1-)")
        limits.check(f[1], "rate", f"{p}[1] (dq1-)")
        for i in range(2, 8):
            limits.check(f[i], "angle", f"{p}[{i}]")
        if f[4] == 0:
            raise SpecError(f"{p}[4]: q2 at the end of the step must be non-zero (a step needs the legs apart)")
        if f[1] == 0:
            raise SpecError(f"{p}[1]: dq1- must be non-zero (negative to walk forward) [rad/s]")
        return GaitSource(form, f)
    if form == "step_length":
        sec = Section(body, p, STEP_LENGTH_KEYS)
        data: dict[str, Any] = {
            "step_length": number(sec.require("step_length", "distance between the feet at impact [m]"), f"{p}.step_length", positive=True),
            "q3_minus": number(sec.require("q3_minus", "torso angle relative to the stance leg at impact [rad]"), f"{p}.q3_minus"),
            "dq1_minus": number(sec.require("dq1_minus", "stance-leg velocity at impact [rad/s], negative"), f"{p}.dq1_minus", nonzero=True),
            "dq2_minus": sec.number("dq2_minus", 0.0),
            "dq3_minus": sec.number("dq3_minus", 0.0),
            "q2_mid": sec.numbers("q2_mid"),
            "q3_mid": sec.numbers("q3_mid"),
        }
        degree = len(data["q2_mid"]) + 3  # M + 1 coefficients: the first two, the middle ones, the last two
        if degree > limits.MAX_BEZIER_DEGREE:
            raise SpecError(f"{p}.q2_mid: {len(data['q2_mid'])} middle coefficients make a Bézier degree of {degree}; the limit is"
                            f" {limits.MAX_BEZIER_DEGREE} (at most {limits.MAX_BEZIER_DEGREE - 3} middle coefficients: the control"
                            " law's round-off grows like 3^degree)")
        limits.check(data["step_length"], "step_length", f"{p}.step_length")
        limits.check(data["q3_minus"], "angle", f"{p}.q3_minus")
        for key in ("dq1_minus", "dq2_minus", "dq3_minus"):
            limits.check(data[key], "rate", f"{p}.{key}")
        for key in ("q2_mid", "q3_mid"):
            for i, c in enumerate(data[key]):
                limits.check(c, "angle", f"{p}.{key}[{i}]")
        if len(data["q3_mid"]) != len(data["q2_mid"]):
            raise SpecError(f"{p}.q3_mid: needs as many numbers as q2_mid ({len(data['q2_mid'])})")
        return GaitSource(form, data)
    sec = Section(body, p, OPTIMIZE_KEYS)
    start = parse_gait(sec.require("from", "the starting gait, e.g. {\"seed_f\": [...]}"), f"{p}.from", allow_optimize=False)
    d = OptimizeSpec()
    mu = sec.number("mu", d.mu, positive=True)
    clearance_m = sec.number("clearance_m", d.clearance_m)
    torque_limit_Nm = sec.number("torque_limit_Nm", None, positive=True)
    target_speed_mps = sec.number("target_speed_mps", None, positive=True)
    min_momentum_ratio = sec.number("min_momentum_ratio", d.min_momentum_ratio)
    nodes = sec.integer("nodes", d.nodes, 6)
    max_iter = sec.integer("max_iter", d.max_iter, 1)
    with at_section(p):
        opt = OptimizeSpec(mu=mu, clearance_m=clearance_m, torque_limit_Nm=torque_limit_Nm, target_speed_mps=target_speed_mps,
                           min_momentum_ratio=min_momentum_ratio, nodes=nodes, max_iter=max_iter)
    return GaitSource(form, (start, opt))


def parse_controller(value: Any) -> ControllerParams:
    """The ``controller`` section: the PD gains ``kp`` [1/s^2] and ``kd`` [1/s], each one number
    for both outputs or a list of two (y2, y3); missing: 250 and 25.

    Args:
      value: the decoded section (an object).
    """
    sec = Section(value, "controller", CONTROLLER_KEYS)
    out: dict[str, tuple[float, float]] = {}
    for key, default in (("kp", 250.0), ("kd", 25.0)):
        if not sec.has(key):
            out[key] = (default, default)
            continue
        raw = sec.value[key]
        values = numbers(raw, f"controller.{key}", length=2) if isinstance(raw, list) else (number(raw, f"controller.{key}"),) * 2
        if any(v < 0 for v in values):
            raise SpecError(f"controller.{key}: gains must be non-negative, got {list(values)}")
        out[key] = (values[0], values[1])
    with at_section("controller"):
        return ControllerParams(**out)


def parse_simulation(value: Any) -> SimulationParams:
    """The ``simulation`` section: the analytic full-order walk (``steps``, the ``guard``, the
    ``start``, ``contact_violation``, the friction ``mu``, ``max_step_time`` [s] and
    ``sample_dt`` [s]); a missing key takes ``SimulationParams``' default.

    Args:
      value: the decoded section (an object).
    """
    sec = Section(value, "simulation", SIMULATION_KEYS)
    d = SimulationParams()
    start: str | float = d.start
    if sec.has("start"):
        raw = sec.value["start"]
        if raw == "fixed_point":
            start = raw
        elif isinstance(raw, dict):
            st = Section(raw, "simulation.start", ("dq1_minus",))
            start = number(st.require("dq1_minus", "pre-impact stance-leg velocity [rad/s]"), "simulation.start.dq1_minus", nonzero=True)
        else:
            raise SpecError('simulation.start: must be "fixed_point" or {"dq1_minus": value}')
    steps = sec.integer("steps", d.steps, 1)
    guard = sec.string("guard", d.guard, GUARDS)
    contact_violation = sec.string("contact_violation", d.contact_violation, CONTACT_VIOLATIONS)
    mu = sec.number("mu", d.mu, positive=True)
    max_step_time = sec.number("max_step_time", d.max_step_time, positive=True)
    sample_dt = sec.number("sample_dt", d.sample_dt, positive=True)
    with at_section("simulation"):
        return SimulationParams(steps=steps, guard=guard, start=start, contact_violation=contact_violation, mu=mu,
                                max_step_time=max_step_time, sample_dt=sample_dt)


MUJOCO_KEYS = (
    "preset", "steps", "timestep", "integrator", "solref", "solimp", "cone", "impratio", "friction",
    "foot_radius", "control_dt", "old_foot_frictionless", "hold_torque_through_footstrike", "old_foot_released", "coarse_timestep", "fine_before_s", "fine_after_s",
    "roundoff_walks",
)


def parse_mujoco(value: Any) -> tuple[MujocoSettings, int | None]:
    """The ``mujoco`` section: a preset and any setting overridden beside it (SI units).

    Each value is read here by type; its range and the rules between settings are
    ``MujocoSettings``' own (``engine.settings``), whose messages already name ``mujoco.KEY``.

    Args:
      value: the decoded section (an object).
    Returns:
      ``(settings, steps)``: the ``MujocoSettings``, and ``mujoco.steps`` (footstrikes to walk)
      or None when not given.
    """
    sec = Section(value, "mujoco", MUJOCO_KEYS)
    preset = sec.string("preset", "validation", tuple(PRESETS))
    over: dict[str, Any] = {}
    for key in ("timestep", "impratio", "foot_radius", "control_dt"):
        if sec.has(key):
            over[key] = sec.number(key, positive=True)
    if sec.has("coarse_timestep") and sec.value["coarse_timestep"] is not None:  # null: a fixed step
        over["coarse_timestep"] = sec.number("coarse_timestep", positive=True)
    for key in ("fine_before_s", "fine_after_s"):
        if sec.has(key):
            over[key] = sec.number(key)
    if sec.has("friction"):  # non-negative and at most limits.BOUNDS["mujoco.friction"]: MujocoSettings' rule
        over["friction"] = sec.number("friction")
    if sec.has("integrator"):
        over["integrator"] = sec.string("integrator", "", INTEGRATORS)
    if sec.has("cone"):
        over["cone"] = sec.string("cone", "", CONES)
    if sec.has("solref"):
        over["solref"] = sec.numbers("solref", length=2)
    if sec.has("solimp"):
        over["solimp"] = sec.numbers("solimp", length=5)
    for key in ("old_foot_frictionless", "hold_torque_through_footstrike", "old_foot_released"):
        if sec.has(key):
            flag = sec.value[key]
            if not isinstance(flag, bool):
                raise SpecError(f"mujoco.{key}: expected true or false, got {kind_of(flag)}")
            over[key] = flag
    steps = sec.integer("steps", None, 1) if sec.has("steps") else None
    return settings_from(preset, **over), steps


def parse_roundoff(value: Any) -> int:
    """``mujoco.roundoff_walks``: 0 (none, the default) or the round-off ensemble's size, from
    ``limits.MIN_ROUNDOFF_WALKS`` to ``limits.MAX_ROUNDOFF_WALKS``."""
    MIN_WALKS = limits.MIN_ROUNDOFF_WALKS
    if not isinstance(value, dict) or "roundoff_walks" not in value:
        return 0
    walks = value["roundoff_walks"]
    if isinstance(walks, bool) or not isinstance(walks, int) or not (walks == 0 or MIN_WALKS <= walks <= limits.MAX_ROUNDOFF_WALKS):
        raise SpecError(f"mujoco.roundoff_walks: 0 (no round-off ensemble) or a whole number from {MIN_WALKS} to "
                        f"{limits.MAX_ROUNDOFF_WALKS}, got {walks!r}")
    return walks


def engine_keys() -> dict[str, tuple[str, ...]]:
    """The ``engine`` section's keys of each registered engine (``name`` first; MuJoCo's own
    settings are the ``mujoco`` section)."""
    return {name: registry.get(name).section_keys for name in registry.names()}


def parse_engine(value: Any, mujoco: MujocoSettings) -> EngineSettings | None:
    """The ``engine`` section: which engine walks the biped, and that engine's settings (SI).

    ``{"name": "mujoco"}`` (or no section) is MuJoCo with the ``mujoco`` section's settings;
    ``{"name": "drake", ...}``, ``{"name": "dart", ...}`` or any other registered engine's name
    take that engine's keys (``registry.Engine.keys``: each checked for its type here, its
    range by the engine's settings record). The friction and the foot radius default to the
    ``mujoco`` section's, so that every engine walks the same biped on the same floor; the
    control period is the run's (``mujoco.control_dt``), a whole number of the engine's timesteps.

    Args:
      value: the decoded section (an object); mujoco: the run's MuJoCo settings.
    Returns:
      The engine's settings, or None for MuJoCo.
    """
    keys = engine_keys()
    every = tuple(dict.fromkeys(k for ks in keys.values() for k in ks))
    name = Section(value, "engine", every).string("name", "", registry.names())
    if not name:
        raise SpecError(f"engine.name: missing; one of {', '.join(registry.names())}")
    for key in value:
        if key not in keys[name]:
            owners = [e for e in keys if key in keys[e]]
            settings_of = "MuJoCo's are the mujoco section's" if name == "mujoco" else f"{name}'s keys: {', '.join(keys[name][1:])}"
            raise SpecError(f"engine.{key}: a setting of {' and '.join(owners)}, not of {name} ({settings_of})")
    entry = registry.get(name)
    if entry.settings is None:
        return None
    over: dict[str, Any] = {"friction": mujoco.friction, "foot_radius": mujoco.foot_radius}
    for setting in entry.keys:
        if setting.key in value and not (value[setting.key] is None and setting.nullable):  # null: the engine's default
            over[setting.key] = setting.parse(value[setting.key], f"engine.{setting.key}")
    try:
        settings: EngineSettings = entry.settings(**over)
        walk_settings(mujoco, settings, name)  # the control period is a whole number of its timesteps
    except SpecError as err:  # the settings name themselves "drake.X": in the gait file they are "engine.X"
        raise SpecError(re.sub(rf"^{name}\.", "engine.", str(err))) from None
    return settings


def engine_override(spec: "RunSpec", name: str) -> "RunSpec":
    """``spec`` walked on engine ``name`` (``--engine``): the file's own settings when its
    ``engine`` section names the same engine, else that engine's defaults (with the run's
    friction and foot radius)."""
    from dataclasses import replace

    if name not in registry.names():
        raise SpecError(f"--engine: one of {', '.join(registry.names())}, got {name!r}")
    if name == spec.engine_name:
        return spec
    return replace(spec, engine=parse_engine({"name": name}, spec.mujoco))


RENDER_KEYS = ("width", "height", "fps", "duration_s", "preset", "slowmo", "slowmo_factor", "slowmo_strike", "ghost", "forces")


def parse_render(value: Any) -> RenderSettings:
    """The ``render`` section: video size [px], rate [frames/s], length [s] and preset.

    Args:
      value: the decoded section (an object).
    """
    sec = Section(value, "render", RENDER_KEYS)
    d = RenderSettings()
    flags = {}
    for key in ("slowmo", "ghost", "forces"):
        if sec.has(key):
            if not isinstance(sec.value[key], bool):
                raise SpecError(f"render.{key}: expected true or false, got {kind_of(sec.value[key])}")
            flags[key] = sec.value[key]
    return RenderSettings(
        width=sec.integer("width", d.width, 64),
        height=sec.integer("height", d.height, 64),
        fps=sec.integer("fps", d.fps, 1),
        duration_s=sec.number("duration_s", None, positive=True),
        preset=sec.string("preset", d.preset, RENDER_PRESETS),
        slowmo_factor=sec.number("slowmo_factor", d.slowmo_factor, positive=True),
        slowmo_strike=sec.integer("slowmo_strike", None, 1) if sec.has("slowmo_strike") else None,
        **flags,
    )


TOP_KEYS = ("$schema", "name", "description", "robot", "model", "gait", "controller", "simulation", "mujoco", "engine", "render")
"""Top-level keys; ``$schema`` may point an editor at the gait-file JSON Schema (it is not read)."""


def parse_spec(raw: Any, default_name: str = "run") -> RunSpec:
    """Validate a decoded gait file; every failure is a one-line ``SpecError`` naming the field.

    Args:
      raw: the decoded JSON (an object).
      default_name: the run's name when the file gives none.
    """
    if not isinstance(raw, dict):
        raise SpecError(f"gait file: the top level must be a JSON object {{...}}, got {kind_of(raw)}")
    sec = Section(raw, "", TOP_KEYS)
    sec.string("$schema", "")  # for editors only: must be a string (a path or URL)
    if "robot" in raw and raw["robot"] != "biped3":  # a described robot's file: robot_gait_file's (parse_any)
        raise SpecError(f"robot: {raw['robot']!r}: only python -m hzd_mj.run reads a described robot's gait file in this version "
                        "(sweeps, compare and the studies take the three-link biped, \"robot\": \"biped3\")")
    name = sec.string("name", default_name)
    if not NAME_PATTERN.fullmatch(name):
        raise SpecError(f"name: use 1-64 letters, digits, '-' or '_' (it names the run folder), got {name[:80]!r}")
    if "gait" not in raw:
        raise SpecError('gait: missing; add e.g. "gait": {"seed_f": [...]} (forms: ' + ", ".join(GAIT_FORMS) + ")")
    mujoco_settings, mujoco_steps = parse_mujoco(raw.get("mujoco", {}))
    spec = RunSpec(
        name=name,
        description=sec.string("description", ""),
        model=parse_model(raw.get("model", {})),
        gait=parse_gait(raw["gait"]),
        controller=parse_controller(raw.get("controller", {})),
        simulation=parse_simulation(raw.get("simulation", {})),
        mujoco=mujoco_settings,
        mujoco_steps=mujoco_steps,
        roundoff_walks=parse_roundoff(raw.get("mujoco", {})),
        render=parse_render(raw.get("render", {})),
        raw=raw,
        engine=parse_engine(raw["engine"], mujoco_settings) if "engine" in raw else None,
    )
    limits.check_sampled_gains(spec.controller.kp, spec.controller.kd, spec.mujoco.control_dt)
    return spec


def read_gait_file(path: str | Path) -> str:
    """The text of a gait file, checked to be a readable, well-formed JSON file (at most
    ``limits.MAX_FILE_BYTES``).

    Args:
      path: the file.
    """
    return read_json_file(path, "gait file", "gaits/optimized.json")[0]


def parse_text(text: str, path: str | Path) -> RunSpec:
    """Validate the text of a gait file read by ``read_gait_file``.

    Args:
      text: the file's text.
      path: where it was read (its stem is the run's default name).
    """
    raw = decode(text)
    stem = re.sub(r"[^A-Za-z0-9_-]", "_", Path(path).stem)[:64] or "run"
    return parse_spec(raw, default_name=stem)


def load_spec(path: str | Path) -> RunSpec:
    """Read and validate a gait file; every failure is a one-line ``SpecError``.

    Args:
      path: the gait file.
    """
    text = read_gait_file(path)
    return parse_text(text, path)


@dataclass(frozen=True)
class ResolvedGait:
    """The explicit gait a run simulates, with where it came from.

    Attributes:
      gait: the explicit Bézier gait.
      dq1_minus_nominal: the file's nominal pre-impact stance-leg rate [rad/s], if it has one.
      optimization: the ``optimize.OptimizationResult`` when the form was ``optimize``, else None.
    """

    gait: BezierGait
    dq1_minus_nominal: float | None  # the file's nominal pre-impact velocity, if it has one
    optimization: Any = None  # optimize.OptimizationResult when the form was "optimize"


def resolve_gait(source: GaitSource, params: BipedParams) -> ResolvedGait:
    """Turn any gait form into explicit Bézier coefficients (running the optimizer if asked).

    Args:
      source: the ``gait`` section as parsed (``parse_gait``).
      params: the biped.
    Returns:
      The ``ResolvedGait``. Raises ``SpecError`` naming the ``gait`` section's field when the
      form has no impact-invariant gait (``gait: ...``) or a value is out of the theory's range,
      and ``OptimizationError`` when the optimizer fails.
    """
    with at_section("gait"):
        return _resolve(source, params)


def _resolve(source: GaitSource, params: BipedParams) -> ResolvedGait:
    from ...hzd.optimize import optimize_gait

    if source.form == "bezier":
        return ResolvedGait(source.data, None)
    if source.form == "seed_f":
        gait, dq1 = from_seed_f(np.array(source.data), params)
        return ResolvedGait(gait, dq1)
    if source.form == "step_length":
        d = source.data
        gait = from_step_length(
            d["step_length"], d["q3_minus"], d["dq1_minus"], d["dq2_minus"], d["dq3_minus"], d["q2_mid"], d["q3_mid"], params
        )
        return ResolvedGait(gait, d["dq1_minus"])
    start_source, opt = source.data
    start = _resolve(start_source, params)
    if start.dq1_minus_nominal is not None:
        dq1 = start.dq1_minus_nominal
    else:
        from ...hzd import zero_dynamics

        zd = zero_dynamics.analyze(start.gait, params)
        dq1 = zd.dtheta_minus if zd.fixed_point_exists else -1.0
    result = optimize_gait(start.gait, dq1, params, opt)
    return ResolvedGait(result.gait, result.dtheta_minus, result)


def resolved_gait_file(spec: RunSpec, gait, dq1_minus_nominal) -> dict:
    """The explicit gait file of a run: every coefficient, model and controller spelled out.

    Args:
      spec: the run's gait file, parsed.
      gait: the ``BezierGait`` it resolved to (designed or optimized).
      dq1_minus_nominal: the gait file's nominal pre-impact dq1 [rad/s] or None (unused: the
        file keeps the spec's ``simulation.start``).
    Returns:
      The gait file's JSON content (gait_resolved.json), runnable on its own.
    """
    sim = spec.simulation
    out = {
        "name": f"{spec.name}_resolved",
        "description": f"Explicit gait resolved from '{spec.name}' ({spec.gait.form}) by hzd_mj {__version__}",
        "model": spec.model.as_dict(),
        "gait": {"bezier": gait.to_json()},
        "controller": {"kp": list(spec.controller.kp), "kd": list(spec.controller.kd)},
        "simulation": {
            "steps": sim.steps,
            "guard": sim.guard,
            "start": sim.start if sim.start == "fixed_point" else {"dq1_minus": sim.start},
            "contact_violation": sim.contact_violation,
            "mu": sim.mu,
            "max_step_time": sim.max_step_time,
            "sample_dt": sim.sample_dt,
        },
        "mujoco": {**{k: v for k, v in spec.mujoco.as_dict().items()}, **({"steps": spec.mujoco_steps} if spec.mujoco_steps else {}),
                   **({"roundoff_walks": spec.roundoff_walks} if spec.roundoff_walks else {})},
        "render": {k: getattr(spec.render, k) for k in spec.render.__dataclass_fields__ if getattr(spec.render, k) is not None},
        **({"engine": registry.section_of(spec.engine)} if spec.engine is not None else {}),  # rerun: the same engine
    }
    return out
