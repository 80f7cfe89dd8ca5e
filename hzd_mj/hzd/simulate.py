"""Full-order hybrid simulation of the closed loop (seed section 4.1): swing phases integrated
with the feedback-linearizing PD controller, impacts through the rigid impact map.

A step begins with an impact at a pre-impact state and ends at the next pre-impact state, when
the step-ending guard fires:

* ``"foot_height"`` (default, physically correct): the swing foot's height crosses zero going
  down after the swing foot has passed the stance foot. The straight legs make the swing foot
  touch the ground exactly when the legs are aligned (mid-stance); that scuff is not an impact.
* ``"phase"``: the seed's guard, ``s = 1``. The swing foot need not be on the ground then;
  the drop of the new stance foot below the old one is recorded at every step (the seed's
  "sinking", section 4.4).

Falls end a run with a named reason instead of an exception.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp

from .. import limits
from ..errors import ParameterError
from ..model import dynamics, impact, kinematics
from ..model.params import BipedParams
from .controller import DECOUPLING_MIN_DET, ControlLaw, ControllerParams, control
from .gait import BezierGait

__all__ = [
    "ATOL", "CONTACT_VIOLATIONS", "GUARDS", "HIP_MIN_HEIGHT_FRACTION", "MIN_STEP_FRACTION", "PROPAGATE_MAX_CALLS", "RTOL",
    "STANCE_ANGLE_MAX", "TORSO_TILT_MAX", "closed_loop_rhs", "HybridResult", "pre_impact_start",
    "propagate_zoh", "push_terms", "simulate", "SimulationParams", "StepRecord", "SwingPhase", "swing_phase", "ZohPath",
]

RTOL = 1e-10
"""Relative tolerance of the swing-phase integrator (DOP853): the run is then accurate to ~1e-9,
far below anything compared with MuJoCo, and steps still take tens of milliseconds."""
ATOL = 1e-11
"""Absolute tolerance of the integrator [rad, rad/s]."""

HIP_MIN_HEIGHT_FRACTION = 0.5
"""Fall when the hip is lower than this fraction of the leg length above the stance foot."""
STANCE_ANGLE_MAX = 1.2
"""Fall when |q1| exceeds this [rad] (about 69 degrees from vertical)."""
TORSO_TILT_MAX = 0.5 * math.pi
"""Fall when the torso is further than this from upright [rad] (below horizontal)."""

PROPAGATE_MAX_CALLS = 20000
"""Right-hand-side evaluations allowed per control interval in ``propagate_zoh`` (a healthy
millisecond takes ~50): more means the state diverged and the integrator is stalling."""

MIN_STEP_FRACTION = 0.05
"""A step that ends with the swing foot less than this fraction of r ahead of the stance foot
is a fall: the foot struck the ground at mid-stance instead of stepping."""

GUARDS = ("foot_height", "phase")
"""The step-ending guards of ``SimulationParams.guard`` (see the module docstring)."""
CONTACT_VIOLATIONS = ("stop", "record")
"""What ``SimulationParams.contact_violation`` does when the stance foot pulls or slips."""


@dataclass(frozen=True)
class SimulationParams:
    """Settings of one full-order simulation.

    steps: number of steps (impact plus swing phase), 1 to ``limits.MAX_STEPS``.
    guard: ``"foot_height"`` or ``"phase"``.
    start: ``"fixed_point"`` or a pre-impact velocity dq1- [rad/s] on the manifold.
    contact_violation: ``"stop"`` ends the run as a fall when the stance foot would pull on the
      ground or slip (normal force < 0, friction cone left, impulse outside the cone);
      ``"record"`` only records it (to reproduce the seed, whose model is pinned).
    mu: friction coefficient used by those checks (dimensionless).
    max_step_time: a step longer than this [s] ends the run ("time limit").
    sample_dt: spacing of the recorded trajectory samples [s].

    Raises ``ParameterError`` (a ``SpecError``) naming the field (``"steps"``,
    ``"start.dq1_minus"``) for a value of the wrong type or outside ``limits.BOUNDS``.
    """

    steps: int = 10
    guard: str = "foot_height"
    start: str | float = "fixed_point"
    contact_violation: str = "stop"
    mu: float = 0.6
    max_step_time: float = 3.0
    sample_dt: float = 1e-3

    def __post_init__(self) -> None:
        if isinstance(self.steps, bool) or not isinstance(self.steps, int) or self.steps < 1:
            raise ParameterError("steps", f"must be a positive integer, got {self.steps!r}")
        limits.check(self.steps, "simulation.steps", "steps")
        if self.guard not in GUARDS:
            raise ParameterError("guard", f"must be one of {', '.join(GUARDS)}, got {self.guard!r}")
        if self.contact_violation not in CONTACT_VIOLATIONS:
            choices = " or ".join(repr(c) for c in CONTACT_VIOLATIONS)  # 'stop' or 'record'
            raise ParameterError("contact_violation", f"must be {choices}, got {self.contact_violation!r}")
        for name in ("mu", "max_step_time", "sample_dt"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ParameterError(name, f"must be a positive number, got {value!r}")
            limits.check(value, f"simulation.{name}", name)
        if self.start != "fixed_point" and not (
            isinstance(self.start, (int, float)) and math.isfinite(self.start) and self.start != 0
        ):
            raise ParameterError(
                "start", f"must be \"fixed_point\" or {{\"dq1_minus\": non-zero number}}, got {self.start!r}"
            )
        if not isinstance(self.start, str):  # a str here is "fixed_point" (any other was refused above)
            limits.check(self.start, "rate", "start.dq1_minus")


@dataclass(frozen=True)
class StepRecord:
    """One step: the impact that starts it and the swing phase that follows (SI units)."""

    index: int  # 1 for the first step
    t_start: float  # [s] time of the impact that starts it
    q_minus_before: np.ndarray  # (3,) [rad] pre-impact state that started the step
    dq_minus_before: np.ndarray  # (3,) [rad/s]
    impulse: np.ndarray  # (2,) [N s] on the new stance foot
    energy_loss_J: float  # [J] kinetic energy lost in the impact
    old_foot_lift_velocity: float  # [m/s] vertical velocity of the trailing foot after impact
    stance_foot_world: np.ndarray  # (2,) [m] new stance foot position in the world
    stance_foot_drop_m: float  # how far the new stance foot is below the old one [m]
    duration: float  # [s] nan if the step did not finish
    q_minus: np.ndarray | None  # (3,) [rad] pre-impact state that ends it, None if it did not finish
    dq_minus: np.ndarray | None  # (3,) [rad/s], None if it did not finish
    cost_u2: float  # int ||u||^2 dt over the swing phase [N^2 m^2 s]
    peak_motor_torque: np.ndarray  # (2,) [N m] (stance hip, swing hip)
    min_normal_force: float  # [N]
    max_friction_ratio: float  # max |Ft| / Fn (dimensionless)
    scuff_depth_m: float  # deepest swing-foot penetration before it passes the stance foot [m]


@dataclass(frozen=True)
class HybridResult:
    """A full-order run: per-step records, a sampled trajectory, and how it ended."""

    steps: list[StepRecord]
    t: np.ndarray  # (n,) [s]
    q: np.ndarray  # (n, 3) [rad]
    dq: np.ndarray  # (n, 3) [rad/s]
    u: np.ndarray  # (n, 2) [N m] on (q2, q3)
    motor_torque: np.ndarray  # (n, 2) [N m] (stance hip, swing hip)
    y: np.ndarray  # (n, 2) [rad]
    dy: np.ndarray  # (n, 2) [rad/s]
    ground_force: np.ndarray  # (n, 2) [N] (tangential, normal) on the stance foot
    stance_foot_world: np.ndarray  # (n, 2) [m]
    step_index: np.ndarray  # (n,) int, the StepRecord.index of each sample
    fell: bool
    fall_reason: str | None  # "step k: why", None if it walked every step
    violations: list[str] = field(default_factory=list)  # contact violations, one line each

    @property
    def steps_completed(self) -> int:
        """Steps that reached their pre-impact state (``q_minus`` not None)."""
        return sum(1 for s in self.steps if s.q_minus is not None)


class _Singular(Exception):
    """The closed loop's decoupling matrix is singular at a state (the law is undefined there)."""


