"""Gait files of a described robot (``"robot": "rabbit"`` or a path to a robot file): JSON ->
a validated ``RobotRunSpec``. The seed's three-link biped (no ``robot`` key, or ``"robot":
"biped3"``) keeps its own gait file (``gait_file``); every other robot is read here.

A described robot's gait file has the three-link file's top-level layout without ``model`` (the
robot file is the model):

* ``gait``: ``{"bezier": {"theta_plus", "theta_minus", "alpha"}}`` (one row of Bézier
  coefficients per controlled coordinate, in the robot's coordinate order without the undriven
  one; ``hzd.robot_gait.RobotGait``), or ``{"optimize": {...}}`` (``hzd.robot_optimize``: a
  ``speed_mps``, optionally a ``step_length_m``, the friction ``mu``, the least normal force
  ``min_normal_force_N``, the swing foot's mid-step ``clearance_m``, the Bézier ``degree``,
  ``max_iter``, and the ``start``: a pre-impact ``pose`` by coordinate name, the two coordinates
  ``free`` to put the swing foot on the ground ``step_length_m`` ahead, and ``mid_step`` bends
  added at mid-step by coordinate name);
* ``controller``: ``epsilon`` [s] (every output critically damped with a double pole at
  -1/epsilon), or ``kp`` [1/s^2] and ``kd`` [1/s], each one number or one per output;
* ``simulation``: the analytic walk's ``steps``, ``max_step_time`` [s], and the gains
  ``poincare_epsilons`` [s] at which the full-order Poincaré map is linearized;
* ``mujoco``, ``engine``, ``render``: as the three-link file's (``gait_file.parse_mujoco``,
  ``parse_engine``), less the settings the described robot's walker does not have
  (``UNSUPPORTED_MUJOCO``: named in a one-line error); the engine Drake (its discrete plant) or
  DART (for a robot without armature: dartpy binds none).

Every failure is a one-line ``SpecError`` naming the field and the fix.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ...engine import registry
from ...engine.settings import EngineSettings, MujocoSettings
from ...errors import SpecError
from ...jsonfile import NAME_PATTERN, Section, decode, kind_of, number, numbers
from ...model.robot import Robot, find_robot, load_robot
from ..figures.render_settings import RenderSettings
from .gait_file import EngineChoice, RunSpec, parse_engine, parse_mujoco, parse_render, parse_roundoff, parse_text

__all__ = [
    "DEFAULT_EPSILON", "DEFAULT_POINCARE_EPSILONS", "ROBOT_BEZIER_KEYS", "ROBOT_CONTROLLER_KEYS", "ROBOT_GAIT_FORMS",
    "ROBOT_OPTIMIZE_KEYS", "ROBOT_SIMULATION_KEYS", "ROBOT_START_KEYS", "ROBOT_TOP_KEYS", "UNSUPPORTED_MUJOCO",
    "RobotControllerSpec", "RobotGaitSource", "RobotOptimizeSpec", "RobotRunSpec", "RobotSimulationSpec",
    "check_engine", "engine_override", "is_described_robot", "parse_any", "parse_robot_spec", "resolve_robot_gait",
]

ROBOT_TOP_KEYS = ("$schema", "name", "description", "robot", "gait", "controller", "simulation", "mujoco", "engine", "render")
ROBOT_GAIT_FORMS = ("bezier", "optimize")
ROBOT_BEZIER_KEYS = ("theta_plus", "theta_minus", "alpha")
ROBOT_OPTIMIZE_KEYS = ("start", "speed_mps", "step_length_m", "mu", "min_normal_force_N", "clearance_m", "degree", "max_iter")
ROBOT_START_KEYS = ("pose", "free", "mid_step")
ROBOT_CONTROLLER_KEYS = ("epsilon", "kp", "kd")
ROBOT_SIMULATION_KEYS = ("steps", "max_step_time", "poincare_epsilons")
UNSUPPORTED_MUJOCO = ("coarse_timestep", "fine_before_s", "fine_after_s", "hold_torque_through_footstrike", "old_foot_released")
"""``mujoco`` settings the three-link walker has and a described robot's walker
(``engine.walk.robot_walker``) does not: a described robot's gait file naming one is refused."""
DEFAULT_EPSILON = 0.05
"""[s] the outputs' double pole at -1/epsilon when the file gives no gains (kp 400, kd 40)."""
DEFAULT_POINCARE_EPSILONS = (0.1, 0.05, 0.02)
"""[s] the gains at which the full-order Poincaré map is linearized: its dominant eigenvalue
approaches delta^2 as epsilon shrinks (the HZD identity a run checks)."""


