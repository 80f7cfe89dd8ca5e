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
"""

from __future__ import annotations

import copy

import mujoco

from ..model.params import BipedParams
from . import ablation, comparison
from .analysis import contact_work, forget_costs, stance_contact_terms, step_cost
from .contact_theory import recovery_time, steady_penetration
from .coordinates import seed_state, tip_state
from .footstrike import FootStrike
from .ladder import contact_stance, isolated_footstrike, pinned_stance
from .mjcf import Indices, build_model as _build
from .settings import MujocoSettings
from .walker import Start, WalkResult, run_fleet

__all__ = [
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