class _Stalled(Exception):
    """An integration took more right-hand-side calls than PROPAGATE_MAX_CALLS (it diverges)."""


@dataclass(frozen=True)
class SwingPhase:
    """One integrated swing phase (``swing_phase``).

    Fields:
      t: (n,) [s] sample times, both end points included.
      x: (n, 6) [rad, rad/s] rows (q, dq).
      end: "guard", "fall" or "time limit".
      reason: why it fell or timed out, None at the guard.
      scuff_depth: [m] the deepest the swing foot went below the ground before mid-stance.
    """

    t: np.ndarray
    x: np.ndarray
    end: str
    reason: str | None
    scuff_depth: float

    def as_dict(self) -> dict:
        """The fields as a dict (``t``, ``x``, ``end``, ``reason``, ``scuff_depth``)."""
        return {"t": self.t, "x": self.x, "end": self.end, "reason": self.reason, "scuff_depth": self.scuff_depth}


@dataclass(frozen=True)
class ZohPath:
    """The pinned closed loop carried through a sampled-data controller (``propagate_zoh``),
    sampled at t0, every tick and t1 (m samples).

    Fields:
      t: (m,) [s]; q: (m, 3) [rad]; dq: (m, 3) [rad/s];
      u: (m, 2) [N m], ``u[i]`` the input held up to ``t[i]`` (``u[0]`` = u0).
    """

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    u: np.ndarray

    def as_dict(self) -> dict:
        """The fields as a dict (``t``, ``q``, ``dq``, ``u``)."""
        return {"t": self.t, "q": self.q, "dq": self.dq, "u": self.u}


