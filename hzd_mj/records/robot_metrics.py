"""metrics.json of a described robot's run (``python -m hzd_mj.run`` on a gait file naming a
robot other than the three-link biped): the same top-level story as ``records.metrics.Metrics``
(the gait, its zero dynamics, the analytic closed loop, the model check, the MuJoCo walk with
every footstrike against the rigid impact map, the video, the checks), written for any number of
links; ``--ablation``'s ladder is the three-link run's record (``records.metrics.Ablation``); the
gait budget is the described robot's own (``RobotBudget``, ``engine.experiments.robot_budget``).
The three-link run's ladder of control experiments has no described-robot counterpart yet;
docs/robots.md says so.

Only the standard library (``records.base``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from .base import Record, doc
from .base import ABSENT
from .metrics import Ablation, Check, EngineRecord, Environment, RoundoffEnsemble, Skipped, engine_walk_in, engine_walk_out

__all__ = [
    "RobotAnalytic", "RobotBudget", "RobotBudgetGains", "RobotController", "RobotConverged", "RobotSlowmo", "RobotStance", "RobotFootstrikeRecord", "RobotGaitRecord", "RobotInfo", "RobotMetrics",
    "RobotModelCheck", "RobotOptimization", "RobotOrbit", "RobotPoincare", "RobotVideo", "RobotWalkSection", "RobotWalkSettings",
    "RobotZeroDynamicsRecord", "is_robot_metrics", "robot_metrics_schema",
]


def is_robot_metrics(data: Any) -> bool:
    """Whether decoded metrics.json is a described robot's run (it has a ``robot`` section)."""
    return isinstance(data, dict) and isinstance(data.get("robot"), dict)


@dataclass(frozen=True, kw_only=True)
class RobotInfo(Record):
    """The robot walked, as its description gives it."""

    name: str = doc("the description's name")
    source: str = doc("the gait file's robot key: a shipped robot's name or a path")
    description: str = doc("")
    links: int = doc("links in the planar tree")
    coordinates: tuple[str, ...] = doc("the generalized coordinates, in order")
    undriven: str = doc("the coordinate no motor drives")
    actuated: tuple[str, ...] = doc("the actuated joints")
    torque_limits_Nm: tuple[float | None, ...] = doc("each actuated joint's torque limit (null: none)", "N m")
    armature_kg_m2: tuple[float, ...] = doc("each actuated joint's armature (reflected rotor inertia)", "kg m^2")
    total_mass_kg: float = doc("", "kg")
    phase: dict[str, float] = doc("the phase variable's coefficients by coordinate")


@dataclass(frozen=True, kw_only=True)
class RobotController(Record):
    """The PD gains of the outputs' dynamics ``ddy = -kp y - kd dy``."""

    kp: tuple[float, ...] = doc("", "1/s^2")
    kd: tuple[float, ...] = doc("", "1/s")
    epsilon: float | None = doc("the double pole at -1/epsilon the gains came from (null: given as kp, kd)", "s")


@dataclass(frozen=True, kw_only=True)
class RobotGaitRecord(Record):
    """The resolved gait: Bézier polynomials of the phase for every controlled coordinate."""

    theta_plus: float = doc("the phase variable just after the impact", "rad")
    theta_minus: float = doc("the phase variable just before the impact", "rad")
    degree: int = doc("the polynomials' degree")
    outputs: tuple[str, ...] = doc("the controlled coordinates, one row of alpha each")
    alpha: tuple[tuple[float, ...], ...] = doc("the Bézier coefficients", "rad")
    impact_invariance_residual: float = doc("max |H0 Delta_q(q-) - y+ desired| and its velocity counterpart", "rad")


