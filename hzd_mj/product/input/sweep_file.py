"""Sweep files: JSON -> a validated list of points (no mujoco import).

A sweep file names a base gait file, an experiment and the settings to vary::

    {
      "name": "timeconst_timestep",
      "description": "...",
      "gait": "../gaits/optimized.json",          relative to the sweep file
      "experiment": {"kind": "footstrike", "random_states": 4},
      "base": {"preset": "validation"},           optional: the gait file's mujoco section
      "grid": {"timeconst": [0.001, 0.004], "timestep": [2.5e-5, 1e-4]},
      "points": [{"preset": "mujoco_default"}],    optional: extra points after the grid
      "chunk": 16                                  points per batch (and per Ray task)
    }

The grid is the Cartesian product of its axes, in the order written (the last varies
fastest); ``points`` are appended. Axes (``plan.axes()``): the contact and integration settings
of ``engine.settings.MujocoSettings`` (``timeconst``/``dampratio`` for solref's standard form,
``stiffness``/``damping`` for its direct form, ``solimp``, or ``solimp_d`` for d0 = dwidth), a
base ``preset`` per point, and the start perturbations ``start_dq_scale`` (the pre-impact
velocity of the fixed point times this), ``start_torso_offset`` [rad] (added to the torso
angle before the impact), ``push_force`` [N] on the torso, starting at phase ``push_phase``
of the first step for ``push_duration`` [s].

Experiments (``experiment.kind``):

* ``footstrike``: one footstrike from the periodic orbit ``lead_s`` before impact, plus
  ``random_states`` random pre-impact states (torso angle and joint rates perturbed, the same
  states for every point), each compared with the impact map;
* ``walk``: ``steps`` footstrikes from the fixed point (perturbed as the point says), with
  the analytic walk from the same start when ``analytic`` is true (survival maps);
* ``poincare``: the Poincaré map of the MuJoCo walk at the pre-impact section: its fixed
  point and the eigenvalues of its Jacobian by finite differences (``experiments.py``);
* ``ladder``: the walk of every point with its budget, and the ladder's rungs below it;
* ``ablation``: the ablation ladder at every point (``engine/experiments/ablation.py``): counterfactual
  walks of ``steps`` footstrikes each (default 24), each ingredient alone and all together
  (``subsets``: "singles"), or every subset for Shapley shares ("all").

When a point sets ``timestep`` and not ``control_dt``, the control period is the base one if
it is a whole number of timesteps, else the next whole multiple of the timestep.

Every point is held to a run's bounds when the sweep is planned, before any work
(``check_point_work``): the gait file's gains against the point's control period, its MuJoCo
physics steps against ``limits.MAX_PHYSICS_STEPS`` and, for analytic walks, their samples
against ``limits.MAX_ANALYTIC_SAMPLES``.
"""

from __future__ import annotations

import itertools
import json
import math
from dataclasses import replace
from functools import lru_cache
from pathlib import Path
from typing import Any

from ... import limits
from ...engine import registry
from ...engine.settings import ABLATION_SUBSETS, CONES, INTEGRATORS, PRESETS, EngineSettings, MujocoSettings, settings_from, walk_settings
from ...errors import SpecError
from ...jsonfile import NAME_PATTERN, Section, kind_of, number, numbers
from ...study import plan
from ...study.plan import DEFAULT_PUSH_DURATION_S, KINDS, Experiment, Point, SweepSpec

__all__ = ["EXPERIMENT_KEYS", "FOOTSTRIKE_SPAN_S", "ROBOT_AXES_REFUSED", "ROBOT_KINDS", "TOP_KEYS", "check_point_work", "load_sweep", "parse_sweep", "point_simulated_s",
           "sweep_context"]

TOP_KEYS = ("$schema", "name", "description", "gait", "experiment", "base", "grid", "points", "chunk")
"""Top-level keys; ``$schema`` may point an editor at the sweep-file JSON Schema (it is not read)."""
EXPERIMENT_KEYS = ("kind", "steps", "analytic", "random_states", "seed", "dq_spread", "torso_spread", "lead_s", "eps", "samples", "iterations",
                   "subsets")