def is_described_robot(raw: Any) -> bool:
    """Whether a decoded gait file names a robot other than the seed's three-link biped (whose
    gait files ``gait_file`` reads)."""
    return isinstance(raw, dict) and "robot" in raw and raw["robot"] != "biped3"


@dataclass(frozen=True)
class RobotOptimizeSpec:
    """The ``gait.optimize`` section (``hzd.robot_optimize.DesignTarget`` and its start)."""

    speed: float
    step_length: float | None
    mu: float
    min_normal_force: float
    clearance: float
    degree: int
    max_iter: int
    pose: tuple[float, ...]
    """The start's pre-impact pose guess, in coordinate order [rad]."""
    free: tuple[int, int]
    """The two coordinates solved to put the swing foot on the ground (indices)."""
    mid_step: dict[int, float]
    """Output row -> the bend added at mid-step [rad]."""


@dataclass(frozen=True)
class RobotGaitSource:
    """The ``gait`` section: ``form`` (``ROBOT_GAIT_FORMS``) and its content: (theta_plus,
    theta_minus, alpha) for ``bezier``, a ``RobotOptimizeSpec`` for ``optimize``."""

    form: str
    data: Any


@dataclass(frozen=True)
class RobotControllerSpec:
    """The PD gains, one per output: ``ddy = -kp y - kd dy``; ``epsilon`` when they came from it."""

    kp: tuple[float, ...]
    kd: tuple[float, ...]
    epsilon: float | None = None


@dataclass(frozen=True)
class RobotSimulationSpec:
    """The analytic walk: ``steps`` footstrikes, ``max_step_time`` [s], and the gains
    ``poincare_epsilons`` [s] of the full-order Poincaré analysis."""

    steps: int = 10
    max_step_time: float = 3.0
    poincare_epsilons: tuple[float, ...] = DEFAULT_POINCARE_EPSILONS


@dataclass(frozen=True)
class RobotRunSpec(EngineChoice):
    """A described robot's gait file, validated (``parse_robot_spec``); ``robot_source`` is the
    ``robot`` key as written (a shipped name or a path), ``robot_file`` the file it names."""

    name: str
    description: str
    robot: Robot
    robot_source: str
    robot_file: Path
    gait: RobotGaitSource
    controller: RobotControllerSpec
    simulation: RobotSimulationSpec
    mujoco: MujocoSettings = field(default_factory=MujocoSettings)
    mujoco_steps: int | None = None
    roundoff_walks: int = 0  # the round-off ensemble's walks (mujoco.roundoff_walks; 0: none)
    render: RenderSettings = field(default_factory=RenderSettings)
    raw: dict = field(repr=False, default_factory=dict)
    engine: EngineSettings | None = None
    """The engine of the physical walk (``engine``: ``DrakeSettings``, ``DartSettings``), or None for MuJoCo."""

    @property
    def footstrikes(self) -> int:
        """Footstrikes the MuJoCo walk is asked for: ``mujoco.steps``, else ``simulation.steps``."""
        return self.mujoco_steps or self.simulation.steps

    def with_steps(self, steps: int | None) -> RobotRunSpec:
        """The spec with ``--steps`` applied to both walks (None: unchanged)."""
        if steps is None:
            return self
        return dataclasses.replace(self, simulation=dataclasses.replace(self.simulation, steps=steps), mujoco_steps=steps)


def _coordinate(robot: Robot, name: Any, where: str) -> int:
    names = [c.name for c in robot.coordinates]
    if not isinstance(name, str) or name not in names:
        raise SpecError(f"{where}: must name one of {robot.name}'s coordinates ({', '.join(names)}), got {name!r}")
    return names.index(name)


def _by_coordinate(robot: Robot, value: Any, where: str) -> dict[int, float]:
    if not isinstance(value, dict):
        raise SpecError(f"{where}: expected an object of angles by coordinate name [rad], got {kind_of(value)}")
    return {_coordinate(robot, k, f"{where}.{k}"): number(v, f"{where}.{k}") for k, v in value.items()}


