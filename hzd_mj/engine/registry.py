"""The registry of physics engines: each engine the biped can walk on is one ``Engine`` entry,
and everything above the engine asks the registry what an engine is and can do.

Pure data (no mujoco, pydrake or dartpy import), so gait files, sweep files and their schemas
are read without any engine. An entry holds:

* its identity: ``name`` (the gait file's ``engine.name``, metrics.json's ``engine.name``, the
  walk's section of metrics.json), ``label`` (figures, reports, progress lines) and ``family``
  (its contact model, in words);
* its settings: the frozen record a gait file's ``engine`` section becomes (``settings``) and
  the keys it owns (``keys``, each a ``Setting`` with its type and range, and its sweep axis
  ``<name>_<key>``); every other engine than MuJoCo has ``timestep``, ``friction`` and
  ``foot_radius`` (``COMMON_KEYS``, the sweep's own ``timestep``, ``friction`` and
  ``foot_radius`` axes), since the walk loop's bookkeeping model is built at them
  (``settings.walk_settings``);
* its build: ``sim`` and ``probe``, ``"module:attribute"`` paths (or callables) of the class
  that builds its ``ContactSim`` and of the function that says why it cannot run here
  (imported only when asked), ``version`` likewise, and the pip ``extra`` that installs it;
* its ``capabilities``: what the testbed can do with it (the ablation ladder, a sweep's pushes,
  the Warp executor, which sweep experiments, whether its contact is rigid) and what its
  ladder's rungs are (``ladder``).

MuJoCo's entry has no ``settings`` of its own here: its settings are the gait file's ``mujoco``
section (``settings.MujocoSettings``), so a ``RunSpec`` on MuJoCo carries ``engine=None``.

Adding an engine is one module and one registration: write its ``ContactSim`` (as
``engine/contact/drake_sim.py`` does) and its settings record (a frozen dataclass with at least
``timestep``, ``friction`` and ``foot_radius``, validating itself and naming its fields
``<name>.<field>``), then ``register(Engine(...))`` with them. The gait file, its JSON Schema,
the sweep's axes, the command line's ``--engine`` choices, the labels of figures and reports,
and the CI extras then read it from here (docs/architecture.md, "Adding an engine").
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field, fields
from typing import Any

from ..errors import SpecError
from ..jsonfile import kind_of, number
from .settings import DART_SOLVERS, DRAKE_SOLVERS, DartSettings, DrakeSettings, MujocoSettings

__all__ = ["COMMON_KEYS", "MUJOCO", "Capabilities", "Engine", "Setting", "described_robot_problem", "engine_of", "get", "names", "register", "registered",
           "section_of", "sweep_axes"]

SETTING_KINDS = ("positive", "nonnegative", "fraction", "open_fraction", "flag", "choice")
"""What a ``Setting``'s value is: a positive number, a non-negative number, a number in [0, 1],
a number in (0, 1), true or false, or one of ``choices``."""


@dataclass(frozen=True)
class Setting:
    """One key of a gait file's ``engine`` section, owned by one engine.

    Attributes:
      key: the key (and the settings record's field of that name).
      kind: one of ``SETTING_KINDS``.
      doc: one line for the JSON Schema (units in brackets).
      choices: the names a ``choice`` takes.
      nullable: null is accepted and means the engine's own default (the record's None).
      axis: whether a sweep may vary it (as ``<engine>_<key>``).
    """

    key: str
    kind: str
    doc: str = ""
    choices: tuple[str, ...] = ()
    nullable: bool = False
    axis: bool = True

    def __post_init__(self) -> None:
        if self.kind not in SETTING_KINDS:
            raise ValueError(f"Setting {self.key}: kind must be one of {', '.join(SETTING_KINDS)}, got {self.kind!r}")
        if (self.kind == "choice") != bool(self.choices):
            raise ValueError(f"Setting {self.key}: choices go with kind 'choice' and only with it")

    def value_schema(self) -> dict:
        """The JSON Schema of one value (not null)."""
        if self.kind == "positive":
            return {"type": "number", "exclusiveMinimum": 0}
        if self.kind == "nonnegative":
            return {"type": "number", "minimum": 0}
        if self.kind == "fraction":
            return {"type": "number", "minimum": 0, "maximum": 1}
        if self.kind == "open_fraction":
            return {"type": "number", "exclusiveMinimum": 0, "exclusiveMaximum": 1}
        if self.kind == "flag":
            return {"type": "boolean"}
        return {"enum": list(self.choices)}

    def schema(self) -> dict:
        """The JSON Schema of the key in a gait file (null too when ``nullable``), with its doc."""
        out = {"oneOf": [self.value_schema(), {"type": "null"}]} if self.nullable else self.value_schema()
        return {**out, "description": self.doc} if self.doc else out

    def parse(self, value: Any, path: str) -> Any:
        """``value`` checked for its kind and range (``jsonfile``'s messages; the record checks
        the rules between its fields); a one-line ``SpecError`` naming ``path`` otherwise. None
        passes where ``nullable``."""
        if value is None and self.nullable:
            return None
        if self.kind == "flag":
            if not isinstance(value, bool):
                raise SpecError(f"{path}: expected true or false, got {kind_of(value)}")
            return value
        if self.kind == "choice":
            if value not in self.choices:
                raise SpecError(f"{path}: must be one of {', '.join(self.choices)}, got {kind_of(value)}")
            return value
        v = number(value, path, positive=self.kind == "positive")
        if self.kind == "nonnegative" and v < 0:
            raise SpecError(f"{path}: must be a non-negative number, got {v:g}")
        if self.kind == "fraction" and not 0 <= v <= 1:
            raise SpecError(f"{path}: must be a number from 0 to 1, got {v:g}")
        if self.kind == "open_fraction" and not 0 < v < 1:
            raise SpecError(f"{path}: must be a number between 0 and 1 (both excluded), got {v:g}")
        return v


COMMON_KEYS = (
    Setting("timestep", "positive", "physics timestep [s]; the control period is a whole number of them"),
    Setting("friction", "positive", "Coulomb coefficient of a foot on the floor (default: mujoco.friction)"),
    Setting("foot_radius", "positive", "sphere foot radius [m] (default: mujoco.foot_radius)"),
)
"""The keys every engine other than MuJoCo owns (its record's fields ``timestep``, ``friction``,
``foot_radius``): the sweep's shared axes, not ``<engine>_`` ones. The friction and the foot
radius default to the run's ``mujoco`` section's, so that every engine walks the same biped."""
COMMON_AXES = tuple(s.key for s in COMMON_KEYS)


@dataclass(frozen=True)
class Capabilities:
    """What the testbed can do with an engine.

    Attributes:
      ablation: ``--ablation`` (the ablation ladder's ingredients are this engine's settings).
      push: a sweep point's push on the torso.
      warp: the MuJoCo Warp executor.
      fleet: its simulations step as one batch (``mujoco.batch``); else one at a time.
      sweep_kinds: the sweep experiments a point on it can run.
      rigid: its contact is rigid (its footstrike and stance are not called "soft").
      model_file: the run folder's MJCF is its physics (else the MJCF is the walk's bookkeeping).
    """

    ablation: bool = False
    push: bool = False
    warp: bool = False
    fleet: bool = False
    sweep_kinds: tuple[str, ...] = ("walk", "footstrike")
    rigid: bool = False
    model_file: bool = False


@dataclass(frozen=True)
class Engine:
    """One physics engine the biped walks on (see the module docstring).

    Attributes:
      name: lower-case identifier ("drake").
      label: how figures and reports name it ("Drake").
      family: its contact model in words ("compliant point contact").
      settings: its settings record (a frozen dataclass), or None (MuJoCo: the ``mujoco`` section).
      keys: the ``engine`` section's keys it owns besides ``name``, in the schema's order
        (``COMMON_KEYS`` among them for every engine with ``settings``).
      sim: ``"module:attribute"`` of (or a callable) ``(params, settings) -> ContactSim``.
      probe: ``"module:attribute"`` of (or a callable) ``() -> str | None``: why it cannot run
        here, with its install command; None: always there.
      version: ``"module:attribute"`` of (or a callable) ``() -> str`` ("drake 1.51.1").
      extra: the pip extra that installs it (``pip install -e '.[extra]'``), or None.
      capabilities: what the testbed does with it.
      ladder: what its ladder of control experiments' rungs are, in one line.
      doc: one line for the JSON Schema's ``engine`` form.
    """

    name: str
    label: str
    family: str
    settings: type | None = None
    keys: tuple[Setting, ...] = ()
    sim: str | Callable[..., Any] | None = None
    probe: str | Callable[[], str | None] | None = None
    version: str | Callable[[], str] | None = None
    extra: str | None = None
    capabilities: Capabilities = field(default_factory=Capabilities)
    ladder: str = ""
    doc: str = ""

    def __post_init__(self) -> None:
        if not self.name.isidentifier() or self.name != self.name.lower():
            raise ValueError(f"Engine name must be a lower-case identifier, got {self.name!r}")
        if self.settings is not None:
            names = {f.name for f in fields(self.settings)}
            missing = [k for k in (*COMMON_AXES, *(s.key for s in self.keys)) if k not in names]
            if missing:
                raise ValueError(f"Engine {self.name}: its settings record has no field {', '.join(missing)}")
            if not all(k in {s.key for s in self.keys} for k in COMMON_AXES):
                raise ValueError(f"Engine {self.name}: its keys must include {', '.join(COMMON_AXES)} (COMMON_KEYS)")

    @property
    def section_keys(self) -> tuple[str, ...]:
        """The ``engine`` section's keys for this engine: ``name`` and its own."""
        return ("name", *(s.key for s in self.keys))

    @property
    def axes(self) -> dict[str, Setting]:
        """The sweep axes of this engine's own settings: ``<name>_<key>`` -> its ``Setting``."""
        return {f"{self.name}_{s.key}": s for s in self.keys if s.axis and s.key not in COMMON_AXES}

    def problem(self) -> str | None:
        """Why the engine cannot run in this process (one line with its install command), or None."""
        return None if self.probe is None else _load(self.probe)()

    def engine_version(self) -> str:
        """Its name and version ("drake 1.51.1"). Raises ``UnsupportedEngineError`` where it cannot run."""
        from ..errors import UnsupportedEngineError

        if (why := self.problem()) is not None:
            raise UnsupportedEngineError(why)
        if self.version is None:
            raise ValueError(f"engine {self.name} has no version function")
        return _load(self.version)()

    def build(self, params: Any, settings: Any) -> Any:
        """The biped in this engine, as a ``ContactSim``. Raises ``UnsupportedEngineError`` where
        it cannot run here (the line says how to install it)."""
        from ..errors import UnsupportedEngineError

        if (why := self.problem()) is not None:
            raise UnsupportedEngineError(why)
        if self.sim is None:
            raise ValueError(f"engine {self.name} has no ContactSim")
        return _load(self.sim)(params, settings)

    def section(self, settings: Any) -> dict:
        """The gait file's ``engine`` section that gives ``settings`` back (``parse_engine``'s
        inverse: gait_resolved.json's, metrics.json's ``engine.settings``)."""
        if self.settings is None:
            return {"name": self.name}
        return {"name": self.name, **{s.key: getattr(settings, s.key) for s in self.keys}}


