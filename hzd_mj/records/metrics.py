"""metrics.json as records: one frozen record per section, each key a typed field with its unit.

``Metrics.from_dict(json.load(f), "metrics.json: ")`` reads a run folder's metrics.json back
(a folder that does not fit is one ``RecordError`` naming the key); ``Metrics.as_dict()``
writes it; ``metrics_schema()`` is its JSON Schema (hzd_mj/schemas/metrics.schema.json,
written by ``python -m hzd_mj.product.input.schema --write``). The run writes its metrics.json
through ``Metrics`` (product/run/run.py), so no key leaves the run that is not here; every
recorded and shipped run folder reads back to the same JSON (tests/test_records.py), and the
tables of docs/metrics.md are held to these records by the same tests.

The physical walk's section is under its engine's name: ``mujoco``, or ``drake``, ``dart`` or
another registered engine's (``engine.name``), with ``mujoco`` then null. ``Metrics.walk`` is
that section whichever engine walked.

A field that may be missing (``ABSENT``) is one that some runs do not write (a walk without an
orbit has no footstrike terms, a run without ``--ablation`` no ablation) or that folders of
earlier versions lack; a number that may be ``null`` is one that can be NaN or not available.
Units are SI and angles radians (docs/metrics.md); each field's unit is in its metadata.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from .base import ABSENT, Record, RecordError, doc

__all__ = [
    "Ablation", "AblationCost", "AblationEstimate", "AblationExtrapolation", "AblationTie", "AblationWalk", "Analytic",
    "Check", "Controller", "EngineRecord", "Environment", "Gait", "GaitBudget", "GhostLagStill", "Graze", "Impact", "Ladder",
    "LadderFootstrike", "LadderStance", "LadderWalk", "Metrics", "Model", "ModelConsistency", "MujocoContact", "Optimization", "PoincareFixedPoint", "RoundoffEnsemble",
    "SlowmoVideo", "Skipped", "Simulation", "Stance", "Start", "TwoContactModes", "Video", "WalkSection", "WalkSettings",
    "WalkSummary", "WalkVideo", "ZeroDynamics", "HipTorques", "BudgetContributions", "BudgetGains", "ImpactRatioSplit",
    "engine_walk_in", "engine_walk_out", "metrics_schema",
]

Num = float | None
"""A number that may be null (NaN, or not available)."""
Nums = tuple[Num, ...]


@dataclass(frozen=True, kw_only=True)
class Skipped(Record):
    """A stage that did not run, and why (``{"skipped": reason}``)."""

    skipped: str = doc("why the stage did not run")


@dataclass(frozen=True, kw_only=True)
class Model(Record):
    """The biped's parameters (``BipedParams``)."""

    r: float = doc("leg length", "m")
    l: float = doc("torso length", "m")
    m: float = doc("leg mass", "kg")
    Mh: float = doc("hip mass", "kg")
    Mt: float = doc("torso mass", "kg")
    g: float = doc("gravity", "m/s^2")


@dataclass(frozen=True, kw_only=True)
class Controller(Record):
    """The PD gains, one per output (q2, q3)."""

    kp: tuple[float, ...] = doc("proportional gains", "1/s^2")
    kd: tuple[float, ...] = doc("derivative gains", "1/s")


@dataclass(frozen=True, kw_only=True)
class Start(Record):
    """Where the walks start."""

    dq1_minus: float = doc("the pre-impact stance-leg velocity the walk starts from", "rad/s")
    # ``from`` is a Python keyword: the field is from_, the key "from" (as_dict, from_dict)
    from_: str = doc("fixed_point or file")

    def as_dict(self) -> dict:
        """The JSON keys: ``dq1_minus`` and ``from``."""
        return {"dq1_minus": self.dq1_minus, "from": self.from_}

    @classmethod
    def from_dict(cls, data: Any, where: str = "", path: str = "") -> Start:
        """``{"dq1_minus", "from"}`` read back."""
        if isinstance(data, dict) and "from" in data:
            data = {("from_" if k == "from" else k): v for k, v in data.items()}
        elif isinstance(data, dict) and "from_" in data:
            raise RecordError(f"{where}{path}.from_: a key Start does not have (one of dq1_minus, from)")
        return super().from_dict(data, where, path)

    @classmethod
    def keys(cls) -> tuple[str, ...]:
        return ("dq1_minus", "from")

    @classmethod
    def schema(cls) -> dict:
        out = super().schema()
        out["properties"]["from"] = out["properties"].pop("from_")
        out["required"] = ["dq1_minus", "from"]
        return out


@dataclass(frozen=True, kw_only=True)
class Simulation(Record):
    """The analytic simulation's settings in effect (after ``--steps``)."""

    steps: int = doc("steps to walk")
    guard: str = doc("foot_height or phase")
    start: str | dict[str, float] = doc("fixed_point, or {dq1_minus}")
    contact_violation: str = doc("what a contact violation does")
    mu: float = doc("friction coefficient of the checks")
    max_step_time: float = doc("longest step before a fall", "s")
    sample_dt: float = doc("sample spacing of the trajectory", "s")


@dataclass(frozen=True, kw_only=True)
class Gait(Record):
    """The resolved Bézier gait."""

    theta_plus: float = doc("q1 at s = 0", "rad")
    theta_minus: float = doc("q1 at s = 1", "rad")
    degree: int = doc("Bézier degree M")
    q2: tuple[float, ...] = doc("the M + 1 Bézier coefficients of q2", "rad")
    q3: tuple[float, ...] = doc("the M + 1 Bézier coefficients of q3", "rad")
    swing_foot_at_s1_m: tuple[float, ...] = doc("swing foot (x forward, y up) relative to the stance foot at s = 1", "m")
    impact_invariant: bool = doc("the impact maps the manifold's end onto its start (residual < 1e-9)")
    impact_invariance_residual: float = doc("max over the position and slope mismatch", "rad, -")
    dq1_minus_nominal: Num = doc("the pre-impact velocity the gait file states, or null", "rad/s")