CHOICE_AXES: dict[str, tuple[str, ...]] = {"preset": tuple(PRESETS), "integrator": INTEGRATORS, "cone": CONES}
"""The MuJoCo axes whose values are names, and the names each takes (``engine`` takes the
registered engines' names; each engine's own axes are typed by its ``registry.Setting``)."""
FLAG_AXES = ("old_foot_frictionless", "old_foot_released")
"""The MuJoCo axes whose values are true or false."""


def _axis_value(axis: str, value: Any, path: str) -> Any:
    if axis == "engine":
        if value not in registry.names():
            raise SpecError(f"{path}: must be one of {', '.join(registry.names())}, got {kind_of(value)}")
        return value
    if (setting := registry.sweep_axes().get(axis)) is not None:  # an engine's own: its type here, its range by its record
        if setting.nullable and value is None:
            raise SpecError(f"{path}: a sweep gives every point a value ({setting.key} null is the engine's default: leave the axis out)")
        return setting.parse(value, path)
    if axis in CHOICE_AXES:
        if value not in CHOICE_AXES[axis]:
            raise SpecError(f"{path}: must be one of {', '.join(CHOICE_AXES[axis])}, got {kind_of(value)}")
        return value
    if axis in FLAG_AXES:
        if not isinstance(value, bool):
            raise SpecError(f"{path}: expected true or false, got {kind_of(value)}")
        return value
    if axis == "solimp":
        return list(numbers(value, path, length=5))
    if axis == "start_torso_offset":
        v = number(value, path)
        if abs(v) > 1.0:
            raise SpecError(f"{path}: a torso offset within +-1 rad, got {v:g}")
        return v
    if axis == "push_force":
        v = number(value, path)
        if abs(v) > 1e5:
            raise SpecError(f"{path}: a push within +-1e5 N, got {v:g}")
        return v
    if axis == "start_dq_scale":
        v = number(value, path, positive=True)
        if v > 10:
            raise SpecError(f"{path}: a scale of the fixed point's velocity up to 10, got {v:g}")
        return v
    if axis == "push_duration":
        v = number(value, path, positive=True)
        if v > 10:
            raise SpecError(f"{path}: a push of at most 10 s, got {v:g}")
        return v
    if axis == "push_phase":
        v = number(value, path)
        if not 0.0 <= v < 1.0:
            raise SpecError(f"{path}: a phase of the first step, in [0, 1), got {v:g}")
        return v
    if axis in ("fine_before_s", "fine_after_s"):
        v = number(value, path)
        if not 0.0 <= v <= 1.0:
            raise SpecError(f"{path}: a duration in [0, 1] s, got {v:g}")
        return v
    return number(value, path, positive=True)


def _settings(values: dict, base: MujocoSettings, path: str) -> MujocoSettings:
    s = settings_from(values["preset"]) if "preset" in values else base
    over: dict[str, Any] = {}
    for axis in ("timestep", "integrator", "cone", "impratio", "friction", "foot_radius", "control_dt", "old_foot_frictionless", "old_foot_released",
                 "coarse_timestep", "fine_before_s", "fine_after_s"):
        if axis in values:
            over[axis] = values[axis]
    if "solimp" in values:
        over["solimp"] = tuple(values["solimp"])
    if "solimp_d" in values:
        d = values["solimp_d"]
        imp = over.get("solimp", s.solimp)
        over["solimp"] = (d, d, *imp[2:])
    standard = "timeconst" in values or "dampratio" in values
    direct = "stiffness" in values or "damping" in values
    if standard and direct:
        raise SpecError(f"{path}: give solref as timeconst/dampratio or as stiffness/damping, not both")
    if standard:
        tc, dr = (s.solref if s.solref[0] > 0 else PRESETS["validation"].solref)
        over["solref"] = (values.get("timeconst", tc), values.get("dampratio", dr))
    if direct:
        if s.solref[0] > 0 and not ("stiffness" in values and "damping" in values):
            raise SpecError(f"{path}: the base solref is in standard form; give both stiffness and damping")
        k, b = -s.solref[0], -s.solref[1]
        over["solref"] = (-values.get("stiffness", k), -values.get("damping", b))
    if "timestep" in values and "control_dt" not in values:
        h, cdt = values["timestep"], s.control_dt
        ratio = cdt / h
        if abs(ratio - round(ratio)) > 1e-6 * ratio or round(ratio) < 1:
            over["control_dt"] = math.ceil(ratio - 1e-9) * h
    try:
        return replace(s, **over)
    except SpecError as err:
        raise SpecError(f"{path}: {err}") from None


