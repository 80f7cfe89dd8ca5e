"""Upper and lower bounds on every count, duration, rate and size a gait or sweep file can set:
what this program can do in memory and time on one machine, and what keeps its arithmetic
finite. A value outside gets one line naming the field and the limit (exit 2), before any work.

Each bound is ``(low, high, reason)``; ``None`` is no bound on that side. Only the standard
library is imported (the command line checks ``--steps`` before its heavy imports).
"""

from __future__ import annotations

__all__ = [
    "BOUNDS", "MAX_ANALYTIC_SAMPLES", "MAX_FILE_BYTES", "MAX_INT_DIGITS", "MAX_JSON_DEPTH",
    "MAX_ABLATION_WALL_S", "MAX_PHYSICS_STEPS", "MAX_STEPS", "MAX_SUBSTEPS", "MAX_SWEEP_POINTS", "MAX_VIDEO_FRAMES", "check",
    "describe",
]

MAX_STEPS = 1000
"""Steps of one walk (analytic or MuJoCo): about 12 simulated minutes of the example gait."""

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
"""The ablation ladder's estimated wall time (``engine.ablation.estimate_cost``) one run may
ask for [s]: walks that would take longer are refused before any work."""
MAX_ANALYTIC_SAMPLES = 2.0e7
"""Recorded samples of the analytic walk (steps x period / sample_dt): about 2 GB of arrays."""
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


def describe(key: str) -> str:
    low, high, reason = BOUNDS[key]
    return reason


def check(value: float, key: str, path: str | None = None) -> None:
    """SpecError when ``value`` is outside BOUNDS[key]; the message names ``path`` (default key)."""
    from .errors import SpecError

    low, high, reason = BOUNDS[key]
    where = path or key
    if (low is not None and value < low) or (high is not None and value > high):
        lo = "" if low is None else f"{low:g}"
        hi = "" if high is None else f"{high:g}"
        raise SpecError(f"{where}: {value:g} is outside the supported range [{lo}, {hi}] ({reason})")