@dataclass(frozen=True, kw_only=True)
class RobotOptimization(Record):
    """The design (``hzd.robot_optimize``), for an optimize gait."""

    cost_per_m: float = doc("int ||tau||^2 dt per metre walked", "N^2 m^2 s/m")
    success: bool = doc("the solver converged with every constraint met")
    message: str = doc("the solver's last word")
    iterations: int = doc("")
    wall_time_s: float = doc("", "s")
    worst_constraint: float = doc("the least inequality slack in solver units (>= 0: all hold)")
    constraints: dict[str, float] = doc("each inequality family's least slack in solver units")
    target: dict[str, Any] = doc("what the design asked: speed, step length, mu, normal force, clearance, degree")


@dataclass(frozen=True, kw_only=True)
class RobotZeroDynamicsRecord(Record):
    """The two-dimensional zero dynamics and its restricted Poincaré map (``hzd.robot_zero_dynamics``)."""

    delta_zero_squared: float = doc("the restricted Poincaré map's slope", "-")
    V_zero_minus: float = doc("the zero dynamics' potential at theta-", "kg^2 m^4/s^2")
    K: float = doc("max of V_zero over the step: zeta- must exceed it", "kg^2 m^4/s^2")
    fixed_point_exists: bool = doc("")
    stable: bool = doc("0 < delta^2 < 1 with a fixed point")
    zeta_minus: float | None = doc("the fixed point zeta* = -V_zero(theta-) / (1 - delta^2)", "kg^2 m^4/s^2")
    dtheta_minus: float | None = doc("the phase variable's rate before the impact on the orbit", "rad/s")
    period_s: float | None = doc("the orbit's step period", "s")
    step_length_m: float = doc("", "m")
    speed_mps: float | None = doc("step length / period", "m/s")


@dataclass(frozen=True, kw_only=True)
class RobotOrbit(Record):
    """What the periodic orbit asks of the robot and the ground (201 phases)."""

    max_abs_torque_Nm: tuple[float, ...] = doc("each motor's peak torque on the orbit", "N m")
    min_normal_force_N: float = doc("the stance foot's least normal force", "N")
    max_friction_ratio: float = doc("max |F_x| / F_y at the stance foot", "-")
    min_mid_step_clearance_m: float = doc("the swing foot's least height over the middle half of the step", "m")


@dataclass(frozen=True, kw_only=True)
class RobotPoincare(Record):
    """The full-order Poincaré map linearized at the fixed point under one gain."""

    epsilon: float = doc("the outputs' double pole at -1/epsilon", "s")
    eigenvalue_magnitudes: tuple[float, ...] = doc("sorted, largest first", "-")
    dominant: float = doc("the largest magnitude", "-")


@dataclass(frozen=True, kw_only=True)
class RobotAnalytic(Record):
    """The full-order closed loop on the analytic model (``hzd.robot_walk``)."""

    steps_requested: int = doc("")
    steps_completed: int = doc("")
    fell: bool = doc("")
    fall_reason: str | None = doc("")
    one_step_return_error: float = doc("max |x1- - x*| after one step from the fixed point x*", "rad, rad/s")
    last_step_error: float = doc("max |x_k- - x*| at the last step", "rad, rad/s")
    periods_s: tuple[float, ...] = doc("each step's period", "s")
    max_abs_torque_Nm: tuple[float, ...] = doc("each motor's peak torque over the walk", "N m")
    poincare: tuple[RobotPoincare, ...] = doc("the full-order map at each gain")


@dataclass(frozen=True, kw_only=True)
class RobotModelCheck(Record):
    """MuJoCo's mass matrix and bias forces against the analytic model on random states."""

    mass_matrix: float = doc("max relative error", "-")
    bias: float = doc("max relative error", "-")
    samples: float = doc("random states")


@dataclass(frozen=True, kw_only=True)
class RobotWalkSettings(Record):
    """The MuJoCo model and control the walk ran."""

    preset: str = doc("")
    timestep: float = doc("", "s")
    control_dt: float = doc("", "s")
    integrator: str = doc("")
    cone: str = doc("")
    impratio: float = doc("", "-")
    solref: tuple[float, ...] = doc("(timeconst, dampratio) or (-stiffness, -damping)")
    solimp: tuple[float, ...] = doc("")
    friction: float = doc("", "-")
    foot_radius: float = doc("", "m")
    old_foot_frictionless: bool = doc("")


