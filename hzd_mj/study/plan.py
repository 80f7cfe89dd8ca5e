"""A sweep's plan: its experiment and its points, each with its MuJoCo settings and start
perturbation (pure data; ``product.sweep_file`` parses sweep files into it).

Axes (``axes()``): the contact and integration settings of ``engine.settings.MujocoSettings``
(``timeconst``/``dampratio`` for solref's standard form, ``stiffness``/``damping`` for its
direct form, ``solimp``, or ``solimp_d`` for d0 = dwidth), a base ``preset`` per point, and
the start perturbations ``start_dq_scale`` (the pre-impact velocity of the fixed point times
this), ``start_torso_offset`` [rad] (added to the torso angle before the impact),
``push_force`` [N] on the torso, starting at phase ``push_phase`` of the first step for
``push_duration`` [s]. ``engine`` walks the point on another registered engine
(``engine_axes()``: each engine's own settings as ``<engine>_<key>``, from ``engine.registry``;
the point's MuJoCo settings are then its walk's bookkeeping, ``walk_settings``). The
experiments are ``study.experiments``'.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

from ..engine import registry
from ..engine.settings import EngineSettings, MujocoSettings

__all__ = [
    "DEFAULT_PUSH_DURATION_S", "EXECUTORS", "axes", "engine_axes", "KINDS", "SETTING_AXES", "START_AXES", "Experiment", "Point",
    "SweepSpec", "settings_columns",
]

SETTING_AXES = (
    "preset",
    "timeconst",
    "dampratio",
    "stiffness",
    "damping",
    "timestep",
    "integrator",
    "cone",
    "impratio",
    "friction",
    "solimp",
    "solimp_d",
    "foot_radius",
    "control_dt",
    "old_foot_frictionless",
    "coarse_timestep",
    "fine_before_s",
    "fine_after_s",
)
START_AXES = ("start_dq_scale", "start_torso_offset", "push_force", "push_phase", "push_duration")


def engine_axes() -> tuple[str, ...]:
    """The engine of a point's walk (``engine``: a registered engine's name) and each registered
    engine's own settings (``<engine>_<key>``, ``registry.sweep_axes``); ``timestep``,
    ``friction`` and ``foot_radius`` are every engine's, and so is the counterfactual
    ``old_foot_released`` (``MujocoSettings.old_foot_released``)."""
    return ("engine", *registry.sweep_axes(), "old_foot_released")


def axes() -> tuple[str, ...]:
    """Every sweep axis, in the order a sweep report lists them: the MuJoCo settings, the start
    perturbations, the engines' (``engine_axes``)."""
    return SETTING_AXES + START_AXES + engine_axes()

KINDS = ("footstrike", "walk", "poincare", "ladder", "ablation")
EXECUTORS = ("local", "serial", "ray", "warp")
"""Where a sweep's chunks run (``study.runner``): the batch here, one simulation at a time, a Ray
cluster, MuJoCo Warp (here, so that the command line can offer them without importing MuJoCo)."""
DEFAULT_PUSH_DURATION_S = 0.1


@dataclass(frozen=True)
class Experiment:
    """What a sweep evaluates at every point (the sweep file's ``experiment``): ``kind`` is one
    of KINDS; each other field applies to the kinds its comment names."""

    kind: str
    steps: int = 10  # walk: footstrikes; poincare: steps to settle
    analytic: bool = False  # walk: also walk the analytic model from the same start
    random_states: int = 0  # footstrike
    seed: int = 0
    dq_spread: float = 0.1  # footstrike: relative spread of the joint rates of random states
    torso_spread: float = 0.05  # footstrike: spread of the torso angle [rad]
    lead_s: float = 0.1  # footstrike: start this long before the impact on the orbit [s] (the stance contact settles)
    eps: tuple[float, ...] = (0.05, 0.1)  # poincare: half-spans of the fitted slopes (repeats)
    samples: int = 8  # poincare: strides per coordinate and span
    iterations: int = 3  # poincare: fixed-point iterations of the MuJoCo stride map
    subsets: str = "singles"  # ablation: "singles" (each ablation alone and all together) or "all" (every subset, Shapley)