def _engine(values: dict, settings: MujocoSettings, path: str) -> tuple[MujocoSettings, EngineSettings | None]:
    """A point's engine (None: MuJoCo) and its MuJoCo settings (the walk's bookkeeping on another engine)."""
    name = values.get("engine", "mujoco")
    own = {axis: (other, key) for other in registry.names() for axis, key in
           ((a, s.key) for a, s in registry.get(other).axes.items())}
    for axis in values:
        if axis in own and own[axis][0] != name:
            raise SpecError(f"{path}: {axis} is a setting of {own[axis][0]}, and this point walks on {name}")
    if registry.get(name).settings is None:
        return settings, None
    from .gait_file import parse_engine

    section: dict[str, Any] = {"name": name, "friction": settings.friction, "foot_radius": settings.foot_radius}
    if "timestep" in values:
        section["timestep"] = values["timestep"]
    for axis, v in values.items():
        if axis in own:
            section[own[axis][1]] = v
    try:
        engine = parse_engine(section, settings)
    except SpecError as err:
        raise SpecError(f"{path}: {err}") from None
    assert engine is not None  # the section names an engine with settings of its own
    return walk_settings(settings, engine, name), engine


def _describe(values: dict) -> str:
    return ", ".join(f"{k}={json.dumps(v)}" for k, v in values.items()) or "the base settings"


