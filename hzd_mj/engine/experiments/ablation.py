"""The ablation ladder: what each ingredient of MuJoCo's walk does to its limit cycle, measured
by walking the same gait on the same model without it.

The gait-level budget (``budget.gait_budget``) splits the converged period gap into shares by
a model (the zero dynamics' fixed point fed with per-step gains). A share is a definition; an
*effect* is what a counterfactual walk shows. This module walks the counterfactuals. Each
ablation turns one ingredient of the base walk toward the ideal of the HZD theory:

* ``control_every_step``: the control law at every physics step of the base walk instead of
  every ``control_dt`` (the zero-order hold of a sampled controller);
* ``small_foot``: foot radius ``SMALL_FOOT_RADIUS`` instead of the preset's (the rolling foot);
* ``rigid_impact``: solref's time constant tau toward 0 at a fixed timestep/tau, walked at the
  base tau times each of ``RIGID_TAU_SCALES`` and extrapolated linearly to tau = 0 (the soft
  footstrike's finite duration), with the fit's residual;
* ``fine_timestep``: the timestep divided by ``FINE_FACTOR`` at the same tau (integration);
* ``law_through_footstrike``: the hip torque held at its last pre-contact value from the swing
  foot's first contact until the footstrike's transient ends
  (``MujocoSettings.hold_torque_through_footstrike``), so the control law's reaction to the
  soft impact is taken out.

``ideal`` is all of them together; its gap is the testbed's rigid limit. Where the timestep is
made smaller as well (``fine_timestep``, ``rigid_impact``), ``control_every_step`` keeps the
control period at the base walk's physics step (a whole number of the smaller steps; the hold
left there is 1/40 of the base's, and the control law's Python at every step of a 1.6 us walk
would cost about 15 minutes a walk).

Every walk starts from the analytic fixed point's post-impact state and walks ``footstrikes``
footstrikes; its converged period gap is ``hzd.convergence.converged`` of its step periods (the rate
fitted freely, the uncertainty from the fit and the spread over fit windows). An ablation's
effect is the base walk's gap minus the ablated walk's, so an effect and a share of the budget
mean the same thing: what the ingredient contributes to the gap. With ``subsets="all"`` every
subset of the five is walked too and the ablations get Shapley shares, which add up to the
base walk's gap minus the ideal's; single effects need not (``interaction``).

All walks of one ablation ladder are one fleet (``walker.run_fleet``): they step together.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ...errors import SpecError
from ...hzd import convergence, zero_dynamics
from ...hzd.controller import ControllerParams
from ...model.params import BipedParams
from ..mujoco.mjcf import build_model
from ..settings import ABLATION_SUBSETS, MujocoSettings
from ..walk.walker import Start, run_fleet, state3

__all__ = [
    "ABLATIONS", "AGREEMENT_PP", "COST_PER_PHYSICS_STEP_S", "COST_PER_TICK_S", "DEFAULT_FOOTSTRIKES", "FINE_FACTOR",
    "RIGID_TAU_SCALES", "SMALL_FOOT_RADIUS", "SUBSETS", "Walk", "ablation_walks", "changed", "estimate_cost", "extrapolate", "problem", "run_ablation",
    "summarize",
    "tie_to_budget", "variant_settings", "walk_gap",
]

ABLATIONS = ("control_every_step", "small_foot", "rigid_impact", "fine_timestep", "law_through_footstrike")
"""The ingredients, each turned toward the ideal by one counterfactual walk (see the module)."""
SUBSETS = ABLATION_SUBSETS
SMALL_FOOT_RADIUS = 1e-4
"""Foot radius of ``small_foot`` [m]: 0.1 mm, a twentieth of the presets' 2 mm."""
RIGID_TAU_SCALES = (1.0, 0.5, 0.25)
"""``rigid_impact``: solref's time constant and the timestep, both times each of these (fixed
timestep / time constant), extrapolated linearly to a time constant of 0."""
FINE_FACTOR = 4
"""``fine_timestep``: the timestep divided by this, at the same time constant."""
DEFAULT_FOOTSTRIKES = 24
"""Footstrikes per walk: the shipped physical gaits converge within 16 (rate about 0.7 a step),
and the rest pins the limit to about 0.01 points."""
AGREEMENT_PP = 0.05e-2
"""A budget share and its ablation's effect agree within max(this, 2 sigma) (0.05 points)."""
COST_PER_PHYSICS_STEP_S = 6e-6
COST_PER_TICK_S = 80e-6
"""The cost model of ``estimate_cost`` [s]: a physics step of this biped in MuJoCo, and one
control update with its Python bookkeeping, in a fleet on two threads (benchmarks/bench.py
--only ablation times the real thing)."""