@dataclass(frozen=True, kw_only=True)
class RobotFootstrikeRecord(Record):
    """One footstrike against the rigid impact map (``engine.walk.robot_walker``)."""

    index: int = doc("")
    t_pre: float = doc("the last physics step before the contact", "s")
    t_end: float = doc("the transient's end", "s")
    velocity_error: float = doc("kinetic-energy metric of MuJoCo's state against the ideal carried to t_end", "-")
    approach_speed: float = doc("the new foot's speed before the contact", "m/s")
    peak_penetration_m: float = doc("", "m")
    transient_capped: bool = doc("the transient ended at its time cap")
    old_foot_contact_steps: int = doc("physics steps of the transient in which the old stance foot touched")
    first_tick_after_s: float | None = doc("the first control tick inside the transient, after t_pre (null: none)", "s")
    transient_max_abs_torque_Nm: tuple[float, ...] = doc("each motor role's peak torque at the ticks inside the transient", "N m")


@dataclass(frozen=True, kw_only=True)
class RobotStance(Record):
    """One stance against the HZD orbit (``engine.experiments.robot_stances``)."""

    step: int = doc("the stance's number in the walk (1 for the first)")
    stance_side: int = doc("0: the description's stance foot, 1: the other")
    steady_penetration_m: float | None = doc("the engine's contact depth, median over s in [0.25, 0.75]", "m")
    max_penetration_m: float = doc("", "m")
    end_penetration_m: float = doc("at the stance's last control tick", "m")
    normal_force_rms_error: float | None = doc("RMS of (the engine's floor force - the orbit's ground reaction at the same s) / (M g)", "-")
    tangential_force_rms_error: float | None = doc("the same, tangential", "-")
    contact_drops: int = doc("control ticks of the stance at which the engine had no contact on the stance foot")
    slip_m: float = doc("the stance foot's material contact point's x displacement while the floor pushes on it", "m")


@dataclass(frozen=True, kw_only=True)
class RobotConverged(Record):
    """The walk's converged step period (``hzd.convergence``) against the orbit's."""

    period_s: float | None = doc("", "s")
    uncertainty_s: float | None = doc("the fit's uncertainty", "s")
    gap: float | None = doc("converged period / orbit period - 1", "-")
    gap_uncertainty: float | None = doc("", "-")
    rate: float | None = doc("the fitted rate per step", "-")
    converged: bool = doc("")
    steps_to_converge: int | None = doc("")


@dataclass(frozen=True, kw_only=True)
class RobotBudgetGains(Record):
    """One value per budget gain (``engine.experiments.robot_budget``), in the step's order."""

    map: float = doc("the rigid impact of the engine's pre-impact state against the ideal's linear map")
    carry: float = doc("the analytic closed loop's own change of E through the transient")
    footstrike: float = doc("the engine's footstrike against the rigid one at the transient's end")
    stance: float = doc("the engine's stance (the zero dynamics keeps E)")