def parse_sweep(raw: Any, sweep_path: Path) -> SweepSpec:
    """Validate a sweep file's content; every failure is a one-line SpecError naming the field.

    The gait file it names is loaded and validated too (its errors prefixed ``gait: ``), and
    every point is held to a run's bounds (``check_point_work``).

    Args:
      raw: the decoded JSON (an object).
      sweep_path: the sweep file (its stem is the default name; ``gait`` is relative to its folder).
    """
    from .gait_file import read_gait_file
    from .robot_gait_file import RobotRunSpec, parse_any

    sec = Section(raw, "", TOP_KEYS)
    sec.string("$schema", "")  # for editors only: must be a string (a path or URL)
    name = sec.string("name", sweep_path.stem)
    if not NAME_PATTERN.fullmatch(name):
        raise SpecError(f"name: use 1-64 letters, digits, '_' or '-', got {name!r}")
    description = sec.string("description", "")
    gait_rel = sec.require("gait", "give the path of a gait file, relative to the sweep file")
    if not isinstance(gait_rel, str):
        raise SpecError(f"gait: expected a path (string), got {kind_of(gait_rel)}")
    gait_path = (sweep_path.parent / gait_rel).resolve()
    try:
        gait_spec = parse_any(read_gait_file(gait_path), gait_path)
    except SpecError as err:
        raise SpecError(f"gait: {err}") from None
    robot_name = gait_spec.robot.name if isinstance(gait_spec, RobotRunSpec) else None
    robot = robot_name is not None
    ex = Section(sec.require("experiment", f"an object with kind: one of {', '.join(KINDS)}"), "experiment", EXPERIMENT_KEYS)
    kind = ex.string("kind", "", KINDS)
    if not kind:
        raise SpecError(f"experiment.kind: missing; one of {', '.join(KINDS)}")
    if robot and kind not in ROBOT_KINDS:
        raise SpecError(f"experiment.kind: a described robot's sweep ({robot_name}) has {', '.join(ROBOT_KINDS)} only; "
                        f"{kind} is the three-link biped's (docs/robots.md)")
    if robot and ex.value.get("analytic", False) is True:
        raise SpecError("experiment.analytic: a described robot's sweep walks the engine only (the analytic walk is the run's: "
                        "python -m hzd_mj.run)")
    analytic = ex.value.get("analytic", False)
    if not isinstance(analytic, bool):
        raise SpecError(f"experiment.analytic: expected true or false, got {kind_of(analytic)}")
    for key, high in (("steps", limits.MAX_STEPS), ("random_states", 10000), ("samples", 1000), ("iterations", 100)):
        if ex.has(key) and ex.integer(key, 0, 0) > high:
            raise SpecError(f"experiment.{key}: at most {high}, got {ex.value[key]}")
    experiment = Experiment(
        kind=kind,
        steps=ex.integer("steps", 24 if kind == "ablation" else 10, 1),
        analytic=analytic,
        random_states=ex.integer("random_states", 0, 0),
        seed=ex.integer("seed", 0, 0),
        dq_spread=ex.number("dq_spread", 0.1, positive=True),
        torso_spread=ex.number("torso_spread", 0.05, positive=True),
        lead_s=ex.number("lead_s", 0.1, positive=True),
        eps=ex.numbers("eps") if ex.has("eps") else (0.05, 0.1),
        samples=ex.integer("samples", 8, 2),
        iterations=ex.integer("iterations", 3, 0),
        subsets=ex.string("subsets", "singles", ABLATION_SUBSETS),
    )
    if any(e <= 0 for e in experiment.eps):
        raise SpecError("experiment.eps: finite-difference steps must be positive")
    base_raw = sec.value.get("base")
    if base_raw is None:
        base = gait_spec.mujoco
    else:
        from .gait_file import parse_mujoco

        try:
            base, _ = parse_mujoco(base_raw)
        except SpecError as err:
            raise SpecError(f"base{str(err)[len('mujoco'):]}" if str(err).startswith("mujoco") else f"base: {err}") from None
    chunk = sec.integer("chunk", 16, 1)

    combos: list[dict] = []
    grid = sec.value.get("grid", {})
    if not isinstance(grid, dict):
        raise SpecError(f"grid: expected an object of axis: [values], got {kind_of(grid)}")
    gsec = Section(grid, "grid", plan.axes())
    axes = []
    for axis, values in gsec.value.items():
        if not isinstance(values, list) or not values:
            raise SpecError(f"grid.{axis}: expected a non-empty list of values")
        axes.append((axis, [_axis_value(axis, v, f"grid.{axis}[{i}]") for i, v in enumerate(values)]))
    size = math.prod(len(vals) for _, vals in axes) if axes else 0
    extra_n = len(sec.value.get("points", [])) if isinstance(sec.value.get("points", []), list) else 0
    if size + extra_n > limits.MAX_SWEEP_POINTS:
        raise SpecError(f"grid: {size + extra_n} points; a sweep file gives at most {limits.MAX_SWEEP_POINTS} (split it into several)")
    if axes:
        for combo in itertools.product(*[vals for _, vals in axes]):
            combos.append({axis: v for (axis, _), v in zip(axes, combo)})
    extra = sec.value.get("points", [])
    if not isinstance(extra, list):
        raise SpecError(f"points: expected a list of objects, got {kind_of(extra)}")
    for i, item in enumerate(extra):
        psec = Section(item, f"points[{i}]", plan.axes())
        combos.append({axis: _axis_value(axis, v, f"points[{i}].{axis}") for axis, v in psec.value.items()})
    if not combos:
        combos = [{}]
    points = []
    for k, values in enumerate(combos):
        where = f"point {k} ({_describe(values)})"
        settings, engine = _engine(values, _settings(values, base, where), where)
        push = None
        if "push_force" in values:
            push = (values.get("push_phase", 0.5), values.get("push_duration", DEFAULT_PUSH_DURATION_S), values["push_force"])
        elif "push_phase" in values or "push_duration" in values:
            raise SpecError(f"{where}: push_phase and push_duration need push_force")
        points.append(Point(k, values, settings, values.get("start_dq_scale", 1.0), values.get("start_torso_offset", 0.0), push, engine))
    for p in points:
        entry = registry.engine_of(p.engine)
        if kind not in entry.capabilities.sweep_kinds:
            raise SpecError(f"grid: the engine axis applies to {' and '.join(entry.capabilities.sweep_kinds)} experiments on "
                            f"{entry.name}; {kind} is MuJoCo's (its walks use MuJoCo's own settings)")
        if p.push is not None and not entry.capabilities.push:
            raise SpecError(f"grid: a push on the torso is implemented on MuJoCo only, not on {entry.label}")
    if kind == "footstrike" and any(p.push is not None or p.start_dq_scale != 1.0 or p.start_torso_offset != 0.0 for p in points):
        raise SpecError("grid: start perturbations and pushes apply to walk and poincare experiments; footstrike uses random_states")
    if isinstance(gait_spec, RobotRunSpec):
        _check_robot_points(gait_spec, points)
    step_s = _step_duration(gait_spec)
    check_point_work(points, experiment, step_s, gait_spec.controller)
    if experiment.kind == "walk" and experiment.analytic and not isinstance(gait_spec, RobotRunSpec):  # the run's sample bound
        sim = gait_spec.simulation
        samples = experiment.steps * min(1.5 * step_s, sim.max_step_time) / sim.sample_dt
        if samples > limits.MAX_ANALYTIC_SAMPLES:
            raise SpecError(f"experiment.analytic: {experiment.steps} analytic steps of about {step_s:.3g} s at the gait file's"
                            f" simulation.sample_dt {sim.sample_dt:g} s are about {samples:.3g} samples a point, more than the"
                            f" {limits.MAX_ANALYTIC_SAMPLES:.3g} of a run; use fewer experiment.steps or a larger sample_dt")
    return SweepSpec(name, description, gait_path, experiment, base.as_dict(), tuple(points), chunk, raw, robot_name)