@dataclass(frozen=True, kw_only=True)
class Optimization(Record):
    """The gait optimization (``optimize`` gaits only)."""

    cost_u2: float = doc("J = integral of |u|^2 over one step of the optimized orbit", "N^2 m^2 s")
    start_cost_u2: float = doc("J at the starting point after the speed scan", "N^2 m^2 s")
    start_violation: float = doc("largest constraint violation at that point")
    iterations: int = doc("SLSQP iterations")
    evaluations: int = doc("cost and constraint evaluations")
    message: str = doc("scipy's message")
    max_constraint_violation: float = doc("at the optimum, on the constraint points and the dense grid", "-", optional=True)
    constraint_points: int = doc("phases the last solve constrained", optional=True)
    dtheta_minus: float = doc("pre-impact velocity of the optimized orbit", "rad/s")


@dataclass(frozen=True, kw_only=True)
class HipTorques(Record):
    """Peak hip motor torques."""

    stance: float = doc("stance hip", "N m")
    swing: float = doc("swing hip", "N m")


@dataclass(frozen=True, kw_only=True)
class ZeroDynamics(Record):
    """The zero dynamics and its periodic orbit (the keys from ``cost_u2_per_step`` on only when the fixed point exists)."""

    delta_zero: float = doc("sigma+/sigma- through the impact")
    V_zero_minus: float = doc("V_zero(theta_minus)", "kg^2 m^4/s^2")
    K: float = doc("max of V_zero over the step", "kg^2 m^4/s^2")
    fixed_point_exists: bool = doc("the restricted Poincaré map has a fixed point the stance leg completes")
    stable: bool = doc("the fixed point exists and delta^2 < 1")
    dtheta_minus: Num = doc("dq1 just before the impact on the orbit", "rad/s")
    dtheta_plus: Num = doc("dq1 just after the impact on the orbit", "rad/s")
    period_s: Num = doc("duration of one step on the orbit", "s")
    step_length_m: Num = doc("swing-foot x at s = 1", "m")
    speed_mps: Num = doc("step length / period", "m/s")
    poincare_eigenvalue: Num = doc("derivative of the restricted Poincaré map, delta^2")
    swing_foot_at_s1_m: tuple[float, ...] = doc("as in gait", "m")
    cost_u2_per_step: Num = doc("integral of |u|^2 on the orbit", "N^2 m^2 s", optional=True)
    mechanical_cot: Num = doc("mechanical cost of transport", "-", optional=True)
    min_normal_force_N: Num = doc("minimum normal ground force on the orbit", "N", optional=True)
    max_friction_ratio: Num = doc("max |Ft|/Fn on the orbit", "-", optional=True)
    friction_mu: Num = doc("mu of the checks", "-", optional=True)
    impact_impulse_Ns: Nums = doc("(horizontal, vertical) impulse on the new stance foot", "N s", optional=True)
    impact_energy_loss_J: Num = doc("kinetic energy lost at the impact", "J", optional=True)
    trailing_foot_lift_velocity_mps: Num = doc("vertical velocity of the old stance foot just after the impact", "m/s", optional=True)
    peak_hip_torque_Nm: HipTorques = doc("max |motor torque| on the orbit", "N m", optional=True)
    min_swing_height_after_midstance_m: Num = doc("lowest swing-foot height once past the stance foot", "m", optional=True)
    max_swing_penetration_before_midstance_m: Num = doc("deepest swing-foot penetration before mid-stance", "m", optional=True)
    physical: bool = doc("every physical condition holds", optional=True)
    physical_reasons: tuple[str, ...] = doc("each failing condition, in a sentence", optional=True)


@dataclass(frozen=True, kw_only=True)
class PoincareFixedPoint(Record):
    """The full-order Poincaré map's fixed point."""

    q_minus: tuple[float, ...] = doc("pre-impact configuration", "rad")
    dq_minus: tuple[float, ...] = doc("pre-impact velocity", "rad/s")


@dataclass(frozen=True, kw_only=True)
class Analytic(Record):
    """The full-order closed-loop simulation of the analytic model."""

    guard: str = doc("foot_height or phase")
    steps_requested: int = doc("steps asked for", optional=True)
    steps_completed: int = doc("steps that ended at the guard")
    fell: bool = doc("the run ended early")
    fall_reason: str | None = doc("why it ended early, or null")
    contact_violations: tuple[str, ...] = doc("sentences: negative normal force, friction cone, impulse outside the cone")
    poincare_eigenvalues: Nums | None = doc("magnitudes of the Poincaré map's eigenvalues, largest first")
    poincare_stable: bool | None = doc("all eigenvalues inside the unit circle")
    poincare_eigenvalues_complex: tuple[Nums, ...] | None = doc("the eigenvalues as [re, im]")
    poincare_fixed_point_residual: Num = doc("|P(z*) - z*| at the Newton solution", "rad, rad/s")
    poincare_fixed_point: PoincareFixedPoint | None = doc("the full-order fixed point", "rad, rad/s")
    perturbation_distances: Nums | None = doc("|z_k - z*| after a perturbed start", "rad, rad/s")
    energy_loss_per_impact_J: Nums = doc("one per impact", "J")
    impulse_per_impact_Ns: tuple[Nums, ...] = doc("(horizontal, vertical) impulses", "N s")
    peak_hip_torque_Nm: HipTorques = doc("over the whole run", "N m")
    cost_u2_per_step: Nums = doc("integral of |u|^2 per swing phase", "N^2 m^2 s")
    step_duration_s: Nums = doc("per step", "s")
    stance_foot_drop_per_step_m: Nums = doc("how far each new stance foot is below the old one", "m")
    stance_foot_world_m: tuple[Nums, ...] = doc("world positions of each new stance foot", "m")
    min_normal_force_N: Num = doc("over the run", "N")
    max_output_error_rad: Num = doc("max |y| over the run", "rad")
    scuff_depth_per_step_m: Nums = doc("deepest swing-foot penetration before mid-stance, per step", "m")