@dataclass(frozen=True)
class Walk:
    """One walk of the ladder: the ablations it has on (without ``rigid_impact``, which is the
    tau scale) and its tau scale."""

    on: frozenset
    tau_scale: float = 1.0

    @property
    def label(self) -> str:
        """"base", or its ablations joined by "+", with " @ tau x <scale>" when the tau scale is not 1."""
        names = "+".join(n for n in ABLATIONS if n in self.on) or "base"
        return names if self.tau_scale == 1.0 else f"{names} @ tau x {self.tau_scale:g}"


def variant_settings(settings: MujocoSettings, walk: Walk) -> MujocoSettings:
    """The base settings with ``walk``'s ablations on (validated again)."""
    h, tau, zeta = settings.timestep * walk.tau_scale, settings.solref[0] * walk.tau_scale, settings.solref[1]
    if "fine_timestep" in walk.on:
        h /= FINE_FACTOR
    changes: dict = {"timestep": h, "solref": (tau, zeta)}
    if "control_every_step" in walk.on:
        changes["control_dt"] = settings.timestep  # every physics step of the base walk
    if "small_foot" in walk.on:
        changes["foot_radius"] = SMALL_FOOT_RADIUS
    if "law_through_footstrike" in walk.on:
        changes["hold_torque_through_footstrike"] = True
    return replace(settings, **changes)


def changed(settings: MujocoSettings, other: MujocoSettings) -> dict:
    """The settings ``other`` changes against ``settings`` (name -> new value)."""
    a, b = settings.as_dict(), other.as_dict()
    return {k: v for k, v in b.items() if a.get(k) != v}


def problem(settings: MujocoSettings) -> str | None:
    """Why the ladder cannot start from these settings (one line naming the field), or None."""
    if settings.solref[0] <= 0:
        return "mujoco.solref: the ablations need solref's standard form (timeconst, dampratio); the direct form has no time constant to shrink"
    if settings.coarse_timestep is not None:
        return "mujoco.coarse_timestep: the ablations walk at a fixed step; remove coarse_timestep (multi-rate) to ask for them"
    if settings.hold_torque_through_footstrike or settings.control_dt <= settings.timestep * (1 + 1e-9):
        return "mujoco: the base walk already has an ablation on (hold_torque_through_footstrike, or control_dt equal to the timestep)"
    return None


def ablation_walks(subsets: str = "singles") -> list[Walk]:
    """The walks a ladder needs, the base first."""
    if subsets not in SUBSETS:
        raise ValueError(f"subsets must be one of {SUBSETS}, got {subsets!r}")
    others = [n for n in ABLATIONS if n != "rigid_impact"]
    if subsets == "singles":
        combos: list[frozenset[str]] = [frozenset()] + [frozenset([n]) for n in others] + [frozenset(others)]
        rigid_combos = [frozenset(), frozenset(others)]
    else:
        combos = [frozenset(c) for r in range(len(others) + 1) for c in itertools.combinations(others, r)]
        rigid_combos = combos
    walks = [Walk(c) for c in combos]
    walks += [Walk(c, s) for c in rigid_combos for s in RIGID_TAU_SCALES if s != 1.0]
    return walks