def _undriven(robot: Robot) -> int:
    """The coordinate no motor drives (``hzd.robot_gait.outputs_of``)."""
    from ...hzd.robot_gait import outputs_of
    from ...model.planar import model_of

    try:
        return outputs_of(model_of(robot)).unactuated
    except ValueError as err:
        raise SpecError(f"robot: {err}") from None


def parse_gait(value: Any, robot: Robot) -> RobotGaitSource:
    """The ``gait`` section of a described robot's file (module docstring)."""
    if not isinstance(value, dict) or len(value) != 1:
        raise SpecError('gait: must be an object with exactly one form, e.g. {"bezier": {...}} (forms: ' + ", ".join(ROBOT_GAIT_FORMS) + ")")
    form = next(iter(value))
    if form not in ROBOT_GAIT_FORMS:
        raise SpecError(f"gait: unknown form {form!r} for a described robot; use one of {', '.join(ROBOT_GAIT_FORMS)}")
    outputs = len(robot.coordinates) - 1
    if form == "bezier":
        sec = Section(value["bezier"], "gait.bezier", ROBOT_BEZIER_KEYS)
        tp = number(sec.require("theta_plus", "the phase variable just after the impact [rad]"), "gait.bezier.theta_plus")
        tm = number(sec.require("theta_minus", "the phase variable just before the impact [rad]"), "gait.bezier.theta_minus")
        rows = sec.require("alpha", f"give {outputs} rows of Bézier coefficients, one per controlled coordinate")
        if not isinstance(rows, list) or len(rows) != outputs:
            raise SpecError(f"gait.bezier.alpha: must be {outputs} rows (one per controlled coordinate of {robot.name}), got "
                            f"{len(rows) if isinstance(rows, list) else kind_of(rows)}")
        alpha = [numbers(r, f"gait.bezier.alpha[{i}]", min_length=3) for i, r in enumerate(rows)]
        if len({len(r) for r in alpha}) != 1:
            raise SpecError("gait.bezier.alpha: every row must have the same number of coefficients (the degree + 1)")
        if tp == tm:
            raise SpecError("gait.bezier.theta_plus: must differ from theta_minus (the phase variable must move over the step)")
        return RobotGaitSource("bezier", (tp, tm, np.array(alpha)))
    sec = Section(value["optimize"], "gait.optimize", ROBOT_OPTIMIZE_KEYS)
    start = Section(sec.require("start", 'give {"pose": {...}, "free": [two coordinates]} (the pre-impact guess)'),
                    "gait.optimize.start", ROBOT_START_KEYS)
    pose = np.zeros(len(robot.coordinates))
    for i, v in _by_coordinate(robot, start.require("pose", "give the pre-impact pose guess by coordinate name [rad]"),
                               "gait.optimize.start.pose").items():
        pose[i] = v
    free_raw = start.require("free", "name the two coordinates solved to put the swing foot on the ground")
    if not isinstance(free_raw, list) or len(free_raw) != 2:
        raise SpecError("gait.optimize.start.free: must name two coordinates, e.g. [\"q1\", \"q2\"]")
    free = (_coordinate(robot, free_raw[0], "gait.optimize.start.free[0]"), _coordinate(robot, free_raw[1], "gait.optimize.start.free[1]"))
    if free[0] == free[1]:
        raise SpecError("gait.optimize.start.free: must name two different coordinates")
    undriven = _undriven(robot)
    mid: dict[int, float] = {}
    for i, v in (_by_coordinate(robot, start.value["mid_step"], "gait.optimize.start.mid_step") if start.has("mid_step") else {}).items():
        if i == undriven:
            raise SpecError(f"gait.optimize.start.mid_step: {robot.coordinates[i].name} is the undriven coordinate (no output to bend)")
        mid[i if i < undriven else i - 1] = v
    speed = sec.number("speed_mps", None, positive=True)
    if speed is None:
        raise SpecError("gait.optimize.speed_mps: missing; give the walking speed the design targets [m/s]")
    mu = sec.number("mu", 0.7, positive=True)
    return RobotGaitSource("optimize", RobotOptimizeSpec(
        speed=speed, step_length=sec.number("step_length_m", None, positive=True), mu=mu,
        min_normal_force=sec.number("min_normal_force_N", 50.0, positive=True), clearance=sec.number("clearance_m", 0.03),
        degree=sec.integer("degree", 5, 3), max_iter=sec.integer("max_iter", 300, 1), pose=tuple(pose), free=free, mid_step=mid))


