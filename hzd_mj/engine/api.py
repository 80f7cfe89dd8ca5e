"""The engine's interface to the studies: everything a study of the twin needs from a physics
engine, and nothing else. A study (``hzd_mj.study``) imports the engine through this module
only (tests/test_layers.py holds it to that), so a second engine (MuJoCo Warp, MJX, another
simulator) can be put behind the same functions:

* ``engine_version(executor)``: the name and version that computed a result row;
* ``build_model(params, settings)`` and ``copy_model(model)``: one compiled model per point;
* ``walk_fleet(models, settings, starts, gait, gains, params, period_s, executor, nthread)``:
  walk N simulations at once from ``Start`` states; a ``WalkResult`` each, with its
  ``FootStrike`` records, tick log and how it ended;
* ``compare_walk`` and ``compare_footstrike``: every footstrike against the rigid impact map,
  and the stances (``comparison``);
* ``guard_state(model, strike)``: the seed state at the instant a footstrike's foot reaches
  the ground (the Poincaré section), and ``guard_foot``: where the stance leg end is then,
  and how it moves (to start strides from the section without dropping the foot's state);
* ``step_cost``, ``contact_work``, ``stance_contact_terms``: what a setting costs to step,
  and the engine-specific measurements of its contact (``analysis``);
* ``steady_penetration`` and ``recovery_time``: the contact model's own formulas
  (``contact_theory``);
* ``warp_problem(models)``: why a fleet cannot run on the MuJoCo Warp executor, if it cannot;
* ``ladder_rungs``: the pinned chain, one contact stance and one isolated footstrike, each
  against the zero dynamics (``ladder``);
* ``ablation_ladder``, ``ablation_cost``, ``ablation_problem`` and ``ablation_ties``: the
  counterfactual walks that measure what each ingredient of the walk does to its limit cycle,
  what they will cost, why a setting cannot have them, and each share of the budget beside the
  effect that tests it (``ablation``).

And to the product (``hzd_mj.product``, held to this module, ``settings`` and ``versions`` by
tests/test_layers.py as the studies are):

* ``walk_twin(...)``: the whole MuJoCo side of a run in one call: the run's model (its MJCF
  with the post-impact keyframe), its consistency with the analytic model, the walk, the walk
  in seed coordinates and every footstrike and stance against the rigid impact map, returned
  as one ``TwinRun``; ``twin_ladder(...)``: the ladder of control experiments on that model;
* ``Indices``, ``mujoco_state`` and ``WalkResult``: what the renderer needs to draw a walk and
  its analytic ghost in MuJoCo's coordinates;
* ``restitution`` and ``solref_stiffness``: the contact model's formulas the sweep figures
  draw, and ``warp_unavailable()``: why the MuJoCo Warp executor cannot run here, if it cannot.

And to the benchmarks (``benchmarks/bench.py``, held to the same door): ``walk`` (one walk),
``ablation_walks``, ``ablation_variant_settings`` and the ablation cost model's constants, and
``warp_device()``.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import mujoco
import numpy as np

from ..model.params import BipedParams
from . import ablation, comparison
from .analysis import contact_work, forget_costs, stance_contact_terms, step_cost
from .contact_theory import recovery_time, restitution, solref_stiffness, steady_penetration
from .coordinates import mujoco_state, seed_state, tip_state
from .footstrike import FootStrike
from .ladder import contact_stance, isolated_footstrike, ladder as _ladder, pinned_stance
from .mjcf import JOINTS, Indices, build_model as _build
from .settings import MujocoSettings
from .walker import Start, WalkResult, run_fleet, walk

__all__ = [
    "ABLATION_COST_PER_PHYSICS_STEP_S", "ABLATION_COST_PER_TICK_S", "ablation_variant_settings", "ablation_walks", "walk",
    "warp_device", "Indices", "JOINTS", "TwinRun", "mujoco_state", "restitution", "solref_stiffness", "twin_ladder", "walk_twin",
    "warp_unavailable",
    "ABLATION_FOOTSTRIKES", "ABLATIONS", "ablation_cost", "ablation_ladder", "ablation_problem", "ablation_ties", "FootStrike", "MujocoSettings", "Start", "WalkResult", "build_model", "compare_footstrike", "compare_walk", "contact_work",
    "copy_model", "engine_version", "forget_costs", "guard_foot", "guard_state", "ladder_rungs", "recovery_time", "stance_contact_terms",
    "steady_penetration", "step_cost", "walk_fleet", "warp_problem",
]


def warp_problem(models) -> str | None:
    """Why these models cannot walk on the MuJoCo Warp executor (one line), or None."""
    from . import warp_stepper

    reason = warp_stepper.available()
    if reason is None and (k := warp_stepper.first_difference(models)) is not None:
        reason = (f"simulation {k} differs from simulation 0 in more than {', '.join(warp_stepper.PER_WORLD)} and the timestep "
                  "(MuJoCo Warp varies only those per world)")
    return reason


def engine_version(executor: str = "batch") -> str:
    """The engine, and its version, that ``walk_fleet(..., executor)`` steps with in this
    process (a result row records it): MuJoCo's version, and for the MuJoCo Warp executor also
    mujoco_warp's and the device ("4.1.0 + mujoco_warp 4.0.0 on cpu")."""
    if executor != "warp":
        return mujoco.__version__
    from .warp_stepper import engine_label

    return f"{mujoco.__version__} + {engine_label()}"