def estimate_cost(settings: MujocoSettings, period_s: float, footstrikes: int = DEFAULT_FOOTSTRIKES,
                  subsets: str = "singles", per_step_s: float = COST_PER_PHYSICS_STEP_S, per_tick_s: float = COST_PER_TICK_S) -> dict:
    """What a ladder will cost before it starts: walks, physics steps, control updates and an
    estimate of its wall time [s] at ``per_step_s`` a physics step and ``per_tick_s`` a control
    update (by default ``COST_PER_*``, measured with the three-link fleet on this project's
    2-core machines: 406-414 s estimated against 329-536 s measured for the singles, 2588 s
    against 2277 s for every subset, MuJoCo 4.1.0; a described robot's walker passes its own)."""
    steps = ticks = 0.0
    walks = ablation_walks(subsets)
    simulated = footstrikes * period_s
    for w in walks:
        v = variant_settings(settings, w)
        steps += simulated / v.timestep
        ticks += simulated / v.control_dt
    return {"walks": len(walks), "footstrikes": footstrikes, "physics_steps": steps, "control_updates": ticks,
            "estimated_wall_s": steps * per_step_s + ticks * per_tick_s}


def walk_gap(periods: np.ndarray, zd) -> dict:
    """The converged period gap of one walk from its step periods (``hzd.convergence.converged``)."""
    c = convergence.converged(periods, zd.delta_zero**2)
    return {"gap": c["value"] / zd.period_s - 1.0, "gap_uncertainty": c["uncertainty"] / zd.period_s,
            "converged": c["converged"], "steps_to_converge": c["steps_to_converge"], "convergence_rate": c["rate"],
            "footstrikes_needed": c["footstrikes_needed"]}


def extrapolate(scales, gaps, sigmas) -> dict:
    """Weighted linear fit gap = a + b tau_scale; a (tau -> 0) with its uncertainty, inflated by
    the residual when the points scatter more than their uncertainties say."""
    x, y = np.asarray(scales, dtype=float), np.asarray(gaps, dtype=float)
    s = np.maximum(np.asarray(sigmas, dtype=float), 1e-12)
    design = np.column_stack([np.ones_like(x), x])
    w = 1.0 / s**2
    cov = np.linalg.inv(design.T @ (design * w[:, None]))
    coef = cov @ (design.T @ (w * y))
    res = y - design @ coef
    dof = len(x) - 2
    chi2 = float(np.sum(w * res**2))
    scale = max(1.0, chi2 / dof) if dof > 0 else 1.0
    return {"value": float(coef[0]), "uncertainty": float(math.sqrt(cov[0, 0] * scale)), "slope_per_tau_scale": float(coef[1]),
            "max_residual": float(np.max(np.abs(res))), "tau_scales": [float(v) for v in x], "gaps": [float(v) for v in y]}


def run_ablation(zd: zero_dynamics.ZeroDynamics, gains: ControllerParams, params: BipedParams, settings: MujocoSettings, *,
                 footstrikes: int = DEFAULT_FOOTSTRIKES, subsets: str = "singles", executor: str = "batch", nthread: int = 2,
                 progress=None) -> dict:
    """Walk the ladder and measure every effect.

    Returns ``base``, each of ``ABLATIONS`` and ``ideal`` (each with gap, gap_uncertainty,
    effect, effect_uncertainty, footstrikes, converged, settings: what it changed), ``rigid_limit``
    (the ideal's gap) with ``rigid_limit_uncertainty``, ``sum_of_single_effects`` and
    ``interaction`` (the whole, base minus ideal, less that sum), ``shapley`` with
    ``subsets="all"`` (else None), every walk under ``walks``, and the cost. Gaps are fractions
    of the analytic period (like ``gait_budget.period_gap_measured``).

    ``progress(done, total)``: footstrikes walked over the whole fleet.
    """
    why = problem(settings)
    if why is not None:
        raise SpecError(why)
    if not zd.fixed_point_exists:
        raise SpecError("gait: the ablations walk from the zero dynamics' fixed point, and this gait has none")
    walks = ablation_walks(subsets)
    variants = [variant_settings(settings, w) for w in walks]
    models = [build_model(params, v) for v in variants]
    orb = zero_dynamics.orbit_at(zd, np.array([0.0]))
    start = Start(state3(orb.q[0]), state3(orb.dq[0]), footstrikes, tick_log=False)
    done = [0] * len(walks)

    def report(i: int, k: int, _n: int) -> None:
        done[i] = k
        if progress is not None:
            progress(sum(done), footstrikes * len(walks))

    t0 = time.perf_counter()
    results = run_fleet(models, variants, [start] * len(walks), zd.gait, gains, params, zd.period_s, executor, nthread,
                        progress=report)
    wall = time.perf_counter() - t0
    measured: dict[Walk, dict] = {}
    for w, v, r in zip(walks, variants, results):
        t_contact = np.array([s.t_contact for s in r.strikes if s.done])
        m = walk_gap(np.diff(t_contact), zd) if not r.fell else {"gap": math.nan, "gap_uncertainty": math.nan, "converged": False,
                                                                "steps_to_converge": None, "convergence_rate": None,
                                                                "footstrikes_needed": None}
        m.update(footstrikes=r.steps_completed, fell=r.fell, fall_reason=r.fall_reason, physics_steps=r.physics_steps,
                 wall_share_s=r.wall_time_s, settings=changed(settings, v))
        measured[w] = m
    out = summarize(measured, footstrikes, subsets)
    out["cost"] = {"walks": len(walks), "wall_s": wall, "physics_steps": int(sum(r.physics_steps for r in results)),
                   "simulated_s": float(sum(r.simulated_s for r in results)), "executor": executor, "nthread": nthread}
    return out