def parse_controller(value: Any, robot: Robot) -> RobotControllerSpec:
    """The ``controller`` section: ``epsilon`` [s] or ``kp``/``kd`` (module docstring)."""
    sec = Section(value, "controller", ROBOT_CONTROLLER_KEYS)
    m = len(robot.coordinates) - 1
    if sec.has("epsilon"):
        if sec.has("kp") or sec.has("kd"):
            raise SpecError("controller.epsilon: give either epsilon or kp and kd, not both")
        eps = sec.number("epsilon", DEFAULT_EPSILON, positive=True)
        return RobotControllerSpec((1.0 / eps**2,) * m, (2.0 / eps,) * m, eps)
    if not (sec.has("kp") or sec.has("kd")):
        eps = DEFAULT_EPSILON
        return RobotControllerSpec((1.0 / eps**2,) * m, (2.0 / eps,) * m, eps)
    out = {}
    for key in ("kp", "kd"):
        raw = sec.require(key, f"give {key} too (one number, or {m}: one per output)")
        vals = numbers(raw, f"controller.{key}", length=m) if isinstance(raw, list) else (number(raw, f"controller.{key}"),) * m
        if any(v <= 0 for v in vals):
            raise SpecError(f"controller.{key}: gains must be positive, got {list(vals)}")
        out[key] = tuple(vals)
    return RobotControllerSpec(out["kp"], out["kd"])


def parse_simulation(value: Any) -> RobotSimulationSpec:
    """The ``simulation`` section (module docstring)."""
    from ... import limits

    sec = Section(value, "simulation", ROBOT_SIMULATION_KEYS)
    d = RobotSimulationSpec()
    steps = sec.integer("steps", d.steps, 1)
    if steps > limits.MAX_STEPS:
        raise SpecError(f"simulation.steps: at most {limits.MAX_STEPS}, got {steps}")
    eps = sec.numbers("poincare_epsilons", min_length=1) if sec.has("poincare_epsilons") else d.poincare_epsilons
    if any(e <= 0 for e in eps):
        raise SpecError(f"simulation.poincare_epsilons: each must be positive [s], got {list(eps)}")
    return RobotSimulationSpec(steps, sec.number("max_step_time", d.max_step_time, positive=True), tuple(eps))


def parse_robot_spec(raw: dict, default_name: str = "run", base: Path | None = None) -> RobotRunSpec:
    """Validate a described robot's gait file (``is_described_robot``); every failure is a
    one-line ``SpecError`` naming the field.

    Args:
      raw: the decoded JSON object.
      default_name: the run's name when the file gives none.
      base: the gait file's folder (a robot path is relative to it).
    """
    sec = Section(raw, "", ROBOT_TOP_KEYS)
    sec.string("$schema", "")
    name = sec.string("name", default_name)
    if not NAME_PATTERN.fullmatch(name):
        raise SpecError(f"name: use 1-64 letters, digits, '-' or '_' (it names the run folder), got {name[:80]!r}")
    source = raw["robot"]
    if not isinstance(source, str) or not source:
        raise SpecError(f'robot: expected a shipped robot\'s name ("rabbit") or a path to a robot file, got {kind_of(source)}')
    path = find_robot(source, base)
    robot = load_robot(source, base)
    if "gait" not in raw:
        raise SpecError('gait: missing; add e.g. "gait": {"bezier": {...}} (forms: ' + ", ".join(ROBOT_GAIT_FORMS) + ")")
    for key in UNSUPPORTED_MUJOCO:
        if isinstance(raw.get("mujoco"), dict) and key in raw["mujoco"]:
            raise SpecError(f"mujoco.{key}: not available for a described robot (its walker has no such setting); remove it")
    mujoco_settings, mujoco_steps = parse_mujoco(raw.get("mujoco", {}))
    engine = parse_engine(raw["engine"], mujoco_settings) if "engine" in raw else None
    check_engine(robot, engine, mujoco_settings, "engine")
    render = parse_render(raw.get("render", {}))
    return RobotRunSpec(
        name=name, description=sec.string("description", ""), robot=robot, robot_source=source, robot_file=path,
        gait=parse_gait(raw["gait"], robot), controller=parse_controller(raw.get("controller", {}), robot),
        simulation=parse_simulation(raw.get("simulation", {})), mujoco=mujoco_settings, mujoco_steps=mujoco_steps,
        roundoff_walks=parse_roundoff(raw.get("mujoco", {})),
        render=render, raw=raw, engine=engine)