FOOTSTRIKE_SPAN_S = 0.1
"""Simulated time of a footstrike experiment's simulation after its ``lead_s`` [s]: the
footstrike's transient and the old foot's lift-off (``engine.walk.walker.OLD_FOOT_TIMEOUT_S``)."""


ROBOT_KINDS = ("walk",)
"""The experiments a described robot's sweep has (``study.robot_experiments``)."""
ROBOT_AXES_REFUSED = ("start_dq_scale", "start_torso_offset", "push_force", "push_phase", "push_duration", "coarse_timestep",
                      "fine_before_s", "fine_after_s", "old_foot_released")
"""Sweep axes the described-robot walker does not have (its walk starts on the orbit, unpushed,
at one timestep, the old foot's contact as the run's)."""


def _check_robot_points(gait_spec, points) -> None:
    """Refuse a described robot's point that asks for what its walker lacks, or an engine that
    cannot hold the robot (``robot_gait_file.check_engine``)."""
    from .robot_gait_file import check_engine

    for p in points:
        where = f"point {p.id} ({_describe(p.values)})"
        for axis in ROBOT_AXES_REFUSED:
            if axis in p.values:
                raise SpecError(f"{where}: {axis} is the three-link biped's; a described robot's walk has no such setting "
                                "(docs/robots.md)")
        check_engine(gait_spec.robot, p.engine, p.settings, where)


def _step_duration(gait_spec) -> float:
    """One step's simulated duration [s], as ``product.pipeline.check_budget`` takes it: the
    analytic period of the gait (cheap for explicit gaits: the zero dynamics only), or
    ``simulation.max_step_time`` for an ``optimize`` gait (not optimized here) or a gait
    without a periodic orbit."""
    if gait_spec.gait.form == "optimize":
        return gait_spec.simulation.max_step_time
    from .robot_gait_file import RobotRunSpec, resolve_robot_gait

    if isinstance(gait_spec, RobotRunSpec):
        from ...hzd import robot_zero_dynamics as rz
        from ...model.planar import model_of

        model = model_of(gait_spec.robot)
        rzd = rz.analyze(model, resolve_robot_gait(gait_spec, model)[0])
        return rzd.period_s if rzd.fixed_point_exists and rzd.period_s > 0 else gait_spec.simulation.max_step_time
    from ...hzd import zero_dynamics
    from .gait_file import resolve_gait

    zd = zero_dynamics.analyze(resolve_gait(gait_spec.gait, gait_spec.model).gait, gait_spec.model)
    return zd.period_s if zd.fixed_point_exists and zd.period_s > 0 else gait_spec.simulation.max_step_time