def _load(ref: str | Callable[..., Any]) -> Callable[..., Any]:
    if callable(ref):
        return ref
    module, _, attribute = ref.partition(":")
    return getattr(importlib.import_module(module), attribute)


_ENGINES: dict[str, Engine] = {}


def register(engine: Engine) -> Engine:
    """Add ``engine`` to the registry (its name must be new, and so must its settings record).

    Returns:
      The engine, so that a module can write ``ENGINE = register(Engine(...))``.
    """
    if engine.name in _ENGINES:
        raise ValueError(f"engine {engine.name!r} is registered already")
    if engine.settings is not None and any(e.settings is engine.settings for e in _ENGINES.values()):
        raise ValueError(f"engine {engine.name!r}: its settings record {engine.settings.__name__} is another engine's")
    _ENGINES[engine.name] = engine
    return engine


@contextmanager
def registered(engine: Engine) -> Iterator[Engine]:
    """``engine`` registered for the duration of a ``with`` block (a test's engine), then removed."""
    register(engine)
    try:
        yield engine
    finally:
        del _ENGINES[engine.name]


def names() -> tuple[str, ...]:
    """Every registered engine's name, MuJoCo first, in the order registered."""
    return tuple(_ENGINES)


def get(name: str) -> Engine:
    """The engine called ``name``. Raises ``SpecError`` naming the registered ones otherwise."""
    try:
        return _ENGINES[name]
    except KeyError:
        raise SpecError(f"engine.name: one of {', '.join(_ENGINES)}, got {kind_of(name)}") from None