@dataclass(frozen=True)
class Point:
    """One point of a sweep: its id, the axis values it sets, its MuJoCo settings and start."""

    id: int
    values: dict  # axis -> value, as written in the sweep file (JSON types, its units)
    settings: MujocoSettings
    start_dq_scale: float = 1.0  # the fixed point's pre-impact velocity times this (dimensionless)
    start_torso_offset: float = 0.0  # added to the pre-impact torso angle q3 [rad]
    push: tuple[float, float, float] | None = None  # (phase, duration [s], force [N]), phase of the first step
    engine: EngineSettings | None = None  # the engine of its walk (Drake, DART; ``settings`` is then its bookkeeping), or None: MuJoCo

    @property
    def key(self) -> str:
        """A stable text key of the point's values (resume checks it)."""
        return json.dumps(self.values, sort_keys=True)


@dataclass(frozen=True)
class SweepSpec:
    """A parsed sweep file (``product.sweep_file``)."""

    name: str
    description: str
    gait_path: Path  # the gait file the sweep walks
    experiment: Experiment
    base: dict  # the base MuJoCo settings (``MujocoSettings.as_dict``) the points vary
    points: tuple[Point, ...]
    chunk: int  # points per chunk (one fleet, one Ray task)
    raw: dict  # the sweep file's JSON
    robot: str | None = None  # the described robot the gait file names (None: the three-link biped)

    @property
    def digest(self) -> str:
        """Hash of the resolved points and experiment: a resumed sweep must have the same."""
        ex = dict(self.experiment.__dict__)
        if ex["kind"] != "ablation":  # the field came with the ablation experiment: older sweeps keep their digest
            ex.pop("subsets")
        text = json.dumps({"experiment": ex, "points": [p.key for p in self.points],
                           "gait": self.raw.get("gait")}, sort_keys=True, default=list)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def varied(self) -> list[str]:
        """Axes (names of ``axes()``, in its order) that take more than one value across the points."""
        out = []
        for axis in axes():
            vals = {json.dumps(p.values.get(axis)) for p in self.points}
            if len(vals) > 1:
                out.append(axis)
        return out


def settings_columns(p: Point) -> dict:
    """SETTINGS_COLUMNS of a point: its resolved MuJoCo settings (timestep_s, coarse_timestep_s
    ("" when none), control_dt_s [s], foot_radius_m [m], solref, solimp as text, ...)."""
    s = p.settings
    return {
        "preset": s.preset,
        "timestep_s": s.timestep,
        "integrator": s.integrator,
        "solref_0": s.solref[0],
        "solref_1": s.solref[1],
        "solimp": " ".join(f"{v:g}" for v in s.solimp),
        "cone": s.cone,
        "impratio": s.impratio,
        "friction": s.friction,
        "foot_radius_m": s.foot_radius,
        "control_dt_s": s.control_dt,
        "old_foot_frictionless": s.old_foot_frictionless,
        "coarse_timestep_s": s.coarse_timestep if s.coarse_timestep is not None else "",
        **(_engine_columns(p) if "engine" in p.values else {}),
        **({"old_foot_released": True} if s.old_foot_released else {}),
    }


def _engine_columns(p: Point) -> dict:
    """A point of a sweep with an engine axis: its engine and that engine's own settings
    (``engine_settings``, as JSON); "mujoco" and "" for a MuJoCo point."""
    if p.engine is None:
        return {"engine": "mujoco", "engine_settings": ""}
    import dataclasses
    import json

    return {"engine": registry.engine_of(p.engine).name,
            "engine_settings": json.dumps(dataclasses.asdict(p.engine), sort_keys=True)}