def push_terms(t: np.ndarray, q: np.ndarray, push, params: BipedParams) -> tuple[np.ndarray, np.ndarray]:
    """A horizontal push on the torso's point mass: ``push = (t_start [s], duration [s], force [N])``.

    Returns, per sample (t (n,), q (n, 3)), the acceleration it adds to the pinned model,
    ``D^-1 J_torso' (F, 0)`` (n, 3), and the force itself (n, 2) (zero outside the window). The
    control law does not know about it: it is a disturbance.

    Args:
      t: (n,) [s] sample times (a scalar is one sample).
      q: (n, 3) [rad] configurations.
      push: ``(t_start [s], duration [s], force_x [N])``, or None (no force).
      params: the biped.
    Returns:
      ``(ddq_extra (n, 3) [rad/s^2], force (n, 2) [N] (x, y; y is zero))``.
    """
    t = np.atleast_1d(np.asarray(t, dtype=float))
    q = np.asarray(q, dtype=float).reshape(len(t), 3)
    force = np.zeros((len(t), 2))
    if push is not None:
        t0, dur, fx = push
        force[(t >= t0) & (t < t0 + dur), 0] = fx
    jt = kinematics.jacobians(q, params)["torso"]  # (n, 2, 3)
    gen = np.einsum("nij,ni->nj", jt, force)
    return np.linalg.solve(dynamics.mass_matrix(q, params), gen[..., None])[..., 0], force


def closed_loop_rhs(law: ControlLaw, push=None):
    """f(t, x) of the closed loop, x = (q, dq) (6,), on the fast scalar control path
    (with an optional push on the torso, see ``push_terms``).

    Args:
      law: the control law (and its biped).
      push: ``(t_start [s], duration [s], force_x [N])``, or None.
    Returns:
      ``rhs(t [s], x (6,) [rad, rad/s]) -> [dq (3) [rad/s], ddq (3) [rad/s^2]]`` (a list of 6),
      which raises an internal exception when |det L_g L_f h| < DECOUPLING_MIN_DET.
    """
    params = law.params

    def rhs(t, x):
        out = law.evaluate(x[0], x[1], x[2], x[3], x[4], x[5])
        if abs(out.det) < DECOUPLING_MIN_DET:
            raise _Singular
        if push is not None and push[0] <= t < push[0] + push[1]:
            extra = push_terms(np.array([t]), np.asarray(x[:3]), push, params)[0][0]
            return [x[3], x[4], x[5], out.ddq1 + extra[0], out.ddq2 + extra[1], out.ddq3 + extra[2]]
        return [x[3], x[4], x[5], out.ddq1, out.ddq2, out.ddq3]

    return rhs


def _event(fn, terminal=True, direction=0.0):
    fn.terminal = terminal
    fn.direction = direction
    return fn