@dataclass(frozen=True, kw_only=True)
class EngineRecord(Record):
    """The engine of a walk on another engine than MuJoCo."""

    name: str = doc("the registered engine's name (engine.registry)")
    version: str | None = doc("its name and version")
    settings: dict[str, Any] = doc("that engine's own settings (its settings record's fields)")


@dataclass(frozen=True, kw_only=True)
class WalkSettings(Record):
    """The walk's MuJoCo settings in effect (``MujocoSettings.as_dict``; on another engine, its bookkeeping)."""

    preset: str = doc("validation or mujoco_default")
    timestep: float = doc("physics timestep", "s")
    integrator: str = doc("MuJoCo's integrator")
    solref: tuple[float, ...] = doc("(timeconst s, dampratio) or (-stiffness, -damping)")
    solimp: tuple[float, ...] = doc("(d0, dwidth, width m, midpoint, power)")
    cone: str = doc("pyramidal or elliptic")
    impratio: float = doc("MuJoCo's impratio")
    friction: float = doc("sliding friction of the feet")
    foot_radius: float = doc("sphere foot radius", "m")
    control_dt: float = doc("control period", "s")
    old_foot_frictionless: bool = doc("diagnostic: the old stance foot frictionless through the footstrike")
    hold_torque_through_footstrike: bool = doc("ablation: the pre-contact torque held through the footstrike", optional=True)
    old_foot_released: bool = doc("counterfactual: the old foot's contact off from the new foot's first contact", optional=True)
    coarse_timestep: float = doc("multi-rate: the physics step between footstrikes", "s", optional=True)
    fine_before_s: float = doc("multi-rate: fine steps from this long before contact", "s", optional=True)
    fine_after_s: float = doc("multi-rate: and this long after the footstrike", "s", optional=True)


@dataclass(frozen=True, kw_only=True)
class MujocoContact(Record):
    """The foot contact as MuJoCo compiled it (read back from the model)."""

    solref: tuple[float, ...] = doc("(timeconst s, dampratio) or (-stiffness, -damping)")
    solimp: tuple[float, ...] = doc("(d0, dwidth, width m, midpoint, power)")
    friction: float = doc("sliding friction of the foot pair")
    condim: int = doc("contact dimensionality")


@dataclass(frozen=True, kw_only=True)
class ModelConsistency(Record):
    """The engine's dynamics against the analytic model (max relative errors)."""

    mass_matrix: float = doc("mass matrix", "-")
    bias: float = doc("bias forces", "-")
    foot_jacobian: float = doc("swing-foot Jacobian (MuJoCo only)", "-", optional=True)
    samples: int = doc("random states compared")


@dataclass(frozen=True, kw_only=True)
class Graze(Record):
    """A dip of the disabled swing foot below the ground (the mid-stance scuff)."""

    step: int = doc("step")
    t_start: float = doc("when it began", "s")
    depth_m: float = doc("deepest", "m")


@dataclass(frozen=True, kw_only=True)
class TwoContactModes(Record):
    """The two-contact rigid impact's contact modes."""

    new: str = doc("the new foot's mode: stick, free, slide+, slide-")
    old: str = doc("the old foot's mode")
    solutions: int = doc("consistent mode combinations")


