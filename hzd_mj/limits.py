"""Upper and lower bounds on every count, duration, rate and size a gait or sweep file can set:
what this program can do in memory and time on one machine, and what keeps its arithmetic
finite. A value outside gets one line naming the field and the limit (exit 2), before any work.

Each bound is ``(low, high, reason)``; ``None`` is no bound on that side. Only the standard
library is imported (the command line checks ``--steps`` before its heavy imports).
"""

from __future__ import annotations

__all__ = [
    "BOUNDS", "MAX_ANALYTIC_SAMPLES", "MAX_BEZIER_DEGREE", "MAX_FILE_BYTES", "MAX_INT_DIGITS", "MAX_JSON_DEPTH",
    "MAX_ABLATION_WALL_S", "MAX_KD_DT", "MAX_KP_DT", "MAX_PHYSICS_STEPS", "MAX_ROUNDOFF_WALKS", "MAX_STEPS", "MIN_ROUNDOFF_WALKS", "MAX_SUBSTEPS", "MAX_SWEEP_POINTS",
    "MAX_VIDEO_FRAMES", "check", "check_sampled_gains", "describe",
]

MAX_STEPS = 1000
"""Steps of one walk (analytic or MuJoCo): about 12 simulated minutes of the example gait."""
MAX_ROUNDOFF_WALKS = 64
"""The most walks a round-off ensemble may ask for (``mujoco.roundoff_walks``)."""
MIN_ROUNDOFF_WALKS = 3
"""The fewest walks whose spread a round-off ensemble reports."""

BOUNDS: dict[str, tuple[float | None, float | None, str]] = {
    # the biped (SI units)
    "model.r": (0.05, 10.0, "a leg between 5 cm and 10 m"),
    "model.l": (0.01, 10.0, "a torso between 1 cm and 10 m"),
    "model.m": (1e-3, 1e4, "a leg mass between 1 g and 10 t"),
    "model.Mh": (1e-3, 1e4, "a hip mass between 1 g and 10 t"),
    "model.Mt": (1e-3, 1e4, "a torso mass between 1 g and 10 t"),
    "model.g": (0.1, 100.0, "gravity between 0.1 and 100 m/s^2"),
    # gait angles [rad] and rates [rad/s]
    "angle": (-20.0, 20.0, "an angle within +-20 rad (about three turns)"),
    "stance_angle": (-1.5, 1.5, "the stance leg within +-1.5 rad of vertical"),
    "rate": (-100.0, 100.0, "a joint rate within +-100 rad/s"),
    "step_length": (1e-3, None, "a step longer than 1 mm"),
    # the controller
    "controller.kp": (0.0, 1e6, "a proportional gain up to 1e6 1/s^2"),
    "controller.kd": (0.0, 1e4, "a derivative gain up to 1e4 1/s"),
    # the analytic simulation
    "simulation.steps": (1, MAX_STEPS, "at most 1000 steps"),
    "simulation.sample_dt": (1e-5, 0.1, "samples between 10 us and 0.1 s apart"),
    "simulation.max_step_time": (0.01, 60.0, "a step time limit between 10 ms and 60 s"),
    "simulation.mu": (1e-3, 10.0, "a friction coefficient between 0.001 and 10"),
    # the optimizer
    "gait.optimize.nodes": (6, 200, "6 to 200 collocation nodes"),
    "gait.optimize.max_iter": (1, 10000, "1 to 10000 SLSQP iterations"),
    "gait.optimize.mu": (1e-3, 10.0, "a friction coefficient between 0.001 and 10"),
    "gait.optimize.clearance_m": (0.0, 0.5, "a clearance from 0 to 0.5 m"),
    "gait.optimize.torque_limit_Nm": (1e-3, 1e5, "a torque limit from 1e-3 to 1e5 N m"),
    "gait.optimize.target_speed_mps": (1e-3, 100.0, "a target speed from 1 mm/s to 100 m/s"),
    "gait.optimize.min_momentum_ratio": (0.0, 1.0, "a ratio from 0 to 1"),
    # MuJoCo
    "mujoco.steps": (1, MAX_STEPS, "at most 1000 footstrikes"),
    "mujoco.timestep": (1e-6, 0.01, "a timestep between 1 us and 10 ms"),
    "mujoco.control_dt": (1e-5, 0.1, "a control period between 10 us and 0.1 s"),
    "mujoco.impratio": (1e-3, 1e3, "an impratio between 0.001 and 1000"),
    "mujoco.friction": (0.0, 10.0, "a friction coefficient from 0 to 10"),
    "mujoco.timeconst": (1e-6, 1.0, "a solref time constant between 1 us and 1 s"),
    "mujoco.dampratio": (1e-3, 1e3, "a solref damping ratio between 0.001 and 1000"),
    "mujoco.stiffness": (1e-3, 1e14, "a direct stiffness up to 1e14 1/s^2"),
    "mujoco.damping": (0.0, 1e8, "a direct damping up to 1e8 1/s"),
    "mujoco.solimp_width": (1e-9, 1.0, "a solimp width between 1 nm and 1 m"),
    "mujoco.solimp_power": (1.0, 100.0, "a solimp power from 1 to 100"),
    # the video
    "render.duration_s": (1e-3, 600.0, "at most 10 simulated minutes of video"),
    "render.slowmo_factor": (1.0, 5000.0, "a slow-down of at most 5000x"),
}

