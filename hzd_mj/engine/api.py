"""The engine's interface to the studies: everything a study of the twin needs from a physics
engine, and nothing else. A study (``hzd_mj.study``) imports the engine through this module
only (tests/test_layers.py holds it to that), so a second engine (MuJoCo Warp, MJX, Drake,
DART) can be put behind the same functions.

**The interface a second engine implements** (each takes or returns this engine's models and
records, and nothing above the engine knows more of them):

* ``engine_version(executor)``: the name and version that computed a result row;
* ``build_model(params, settings)`` and ``copy_model(model)``: one compiled model per point;
* ``walk_fleet(models, settings, starts, gait, gains, params, period_s, executor, nthread)``
  and ``walk`` (one simulation): walk N simulations at once from ``Start`` states; a
  ``WalkResult`` each, with its ``FootStrike`` records, tick log and how it ended;
* ``compare_walk`` and ``compare_footstrike``: every footstrike against the rigid impact map,
  and the stances (``comparison``): a ``WalkComparison`` (its ``StrikeComparison`` records,
  ``WalkSummary`` and ``GaitBudget`` or ``BudgetUnavailable``) and a ``StrikeComparison``,
  each with ``as_dict()``, the form metrics.json stores;
* ``guard_state(model, strike)``: the seed state at the instant a footstrike's foot reaches
  the ground (the Poincaré section), and ``guard_foot``: where the stance leg end is then,
  and how it moves (to start strides from the section without dropping the foot's state);
* ``step_cost``, ``contact_work``, ``stance_contact_terms``: what a setting costs to step,
  and the engine-specific measurements of its contact (``analysis``);
* ``ladder_rungs``: the pinned chain, one contact stance and one isolated footstrike, each
  against the zero dynamics (``ladder``);
* ``ablation_ladder`` and ``ablation_cost``: the counterfactual walks that measure what each
  ingredient of the walk does to its limit cycle, and what they will cost (``ablation``);
* for the product: ``walk_twin(...)``, the whole MuJoCo side of a run in one call (the run's
  model with its post-impact keyframe and MJCF, its consistency with the analytic model, the
  walk, the walk in seed coordinates and its ``WalkComparison``), returned as one
  ``TwinRun``, and ``twin_ladder(...)``, the ladder of control experiments on that model.

**Drake and DART** are behind this door already: ``contact_sim(params, settings)`` builds the
biped in any of the three engines as a ``ContactSim`` (one physics step at a time), and
``walk_twin``, ``twin_ladder`` and ``walk_fleet`` take an ``engine`` (``DrakeSettings``,
``DartSettings``) whose physics then walks through the same walk loop (``engine_stepper``), so
every record above is the same on every engine. ``engine_problem``, ``engine_consistency``,
``contact_engine_version``, ``drop_case`` and ``drop_test`` are the rest of their part.

**MuJoCo's own**, which a second engine replaces by its equivalents or leaves out:

* the contact model's formulas: ``steady_penetration``, ``recovery_time`` (``contact_theory``),
  and ``restitution`` and ``solref_stiffness``, which the sweep figures draw;
* MuJoCo Warp: ``warp_problem(models)`` (why a fleet cannot run on its executor),
  ``warp_unavailable()`` (why it cannot run here) and ``warp_device()``;
* the ablations' settings: ``ablation_problem``, ``ablation_walks``,
  ``ablation_variant_settings``, ``ABLATIONS``, ``ABLATION_FOOTSTRIKES`` and the cost model's
  constants (``ABLATION_COST_PER_*``), and ``ablation_ties`` (each share of the budget beside
  the effect that tests it);
* what the renderer needs to draw a walk and its analytic ghost in MuJoCo's coordinates:
  ``Indices``, ``JOINTS`` and ``mujoco_state``.

The product (``hzd_mj.product``) is held to this module, ``settings`` and ``versions`` by
tests/test_layers.py as the studies are; the benchmarks (``benchmarks/bench.py``) to the same
door (``walk``, ``walk_fleet``, the ablations, ``forget_costs`` and ``warp_device()``).

Units are SI throughout: seed states (q, dq) are (3,) arrays [rad, rad/s], MuJoCo's (qpos,
qvel) (nq,) arrays [m, rad] and [m/s, rad/s], times [s].
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from ..hzd.controller import ControllerParams
from ..hzd.gait import BezierGait
from ..hzd.zero_dynamics import ZeroDynamics
from ..model.params import BipedParams
from .experiments import ablation, comparison
from .experiments import robot_ablation as robot_ablation_module
from .contact import model_check
from . import registry
from .experiments.analysis import contact_work, forget_costs, stance_contact_terms, step_cost
from .experiments.budget import BudgetUnavailable, FootstrikeTerms, GaitBudget
from .experiments.comparison import StrikeComparison, WalkComparison, WalkSummary
from .contact.contact_sim import ContactSim
from .mujoco.contact_theory import recovery_time, restitution, solref_stiffness, steady_penetration
from .mujoco.coordinates import mujoco_state, seed_state, tip_state
from .walk.footstrike import FootStrike
from .experiments.ladder import contact_stance, isolated_footstrike, ladder as _ladder, pinned_stance
from .mujoco.mjcf import JOINTS, Indices, build_model as _build
from .contact.drop import CASES, DropCase, DropResult, drop as _drop, single_contact_case, two_contact_case
from .settings import EngineSettings, MujocoSettings, walk_settings
from .walk.walker import Start, WalkResult, run_fleet, walk
from .walk.robot_walker import RobotFootstrike, RobotMujocoWalk

__all__ = [
    "ABLATION_COST_PER_PHYSICS_STEP_S", "ABLATION_COST_PER_TICK_S", "ablation_variant_settings", "ablation_walks", "walk",
    "warp_device", "Indices", "JOINTS", "TwinRun", "mujoco_state", "restitution", "solref_stiffness", "twin_ladder", "walk_twin",
    "warp_unavailable",
    "ABLATION_FOOTSTRIKES", "ABLATIONS", "ablation_cost", "ablation_ladder", "ablation_problem", "ablation_ties", "FootStrike",
    "MujocoSettings", "Start", "WalkResult", "build_model", "compare_footstrike", "compare_walk", "contact_work",
    "copy_model", "engine_version", "forget_costs", "guard_foot", "guard_state", "ladder_rungs", "recovery_time", "stance_contact_terms",
    "steady_penetration", "step_cost", "walk_fleet", "warp_problem",
    "BudgetUnavailable", "FootstrikeTerms", "GaitBudget", "StrikeComparison", "WalkComparison", "WalkSummary",
    "ContactSim", "DropCase", "DropResult", "contact_sim", "drop_case", "drop_test", "engine_consistency", "engine_problem",
    "contact_engine_version",
    "RobotFootstrike", "RobotMujocoWalk", "RobotGhost", "robot_ablation", "robot_ablation_estimate", "robot_budget", "roundoff_ensemble", "robot_roundoff", "combined_uncertainty", "robot_converged_gap", "robot_side_feet", "robot_stances", "robot_walk_record",
    "robot_mjcf", "robot_model_check", "walk_robot",
]


def warp_problem(models: list[mujoco.MjModel], settings: list[MujocoSettings] | None = None) -> str | None:
    """Why these models cannot walk together on the MuJoCo Warp executor, or None.

    Args:
      models: the fleet's compiled models, one per simulation.
      settings: their settings, when known (a setting MuJoCo Warp cannot walk is refused first).
    Returns:
      One line (a setting Warp cannot walk, mujoco_warp missing, or the first simulation whose
      model differs from simulation 0's in more than MuJoCo Warp varies per world), or None.
    """
    from .mujoco import warp_stepper

    reason = warp_stepper.settings_problem(settings or [])
    if reason is None:
        reason = warp_stepper.available()
    if reason is None and (k := warp_stepper.first_difference(models)) is not None:
        reason = (f"simulation {k} differs from simulation 0 in more than {', '.join(warp_stepper.PER_WORLD)} and the timestep "
                  "(MuJoCo Warp varies only those per world)")
    return reason


def engine_version(executor: str = "batch") -> str:
    """The engine, and its version, that ``walk_fleet(..., executor)`` steps with in this
    process (a result row records it).

    Args:
      executor: one of ``walker.EXECUTORS`` ("batch", "serial", "warp").
    Returns:
      MuJoCo's version, and for the MuJoCo Warp executor also mujoco_warp's and the device
      ("4.1.0 + mujoco_warp 4.0.0 on cpu").
    """
    if executor != "warp":
        return mujoco.__version__
    from .mujoco.warp_stepper import engine_label

    return f"{mujoco.__version__} + {engine_label()}"


def build_model(params: BipedParams, settings: MujocoSettings) -> mujoco.MjModel:
    """The biped's compiled MuJoCo model (``mjcf.build_model``).

    Args:
      params: the biped (masses [kg], lengths [m], gravity [m/s^2]).
      settings: contact and integration settings (timestep [s], solref, solimp, friction, foot
        radius [m], ...).
    Returns:
      The MjModel, its keyframe "post_impact" at qpos = qvel = 0.
    """
    return _build(params, settings)


def copy_model(model: mujoco.MjModel) -> mujoco.MjModel:
    """An independent copy of a compiled model (each simulation edits its own contacts).

    Args:
      model: a model from ``build_model``.
    Returns:
      A copy sharing nothing with ``model``.
    """
    return copy.copy(model)


def walk_fleet(models: list[mujoco.MjModel], settings: list[MujocoSettings], starts: list[Start], gait: BezierGait,
               gains: ControllerParams, params: BipedParams, period_s: float, executor: str = "batch", nthread: int = 2, *,
               progress: Callable[[int, int, int], None] | None = None,
               engines: list[EngineSettings | None] | None = None) -> list[WalkResult]:
    """Walk every simulation of a fleet to its end under the control law (``walker.run_fleet``).

    Args:
      models: simulation i's compiled model (``build_model(params, settings[i])``), edited
        during the walk (contact switches) and restored after it.
      settings: simulation i's settings.
      starts: simulation i's ``Start``: seed state (q, dq) (3,) [rad, rad/s], footstrikes to
        walk, optional push (t_start [s], duration [s], force_x [N]).
      gait, gains, params: the gait, PD gains and biped every simulation walks.
      period_s: the analytic period [s] (a step longer than ``walker.STEP_TIME_FACTOR`` of it is a fall).
      executor: "batch" (mujoco.batch), "serial" (one MjData each, the reference) or "warp".
      nthread: the batch's threads.
      progress: ``progress(i, done, steps)`` whenever simulation i completes a footstrike.
      engines: simulation i's engine (``DrakeSettings``, ``DartSettings``; its model and
        settings are then the walk's bookkeeping, ``settings.walk_settings``) or None (MuJoCo);
        None: all MuJoCo. The MuJoCo simulations walk as one fleet, each other one on its own.
    Returns:
      One ``WalkResult`` per simulation, in order.
    """
    if engines is None or all(e is None for e in engines):
        return run_fleet(models, settings, starts, gait, gains, params, period_s, executor, nthread, progress=progress)
    out: dict[int, WalkResult] = {}
    native = [i for i, e in enumerate(engines) if e is None]
    if native:
        sub = None if progress is None else (lambda j, done, n: progress(native[j], done, n))
        for i, r in zip(native, run_fleet([models[i] for i in native], [settings[i] for i in native], [starts[i] for i in native],
                                          gait, gains, params, period_s, executor, nthread, progress=sub)):
            out[i] = r
    for i, e in enumerate(engines):
        if e is not None:
            one = None if progress is None else (lambda _j, done, n, i=i: progress(i, done, n))
            (out[i],) = run_fleet([models[i]], [settings[i]], [starts[i]], gait, gains, params, period_s, "serial", 1, progress=one,
                                  engines=[contact_sim(params, e)])
    return [out[i] for i in range(len(models))]


def contact_engine_version(settings: EngineSettings) -> str:
    """The name and version of the engine ``settings`` are for ("drake 1.51.1", "dartpy 6.20.0"),
    from the registry (``registry.Engine.engine_version``)."""
    return registry.engine_of(settings).engine_version()


ABLATIONS = ablation.ABLATIONS
ABLATION_FOOTSTRIKES = ablation.DEFAULT_FOOTSTRIKES
ABLATION_COST_PER_PHYSICS_STEP_S = ablation.COST_PER_PHYSICS_STEP_S
ABLATION_COST_PER_TICK_S = ablation.COST_PER_TICK_S


def ablation_ladder(zd: ZeroDynamics, gains: ControllerParams, params: BipedParams, settings: MujocoSettings, *,
                    footstrikes: int = ablation.DEFAULT_FOOTSTRIKES, subsets: str = "singles", executor: str = "batch",
                    nthread: int = 2, progress: Callable[[int, int], None] | None = None) -> dict:
    """The ablation ladder of one setting (``ablation.run_ablation``): the walks without each
    ingredient, one fleet, and each ingredient's effect on the converged period gap.

    Args:
      zd: the gait's zero dynamics (with a fixed point: every walk starts from its post-impact state).
      gains, params, settings: the PD gains, the biped and the base walk's MuJoCo settings.
      footstrikes: footstrikes per walk.
      subsets: "singles" (each ablation alone and all together) or "all" (every subset: Shapley shares).
      executor, nthread: as ``walk_fleet``'s.
      progress: ``progress(done, total)``, footstrikes walked over the whole fleet.
    Returns:
      A dict (metrics.json's ``mujoco.ablation``): ``base``, each of ``ABLATIONS`` and ``ideal``
      with gap and effect (fractions of the analytic period) and their uncertainties, the
      ``rigid_limit``, ``interaction``, ``shapley`` (None for "singles"), ``walks`` and ``cost``.
      Raises ``SpecError`` when the settings cannot have the ladder (``ablation_problem``).
    """
    return ablation.run_ablation(zd, gains, params, settings, footstrikes=footstrikes, subsets=subsets, executor=executor,
                                 nthread=nthread, progress=progress)


def ablation_cost(settings: MujocoSettings, period_s: float, footstrikes: int = ablation.DEFAULT_FOOTSTRIKES,
                  subsets: str = "singles") -> dict:
    """What an ablation ladder will cost before it starts (``ablation.estimate_cost``).

    Args:
      settings: the base walk's settings; period_s: the analytic period [s].
      footstrikes: footstrikes per walk; subsets: "singles" or "all".
    Returns:
      ``{"walks", "footstrikes", "physics_steps", "control_updates", "estimated_wall_s"}``
      (the last in [s], from ``ABLATION_COST_PER_*``).
    """
    return ablation.estimate_cost(settings, period_s, footstrikes, subsets)


def ablation_ties(ladder: Mapping[str, Any], gait_budget: Mapping[str, Any] | None) -> list[dict]:
    """Each named share of the gait budget beside the effect of the ablation that tests it
    (``ablation.tie_to_budget``).

    Args:
      ladder: an ``ablation_ladder`` result.
      gait_budget: the walk's gait budget as metrics.json holds it (``GaitBudget.as_dict()``,
        or a ``BudgetUnavailable``'s, or None).
    Returns:
      One row per share that has both numbers: share, share_value and effect (fractions of the
      analytic period), effect_uncertainty, tolerance, agrees and its status; empty without a budget.
    """
    return ablation.tie_to_budget(ladder, gait_budget)


def ablation_walks(subsets: str = "singles") -> list[ablation.Walk]:
    """The walks an ablation ladder needs, the base first (``ablation.ablation_walks``).

    Args:
      subsets: "singles" or "all".
    Returns:
      One ``ablation.Walk`` each (its ablations and its time-constant scale, and a ``label``).
    """
    return ablation.ablation_walks(subsets)


def ablation_variant_settings(settings: MujocoSettings, walk: ablation.Walk) -> MujocoSettings:
    """The base settings with ``walk``'s ablations on (``ablation.variant_settings``).

    Args:
      settings: the base walk's settings; walk: one of ``ablation_walks()``.
    Returns:
      The variant's settings (timestep [s], solref, control_dt [s], foot radius [m] changed as
      its ablations say), validated again.
    """
    return ablation.variant_settings(settings, walk)


def ablation_problem(settings: MujocoSettings) -> str | None:
    """Why ``settings`` cannot have the ablation ladder, or None.

    Args:
      settings: the base walk's settings.
    Returns:
      One line naming the field (the direct form of solref, multi-rate stepping, or an
      ablation already on), or None.
    """
    return ablation.problem(settings)


def compare_walk(result: WalkResult, zd: ZeroDynamics, gains: ControllerParams, settings: MujocoSettings,
                 model: mujoco.MjModel) -> WalkComparison:
    """Every footstrike and every stance of a walk against the HZD ideal (``comparison.compare``).

    Args:
      result: the walk (``walk`` or ``walk_fleet``) on ``model``.
      zd: its gait's zero dynamics; gains: its PD gains; settings: its MuJoCo settings.
      model: the model it walked on (its indices and physics timestep).
    Returns:
      A ``WalkComparison``: per footstrike a ``StrikeComparison`` (with its ``terms`` in
      zero-dynamics coordinates when the gait has an orbit), per stance its penetrations [m],
      force errors (fractions of m g) and slip [m], a ``WalkSummary``, and from four
      footstrikes on a gait with an orbit the gait budget (``GaitBudget`` or
      ``BudgetUnavailable``). ``as_dict()`` is the form metrics.json stores.
    """
    return comparison.compare(result, zd, gains, settings, Indices.of(model), settings.timestep)


def compare_footstrike(strike: FootStrike, gait: BezierGait, gains: ControllerParams, params: BipedParams,
                       settings: MujocoSettings, model: mujoco.MjModel) -> StrikeComparison:
    """One footstrike against the rigid impact map of its pre-contact state (``comparison.compare_strike``).

    Args:
      strike: a done footstrike of a walk on ``model``.
      gait, gains, params, settings: the walk's gait, PD gains, biped and MuJoCo settings.
      model: the model it walked on.
    Returns:
      A ``StrikeComparison`` (velocity errors, energies [J], impulses (2,) [N s], durations [s],
      penetrations [m]; no ``terms``). Raises ``ValueError`` if its transient has not ended.
    """
    return comparison.compare_strike(strike, gait, gains, params, settings, Indices.of(model), settings.timestep)


def guard_state(model: mujoco.MjModel, strike: FootStrike) -> tuple[np.ndarray, np.ndarray]:
    """The state at the instant the strike's foot reached the ground (the pre-impact section).

    Args:
      model: the model the strike's walk ran on.
      strike: a footstrike.
    Returns:
      Seed (q, dq), each (3,) [rad, rad/s], in the old stance leg's coordinates. Raises
      ``ValueError`` for a footstrike without its section (never, for one from a walk).
    """
    if strike.qpos_guard is None or strike.qvel_guard is None:
        raise ValueError(f"guard_state: footstrike {strike.index} has no section state")
    return seed_state(strike.qpos_guard, strike.qvel_guard, Indices.of(model), 1 - strike.new_leg)


def ladder_rungs(zd: ZeroDynamics, gains: ControllerParams, settings: MujocoSettings, model: mujoco.MjModel) -> dict[str, dict]:
    """The ladder's first three rungs for one setting (the walk is the fourth: its budget).

    Args:
      zd: the gait's zero dynamics; gains: the PD gains; settings: the MuJoCo settings.
      model: the walking model of those settings.
    Returns:
      ``{"pinned", "contact_stance", "footstrike"}`` (``ladder``): each rung's step time [s],
      its gap to the analytic period (fraction) and its gain in E [kg^2 m^4/s^2], or why not.
    """
    return {"pinned": pinned_stance(zd, gains, settings), "contact_stance": contact_stance(zd, gains, settings, model),
            "footstrike": isolated_footstrike(zd, gains, settings, model)}


def guard_foot(model: mujoco.MjModel, strike: FootStrike, params: BipedParams) -> tuple[tuple[float, float], tuple[float, float]]:
    """The old stance leg's end at the strike's section: its penetration and creep, for
    ``Start(foot=..., foot_velocity=...)``.

    Args:
      model: the model the strike's walk ran on; strike: a footstrike; params: the biped.
    Returns:
      ((x, z) [m], (vx, vz) [m/s]) of the leg end (distance r from the hip). Raises
      ``ValueError`` for a footstrike without its section.
    """
    if strike.qpos_guard is None or strike.qvel_guard is None:
        raise ValueError(f"guard_foot: footstrike {strike.index} has no section state")
    return tip_state(strike.qpos_guard, strike.qvel_guard, Indices.of(model), params, 1 - strike.new_leg)


@dataclass
class TwinRun:
    """The MuJoCo side of one run (``walk_twin``)."""

    model: mujoco.MjModel  # the compiled run model, its start keyframe "post_impact" set
    xml: str  # that model's MJCF (the run folder's biped3_run.xml)
    indices: Indices  # its joint, geom, site and actuator indices
    consistency: dict  # largest relative differences of its mass matrix, bias forces and foot Jacobian from the analytic model's
    effective_contact: dict  # solref, solimp, friction and condim read back from a contact
    walk: WalkResult  # the walk: footstrike records, tick log, how it ended
    q_seed: np.ndarray  # (ticks, 3) [rad] the tick log's states in seed coordinates
    dq_seed: np.ndarray  # (ticks, 3) [rad/s]
    comparison: WalkComparison  # every footstrike and stance against the rigid impact map, and the gait budget
    settings: MujocoSettings  # the walk's settings (``walk_settings`` of the run's and the engine's, with another engine)
    engine: str = "mujoco"  # the engine whose physics walked: "mujoco", "drake" or "dart"
    engine_version: str = ""  # its name and version ("mujoco 4.2.0", "drake 1.51.1", "dartpy 6.20.0")


def walk_twin(params: BipedParams, settings: MujocoSettings, gait: BezierGait, gains: ControllerParams, zd: ZeroDynamics,
              q_plus: np.ndarray, dq_plus: np.ndarray, steps: int, *,
              on_model: Callable[[dict, dict], None] | None = None,
              on_walk: Callable[[mujoco.MjModel, WalkResult], None] | None = None,
              on_compare: Callable[[], None] | None = None,
              progress: Callable[[int, int], None] | None = None,
              engine: EngineSettings | None = None) -> TwinRun:
    """Build the run's MuJoCo model at the post-impact state of the orbit, check it against the
    analytic model, walk ``steps`` footstrikes under the control law, and compare every
    footstrike with the rigid impact map.

    With ``engine`` the walk's physics is that engine's (Drake, DART: ``engine_stepper``): the
    MuJoCo model is then built at the engine's timestep, friction and foot radius
    (``settings.walk_settings``) and serves as the walk's bookkeeping and the video's scene,
    the consistency check is the engine's own mass matrix and bias forces against the analytic
    model, and ``effective_contact`` holds the engine's settings. Every footstrike and stance
    is compared by the same code as MuJoCo's.

    Args:
      params, settings: the biped and the MuJoCo settings.
      gait, gains, zd: the gait, the PD gains and the gait's zero dynamics (its period [s]).
      q_plus, dq_plus: (3,) the orbit's post-impact seed state [rad, rad/s], leg a in stance.
      steps: footstrikes to walk.
      on_model: ``on_model(consistency, effective_contact)`` once the model is checked, before the walk.
      on_walk: ``on_walk(model, walk)`` as soon as the walk is over (the product's video).
      on_compare: ``on_compare()`` before the comparison.
      progress: ``progress(done, steps)`` after each footstrike (``walker.walk``).
      engine: ``DrakeSettings`` or ``DartSettings`` (the walk on that engine), or None (MuJoCo).
    Returns:
      The ``TwinRun`` (``settings`` its walk's: ``walk_settings`` with an engine).
    Raises:
      ``UnsupportedEngineError`` when the engine is not installed; ``SpecError`` when the
      control period is not a whole number of its timesteps.
    """
    from .mujoco import mjcf
    from .walk import walker

    sim = None
    if engine is not None:
        settings = walk_settings(settings, engine, registry.engine_of(engine).name)
        sim = contact_sim(params, engine)
    spec_model = mjcf.build_spec(params, settings)
    model = spec_model.compile()
    idx = Indices.of(model)
    qpos0, qvel0 = mujoco_state(q_plus, dq_plus, 0, np.zeros(2), idx, params)
    spec_model.key("post_impact").qpos = list(map(float, qpos0))
    spec_model.key("post_impact").qvel = list(map(float, qvel0))
    model = spec_model.compile()
    xml = spec_model.to_xml()
    if sim is None:
        consistency = model_check.model_consistency(model, params)
        effective = mjcf.effective_contact(model)
    else:
        assert engine is not None  # sim is built from it
        consistency = engine_consistency(sim, params)
        effective = {"engine": registry.engine_of(engine).name, "version": sim.version, **dataclasses.asdict(engine)}
    if on_model is not None:
        on_model(consistency, effective)
    result = walker.walk(model, gait, gains, params, settings, q_plus, dq_plus, steps, zd.period_s, progress=progress, engine=sim)
    log = result.log
    q_seed, dq_seed = seed_state(log["qpos"], log["qvel"], idx, log["stance"])
    if on_walk is not None:
        on_walk(model, result)
    if on_compare is not None:
        on_compare()
    cmp = comparison.compare(result, zd, gains, settings, idx, settings.timestep)
    return TwinRun(model=model, xml=xml, indices=idx, consistency=consistency, effective_contact=effective, walk=result,
                   q_seed=q_seed, dq_seed=dq_seed, comparison=cmp, settings=settings,
                   engine=registry.engine_of(engine).name, engine_version=f"mujoco {mujoco.__version__}" if sim is None else sim.version)


def twin_ladder(zd: ZeroDynamics, gains: ControllerParams, settings: MujocoSettings, model: mujoco.MjModel,
                gait_budget: Mapping[str, Any] | None, engine: EngineSettings | None = None) -> dict[str, dict]:
    """The ladder of control experiments on the run's model (``ladder.ladder``).

    Args:
      zd, gains, settings: the gait's zero dynamics, the PD gains and the MuJoCo settings (the
        walk's: ``TwinRun.settings``).
      model: the run's walking model.
      gait_budget: the walk's budget as metrics.json holds it (``as_dict()``), or None.
      engine: the engine the contact rungs walk on (``walk_twin``'s), or None (MuJoCo). The
        pinned rung has no contact and is MuJoCo's pinned chain either way.
    Returns:
      ``ladder_rungs``'s three rungs and ``walk``: the budget's measured and predicted period
      gaps and its summed per-step E gain [kg^2 m^4/s^2] (or why it has none).
    """
    make = None if engine is None else (lambda: contact_sim(zd.params, engine))
    return _ladder(zd, gains, settings, model, gait_budget, engine=make)


def warp_unavailable() -> str | None:
    """Why the MuJoCo Warp executor cannot run in this process (one line), or None."""
    from .mujoco import warp_stepper

    return warp_stepper.available()


def warp_device() -> str:
    """The device the MuJoCo Warp executor steps on here ("cuda:0", or "cpu" without a GPU)."""
    from .mujoco import warp_stepper

    return warp_stepper.default_device()


# ---------------------------------------------------------------------------------------------
# The three contact families: the biped in MuJoCo, Drake and DART, one step at a time


def engine_problem(name: str) -> str | None:
    """Why engine ``name`` cannot run in this process (one line with its install command), or
    None (``registry.Engine.problem``).

    Args:
      name: a registered engine's name (``registry.names()``: "mujoco", "drake", "dart", ...).
    Returns:
      One line, or None.
    """
    return registry.get(name).problem()


def contact_sim(params: BipedParams, settings: MujocoSettings | EngineSettings) -> ContactSim:
    """The biped in the engine its settings are for, stepped by the caller (the registry's
    ``Engine.build``).

    Args:
      params: the biped.
      settings: ``MujocoSettings`` (the run's MuJoCo model), or a registered engine's settings
        record (``DrakeSettings``, ``DartSettings``, ...).
    Returns:
      A ``ContactSim``: state in MuJoCo's coordinates (root_x, root_z, root_pitch, hip_a, hip_b).
    Raises:
      ``UnsupportedEngineError`` when the engine is not installed (the line says how to install it).
    """
    return registry.engine_of(settings).build(params, settings)


def engine_consistency(sim: ContactSim, params: BipedParams) -> dict:
    """The engine's mass matrix and bias forces against the analytic model (``model_check``).

    Args:
      sim: the biped in one engine; params: the biped's parameters.
    Returns:
      ``{"mass_matrix", "bias"}`` max relative errors over 20 random states, and ``samples``.
    """
    return model_check.dynamics_consistency(sim.dynamics, params)


def drop_test(sim: ContactSim, case: DropCase, params: BipedParams) -> DropResult:
    """One footstrike in ``sim`` from a ``drop_case`` against its rigid reference (``drop``).

    Args:
      sim: the biped in one engine; case: ``drop_case(...)`` for its foot radius; params: the biped.
    Returns:
      ``DropResult``: post-impact velocity error, impulse, duration, penetration, cost per step.
    """
    return _drop(sim, case, params)


def drop_case(kind: str, params: BipedParams, foot_radius: float, zd: ZeroDynamics | None = None, mu: float = 1.0) -> DropCase:
    """A drop test's start and its rigid reference.

    Args:
      kind: "single" (one foot falls 1 cm at 0.3 m/s, the other in the air) or "two_contact"
        (the gait's footstrike at its fixed point: needs ``zd``).
      params: the biped; foot_radius: the feet's spheres [m]; mu: the friction coefficient.
    Returns:
      ``DropCase``.
    """
    if kind == "single":
        return single_contact_case(params, foot_radius)
    if kind == "two_contact":
        if zd is None or not zd.fixed_point_exists:
            raise ValueError("drop_case('two_contact') needs zero dynamics with a fixed point")
        from ..hzd import zero_dynamics

        orb = zero_dynamics.orbit_at(zd, np.array([1.0]))
        return two_contact_case(params, foot_radius, orb.q[-1], orb.dq[-1], mu)
    raise ValueError(f"unknown drop case {kind!r}; one of {', '.join(CASES)}")


# ---------------------------------------------------------------------------------------------
# A described robot (model.robot): its MJCF, its model check and its walk on MuJoCo


def robot_mjcf(robot, settings: MujocoSettings) -> str:
    """The MJCF text of a described robot under a gait file's ``mujoco`` settings
    (``robot_mjcf.robot_xml``).

    Args:
      robot: the description (``model.robot.Robot``).
      settings: the contact, timestep, integrator and the feet's radius and friction.
    """
    from .mujoco.robot_mjcf import robot_xml

    return robot_xml(robot, settings=settings)


def robot_model_check(model, settings: MujocoSettings, engine: EngineSettings | None = None) -> dict[str, float]:
    """The walking engine's mass matrix and bias forces of the robot (MuJoCo's MJCF with feet of
    ``settings.foot_radius``, or ``engine``'s build: Drake's, DART's) against the analytic model on
    random states: ``{"mass_matrix", "bias", "samples"}``, max relative errors
    (``robot_builds.consistency``).

    Args:
      model: the analytic model (``model.planar.PlanarModel``).
      settings: the run's MuJoCo settings.
      engine: ``DrakeSettings`` or ``DartSettings`` for a walk on that engine, or None (MuJoCo).
    """
    from .contact import robot_builds
    from .mujoco.robot_mjcf import with_foot_radius

    name = "mujoco" if engine is None else registry.engine_of(engine).name
    robot = with_foot_radius(model.robot, settings.foot_radius if engine is None else engine.foot_radius)
    dynamics = {"mujoco": robot_builds.mujoco_dynamics, "drake": robot_builds.drake_dynamics, "dart": robot_builds.dart_dynamics}[name]
    return robot_builds.consistency(model, dynamics(robot))


def walk_robot(model, zd, gains, steps: int, settings: MujocoSettings, *, max_step_time: float = 3.0,
               frame_dt: float | None = None, progress: Callable[[int, int], None] | None = None,
               engine: EngineSettings | None = None, fine_strike: int | None = None) -> RobotMujocoWalk:
    """A described robot's walk under the HZD law, every footstrike against the rigid impact map
    (``robot_walker.walk_robot``): on MuJoCo (``settings``), or on ``engine`` (Drake, DART) at the
    run's control period (``walk_settings``), a footstrike's transient capped as the three-link
    walk caps it (``walker.transient_cap``).

    Args:
      model: the analytic model (``model.planar.PlanarModel``).
      zd: the gait's zero dynamics (``hzd.robot_zero_dynamics.RobotZeroDynamics``), with an orbit.
      gains: the law's gains (``hzd.robot_walk.Gains``).
      steps: footstrikes to walk.
      settings: the gait file's ``mujoco`` section.
      max_step_time: a step longer than this [s] is a fall.
      frame_dt: MuJoCo's qpos every this long [s] too (for the video), or None.
      progress: called ``(k, steps)`` after each footstrike.
      engine: ``DrakeSettings`` or ``DartSettings``, or None (MuJoCo).
      fine_strike: keep this footstrike's physics steps (``RobotMujocoWalk.fine``: the slow-motion
        video's), or None.
    """
    from .contact.robot_sims import robot_sim
    from .walk.robot_walker import walk_on_mujoco, walk_robot as _walk
    from .walk.walker import transient_cap

    if engine is None:
        return walk_on_mujoco(model, zd, gains, steps, max_step_time=max_step_time, settings=settings, frame_dt=frame_dt,
                              progress=progress, fine_strike=fine_strike)
    run = walk_settings(settings, engine, registry.engine_of(engine).name)
    return _walk(model, zd, gains, steps, robot_sim(model, run, engine), run.control_dt, transient_cap(run, engine.timestep),
                 max_step_time, frame_dt=frame_dt, progress=progress, fine_strike=fine_strike)


def robot_side_feet(robot) -> list[str]:
    """A described robot's feet by side: the description's stance foot first (``robot_sims.side_feet``)."""
    from .contact.robot_sims import side_feet

    return side_feet(robot)


def robot_converged_gap(periods, zd) -> dict:
    """A described robot's walk's converged period and its gap to the orbit, with the fit's
    uncertainty (``robot_ablation.converged_gap``)."""
    return robot_ablation_module.converged_gap(periods, zd)


def robot_ablation(model, zd, gains, settings: MujocoSettings, footstrikes: int, subsets: str = "singles",
                   progress: Callable[[str], None] | None = None, max_step_time: float = 3.0, base_walk: dict | None = None) -> dict:
    """A described robot's ablation ladder on MuJoCo (``experiments.robot_ablation``: the
    three-link biped's ladder walked by the described-robot walker; its docstring says what each
    walk changes), as ``records.metrics.Ablation``'s keys.

    Args:
      model, zd, gains: the analytic model, the gait's zero dynamics and the law's gains.
      settings: the run's MuJoCo settings (solref as a time constant and a damping ratio).
      footstrikes: each walk's length.
      subsets: ``"singles"`` or ``"all"`` (every subset, for the Shapley shares).
      progress: called with a line as each walk ends.
      max_step_time: a step longer than this [s] is a fall.
      base_walk: the run's own walk (``robot_walk_record``), not walked again; None walks it.
    """
    return robot_ablation_module.robot_ablation(model, zd, gains, settings, footstrikes, subsets, progress, max_step_time,
                                                base_walk)


def roundoff_ensemble(zd: ZeroDynamics, gains: ControllerParams, params: BipedParams, settings: MujocoSettings, walks: int,
                      footstrikes: int, progress: Callable[[int, int], None] | None = None) -> dict:
    """The round-off ensemble (``experiments.roundoff``): ``walks`` MuJoCo walks of the gait from
    the orbit, their starting velocities perturbed at 1e-12, as one fleet; each walk's converged
    gap and their spread."""
    from .experiments.roundoff import roundoff_ensemble as _ensemble

    return _ensemble(zd, gains, params, settings, walks, footstrikes, progress=progress)


def robot_roundoff(model, zd, gains, settings: MujocoSettings, walks: int, footstrikes: int, *, max_step_time: float = 3.0,
                   base_walk: dict | None = None, progress: Callable[[str], None] | None = None) -> dict:
    """A described robot's round-off ensemble (``experiments.roundoff.robot_roundoff_ensemble``):
    ``walks`` MuJoCo walks from starts perturbed at 1e-12 (the first the run's own, ``base_walk``),
    one a process; each walk's converged gap and their spread."""
    from .experiments.roundoff import robot_roundoff_ensemble

    return robot_roundoff_ensemble(model, zd, gains, settings, walks, footstrikes, max_step_time=max_step_time, base_walk=base_walk,
                                   progress=progress)


def combined_uncertainty(fit: float | None, spread: float | None) -> tuple[float | None, str]:
    """The larger of a fit's uncertainty and a round-off ensemble's spread, and which it is
    (``experiments.roundoff.combined_uncertainty``)."""
    from .experiments.roundoff import combined_uncertainty as _combined

    return _combined(fit, spread)


def robot_budget(zd, walk) -> dict:
    """A described robot's gait budget: the walk's zero-dynamics energy footstrike by footstrike,
    the per-step gains, and the converged period gap they predict against the measured one
    (``experiments.robot_budget``; ``walk`` a ``RobotMujocoWalk`` on any engine)."""
    from .experiments.robot_budget import robot_gait_budget

    return robot_gait_budget(zd, walk.footstrikes, walk.periods_s)


def robot_stances(model, zd, walk, foot_radius: float) -> list[dict]:
    """A described robot's walk stance by stance against the HZD orbit: penetration, force
    errors, slip and contact drops (``experiments.robot_stances``; ``walk`` a ``RobotMujocoWalk``
    with its log, on any engine)."""
    from .experiments.robot_stances import stances

    return stances(model, zd, walk.log or {}, walk.footstrikes, foot_radius)


def robot_ablation_estimate(settings: MujocoSettings, zd, footstrikes: int, subsets: str = "singles") -> dict:
    """What a described robot's ladder will cost, before it starts (``robot_ablation.estimate``)."""
    return robot_ablation_module.estimate(settings, zd, footstrikes, subsets)


def robot_walk_record(walk, timestep: float, wall_s: float) -> dict:
    """What a described robot's ladder keeps of the run's own walk (``robot_ablation.walk_record``)."""
    return robot_ablation_module.walk_record(walk, timestep, wall_s)


class RobotGhost:
    """The HZD orbit of a described robot's gait as a ghost for its walk's video: at a walk's time
    ``t``, the orbit at the same time into the current step (the time since that step's first
    contact, held at the orbit's end when the walk's step is longer), its stance foot where the
    walk's stance foot is, in MuJoCo's full qpos of the robot's MJCF.

    Args:
      model: the analytic model; zd: the gait's zero dynamics (with an orbit).
      walk: the walk (``RobotMujocoWalk``: its footstrikes and its log's stance sides).
      mjmodel: the compiled MJCF the video renders.
    """

    def __init__(self, model, zd, walk: RobotMujocoWalk, mjmodel: mujoco.MjModel) -> None:
        from .mujoco import robot_mjcf as rm

        from .contact.robot_sims import side_feet

        self._rm, self.model, self.zd = rm, model, zd
        self.index = rm.RobotIndex.of(model.robot)
        self.foot_sites = [f"{name}_tip" for name in side_feet(model.robot)]
        """The MJCF's foot sites by side (0: the description's stance foot)."""
        self.addr = self.index.addresses(mjmodel)
        self.nq = mjmodel.nq
        s = np.linspace(0.0, 1.0, 401)
        self._s, self._t = s, np.asarray(zd.time_series(s), dtype=float)  # t(s) on the orbit, increasing
        self._contacts = np.array([f.t_pre for f in walk.footstrikes])
        log = walk.log or {}
        self._tick_t, self._tick_side = np.asarray(log.get("t", [0.0])), np.asarray(log.get("stance", [0.0]))

    def side_at(self, t: float) -> int:
        """The walk's stance side (0: the description's stance foot, 1: the other) at time ``t``."""
        i = max(0, int(np.searchsorted(self._tick_t, t, side="right")) - 1)
        return int(self._tick_side[i])

    def qpos(self, t: float, stance_foot_x: float) -> np.ndarray:
        """The ghost's full qpos at walk time ``t``, standing on the walk's stance side with its
        stance foot at world x ``stance_foot_x`` on the floor."""
        k = int(np.searchsorted(self._contacts, t, side="right"))
        start = float(self._contacts[k - 1]) if k else 0.0
        side = self.side_at(t)
        s = float(np.interp(t - start, self._t, self._s))
        gait = self.zd.gait
        q = gait.configuration(np.asarray(gait.theta(s)))
        qpos, _, _ = self._rm.mujoco_state(self.model, self.index, q, np.zeros(self.model.n), side, foot=(stance_foot_x, 0.0))
        out = np.zeros(self.nq)
        out[self.addr] = qpos
        return out