def point_simulated_s(experiment: Experiment, step_s: float) -> tuple[float, str]:
    """Simulated seconds of MuJoCo one point of the experiment asks for (its first estimate),
    and what they are, for the message: ``walk``, ``ladder`` and ``ablation`` walk
    ``steps`` footstrikes (the ablation's reference walk; its counterfactual walks are not
    counted), ``poincare`` settles ``steps`` and then walks two-step strides, 1 + 3 x samples x
    len(eps) per iteration (and one more), ``footstrike`` simulates lead_s + FOOTSTRIKE_SPAN_S
    for the orbit's state and each random one."""
    ex = experiment
    if ex.kind == "footstrike":
        sims = 1 + ex.random_states
        return sims * (ex.lead_s + FOOTSTRIKE_SPAN_S), f"{sims} footstrike simulations of {ex.lead_s + FOOTSTRIKE_SPAN_S:.3g} s"
    strikes = ex.steps
    if ex.kind == "poincare":
        strikes += 2 * (ex.iterations + 1) * (1 + 3 * ex.samples * len(ex.eps))
    return strikes * step_s, f"{strikes} footstrikes of about {step_s:.3g} s"


def check_point_work(points, experiment: Experiment, step_s: float, gains) -> None:
    """Refuse, when the sweep is planned, a point whose control period is too long for the gait
    file's gains ``gains`` (``limits.check_sampled_gains``), or whose MuJoCo physics steps exceed what one run
    may take (``limits.MAX_PHYSICS_STEPS``, estimated as ``check_budget`` does for a run: the
    simulated time x 1.1 / timestep). The message names the point and the fields to change."""
    for p in points:
        limits.check_sampled_gains(gains.kp, gains.kd, p.settings.control_dt, f"point {p.id} ({_describe(p.values)})")
        sim_s, what = point_simulated_s(experiment, step_s)
        physics = sim_s * 1.1 / p.settings.timestep
        if physics > limits.MAX_PHYSICS_STEPS:
            raise SpecError(
                f"point {p.id} ({_describe(p.values)}): {what} at timestep {p.settings.timestep:g} s are about {physics:.3g}"
                f" physics steps, more than the {limits.MAX_PHYSICS_STEPS:.3g} one run may take (about 15 minutes here);"
                f" use fewer experiment.steps{' or random_states' if experiment.kind == 'footstrike' else ''} or a larger timestep")


@lru_cache(maxsize=4)
def _context(gait_path: str, need_poincare: bool):
    from ...study.experiments import make_context
    from .gait_file import read_gait_file, resolve_gait
    from .robot_gait_file import RobotRunSpec, parse_any

    run = parse_any(read_gait_file(gait_path), gait_path)
    if isinstance(run, RobotRunSpec):
        from ...model.planar import model_of
        from ...study.robot_experiments import robot_context
        from .robot_gait_file import resolve_robot_gait

        model = model_of(run.robot)
        try:
            return robot_context(model, resolve_robot_gait(run, model)[0], run.controller.kp, run.controller.kd,
                                 run.simulation.max_step_time)
        except SpecError as err:
            raise SpecError(f"gait: {gait_path}: {str(err).split(': ', 1)[-1]}") from None
    gait = resolve_gait(run.gait, run.model).gait
    try:
        return make_context(run.model, run.controller, run.simulation, gait, need_poincare)
    except SpecError as err:
        raise SpecError(f"gait: {gait_path}: {str(err).split(': ', 1)[-1]}") from None


def sweep_context(spec: SweepSpec):
    """The study context of a sweep: its gait file resolved once (an optimized gait is
    optimized here, once for every worker), its zero dynamics and reference states."""
    return _context(str(spec.gait_path), spec.experiment.kind == "poincare")


def load_sweep(path: str | Path) -> SweepSpec:
    """Read and validate a sweep file; every failure is a one-line ``SpecError``.

    Args:
      path: the sweep file.
    """
    from ...jsonfile import read_json_file

    path = Path(path)
    _, raw = read_json_file(path, "sweep file", "sweeps/timeconst_timestep.json")
    return parse_sweep(raw, path)