def summarize(measured: Mapping[Walk, dict], footstrikes: int, subsets: str) -> dict:
    """The ladder's result from its walks (``run_ablation``'s, less ``cost``), whatever walked them.

    Args:
      measured: each walk of ``ablation_walks(subsets)`` -> its record: ``walk_gap``'s keys with
        ``footstrikes``, ``converged`` and ``settings`` (what it changed), and whatever else it
        carries (``fell``, ``physics_steps``, ...), kept under ``walks``.
      footstrikes: each walk's length as asked.
      subsets: ``"singles"`` or ``"all"`` (the Shapley shares).
    """
    rows = [{"walk": w.label, "ablations": sorted(w.on), "tau_scale": w.tau_scale, **m} for w, m in measured.items()]

    def value(on: frozenset) -> tuple[float, float, dict | None]:
        """The converged gap (and its uncertainty) of the walk with ``on`` ablated; rigid_impact extrapolated."""
        if "rigid_impact" not in on:
            m = measured[Walk(on)]
            return m["gap"], m["gap_uncertainty"], None
        rest = on - {"rigid_impact"}
        pts = [measured[Walk(rest, s)] for s in RIGID_TAU_SCALES]
        ex = extrapolate(RIGID_TAU_SCALES, [p["gap"] for p in pts], [p["gap_uncertainty"] for p in pts])
        return ex["value"], ex["uncertainty"], ex

    base_gap, base_unc, _ = value(frozenset())
    base = {**measured[Walk(frozenset())], "effect": 0.0, "effect_uncertainty": 0.0}
    out: dict = {"footstrikes_per_walk": footstrikes, "subsets": subsets, "base": base}
    singles = 0.0
    for name in ABLATIONS:
        gap, unc, ex = value(frozenset([name]))
        entry = ({**measured[Walk(frozenset([name]))]} if ex is None else
                 {"gap": gap, "gap_uncertainty": unc, "extrapolation": ex,
                  "footstrikes": min(measured[Walk(frozenset(), s)]["footstrikes"] for s in RIGID_TAU_SCALES),
                  "converged": all(measured[Walk(frozenset(), s)]["converged"] for s in RIGID_TAU_SCALES),
                  "settings": {"solref[0] and timestep": f"x {', '.join(f'{s:g}' for s in RIGID_TAU_SCALES)}, extrapolated to 0"}})
        entry["gap"], entry["gap_uncertainty"] = gap, unc
        entry["effect"] = base_gap - gap
        entry["effect_uncertainty"] = math.hypot(base_unc, unc)
        singles += entry["effect"]
        out[name] = entry
    all_on = frozenset(ABLATIONS)
    gap, unc, ex = value(all_on)
    rest = all_on - {"rigid_impact"}
    out["ideal"] = {"gap": gap, "gap_uncertainty": unc, "extrapolation": ex, "effect": base_gap - gap,
                    "effect_uncertainty": math.hypot(base_unc, unc),
                    "footstrikes": min(measured[Walk(rest, s)]["footstrikes"] for s in RIGID_TAU_SCALES),
                    "converged": all(measured[Walk(rest, s)]["converged"] for s in RIGID_TAU_SCALES),
                    "settings": {**measured[Walk(rest)]["settings"],
                                 "solref[0] and timestep": f"x {', '.join(f'{s:g}' for s in RIGID_TAU_SCALES)}, extrapolated to 0"}}
    out["rigid_limit"], out["rigid_limit_uncertainty"] = gap, unc
    out["sum_of_single_effects"] = singles
    out["interaction"] = (base_gap - gap) - singles
    out["shapley"] = _shapley(value) if subsets == "all" else None
    out["walks"] = rows
    out["all_converged"] = all(m["converged"] for m in measured.values())
    return out