def engine_of(settings: Any) -> Engine:
    """The engine whose settings record ``settings`` is (None or ``MujocoSettings``: MuJoCo)."""
    if settings is None:
        return MUJOCO
    for e in _ENGINES.values():
        if e.settings is not None and type(settings) is e.settings:
            return e
    if type(settings) is MujocoSettings:
        return MUJOCO
    raise ValueError(f"no registered engine has settings of type {type(settings).__name__}")


def section_of(settings: Any) -> dict:
    """The ``engine`` section of a walk on ``settings`` (None: MuJoCo's ``{"name": "mujoco"}``)."""
    return engine_of(settings).section(settings)


def sweep_axes() -> dict[str, Setting]:
    """Every registered engine's own sweep axes (``<engine>_<key>``) and their ``Setting``."""
    out: dict[str, Setting] = {}
    for e in _ENGINES.values():
        out.update(e.axes)
    return out


def _mujoco_problem() -> str | None:
    from ..errors import UnsupportedEngineError
    from .versions import check_mujoco

    try:
        check_mujoco()
    except UnsupportedEngineError as err:
        return str(err)
    return None


def _mujoco_version() -> str:
    from .versions import check_mujoco

    return f"mujoco {check_mujoco()}"


MUJOCO = register(Engine(
    name="mujoco", label="MuJoCo", family="soft convex constraint",
    sim="hzd_mj.engine.contact.contact_sim:MujocoSim", probe=_mujoco_problem, version=_mujoco_version,
    capabilities=Capabilities(ablation=True, push=True, warp=True, fleet=True,
                              sweep_kinds=("footstrike", "walk", "poincare", "ladder", "ablation"), model_file=True),
    ladder="pinned chain, one contact stance, one isolated footstrike and the walk, all in MuJoCo",
    doc="MuJoCo, with the mujoco section's settings",
))
DRAKE = register(Engine(
    name="drake", label="Drake", family="compliant point contact", settings=DrakeSettings,
    keys=(COMMON_KEYS[0],
          Setting("solver", "choice", "discrete contact approximation, or continuous (docs/engines.md)", choices=DRAKE_SOLVERS),
          Setting("stiffness", "positive", "point-contact stiffness [N/m] of each foot and of the floor (in series)"),
          Setting("dissipation", "positive", "Hunt-Crossley dissipation [s/m] (lagged, similar, tamsi, continuous; SAP ignores it)"),
          Setting("relaxation_time", "nonnegative", "SAP's relaxation time [s] (null: Drake's default; the others ignore it)",
                  nullable=True),
          Setting("near_rigid_threshold", "nonnegative", "MultibodyPlantConfig.sap_near_rigid_threshold (SAP, similar, lagged; "
                  "0: no near-rigid softening)"),
          Setting("stiction_tolerance", "positive", "MultibodyPlantConfig.stiction_tolerance [m/s] (tamsi, similar, lagged, "
                  "continuous)"),
          Setting("accuracy", "open_fraction", "solver continuous only: the error-controlled integrator's target accuracy"),
          *COMMON_KEYS[1:]),
    sim="hzd_mj.engine.contact.drake_sim:DrakeSim", probe="hzd_mj.engine.contact.drake_sim:available",
    version="hzd_mj.engine.contact.drake_sim:version",
    extra="drake",
    ladder="the pinned rung is MuJoCo's pinned chain (no contact); the contact stance, the footstrike and the walk on Drake",
    doc="Drake: compliant point contact (pip install -e '.[drake]')",
))
DART = register(Engine(
    name="dart", label="DART", family="rigid boxed LCP", settings=DartSettings,
    keys=(COMMON_KEYS[0],
          Setting("solver", "choice", "boxed LCP solver", choices=DART_SOLVERS),
          Setting("restitution", "fraction", "the feet's and the floor's restitution (0: a plastic impact)"),
          Setting("split_impulse", "flag", "position correction kept out of the velocities"),
          *COMMON_KEYS[1:]),
    sim="hzd_mj.engine.contact.dart_sim:DartSim", probe="hzd_mj.engine.contact.dart_sim:available",
    version="hzd_mj.engine.contact.dart_sim:version",
    extra="dart", capabilities=Capabilities(rigid=True),
    ladder="the pinned rung is MuJoCo's pinned chain (no contact); the contact stance, the footstrike and the walk on DART",
    doc="DART: rigid contact as a boxed LCP (pip install -e '.[dart]')",
))


def described_robot_problem(robot: Any, engine: Any) -> str | None:
    """Why the engine of ``engine`` (its settings record; None: MuJoCo) cannot walk the described
    robot ``robot`` (``model.robot.Robot``), in one line, or None."""
    if engine is None:
        return None
    name = engine_of(engine).name
    if name not in ("drake", "dart"):
        return f"a described robot walks on MuJoCo, Drake or DART, not on {name}"
    if name == "dart" and any(j.armature for j in robot.joints):
        heavy = next(j for j in robot.joints if j.armature)
        return (f"DART (dartpy 6.20) binds no joint armature, and {robot.name}'s joints have one ({heavy.name}: {heavy.armature:g} kg m^2, "
                "the motors' reflected rotor inertia); DART cannot build this robot (docs/robots.md: 'Engines')")
    if name == "drake" and getattr(engine, "solver", None) == "continuous":
        return "a described robot walks on Drake's discrete plant (engine.solver sap, tamsi, lagged or similar), not the continuous one"
    return None