@dataclass(frozen=True, kw_only=True)
class Impact(Record):
    """One footstrike against the rigid impact map (``StrikeComparison.as_dict``); the zero-dynamics
    terms (``theta_offset_rad`` on) only when the gait has an orbit."""

    index: int = doc("footstrike number")
    new_stance_leg: str = doc("a or b")
    t_pre_s: float = doc("time of the pre-impact state", "s")
    q_minus: Nums = doc("pre-impact configuration (old stance)", "rad")
    dq_minus: Nums = doc("pre-impact velocity", "rad/s")
    old_foot_speed_pre_mps: Num = doc("speed of the old stance foot's contact point then", "m/s")
    dq_plus_ideal: Nums = doc("the impact map's post-impact velocity", "rad/s")
    dq_plus_two_contact: Nums = doc("the two-contact rigid impact's", "rad/s")
    two_contact_modes: TwoContactModes = doc("its contact modes")
    dq_end_mujoco: Nums = doc("the engine's velocity at the end of the transient", "rad/s")
    dq_end_ideal: Nums = doc("the ideal post-impact velocity carried to that instant", "rad/s")
    velocity_error: Num = doc("kinetic-energy metric between the two", "-")
    velocity_error_two_contact: Num = doc("the same against the two-contact reference", "-")
    velocity_error_closed_loop: Num = doc("the same, the ideal carried by the control law", "-")
    velocity_error_seed_norm: Num = doc("relative error in seed coordinates", "-")
    energy_loss_impact_ideal_J: Num = doc("kinetic energy lost by the ideal impact", "J")
    energy_loss_ideal_J: Num = doc("lost to the end of the transient by the ideal", "J")
    energy_loss_mujoco_J: Num = doc("lost to the end of the transient by the engine", "J")
    energy_loss_ratio: Num = doc("engine / ideal", "-")
    contact_dissipation_J: Num = doc("mechanical energy lost over the window, motor work added back", "J")
    impulse_ideal_Ns: Nums = doc("the impact map's impulse on the new stance foot", "N s")
    impulse_new_foot_Ns: Nums = doc("the engine's on the new foot", "N s")
    impulse_old_foot_Ns: Nums = doc("the engine's on the old foot", "N s")
    impulse_smooth_ideal_Ns: Nums = doc("the ideal ground force over the same window", "N s")
    impulse_total_error: Num = doc("momentum balance against the ideal", "-")
    impact_duration_s: Num = doc("first contact to the end of the transient", "s")
    transient_capped: bool = doc("the transient reached its cap")
    approach_speed_mps: Num = doc("the new foot's contact-point speed before contact", "m/s")
    restitution: Num = doc("largest separating speed / approach normal speed", "-")
    slip_transient_m: Num = doc("the new foot's tangential slip during the transient", "m")
    old_foot_liftoff_after_s: Num = doc("when the old foot lost contact, after first contact", "s")
    old_foot_liftoff_velocity_mps: Num = doc("its vertical velocity then", "m/s")
    old_foot_liftoff_velocity_ideal_mps: Num = doc("the impact map's", "m/s")
    old_foot_velocity_at_transient_end_mps: Num = doc("its vertical velocity at the end of the transient", "m/s")
    peak_penetration_m: Num = doc("deepest penetration of the new foot", "m")
    output_error_rad: Num = doc("|y| at the end of the transient", "rad")
    output_rate_error_radps: Num = doc("|dy| then", "rad/s")
    theta_offset_rad: Num = doc("the head start in theta", "rad", optional=True)
    theta_rate_end_radps: Num = doc("the engine's dq1 then", "rad/s", optional=True)
    sigma_end: Num = doc("the engine's sigma at the end of the transient", "kg m^2/s", optional=True)
    sigma_ideal: Num = doc("the ideal's", "kg m^2/s", optional=True)
    momentum_ratio: Num = doc("sigma / sigma_ideal", "-", optional=True)
    momentum_ratio_rigid: Num = doc("the rigid impact's delta of this state", "-", optional=True)
    zeta_plus_rigid: Num = doc("E just after the rigid impact", "kg^2 m^4/s^2", optional=True)
    zeta_gain_immediate: Num = doc("E - zeta_plus_rigid at the end of the transient", "kg^2 m^4/s^2", optional=True)
    zeta_end_analytic: Num = doc("E at the step's end from the engine's state", "kg^2 m^4/s^2", optional=True)
    stance_time_analytic_s: Num = doc("the analytic stance from the engine's state", "s", optional=True)
    head_start_s: Num = doc("how much earlier that step ends, at equal energy", "s", optional=True)
    zeta_end_ideal: Num = doc("from the ideal's state", "kg^2 m^4/s^2", optional=True)
    zeta_end_rigid: Num = doc("from the rigid impact's state", "kg^2 m^4/s^2", optional=True)
    zeta_gain: Num = doc("zeta_end_analytic - zeta_end_ideal", "kg^2 m^4/s^2", optional=True)
    zeta_gain_theta: Num = doc("what the offset in theta alone is worth", "kg^2 m^4/s^2", optional=True)
    zeta_gain_transient: Num = doc("the head start", "kg^2 m^4/s^2", optional=True)
    zeta_gain_ratio: Num = doc("the momentum the footstrike leaves", "kg^2 m^4/s^2", optional=True)
    zeta_gain_sampling: Num = doc("what the held torques do through the footstrike", "kg^2 m^4/s^2", optional=True)
    sampling_time_s: Num = doc("the same in time", "s", optional=True)
    zeta_gain_momentum: Num = doc("the momentum surplus before the stance", "kg^2 m^4/s^2", optional=True)
    sigma_old_foot: Num = doc("the old foot's angular impulse about the new foot", "kg m^2/s", optional=True)
    zeta_gain_old_foot: Num = doc("what it is worth in E", "kg^2 m^4/s^2", optional=True)


@dataclass(frozen=True, kw_only=True)
class Stance(Record):
    """One stance phase."""

    step: int = doc("step")
    stance_leg: str = doc("a or b")
    steady_penetration_m: Num = doc("median penetration for s in [0.25, 0.75]", "m")
    max_penetration_m: Num = doc("deepest stance-foot penetration", "m")
    end_penetration_m: Num = doc("at the stance's last sample", "m")
    normal_force_rms_error: Num = doc("RMS normal-force error / (M g)", "-")
    tangential_force_rms_error: Num = doc("RMS tangential-force error / (M g)", "-")
    slip_m: Num = doc("tangential slip of the stance foot in contact", "m")


@dataclass(frozen=True, kw_only=True)
class BudgetContributions(Record):
    """Relative period gaps that add up to the measured one."""

    impact_transient: Num = doc("the head start", "-")
    impact_ratio: Num = doc("the momentum the footstrike leaves", "-")
    stance_contact: Num = doc("the stance on a real contact", "-")
    control_sampling: Num = doc("the zero-order hold", "-")
    residual: Num = doc("what the model does not explain", "-")


@dataclass(frozen=True, kw_only=True)
class BudgetGains(Record):
    """The per-step gains in E behind the contributions."""

    impact_transient: Num = doc("", "kg^2 m^4/s^2")
    impact_ratio: Num = doc("", "kg^2 m^4/s^2")
    stance_contact: Num = doc("", "kg^2 m^4/s^2")
    control_sampling: Num = doc("", "kg^2 m^4/s^2")
    control_sampling_footstrike: Num = doc("", "kg^2 m^4/s^2")
    impact_map: Num = doc("", "kg^2 m^4/s^2")