def _fall_events(gait: BezierGait):
    """(event, reason) pairs that end a swing phase as a fall."""
    sgn = math.copysign(1.0, gait.delta_theta)
    return [
        (_event(lambda t, x: math.cos(x[0]) - HIP_MIN_HEIGHT_FRACTION, direction=-1), "hip too low"),
        (_event(lambda t, x: STANCE_ANGLE_MAX - abs(x[0]), direction=-1), "stance leg angle out of range"),
        (_event(lambda t, x: TORSO_TILT_MAX - abs(x[0] + x[2] - math.pi), direction=-1), "torso fell over"),
        (_event(lambda t, x: sgn * x[3], direction=-1), "stance leg stopped and fell back"),
    ]


def pre_impact_start(gait: BezierGait, dq1_minus: float) -> tuple[np.ndarray, np.ndarray]:
    """A pre-impact state on the manifold at theta-: q = Phi(theta-), dq = Phi'(theta-) dq1-.

    Args:
      gait: the gait.
      dq1_minus: pre-impact stance-leg rate [rad/s].
    Returns:
      ``(q (3,) [rad], dq (3,) [rad/s])``.
    """
    theta = np.asarray(gait.theta_minus)
    return gait.configuration(theta), gait.configuration_derivative(theta) * dq1_minus


def swing_phase(
    gait: BezierGait,
    gains: ControllerParams,
    params: BipedParams,
    sim: SimulationParams,
    q0: np.ndarray,
    dq0: np.ndarray,
    t0: float = 0.0,
    push=None,
    sample_dt: float | None = None,
) -> SwingPhase:
    """Integrate one swing phase from (q0, dq0) until the guard or a fall (``push``: see
    ``push_terms``; the integration restarts at its start and end, where the force jumps).
    ``sample_dt`` overrides ``sim.sample_dt`` (the Poincaré map records no samples: 10 s).

    Returns a ``SwingPhase``: ``t``, ``x`` samples (including both end points), ``end``
    ("guard", "fall" or "time limit"), ``reason`` and ``scuff_depth``.

    Args:
      gait, gains, params: the gait, PD gains and biped.
      sim: the simulation settings (guard, max_step_time, sample_dt).
      q0: (3,) [rad] post-impact configuration.
      dq0: (3,) [rad/s] post-impact velocity.
      t0: start time [s].
      push: ``(t_start [s], duration [s], force_x [N])``, or None.
      sample_dt: sample spacing [s], or None for ``sim.sample_dt``.
    Returns:
      ``SwingPhase(t (n,) [s], x (n, 6) [rad, rad/s] rows (q, dq), end, reason (None at the
      guard), scuff_depth [m])``.
    """
    rhs = closed_loop_rhs(ControlLaw(gait, gains, params), push)
    edges = [] if push is None else [push[0], push[0] + push[1]]
    falls = _fall_events(gait)
    fall_fns = [e for e, _ in falls]
    t_end = t0 + sim.max_step_time
    x = np.concatenate([q0, dq0])
    segments = []
    if sim.guard == "foot_height":
        passed = _event(lambda t, x: kinematics.swing_foot(x[:3], params)[0], direction=1)
        land = _event(lambda t, x: kinematics.swing_foot(x[:3], params)[1], direction=-1)
        segments = [("pass", passed), ("land", land)]
        if kinematics.swing_foot(q0, params)[0] > 0:  # already ahead (off-nominal start)
            segments = [("land", land)]
    else:
        segments = [("land", _event(lambda t, x: gait.phase(x[0]) - 1.0, direction=1))]

    ts, xs = [np.array([t0])], [x[:, None]]
    for fn, reason in falls:
        if fn(t0, x) < 0:
            return _phase_result(ts, xs, "fall", reason, 0.0)
    scuff = 0.0
    t = t0
    for name, guard in segments:
        first = len(xs)
        while True:  # up to the next push edge, if the force jumps before the event
            stop = min([e for e in edges if e > t] + [t_end])
            dt = sim.sample_dt if sample_dt is None else sample_dt
            grid = t + dt * np.arange(1, int((stop - t) / dt))
            grid = grid[(grid > t) & (grid < stop)]
            try:
                sol = solve_ivp(
                    rhs, (t, stop), x, method="DOP853", rtol=RTOL, atol=ATOL, events=[guard, *fall_fns], t_eval=grid
                )
            except _Singular:
                return _phase_result(ts, xs, "fall", "decoupling matrix singular", scuff)
            if sol.status == 0 and stop < t_end:  # reached the push edge: continue from there
                ts.append(np.asarray(sol.t, dtype=float).reshape(-1))
                xs.append(np.asarray(sol.y, dtype=float).reshape(6, -1))
                t, x = stop, sol.y[:, -1]
                ts.append(np.array([t]))
                xs.append(x[:, None])
                continue
            break
        ts.append(np.asarray(sol.t, dtype=float).reshape(-1))
        xs.append(np.asarray(sol.y, dtype=float).reshape(6, -1))
        if name == "pass":
            depth = -kinematics.swing_foot(np.concatenate(xs[first:], axis=1)[:3].T, params)[:, 1]
            scuff = max(scuff, float(np.max(depth, initial=0.0)))
        if sol.status == -1:
            return _phase_result(ts, xs, "fall", f"integrator failed: {sol.message}", scuff)
        if sol.status == 0:
            return _phase_result(ts, xs, "time limit", f"step longer than {sim.max_step_time} s", scuff)
        # which terminal event fired
        fired = next(k for k, t_ev in enumerate(sol.t_events) if len(t_ev))
        t, x = float(sol.t_events[fired][-1]), sol.y_events[fired][-1]
        ts.append(np.array([t]))
        xs.append(x[:, None])
        if fired != 0:
            return _phase_result(ts, xs, "fall", falls[fired - 1][1], scuff)
    return _phase_result(ts, xs, "guard", None, scuff)