@dataclass(frozen=True, kw_only=True)
class RobotBudget(Record):
    """Where the walk's zero-dynamics energy E goes, step by step, and the converged period gap
    it predicts (``engine.experiments.robot_budget``). E in kg^2 m^4/s^2."""

    available: bool = doc("false: the walk has not converged or has too few footstrikes (reason)")
    reason: str | None = doc("why no budget (null when available)")
    zeta_plus: float = doc("the orbit's E", "kg^2 m^4/s^2")
    delta_squared: float = doc("the zero dynamics' Poincaré slope", "-")
    V_zero_minus: float = doc("", "kg^2 m^4/s^2")
    e_pre: tuple[float, ...] = doc("each footstrike's E at the engine's pre-impact state", "kg^2 m^4/s^2")
    e_plus_rigid: tuple[float, ...] = doc("... after the rigid impact map of that state", "kg^2 m^4/s^2")
    e_end_ideal: tuple[float, ...] = doc("... of that rigid state carried to the transient's end", "kg^2 m^4/s^2")
    e_end: tuple[float, ...] = doc("... of the engine's state at the transient's end", "kg^2 m^4/s^2")
    s_end: tuple[float, ...] = doc("each footstrike's phase at the transient's end, the engine's", "-")
    s_end_ideal: tuple[float, ...] = doc("... the ideal's", "-")
    gains: RobotBudgetGains | None = doc("mean per-step E gains over the converged half", "kg^2 m^4/s^2", optional=True)
    gain_uncertainties: RobotBudgetGains | None = doc("their standard errors", "kg^2 m^4/s^2", optional=True)
    alone: RobotBudgetGains | None = doc("the period gap each gain predicts on its own (an energy-equivalent, not a cause)", "-",
                                         optional=True)
    interaction: float | None = doc("the energy part of the prediction less the sum of alone", "-", optional=True)
    head_start_s: float | None = doc("mean time the engine's state is ahead of the ideal's at the transient's end", "s", optional=True)
    head_start_gap: float | None = doc("-head_start_s / the orbit's period", "-", optional=True)
    energy_gap: float | None = doc("the period gap the gains predict", "-", optional=True)
    fixed_point_energy: float | None = doc("E at the transient's end at the fixed point of the gains' map", "kg^2 m^4/s^2",
                                           optional=True)
    period_gap_measured: float | None = doc("the converged period's gap (converged_period.gap)", "-", optional=True)
    period_gap_measured_uncertainty: float | None = doc("", "-", optional=True)
    period_gap_predicted: float | None = doc("energy_gap + head_start_gap", "-", optional=True)
    period_gap_predicted_uncertainty: float | None = doc("the gains' and head start's standard errors propagated", "-",
                                                         optional=True)
    closure: float | None = doc("measured - predicted: the timing neither E nor the head start accounts for", "-", optional=True)
    closure_sigmas: float | None = doc("|closure| in units of the measured's and the predicted's uncertainties combined", "-",
                                       optional=True)
    steps_used: int | None = doc("footstrikes in the converged half", optional=True)


@dataclass(frozen=True, kw_only=True)
class RobotWalkSection(Record):
    """The walk on MuJoCo."""

    version: str = doc("MuJoCo's version")
    settings: RobotWalkSettings = doc("")
    model_check: RobotModelCheck = doc("")
    footstrikes_requested: int = doc("")
    footstrikes_completed: int = doc("")
    fell: bool = doc("")
    fall_reason: str | None = doc("")
    simulated_s: float = doc("", "s")
    footstrikes: tuple[RobotFootstrikeRecord, ...] = doc("")
    stances: tuple[RobotStance, ...] = doc("each stance against the orbit (engine.experiments.robot_stances)", optional=True)
    median_velocity_error: float | None = doc("", "-")
    worst_velocity_error: float | None = doc("", "-")
    peak_penetration_m: float | None = doc("", "m")
    periods_s: tuple[float, ...] = doc("each complete step's period", "s")
    converged_period: RobotConverged = doc("")
    grazes: int = doc("dips of the disabled swing foot below the floor")
    max_graze_depth_m: float = doc("", "m")
    max_abs_torque_Nm: tuple[float, ...] = doc("each motor's peak torque at the control ticks outside the footstrikes' transients", "N m")
    ablation: Ablation = doc("the ablation ladder (--ablation; the three-link run's record)", optional=True)
    budget: RobotBudget = doc("the gait budget (engine.experiments.robot_budget)", optional=True)
    roundoff: RoundoffEnsemble | Skipped = doc("the round-off ensemble (mujoco.roundoff_walks; the three-link run's record)",
                                               optional=True)
    max_abs_torque_transient_Nm: tuple[float, ...] = doc("each motor's peak torque at the ticks inside a footstrike's transient "
                                                         "(the law sees a velocity the soft impact has half changed)", "N m")
    transient_ticks: int = doc("control ticks inside a footstrike's transient")
    transient_over_limit: int = doc("footstrikes at whose transient's ticks the law asks for more than a motor's torque limit")
    wall_time_s: float = doc("", "s")