@dataclass(frozen=True, kw_only=True)
class ImpactRatioSplit(Record):
    """``impact_ratio`` in two."""

    old_foot: Num = doc("the old foot's ground force during the footstrike", "kg^2 m^4/s^2")
    other: Num = doc("the rest", "kg^2 m^4/s^2")


@dataclass(frozen=True, kw_only=True)
class GaitBudget(Record):
    """The gait-level budget (``GaitBudget.as_dict`` or ``BudgetUnavailable.as_dict``): with
    ``available`` false, ``reason`` and the convergence fit's keys only."""

    available: bool = doc("the budget was formed")
    reason: str = doc("why not (available false)", optional=True)
    period_gap_measured: Num = doc("(T_walk - T_analytic) / T_analytic at the converged limit cycle", "-", optional=True)
    period_gap_measured_uncertainty: Num = doc("its uncertainty", "-", optional=True)
    period_gap_predicted: Num = doc("the gap the contributions predict", "-", optional=True)
    closure: Num = doc("measured - predicted", "-", optional=True)
    contributions: BudgetContributions = doc("relative period gaps", optional=True)
    converged_period_s: Num = doc("T_inf", "s", optional=True)
    converged_period_uncertainty_s: Num = doc("its standard error", "s", optional=True)
    converged_speed_mps: Num = doc("", "m/s", optional=True)
    converged_speed_uncertainty_mps: Num = doc("", "m/s", optional=True)
    converged_step_length_m: Num = doc("", "m", optional=True)
    speed_gap_measured: Num = doc("converged speed / analytic speed - 1", "-", optional=True)
    converged: bool = doc("the walk reached its limit cycle", optional=True)
    steps_to_converge: int | None = doc("footstrikes after which every period stays in band", optional=True)
    convergence_rate: Num = doc("the fitted rate", "-", optional=True)
    convergence_rate_uncertainty: Num = doc("its standard error", "-", optional=True)
    convergence_rate_assumed: Num = doc("the rate used when too few periods are left to fit it", "-", optional=True)
    footstrikes_needed: int | None = doc("footstrikes a walk needs to converge", optional=True)
    footstrikes: int = doc("footstrikes the walk completed", optional=True)
    period_gap_extrapolated: Num = doc("T_inf / T_analytic - 1 of the fit", "-", optional=True)
    period_gap_extrapolated_uncertainty: Num = doc("its uncertainty", "-", optional=True)
    step_jitter_s: Num = doc("rms step-to-step jitter", "s", optional=True)
    transient_median_period_s: Num = doc("median over all steps", "s", optional=True)
    transient_median_period_gap: Num = doc("its gap", "-", optional=True)
    converged_pre_impact_state: Nums = doc("mean (q, dq) over the second half", "rad, rad/s", optional=True)
    per_step_zeta_gain: BudgetGains = doc("the per-step gains in E", optional=True)
    impact_ratio_split: ImpactRatioSplit = doc("impact_ratio in two", optional=True)
    theta_offset_rad: Num = doc("footstrike mean over the second half", "rad", optional=True)
    head_start_s: Num = doc("footstrike mean over the second half", "s", optional=True)
    stance_timing_s: Num = doc("the stance against the analytic one, its energy removed", "s", optional=True)
    sampling_time_s: Num = doc("mean sampling_time_s of the footstrikes", "s", optional=True)
    momentum_ratio: Num = doc("footstrike mean over the second half", "-", optional=True)
    control_sampling_alone: Num = doc("the period gap of the hold alone", "-", optional=True)
    footstrike_sampling_alone: Num = doc("of the held torques through the footstrike alone", "-", optional=True)
    old_foot_alone: Num = doc("of the old foot's impulse alone", "-", optional=True)
    amplification: Num = doc("1 / (1 - delta_zero^2)", "-", optional=True)
    period_gap_per_unit_zeta_gain: Num = doc("the gap of a per-step gain of 1 in E", "-", optional=True)
    zeta_plus_analytic: Num = doc("E on the HZD orbit", "kg^2 m^4/s^2", optional=True)
    steps_used: int = doc("footstrikes the per-step means use", optional=True)


@dataclass(frozen=True, kw_only=True)
class LadderStance(Record):
    """A stance rung of the ladder (pinned, contact stance); ``fell`` when it did not finish."""

    stance_time_s: Num = doc("its stance time", "s", optional=True)
    stance_time_gap: Num = doc("against the analytic one", "-", optional=True)
    zeta_gain: Num = doc("its gain in E", "kg^2 m^4/s^2", optional=True)
    fell: str = doc("why it did not finish", optional=True)
    reason: str = doc("why it did not run", optional=True)


@dataclass(frozen=True, kw_only=True)
class LadderFootstrike(Record):
    """The isolated footstrike rung."""

    velocity_error: Num = doc("", "-", optional=True)
    theta_offset_rad: Num = doc("", "rad", optional=True)
    momentum_ratio: Num = doc("", "-", optional=True)
    zeta_gain: Num = doc("", "kg^2 m^4/s^2", optional=True)
    zeta_gain_transient: Num = doc("", "kg^2 m^4/s^2", optional=True)
    zeta_gain_ratio: Num = doc("", "kg^2 m^4/s^2", optional=True)
    head_start_s: Num = doc("", "s", optional=True)
    impact_duration_s: Num = doc("", "s", optional=True)
    peak_penetration_m: Num = doc("", "m", optional=True)
    fell: str = doc("why it did not finish", optional=True)
    reason: str = doc("why it did not run", optional=True)