def _shapley(value) -> dict[str, float]:
    """Each ablation's Shapley share of (base gap - ideal gap): the change of the gap when it is
    ablated on top of a subset S of the others, v(S) - v(S + it), averaged over every order in
    which the five can be ablated. The shares add up to the whole."""
    n = len(ABLATIONS)
    share = dict.fromkeys(ABLATIONS, 0.0)
    for name in ABLATIONS:
        others = [a for a in ABLATIONS if a != name]
        for r in range(n):
            weight = math.factorial(r) * math.factorial(n - r - 1) / math.factorial(n)
            for combo in itertools.combinations(others, r):
                s = frozenset(combo)
                share[name] += weight * (value(s)[0] - value(s | {name})[0])
    return share


BUDGET_TIES = (
    # (budget share, what it is, the ablation that tests it)
    ("control_sampling", "control sampling (ZOH), the stance hold and the footstrike's sampled ticks", "control_every_step"),
    ("soft_footstrike", "soft footstrike: head start and momentum (impact_transient + impact_ratio)", "rigid_impact"),
    ("impact_transient", "soft footstrike: the head start alone (impact_transient)", "rigid_impact"),
    ("stance_contact", "stance on soft contact (rolling foot, penetration)", "small_foot"),
    ("footstrike_sampling", "the footstrike part of control sampling (the law's ticks during the impact)", "law_through_footstrike"),
    ("old_foot", "3/4 of the old foot's impulse over the footstrike (part of impact_ratio; proportional to h / tau, so h / 4 "
                 "would take three quarters of it)", "fine_timestep"),
)
"""Which ablation tests which share of the budget."""


def tie_to_budget(ablation: Mapping[str, Any], gait_budget: Mapping[str, Any] | None) -> list[dict]:
    """Each named share of the budget beside the effect of the ablation that tests it: agree
    when within max(AGREEMENT_PP, 2 sigma); otherwise the share is 'by definition' (the model's
    bookkeeping, not an effect anyone can reproduce by that walk)."""
    rows: list[dict] = []
    if not gait_budget or not gait_budget.get("available", True):
        return rows
    c = gait_budget["contributions"]
    shares = {"control_sampling": c.get("control_sampling"), "stance_contact": c.get("stance_contact"),
              "soft_footstrike": (c.get("impact_transient") or 0.0) + (c.get("impact_ratio") or 0.0),
              "impact_transient": c.get("impact_transient"),
              "footstrike_sampling": gait_budget.get("footstrike_sampling_alone"),
              "old_foot": (1.0 - 1.0 / FINE_FACTOR) * gait_budget["old_foot_alone"] if gait_budget.get("old_foot_alone") is not None else None}
    for share, text, name in BUDGET_TIES:
        value, effect = shares.get(share), ablation.get(name, {})
        e, s = effect.get("effect"), effect.get("effect_uncertainty")
        if value is None or e is None or not (math.isfinite(value) and math.isfinite(e)):
            continue
        tol = max(AGREEMENT_PP, 2.0 * (s if s is not None and math.isfinite(s) else 0.0))
        agrees = abs(value - e) <= tol
        rows.append({"share": share, "what": text, "share_value": value, "ablation": name, "effect": e, "effect_uncertainty": s,
                     "tolerance": tol, "agrees": agrees, "status": "confirmed by experiment" if agrees else "by definition"})
    return rows