def build_model(params: BipedParams, settings: MujocoSettings):
    return _build(params, settings)


def copy_model(model):
    """An independent copy of a compiled model (each simulation edits its own contacts)."""
    return copy.copy(model)


walk_fleet = run_fleet
ABLATIONS = ablation.ABLATIONS
ABLATION_FOOTSTRIKES = ablation.DEFAULT_FOOTSTRIKES
ablation_ladder = ablation.run_ablation
ablation_cost = ablation.estimate_cost
ablation_ties = ablation.tie_to_budget
ablation_walks = ablation.ablation_walks
ablation_variant_settings = ablation.variant_settings
ABLATION_COST_PER_PHYSICS_STEP_S = ablation.COST_PER_PHYSICS_STEP_S
ABLATION_COST_PER_TICK_S = ablation.COST_PER_TICK_S


def ablation_problem(settings: MujocoSettings) -> str | None:
    """Why ``settings`` cannot have the ablation ladder (one line naming the field), or None."""
    return ablation.problem(settings)


def compare_walk(result: WalkResult, zd, gains, settings: MujocoSettings, model) -> dict:
    """``comparison.compare`` of a walk on ``model``: every footstrike and every stance."""
    return comparison.compare(result, zd, gains, settings, Indices.of(model), model.opt.timestep)


def compare_footstrike(strike: FootStrike, gait, gains, params: BipedParams, settings: MujocoSettings, model) -> dict:
    """``comparison.compare_strike`` of one footstrike on ``model``."""
    return comparison.compare_strike(strike, gait, gains, params, settings, Indices.of(model), model.opt.timestep)


def guard_state(model, strike: FootStrike):
    """Seed (q, dq) of the state at the instant the strike's foot reached the ground, in the
    old stance leg's coordinates (the pre-impact section)."""
    return seed_state(strike.qpos_guard, strike.qvel_guard, Indices.of(model), 1 - strike.new_leg)


def ladder_rungs(zd, gains, settings: MujocoSettings, model) -> dict:
    """The ladder's first three rungs for one setting (the walk is the fourth: its budget)."""
    return {"pinned": pinned_stance(zd, gains, settings), "contact_stance": contact_stance(zd, gains, settings, model),
            "footstrike": isolated_footstrike(zd, gains, settings, model)}