MAX_SUBSTEPS = 10000
"""Physics steps per control period (control_dt / timestep)."""
MAX_PHYSICS_STEPS = 2.0e8
"""MuJoCo physics steps of one run (estimated from the analytic period before the walk):
about 15 minutes at this machine's 4-5 us per step."""
MAX_ABLATION_WALL_S = 4 * 3600.0
"""The ablation ladder's estimated wall time (``engine.experiments.ablation.estimate_cost``) one run may
ask for [s]: walks that would take longer are refused before any work."""
MAX_ANALYTIC_SAMPLES = 2.0e6
"""Recorded samples of the analytic walk, as ``product.pipeline.check_budget`` estimates them
(steps x min(1.5 periods, max_step_time) / sample_dt). Measured on this machine, a run costs
about 85 us and 0.8 KB per recorded sample (integration, figures and report; 20 steps at
sample_dt 1e-5, 1.48e6 samples: 136 s, 1.29 GB peak), so the worst case allowed (2e6 samples)
finishes in about 3 minutes under about 1.8 GB. 1000 steps of the example gait at the default
sample_dt (1 ms) are 1.1e6."""
MAX_BEZIER_DEGREE = 20
"""Highest Bézier degree of ``gait.bezier`` (q2, q3 of at most 21 coefficients). The control
law evaluates the outputs in power form (``hzd.controller.ControlLaw``), whose round-off grows
like 3^M: about 1e-7 rad at degree 20 and 1e-3 rad at degree 30 for coefficients of 1 rad; the
binomials overflow a float beyond degree 1029."""
MAX_VIDEO_FRAMES = 60000
"""Frames of all videos of one run (duration x fps, slow motion included)."""
MAX_FILE_BYTES = 10_000_000
"""Largest gait or sweep file read [bytes]."""
MAX_SWEEP_POINTS = 100000
"""Points of one sweep file."""
MAX_JSON_DEPTH = 32
"""Deepest nesting of a gait or sweep file (the real ones nest 4 deep)."""
MAX_INT_DIGITS = 20
"""Longest integer literal accepted in a JSON file (Python refuses more than 4300)."""


MAX_KD_DT = 0.5
"""Largest ``kd x control_dt`` of the MuJoCo walk's held PD loop (the control law is evaluated
every ``mujoco.control_dt`` T and held). The held loop of a double integrator is stable only
for kd T < 2 and kp T < 2 kd. Measured on the example gait (kp 250, T = 1 ms, 4 footstrikes):
kd T = 0.3, 0.4, 0.5 walk; 0.6, 0.7, 1 diverge right after the first footstrike (MuJoCo's "Nan,
Inf or huge value in QACC", which resets the simulation). Within the bound a walk may still
fall (kd 5000 at T = 0.1 ms does, the torso over), but it ends. kd 1e4 needs T <= 5e-5 s."""
MAX_KP_DT = 0.1
"""Largest ``sqrt(kp) x control_dt`` (the loop's natural frequency times the hold). Measured
as above at T = 1 ms: 0.1 (kp 1e4) walks with kd 25; 0.25 diverges with kd 25 (the held loop's
kp T > 2 kd) and walks with kd 250; 0.5 and 1 diverge with kd 25. kp 1e6 needs T <= 1e-4 s."""


def check_sampled_gains(kp: tuple[float, ...], kd: tuple[float, ...], control_dt: float, where: str = "") -> None:
    """SpecError when a gain is too stiff for the zero-order hold at ``control_dt`` [s]
    (``MAX_KD_DT``, ``MAX_KP_DT``); the message names the gain, the product and both ways out,
    prefixed by ``where`` (a sweep point) when given.

    Args:
      kp: proportional gains [1/s^2].
      kd: derivative gains [1/s].
      control_dt: the control period [s].
      where: the message's prefix, or "" for none.
    """
    from .errors import SpecError

    prefix = f"{where}: " if where else ""
    for key, gains, bound, power in (("kd", kd, MAX_KD_DT, 1), ("kp", kp, MAX_KP_DT, 2)):
        for value in gains:
            rate = value ** (1 / power)  # kd [1/s], sqrt(kp) [1/s]
            if rate * control_dt > bound:
                unit = "kd x control_dt" if power == 1 else "sqrt(kp) x control_dt"
                raise SpecError(
                    f"{prefix}controller.{key}: {value:g} with mujoco.control_dt {control_dt:g} s is {unit} ="
                    f" {rate * control_dt:.3g}, more than {bound:g}, too stiff for the held control (the walk diverges);"
                    f" use {key} <= {(bound / control_dt) ** power:.3g} or mujoco.control_dt <= {bound / rate:.3g} s")


def describe(key: str) -> str:
    """The reason text of ``BOUNDS[key]`` (what the bound allows, in words with its units)."""
    low, high, reason = BOUNDS[key]
    return reason


def check(value: float, key: str, path: str | None = None) -> None:
    """``ParameterError`` (a ``SpecError``) when ``value`` is outside BOUNDS[key]; the message
    names ``path`` (default ``key``).

    The model and theory layers pass their own parameter's name as ``path`` (``"steps"``, with
    the key ``"simulation.steps"``), and the product re-raises the error at its gait-file path
    (``ParameterError.at``); the product's own checks pass the path itself.

    Args:
      value: the value, in the unit of its bound (SI: [m], [kg], [s], [rad], [rad/s], ...).
      key: a key of ``BOUNDS``.
      path: the name the message gives, or None for ``key``.
    """
    from .errors import ParameterError

    low, high, reason = BOUNDS[key]
    where = path or key
    if (low is not None and value < low) or (high is not None and value > high):
        lo = "" if low is None else f"{low:g}"
        hi = "" if high is None else f"{high:g}"
        raise ParameterError(where, f"{value:g} is outside the supported range [{lo}, {hi}] ({reason})")