def check_engine(robot: Robot, engine: EngineSettings | None, mujoco: MujocoSettings, where: str) -> None:
    """A ``SpecError`` (one line, naming ``where``) when ``engine`` cannot walk ``robot``: an
    engine without a described-robot build, DART for a robot with armature, the MuJoCo-only
    switches of the ``mujoco`` section with another engine."""
    why = registry.described_robot_problem(robot, engine)
    if why is not None:
        raise SpecError(f"{where}: {why}")
    if engine is not None and mujoco.old_foot_frictionless:
        raise SpecError(f"mujoco.old_foot_frictionless: MuJoCo's switch, not {registry.engine_of(engine).label}'s; remove it or walk on MuJoCo")


def engine_override(spec: RobotRunSpec, name: str) -> RobotRunSpec:
    """``spec`` walked on engine ``name`` (``--engine``): the file's own settings when its
    ``engine`` section names it, else that engine's defaults (with the run's friction and foot
    radius). A ``SpecError`` naming ``--engine`` when that engine cannot walk the robot."""
    if name == spec.engine_name:
        return spec
    engine = parse_engine({"name": name}, spec.mujoco)
    check_engine(spec.robot, engine, spec.mujoco, f"--engine {name}")
    return dataclasses.replace(spec, engine=engine)


def parse_any(text: str, path: str | Path) -> RunSpec | RobotRunSpec:
    """The text of any gait file, validated: a ``gait_file.RunSpec`` for the three-link biped,
    or a ``RobotRunSpec`` when the file names another robot (``"robot"``: a shipped name, or a
    path relative to the gait file's folder).

    Args:
      text: the file's text (``gait_file.read_gait_file``).
      path: where it was read (its stem is the run's default name).
    """
    import re

    raw = decode(text)
    if is_described_robot(raw):
        stem = re.sub(r"[^A-Za-z0-9_-]", "_", Path(path).stem)[:64] or "run"
        return parse_robot_spec(raw, default_name=stem, base=Path(path).parent)
    return parse_text(text, path)


def resolve_robot_gait(spec: RobotRunSpec, model, progress=None) -> tuple[Any, dict | None]:
    """The explicit gait of ``spec`` (designed for an optimize gait) and metrics.json's
    ``optimization`` (None for a bezier gait). Raises ``SpecError`` naming the gait section's
    field when the values have no gait (a degree below 3, a pose with no foot on the ground, no
    periodic orbit near the start)."""
    from ...hzd import robot_gait as rg, robot_optimize as ro
    from .gait_file import at_section

    outputs = rg.outputs_of(model)
    with at_section("gait"):
        if spec.gait.form == "bezier":
            tp, tm, alpha = spec.gait.data
            return rg.RobotGait(outputs, tp, tm, alpha), None
        o = spec.gait.data
        try:
            q_minus = ro.pose_on_ground(model, np.array(o.pose), o.step_length or 0.4, o.free)
            start = ro.initial_gait(model, outputs, q_minus, o.degree, o.mid_step)
            target = ro.DesignTarget(speed=o.speed, step_length=o.step_length, mu=o.mu, min_normal_force=o.min_normal_force,
                                     clearance=o.clearance, maxiter=o.max_iter)
            if progress is not None:
                progress.stage(f"design: min int ||tau||^2 dt per metre at {o.speed:g} m/s (SLSQP, at most {o.max_iter} iterations)")
            res = ro.design(model, outputs, start, target)
        except SpecError:
            raise
        except (ValueError, np.linalg.LinAlgError) as err:
            raise SpecError(f"gait.optimize: {str(err).splitlines()[0]}") from None
    opt = {"cost_per_m": res.cost_per_m, "success": res.success, "message": res.message, "iterations": res.iterations,
           "wall_time_s": res.wall_time_s, "worst_constraint": res.worst_constraint, "constraints": res.constraints,
           "target": {"speed_mps": o.speed, "step_length_m": o.step_length, "mu": o.mu,
                      "min_normal_force_N": o.min_normal_force, "clearance_m": o.clearance, "degree": o.degree}}
    return res.gait, opt