def guard_foot(model, strike: FootStrike, params: BipedParams):
    """((x, z), (vx, vz)) of the old stance leg's end at the strike's section: its penetration
    and creep, for ``Start(foot=..., foot_velocity=...)``."""
    return tip_state(strike.qpos_guard, strike.qvel_guard, Indices.of(model), params, 1 - strike.new_leg)


@dataclass
class TwinRun:
    """The MuJoCo side of one run (``walk_twin``).

    ``model``: the compiled run model (MjModel), its start keyframe "post_impact" set;
    ``xml``: that model's MJCF (the run folder's biped3_run.xml); ``indices``: its joint and
    body indices; ``consistency``: the largest differences of its mass matrix, bias forces and
    foot Jacobian from the analytic model's (``model_check.model_consistency``);
    ``effective_contact``: solref, solimp and friction read back from a contact;
    ``walk``: the walk (footstrike records, tick log, how it ended); ``q_seed``, ``dq_seed``:
    the tick log's states in seed coordinates, arrays (ticks, 5); ``comparison``: every
    footstrike and stance against the rigid impact map, and the gait-level budget
    (``comparison.compare``)."""

    model: mujoco.MjModel
    xml: str
    indices: Indices
    consistency: dict
    effective_contact: dict
    walk: WalkResult
    q_seed: np.ndarray
    dq_seed: np.ndarray
    comparison: dict


def walk_twin(params: BipedParams, settings: MujocoSettings, gait, gains, zd, q_plus, dq_plus, steps: int, *,
              on_model=None, on_walk=None, on_compare=None, progress=None) -> TwinRun:
    """Build the run's MuJoCo model at the post-impact state (q_plus, dq_plus) of the orbit,
    check it against the analytic model, walk ``steps`` footstrikes under the control law with
    ``gains``, and compare every footstrike with the rigid impact map.

    Callbacks, for the product's progress and its video: ``on_model(consistency, effective)``
    once the model is checked, before the walk; ``on_walk(model, walk)`` as soon as the walk
    is over; ``on_compare()`` before the comparison; ``progress``: the walk's per-footstrike
    report (``walker.walk``)."""
    from . import mjcf, model_check, walker

    spec_model = mjcf.build_spec(params, settings)
    model = spec_model.compile()
    idx = Indices.of(model)
    qpos0, qvel0 = mujoco_state(q_plus, dq_plus, 0, np.zeros(2), idx, params)
    spec_model.key("post_impact").qpos = list(map(float, qpos0))
    spec_model.key("post_impact").qvel = list(map(float, qvel0))
    model = spec_model.compile()
    xml = spec_model.to_xml()
    consistency = model_check.model_consistency(model, params)
    effective = mjcf.effective_contact(model)
    if on_model is not None:
        on_model(consistency, effective)
    result = walker.walk(model, gait, gains, params, settings, q_plus, dq_plus, steps, zd.period_s, progress=progress)
    log = result.log
    q_seed, dq_seed = seed_state(log["qpos"], log["qvel"], idx, log["stance"])
    if on_walk is not None:
        on_walk(model, result)
    if on_compare is not None:
        on_compare()
    cmp = comparison.compare(result, zd, gains, settings, idx, model.opt.timestep)
    return TwinRun(model=model, xml=xml, indices=idx, consistency=consistency, effective_contact=effective, walk=result,
                   q_seed=q_seed, dq_seed=dq_seed, comparison=cmp)


def twin_ladder(zd, gains, settings: MujocoSettings, model, gait_budget: dict | None) -> dict:
    """The ladder of control experiments on the run's model (``ladder.ladder``): the pinned
    chain, one contact stance, one isolated footstrike, and the walk's budget as the fourth rung."""
    return _ladder(zd, gains, settings, model, gait_budget)


def warp_unavailable() -> str | None:
    """Why the MuJoCo Warp executor cannot run in this process (one line), or None."""
    from . import warp_stepper

    return warp_stepper.available()


def warp_device() -> str:
    """The device the MuJoCo Warp executor steps on here ("cpu" without a GPU)."""
    from . import warp_stepper

    return warp_stepper.default_device()