@dataclass(frozen=True, kw_only=True)
class RobotSlowmo(Record):
    """The slow-motion footstrike (impact_slowmo.mp4)."""

    file: str = doc("")
    frames: int = doc("")
    footstrike: int = doc("the footstrike shown")
    factor: float = doc("times slower than real time around the contact", "-")
    transient_factor: float = doc("times slower over the contact transient", "-")


@dataclass(frozen=True, kw_only=True)
class RobotVideo(Record):
    """The walk's video."""

    file: str = doc("")
    frames: int = doc("")
    width: int = doc("", "px")
    height: int = doc("", "px")
    fps: int = doc("", "1/s")
    slowmo: RobotSlowmo = doc("the slow-motion footstrike (render.slowmo)", optional=True)


@dataclass(frozen=True, kw_only=True)
class RobotMetrics(Record):
    """A described robot's run folder's metrics.json."""

    hzd_mj_version: str = doc("package version")
    name: str = doc("run name")
    robot: RobotInfo = doc("")
    gait_form: str = doc("bezier or optimize")
    controller: RobotController = doc("")
    gait: RobotGaitRecord = doc("")
    optimization: RobotOptimization | None = doc("only for optimize gaits")
    zero_dynamics: RobotZeroDynamicsRecord = doc("")
    orbit: RobotOrbit | None = doc("null without a periodic orbit")
    analytic: RobotAnalytic | Skipped = doc("")
    engine: EngineRecord = doc("only for a walk on another engine than MuJoCo", optional=True)
    mujoco: RobotWalkSection | Skipped | None = doc("the walk on MuJoCo; null with --no-mujoco or on another engine")
    engine_walk: RobotWalkSection | Skipped = doc("the walk on another engine: the key is engine.name", optional=True)
    video: RobotVideo | Skipped | None = doc("")
    checks: tuple[Check, ...] = doc("")
    stage_wall_time_s: dict[str, float] = doc("wall time of each stage", "s")
    environment: Environment = doc("")

    @property
    def walk(self) -> RobotWalkSection | Skipped | None:
        """The physical walk's section, whichever engine walked."""
        return self.engine_walk if self.engine_walk is not ABSENT else self.mujoco

    def as_dict(self) -> dict:
        """metrics.json: the engine's walk under its name, in the writer's order."""
        return engine_walk_out(super().as_dict(), self.engine)

    @classmethod
    def from_dict(cls, data: Any, where: str = "", path: str = "") -> RobotMetrics:
        """metrics.json read back (the engine's walk from under its name)."""
        return super().from_dict(engine_walk_in(cls, data, where), where, path)


def robot_metrics_schema(engine_names: tuple[str, ...] = ()) -> dict:
    """The JSON Schema of a described robot's metrics.json (draft 2020-12), from its records; the
    walk of each of ``engine_names`` (the registered engines other than MuJoCo) under its name."""
    defs = {r.__name__: r.schema() for r in RobotMetrics.nested()}
    top = defs.pop("RobotMetrics")
    walk = top["properties"].pop("engine_walk")
    for name in engine_names:
        top["properties"][name] = {**walk, "description": f"the walk on {name} (engine.name)"}
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", "$id": "hzd_mj/robot_metrics.schema.json",
            "title": "hzd_mj run folder of a described robot: metrics.json", **top, "$defs": defs}