def _phase_result(ts, xs, end, reason, scuff) -> SwingPhase:
    t = np.concatenate(ts)
    x = np.concatenate(xs, axis=1).T
    keep = np.concatenate([[True], np.diff(t) > 0])  # drop duplicated event points
    return SwingPhase(t=t[keep], x=x[keep], end=end, reason=reason, scuff_depth=scuff)


def _contact_violation(grf: np.ndarray, mu: float) -> tuple[int, str] | None:
    """First sample index where the ground force pulls or leaves the friction cone, with why."""
    pulls = grf[:, 1] < 0
    slips = np.abs(grf[:, 0]) > mu * grf[:, 1]
    bad = pulls | slips
    if not np.any(bad):
        return None
    i = int(np.argmax(bad))
    if pulls[i]:
        return i, f"negative normal force {grf[i, 1]:.1f} N (the stance foot would lift off)"
    return i, f"ground force outside the friction cone, |Ft|/Fn = {abs(grf[i, 0]) / grf[i, 1]:.2f} > mu = {mu:g}"


def simulate(
    gait: BezierGait,
    params: BipedParams,
    gains: ControllerParams,
    sim: SimulationParams,
    q_minus: np.ndarray,
    dq_minus: np.ndarray,
    progress=None,
    push=None,
) -> HybridResult:
    """Walk ``sim.steps`` steps starting with an impact at the pre-impact state (q-, dq-).

    ``push``: an optional disturbance on the torso, ``(t_start [s], duration [s], force_x [N])``
    (``push_terms``); the recorded ground force accounts for it.

    Contact is checked on the recorded samples (every ``sim.sample_dt``): a negative normal
    force or a force outside the friction cone is a violation, and with
    ``contact_violation="stop"`` it ends the run as a fall at the first violating sample.
    ``progress(k, n)``, if given, is called after each step.

    Args:
      gait, params, gains: the gait, biped and PD gains.
      sim: the simulation settings.
      q_minus: (3,) [rad] pre-impact configuration of the first impact.
      dq_minus: (3,) [rad/s] pre-impact velocity.
      progress: ``progress(steps_done, sim.steps)``, or None.
      push: ``(t_start [s], duration [s], force_x [N])``, or None.
    Returns:
      ``HybridResult``; a fall ends the run (``fell``, ``fall_reason``) instead of raising.
    """
    q_minus = np.asarray(q_minus, dtype=float)
    dq_minus = np.asarray(dq_minus, dtype=float)
    steps: list[StepRecord] = []
    t_all, x_all, k_all, foot_all = [], [], [], []
    violations: list[str] = []
    foot_world = np.zeros(2)
    t = 0.0
    fell, reason = False, None
    stop = sim.contact_violation == "stop"
    min_step = MIN_STEP_FRACTION * params.r
    for k in range(sim.steps):
        det = impact.impact_details(q_minus, dq_minus, params)
        foot_rel = kinematics.swing_foot(q_minus, params)
        foot_world = foot_world + foot_rel
        end_reason = None
        if not (det.impulse[1] > 0 and abs(det.impulse[0]) <= sim.mu * det.impulse[1]):
            end_reason = f"impact impulse outside the friction cone (F = {det.impulse.round(3).tolist()} N s)"
        phase = swing_phase(gait, gains, params, sim, det.q_plus, det.dq_plus, t, push)
        ts, xs = phase.t, phase.x
        out = control(gait, gains, xs[:, :3], xs[:, 3:], params)
        ddq = dynamics.forward_dynamics(xs[:, :3], xs[:, 3:], out.u, params)
        if push is not None:
            extra, force = push_terms(ts, xs[:, :3], push, params)
            ddq = ddq + extra
        grf = dynamics.ground_reaction_force(xs[:, :3], xs[:, 3:], ddq, params)
        if push is not None:
            grf = grf - force
        finished = phase.end == "guard"
        if end_reason is not None:
            violations.append(f"step {k + 1}: {end_reason}")
        bad = _contact_violation(grf, sim.mu)
        if bad is not None:
            violations.append(f"step {k + 1} at t = {ts[bad[0]]:.3f} s: {bad[1]}")
            if stop:
                end_reason = end_reason or bad[1]
                cut = max(bad[0], 1) + 1
                ts, xs, grf = ts[:cut], xs[:cut], grf[:cut]
                finished = False
        if stop and end_reason is not None:
            finished = False
        if finished and kinematics.swing_foot(xs[-1, :3], params)[0] < min_step:
            x_mm = float(kinematics.swing_foot(xs[-1, :3], params)[0]) * 1000
            where = ("as it passed the stance foot, the legs aligned" if abs(x_mm) < 1.0
                     else f"{abs(x_mm):.1f} mm {'ahead of' if x_mm > 0 else 'behind'} the stance foot")
            end_reason = (
                f"the swing foot struck the ground at mid-stance, {where}, before the step's end: "
                "the gait puts it below the ground once the legs have passed"
            )
            finished = False
        u_used = out.u[: len(ts)]
        steps.append(
            StepRecord(
                index=k + 1,
                t_start=t,
                q_minus_before=q_minus,
                dq_minus_before=dq_minus,
                impulse=det.impulse,
                energy_loss_J=det.energy_loss,
                old_foot_lift_velocity=float(det.old_stance_foot_velocity[1]),
                stance_foot_world=foot_world.copy(),
                stance_foot_drop_m=float(-foot_rel[1]),
                duration=float(ts[-1] - ts[0]) if finished else math.nan,
                q_minus=xs[-1, :3] if finished else None,
                dq_minus=xs[-1, 3:] if finished else None,
                cost_u2=float(np.trapezoid(np.sum(u_used**2, axis=1), ts)) if len(ts) > 1 else 0.0,
                peak_motor_torque=np.max(np.abs(u_used @ dynamics.MOTOR_FROM_U.T), axis=0),
                min_normal_force=float(np.min(grf[:, 1])),
                max_friction_ratio=float(np.max(np.abs(grf[:, 0]) / np.maximum(grf[:, 1], 1e-12))),
                scuff_depth_m=phase.scuff_depth,
            )
        )
        t_all.append(ts)
        x_all.append(xs)
        k_all.append(np.full(len(ts), k + 1))
        foot_all.append(np.tile(foot_world, (len(ts), 1)))
        if progress is not None:
            progress(k + 1, sim.steps)
        if not finished:
            fell, reason = True, f"step {k + 1}: {end_reason or phase.reason}"
            break
        t = float(ts[-1])
        q_minus, dq_minus = xs[-1, :3], xs[-1, 3:]
    t_arr = np.concatenate(t_all)
    x_arr = np.concatenate(x_all)
    out = control(gait, gains, x_arr[:, :3], x_arr[:, 3:], params)
    ddq = dynamics.forward_dynamics(x_arr[:, :3], x_arr[:, 3:], out.u, params)
    push_force = np.zeros((len(t_arr), 2))
    if push is not None:
        extra, push_force = push_terms(t_arr, x_arr[:, :3], push, params)
        ddq = ddq + extra
    return HybridResult(
        steps=steps,
        t=t_arr,
        q=x_arr[:, :3],
        dq=x_arr[:, 3:],
        u=out.u,
        motor_torque=out.motor_torque,
        y=out.y,
        dy=out.dy,
        ground_force=dynamics.ground_reaction_force(x_arr[:, :3], x_arr[:, 3:], ddq, params) - push_force,
        stance_foot_world=np.concatenate(foot_all),
        step_index=np.concatenate(k_all),
        fell=fell,
        fall_reason=reason,
        violations=violations,
    )