@dataclass(frozen=True, kw_only=True)
class LadderWalk(Record):
    """The converged walk's rung (or why it has none)."""

    period_gap: Num = doc("measured", "-", optional=True)
    period_gap_predicted: Num = doc("predicted", "-", optional=True)
    zeta_gain_per_step: Num = doc("the sum of the budget's per-step gains", "kg^2 m^4/s^2", optional=True)
    available: bool = doc("false: no budget", optional=True)
    reason: str = doc("why", optional=True)


@dataclass(frozen=True, kw_only=True)
class Ladder(Record):
    """The ladder of control experiments."""

    pinned: LadderStance = doc("the pinned chain, no contact")
    contact_stance: LadderStance = doc("one stance on the walking model's contact")
    footstrike: LadderFootstrike = doc("an isolated footstrike from the orbit")
    walk: LadderWalk = doc("the converged walk", optional=True)


@dataclass(frozen=True, kw_only=True)
class WalkSummary(Record):
    """The walk's summary (``WalkSummary.as_dict``)."""

    median_velocity_error: Num = doc("over the footstrikes", "-")
    worst_velocity_error: Num = doc("over the footstrikes", "-")
    median_velocity_error_two_contact: Num = doc("against the two-contact reference", "-")
    energy_loss_ratio: Num = doc("median engine / ideal kinetic-energy loss", "-")
    max_penetration_m: Num = doc("deepest penetration of any foot", "m")
    steady_penetration_m: Num = doc("median mid-stance penetration", "m")
    hip_drift_per_step_m: Num = doc("slope of the pre-impact hip height per step", "m")
    end_penetration_m: Num = doc("median end-of-stance penetration", "m")
    end_penetration_growth_per_step_m: Num = doc("its slope per step: sinking", "m")
    period_s: Num = doc("median step period", "s")
    speed_mps: Num = doc("", "m/s")
    step_length_m: Num = doc("", "m")
    analytic_period_s: Num = doc("the orbit's", "s")
    analytic_speed_mps: Num = doc("the orbit's", "m/s")
    analytic_step_length_m: Num = doc("the orbit's", "m")
    median_restitution: Num = doc("", "-")
    median_impact_duration_s: Num = doc("", "s")
    rebounds: int = doc("times a stance foot rose more than 0.1 mm")
    grazes: int = doc("mid-stance scuffs")
    max_graze_depth_m: Num = doc("", "m")
    pre_impact_state_mujoco: Nums = doc("median pre-impact (q, dq) over the second half", "rad, rad/s", optional=True)
    pre_impact_state_analytic: Nums = doc("the analytic fixed point's", "rad, rad/s", optional=True)
    pre_impact_state_error: Num = doc("max |difference|", "rad, rad/s", optional=True)


@dataclass(frozen=True, kw_only=True)
class AblationExtrapolation(Record):
    """The extrapolation of the gap to tau = 0 at a fixed h/tau."""

    value: Num = doc("the gap at tau = 0", "-")
    uncertainty: Num = doc("its uncertainty", "-")
    slope_per_tau_scale: Num = doc("", "-")
    max_residual: Num = doc("", "-")
    tau_scales: Nums = doc("the walked scales", "-")
    gaps: Nums = doc("their gaps", "-")


@dataclass(frozen=True, kw_only=True)
class AblationWalk(Record):
    """One ablation rung's walk, or its result (``effect`` against the base walk)."""

    walk: str = doc("its label", optional=True)
    ablations: tuple[str, ...] = doc("the ablations it has", optional=True)
    tau_scale: float = doc("its solref scale", optional=True)
    gap: Num = doc("its converged period gap", "-")
    gap_uncertainty: Num = doc("", "-")
    extrapolation: AblationExtrapolation = doc("to tau = 0", optional=True)
    converged: bool = doc("within its band", optional=True)
    steps_to_converge: int | None = doc("", optional=True)
    convergence_rate: Num = doc("", "-", optional=True)
    footstrikes_needed: int | None = doc("", optional=True)
    footstrikes: int = doc("", optional=True)
    fell: bool = doc("", optional=True)
    fall_reason: str | None = doc("", optional=True)
    physics_steps: int = doc("", optional=True)
    wall_share_s: float = doc("its share of the ladder's wall time", "s", optional=True)
    settings: dict[str, Any] = doc("what it changed", optional=True)
    effect: Num = doc("the base gap minus this one", "-", optional=True)
    effect_uncertainty: Num = doc("", "-", optional=True)
    worst_velocity_error: Num = doc("its worst footstrike against the impact map (a described robot's ladder)", "-", optional=True)


@dataclass(frozen=True, kw_only=True)
class AblationEstimate(Record):
    """What the ladder was estimated to cost before it started."""

    walks: int = doc("")
    footstrikes: int = doc("")
    physics_steps: float = doc("")
    control_updates: float = doc("")
    estimated_wall_s: float = doc("", "s")


@dataclass(frozen=True, kw_only=True)
class AblationCost(Record):
    """What the ladder cost."""

    walks: int = doc("")
    wall_s: float = doc("", "s")
    physics_steps: int = doc("")
    simulated_s: float = doc("", "s")
    executor: str = doc("")
    nthread: int = doc("")
    estimated: AblationEstimate = doc("the estimate printed before it started", optional=True)


