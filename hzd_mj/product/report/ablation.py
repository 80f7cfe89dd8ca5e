"""The report's section on the ablation ladder: what each ingredient of MuJoCo's walk does to its
limit cycle, by experiment (``python -m hzd_mj.run GAIT --ablation``), and which shares of the
budget those experiments confirm."""

from __future__ import annotations

import math
from pathlib import Path

from ...records.base import ABSENT
from ...records.metrics import Ablation, AblationWalk, WalkSection
from ..figures.ablation import ABLATION_LABELS
from .document import Doc, num
from .reader import RunFolder

__all__ = ["ABLATION_FIGURE", "section_ablation", "write_ablation"]

ABLATION_FIGURE = "ablation.png"

WHAT = {
    "control_every_step": "the control law at every physics step of the base walk instead of every control_dt (sampling)",
    "small_foot": "foot radius 0.1 mm instead of the preset's (the rolling foot)",
    "rigid_impact": "solref's time constant and the timestep both x 1, 0.5, 0.25, extrapolated linearly to 0 (the soft footstrike's duration)",
    "fine_timestep": "the timestep / 4 at the same time constant (integration)",
    "law_through_footstrike": "the motors' torques held at their pre-contact values until the footstrike's transient ends (the law's reaction to the soft impact)",
    "ideal": "all five together: the rigid limit",
}


def _pp(value, sigma=None) -> str:
    """A gap or effect in % (fractions in), '+v ± s %'."""
    if value is None or not isinstance(value, (int, float)) or not math.isfinite(value):
        return "n/a"
    d = 3 if sigma is not None and isinstance(sigma, (int, float)) and math.isfinite(sigma) and 100 * sigma < 0.005 else 2
    text = f"{100 * value:+.{d}f}"
    if sigma is not None and isinstance(sigma, (int, float)) and math.isfinite(sigma):
        text += f" ± {100 * sigma:.{d}f}"
    return text + " %"


def section_ablation(doc: Doc, run: RunFolder) -> None:
    """The measured effects first, then each share of the budget beside the effect that tests it
    (read from the run's record, ``RunFolder.record``).

    Args:
      doc: the report, appended to.
      run: the run folder (nothing is added without an ``ablation`` in its walk's section).
    """
    walk = run.record.walk
    a = walk.ablation if isinstance(walk, WalkSection) else ABSENT
    if not isinstance(a, Ablation):
        return
    ties = walk.ablation_ties if isinstance(walk, WalkSection) else ABSENT
    write_ablation(doc, a, run.path / ABLATION_FIGURE, ties if ties is not ABSENT else ())


def write_ablation(doc: Doc, a: Ablation, figure: Path, ties: tuple = ()) -> None:
    """The ladder's section (``section_ablation``'s, for any robot's run): the walks, their
    effects, the interaction, the rigid limit, the Shapley shares where every subset was walked,
    ``figure`` (the ladder's PNG), and each budget share in ``ties`` beside its ablation."""
    doc.h(2, "What each ingredient does, by experiment", "ablation")
    cost = a.cost
    doc.p(f"Each row is a MuJoCo walk of the same gait on the same model with one ingredient turned toward the HZD "
          f"ideal, started from the analytic fixed point and walked {num(a.footstrikes_per_walk)} footstrikes; its "
          f"converged period gap is fitted as T_inf + A rate^k with the rate free (engine/experiments/ablation.py). The effect is "
          f"the base walk's gap minus the ablated walk's: what the ingredient contributes, by counterfactual. "
          f"{num(cost.walks)} walks, {num(cost.physics_steps, sig=3)} physics steps, "
          f"{num(cost.wall_s, 's', 3)} of wall time ({cost.executor}, {num(cost.nthread)} {'processes' if cost.executor == 'processes' else 'threads'}).")
    rows = []
    for name in ("base", *ABLATION_LABELS, "ideal"):
        e = getattr(a, name, None)
        if not isinstance(e, AblationWalk):
            continue
        conv = "yes" if e.converged else "NO"
        rows.append([name, WHAT.get(name, "the run's settings"), _pp(e.gap, e.gap_uncertainty),
                     "–" if name == "base" else _pp(_given(e.effect), _given(e.effect_uncertainty)), conv])
    doc.table(["walk", "what it changes", "converged period gap", "effect", "converged"], rows,
              f"Sum of the single effects {_pp(a.sum_of_single_effects)} against the whole (base - ideal) "
              f"{_pp(_given(a.ideal.effect))}: the ingredients interact by {_pp(a.interaction)}. "
              f"The rigid limit (every ablation on, tau -> 0) is {_pp(a.rigid_limit, a.rigid_limit_uncertainty)}"
              + ("." if a.all_converged is not False else "; some walks did not converge (see the walks below)."))
    if isinstance(a.shapley, dict):
        doc.table(["ablation", "Shapley share of (base - ideal)"],
                  [[n, _pp(v)] for n, v in a.shapley.items()],
                  "Each ablation's change of the gap averaged over every order of ablating (all 2^5 subsets walked); "
                  "the shares add up to the whole.")
    doc.figure(figure, figure.name,
               "Left: each ablation's measured effect with its 1 sigma uncertainty, the sum of the single effects and the "
               "whole" + ("; the budget's share beside the effect that tests it (open diamond: within max(0.05 points, 2 sigma); "
                          "cross: the share is the model's definition, not what that walk shows)" if ties else "") + ". Right: the converged gap against "
               "solref's time constant at a fixed timestep/time constant, extrapolated to a rigid contact.",
               "What each ingredient does, by experiment")
    if ties:
        doc.h(3, "The budget's shares against the experiments", "ablation-ties")
        doc.p("The gait-level budget below splits the gap by a model (per-step gains in the zero dynamics' energy carried "
              "through its fixed point). A share that its ablation reproduces is an effect; one that it does not is the "
              "model's bookkeeping, shown here as 'by definition' beside what the walk without that ingredient gives.")
        doc.table(["budget share", "share", "tested by", "measured effect", "verdict"],
                  [[t.what, _pp(t.share_value), t.ablation, _pp(t.effect, t.effect_uncertainty), t.status] for t in ties])
    doc.table(["walk", "converged period gap", "converged", "steps to converge", "rate", "physics steps"],
              [[_given(w.walk), _pp(w.gap, w.gap_uncertainty), "yes" if w.converged else "NO",
                num(_given(w.steps_to_converge)), num(_given(w.convergence_rate), sig=3), num(_given(w.physics_steps), sig=3)]
               for w in a.walks], "Every walk of the ladder.")


def _given(value):
    """A record's value, or None where the folder does not have the key (``ABSENT``)."""
    return None if value is ABSENT else value