def propagate_zoh(
    law: ControlLaw,
    q0: np.ndarray,
    dq0: np.ndarray,
    t0: float,
    t1: float,
    tick_times: np.ndarray,
    u0,
    tick_inputs: np.ndarray | None = None,
) -> ZohPath:
    """The pinned closed loop from (q0, dq0) at t0 to t1 with the control held between ticks.

    ``u0`` (2,) is the input held from t0 to the first tick; at each of ``tick_times`` in
    (t0, t1) the law is evaluated on the state and held, or, with ``tick_inputs`` (one (2,)
    row per tick time), that recorded input is held instead (open loop). This is the analytic counterpart of a
    sampled-data controller (used to carry an ideal post-impact state through the same control
    updates as the MuJoCo twin). Returns a ``ZohPath`` (t, q, dq, u) sampled at t0, every tick, t1.

    Args:
      law: the control law (and its biped).
      q0: (3,) [rad] configuration at t0.
      dq0: (3,) [rad/s] velocity at t0.
      t0, t1: start and end times [s].
      tick_times: (k,) [s] control updates (only those in (t0, t1) count).
      u0: (2,) [N m] input held until the first tick.
      tick_inputs: None, or (k, 2) [N m] recorded inputs, one per tick time.
    Returns:
      ``ZohPath(t (m,) [s], q (m, 3) [rad], dq (m, 3) [rad/s], u (m, 2) [N m])`` with m the
      number of ticks in (t0, t1) plus 2; ``u[i]`` is the input held up to ``t[i]`` (``u[0]`` = u0).
      Raises ``FloatingPointError`` when the integration diverges.
    """
    tick_times = np.asarray(tick_times, dtype=float)
    keep = (tick_times > t0) & (tick_times < t1)
    ticks = list(tick_times[keep])
    recorded = None if tick_inputs is None else np.asarray(tick_inputs, dtype=float)[keep]
    bounds_ = [t0, *ticks, t1]
    x = np.concatenate([q0, dq0]).astype(float)
    u = (float(u0[0]), float(u0[1]))
    ts, xs, us = [t0], [x.copy()], [u]
    for k in range(len(bounds_) - 1):
        if k > 0 and recorded is not None:
            u = (float(recorded[k - 1, 0]), float(recorded[k - 1, 1]))
        elif k > 0:
            out = law.evaluate(*x)
            u = (out.u2, out.u3)

        calls = [0]

        def rhs(_t, y, u=u, calls=calls):  # this interval's hold and call count, bound now
            calls[0] += 1
            if calls[0] > PROPAGATE_MAX_CALLS:
                raise _Stalled
            return [y[3], y[4], y[5], *law.accelerations(*y, *u)]

        a, b = bounds_[k], bounds_[k + 1]
        if b > a:
            try:
                sol = solve_ivp(rhs, (a, b), x, method="DOP853", rtol=RTOL, atol=ATOL)
            except _Stalled:
                raise FloatingPointError("propagate_zoh: the pinned model diverged (integrator stalled)") from None
            if sol.status < 0 or not np.all(np.isfinite(sol.y[:, -1])):
                raise FloatingPointError(f"propagate_zoh: {sol.message}")
            x = sol.y[:, -1]
        ts.append(b)
        xs.append(x.copy())
        us.append(u)
    x_arr = np.array(xs)
    return ZohPath(t=np.array(ts), q=x_arr[:, :3], dq=x_arr[:, 3:], u=np.array(us))