@dataclass(frozen=True, kw_only=True)
class Ablation(Record):
    """The ablation ladder (``--ablation``)."""

    footstrikes_per_walk: int = doc("as asked")
    subsets: str = doc("singles or all")
    base: AblationWalk = doc("the run's own settings")
    control_every_step: AblationWalk = doc("the law at every physics step")
    small_foot: AblationWalk = doc("foot radius 0.1 mm")
    rigid_impact: AblationWalk = doc("tau -> 0 at a fixed h/tau")
    fine_timestep: AblationWalk = doc("the timestep / 4")
    law_through_footstrike: AblationWalk = doc("the torque held through the footstrike")
    ideal: AblationWalk = doc("all five together")
    rigid_limit: Num = doc("the ideal's gap", "-")
    rigid_limit_uncertainty: Num = doc("", "-")
    sum_of_single_effects: Num = doc("", "-")
    interaction: Num = doc("the whole less the sum", "-")
    shapley: dict[str, Num] | None = doc("each ablation's Shapley share (all subsets)", "-")
    walks: tuple[AblationWalk, ...] = doc("every walk of the ladder")
    all_converged: bool = doc("")
    cost: AblationCost = doc("")


@dataclass(frozen=True, kw_only=True)
class AblationTie(Record):
    """A share of the budget beside the ablation that tests it."""

    share: str = doc("")
    what: str = doc("")
    share_value: Num = doc("", "-")
    ablation: str = doc("")
    effect: Num = doc("", "-")
    effect_uncertainty: Num = doc("", "-")
    tolerance: Num = doc("", "-")
    agrees: bool | None = doc("")
    status: str = doc("")


@dataclass(frozen=True, kw_only=True)
class WalkSection(Record):
    """The physical walk (metrics.json's ``mujoco``, or the engine's section); ``preset``,
    ``preset_label`` and ``settings_warning`` are MuJoCo's alone."""

    preset: str = doc("validation or mujoco_default", optional=True)
    preset_label: str = doc("the preset and what the gait file overrides", optional=True)
    settings_warning: str = doc("the timestep resolves solref more coarsely than the preset", optional=True)
    settings: WalkSettings = doc("every setting in effect")
    effective_contact: MujocoContact | dict[str, Any] = doc("the contact read back from the engine (MuJoCo's compiled pair; another engine's settings in effect)")
    steps_requested: int = doc("footstrikes to walk")
    model_consistency: ModelConsistency = doc("the engine's dynamics against the analytic model")
    steps_completed: int = doc("footstrikes whose transient finished")
    fell: bool = doc("the walk ended early")
    fall_reason: str | None = doc("why")
    warnings: dict[str, int] = doc("MuJoCo warnings by name, with counts")
    grazes: tuple[Graze, ...] = doc("dips of the disabled swing foot")
    simulated_s: float = doc("length of the walk", "s")
    physics_steps: int = doc("")
    impact_tolerance: float = doc("the velocity error a footstrike must stay under", "-")
    impacts_within_tolerance: bool = doc("worst velocity error within it")
    gait_budget: GaitBudget | None = doc("null for a walk under 4 footstrikes")
    ladder: Ladder = doc("the ladder of control experiments")
    figures_skipped: str = doc("the walk fell before its first footstrike", optional=True)
    impacts: tuple[Impact, ...] = doc("one per footstrike")
    stances: tuple[Stance, ...] = doc("one per stance")
    summary: WalkSummary = doc("")
    ablation: Ablation = doc("the ablation ladder (--ablation)", optional=True)
    ablation_ties: tuple[AblationTie, ...] = doc("each share beside the ablation that tests it (--ablation)", optional=True)
    roundoff: RoundoffEnsemble | Skipped = doc("the round-off ensemble (mujoco.roundoff_walks)", optional=True)


@dataclass(frozen=True, kw_only=True)
class RoundoffEnsemble(Record):
    """The round-off ensemble (``engine.experiments.roundoff``): the same walk from starts
    perturbed at ``level``, its converged gaps' spread beside the fit's uncertainty."""

    walks: int = doc("the ensemble's walks (the first unperturbed)")
    level: float = doc("each start's relative velocity perturbation, per walk number", "-")
    scales: tuple[float, ...] = doc("each walk's velocity scale", "-")
    gaps: tuple[float | None, ...] = doc("each walk's converged period gap (null: it fell)", "-")
    gap_uncertainties: tuple[float | None, ...] = doc("each one's fit uncertainty", "-")
    converged: tuple[bool, ...] = doc("each walk's periods converged")
    mean: float | None = doc("the finished walks' mean gap", "-")
    spread: float | None = doc("their sample standard deviation (null: fewer than two)", "-")
    range: float | None = doc("their max - min", "-")
    wall_s: float = doc("the fleet's wall time", "s")
    fit_uncertainty: float | None = doc("the run's own walk's fit uncertainty (gait_budget)", "-")
    uncertainty: float | None = doc("the run's gap's uncertainty: the larger of the two", "-")
    uncertainty_source: str = doc("which: fit or round-off ensemble")


@dataclass(frozen=True, kw_only=True)
class WalkVideo(Record):
    """mujoco.mp4."""

    file: str = doc("")
    frames: int = doc("")
    simulated_s: float = doc("", "s")
    fall_stamped: bool = doc("the last frame says why the walk fell", optional=True)


@dataclass(frozen=True, kw_only=True)
class SlowmoVideo(Record):
    """impact_slowmo.mp4."""

    file: str = doc("")
    frames: int = doc("")
    footstrike: int = doc("")
    factor: float = doc("slow-down around it")
    transient_factor: float = doc("slow-down over the contact transient", optional=True)
    transient_cut: bool = doc("the transient is longer than shown", optional=True)


@dataclass(frozen=True, kw_only=True)
class GhostLagStill(Record):
    """ghost_lag.png."""

    file: str = doc("")
    footstrike: int = doc("")
    t_s: float = doc("", "s")
    mujoco_step_s: float = doc("how long the engine's step took", "s")
    analytic_time_left_s: float = doc("how much of the analytic step is left then", "s")
    ghost_swing_foot_height_m: float = doc("how high the analytic swing foot still is", "m")


@dataclass(frozen=True, kw_only=True)
class Video(Record):
    """The videos."""

    preset: str = doc("fast or quality")
    width: int = doc("", "px")
    height: int = doc("", "px")
    fps: int = doc("", "1/s")
    mujoco_mp4: WalkVideo = doc("", optional=True)
    impact_slowmo_mp4: SlowmoVideo | Skipped = doc("", optional=True)
    ghost_lag_png: GhostLagStill | Skipped = doc("", optional=True)


@dataclass(frozen=True, kw_only=True)
class Check(Record):
    """One check of the run (its exit code is 1 when any failed)."""

    name: str = doc("")
    passed: bool = doc("")
    detail: str | None = doc("why it failed", optional=True)
    verdict: str = doc("the report verdict it backs", optional=True)


@dataclass(frozen=True, kw_only=True)
class Environment(Record):
    """Versions and platform."""

    python: str = doc("")
    platform: str = doc("")
    cpu: str = doc("the processor's model name", optional=True)
    cpu_id: str = doc("its family, model, stepping and microcode (/proc/cpuinfo; a model name covers generations)", optional=True)
    cpu_flags: str = doc("which of avx2, avx512f, fma it has (they choose kernels)", optional=True)
    blas: str | None = doc("the BLAS numpy runs and the core it chose (OpenBLAS's get_config)", optional=True)
    numpy: str = doc("")
    scipy: str = doc("")
    hzd_mj: str = doc("")
    mujoco: str | None = doc("")


@dataclass(frozen=True, kw_only=True)
class Metrics(Record):
    """A run folder's metrics.json."""

    hzd_mj_version: str = doc("package version")
    name: str = doc("run name")
    gait_form: str = doc("bezier, seed_f, step_length or optimize")
    model: Model = doc("the biped")
    controller: Controller = doc("the PD gains")
    start: Start = doc("where the walks start")
    simulation: Simulation = doc("the analytic simulation's settings")
    gait: Gait = doc("the resolved gait")
    optimization: Optimization | None = doc("only for optimize gaits")
    zero_dynamics: ZeroDynamics = doc("")
    analytic: Analytic = doc("")
    engine: EngineRecord = doc("only for a walk on another engine than MuJoCo", optional=True)
    mujoco: WalkSection | Skipped | None = doc("the physical walk on MuJoCo; null with --no-mujoco or on another engine")
    engine_walk: WalkSection | Skipped = doc("the physical walk on another engine: the key is engine.name", optional=True)
    video: Video | Skipped | None = doc("")
    checks: tuple[Check, ...] = doc("")
    stage_wall_time_s: dict[str, float] = doc("wall time of each stage", "s")
    environment: Environment = doc("")

    @property
    def walk(self) -> WalkSection | Skipped | None:
        """The physical walk's section, whichever engine walked."""
        return self.engine_walk if self.engine_walk is not ABSENT else self.mujoco

    def as_dict(self) -> dict:
        """metrics.json: the engine's walk under its name, in the writer's order."""
        return engine_walk_out(super().as_dict(), self.engine)

    @classmethod
    def from_dict(cls, data: Any, where: str = "", path: str = "") -> Metrics:
        """metrics.json read back (the engine's walk from under its name)."""
        return super().from_dict(engine_walk_in(cls, data, where), where, path)


def engine_walk_out(out: dict, engine: Any) -> dict:
    """A run record's dict with its ``engine_walk`` under the engine's name, right after
    ``mujoco`` (where the run writes it): a metrics.json's layout for a walk on another engine."""
    walk = out.pop("engine_walk", None)
    if walk is None:
        return out
    ordered = {}
    for k, v in out.items():
        ordered[k] = v
        if k == "mujoco":
            ordered[engine.name] = walk
    return ordered


def engine_walk_in(cls: type[Record], data: Any, where: str) -> Any:
    """Decoded metrics.json with the walk on another engine (under ``engine.name``) moved to
    ``engine_walk``, the field of ``cls`` that holds it; a name that cannot name it is one line."""
    if isinstance(data, dict) and isinstance(data.get("engine"), dict) and isinstance(data["engine"].get("name"), str):
        name = data["engine"]["name"]
        if name in ("mujoco", "engine_walk") or name in cls.keys():
            raise RecordError(f"{where}engine.name: {name!r} cannot name the walk's section")
        data = dict(data)
        if name in data:
            data["engine_walk"] = data.pop(name)
    elif isinstance(data, dict) and "engine_walk" in data:
        raise RecordError(f"{where}engine_walk: a key {cls.__name__} does not have")
    return data


def metrics_schema(engine_names: tuple[str, ...] = ()) -> dict:
    """The JSON Schema of metrics.json (draft 2020-12): every record's ``$defs`` entry; the walk
    of each of ``engine_names`` (the registered engines other than MuJoCo) under its name."""
    defs = {r.__name__: r.schema() for r in Metrics.nested()}
    top = defs.pop("Metrics")
    walk = top["properties"].pop("engine_walk")
    for name in engine_names:
        top["properties"][name] = {**walk, "description": f"the physical walk on {name} (engine.name)"}
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", "$id": "hzd_mj/metrics.schema.json",
            "title": "hzd_mj run folder: metrics.json", **top, "$defs": defs}
