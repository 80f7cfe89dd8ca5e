"""One MuJoCo footstrike: its record, how it starts, and when its transient is over.

A footstrike starts at the first physics state in which the enabled swing foot's sphere is
below the ground (the state in which MuJoCo generates its contact). Its pre-impact state is
the last fine-logged state before that; the state interpolated between the two to the instant
the foot reaches the ground is the Poincaré section of the MuJoCo walk (``qpos_guard``).
The transient ends at the first local minimum of the new foot's contact-point speed after
first contact (``advance_transient``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "FINE_KEYS", "TRANSIENT_MAX_TIMECONSTS", "TRANSIENT_MIN_S", "TRANSIENT_SPEED_FRACTION",
    "advance_transient", "begin", "fine_fields", "FootStrike", "Recorder",
]

TRANSIENT_SPEED_FRACTION = 0.001
"""A footstrike transient is over at the latest when the new foot's contact point moves slower
than this fraction of its approach speed (see ``advance_transient`` and docs/metrics.md)."""
TRANSIENT_MIN_S = 2e-4
"""Earliest end of a transient after first contact [s] (a few physics steps)."""
TRANSIENT_MAX_TIMECONSTS = 25.0
"""Latest end of a transient, in solref time constants (then compared as it is, flagged)."""
FINE_KEYS = ("tick", "t", "qpos", "qvel", "ctrl", "contact", "dist", "cvel", "energy", "force")
"""What the fine log keeps of each physics step around a footstrike."""


@dataclass
class Recorder:
    """A column store of per-sample logs (numpy arrays on demand)."""

    columns: dict[str, list] = field(default_factory=dict)

    def arrays(self) -> dict[str, np.ndarray]:
        """Each column as an array, samples first: e.g. ``t`` (n,) [s], ``qpos`` (n, nq),
        ``force`` (n, 2 legs, 2) [N] for a fine log (``FINE_KEYS``)."""
        return {k: np.asarray(v) for k, v in self.columns.items()}

    @staticmethod
    def from_rows(rows: list[dict]) -> "Recorder":
        """A recorder holding ``rows`` (dicts with the same keys), added in order."""
        rec = Recorder()
        if rows:
            rec.columns = {k: [r[k] for r in rows] for k in rows[0]}
        return rec

    def __len__(self) -> int:
        return len(next(iter(self.columns.values()))) if self.columns else 0


@dataclass
class FootStrike:
    """One footstrike in MuJoCo, with the fine log around it (every physics step)."""

    index: int
    new_leg: int  # 0 = a, 1 = b
    t_pre: float  # last state before the new foot's first contact [s]
    qpos_pre: np.ndarray
    qvel_pre: np.ndarray
    ctrl_pre: np.ndarray
    t_contact: float  # first state with the contact
    fine: Recorder = field(default_factory=Recorder)
    t_transient_end: float | None = None
    transient_capped: bool = False
    t_old_liftoff: float | None = None
    old_liftoff_velocity: float | None = None  # [m/s] vertical velocity of the old foot's tip then
    approach_speed: float = 0.0  # [m/s] new foot contact-point speed just before contact
    rebounds: int = 0  # times the new stance foot left the ground again during its stance
    done: bool = False
    last_speed: tuple[float, float] | None = None  # (t, contact-point speed) of the previous fine sample
    qpos_guard: np.ndarray | None = None  # state interpolated to the instant the new foot reaches the
    qvel_guard: np.ndarray | None = None  # ground: the Poincaré section of the MuJoCo walk


def begin(index: int, leg: int, pre: dict, sample: dict, swing_height: float) -> FootStrike:
    """The footstrike of foot ``leg`` first in contact at ``sample``; ``pre`` is the last
    fine-logged state before it (``sample`` itself when there is none), ``swing_height`` the
    foot sphere's height at ``sample`` (negative: below the ground)."""
    strike = FootStrike(
        index=index,
        new_leg=leg,
        t_pre=pre["t"],
        qpos_pre=np.array(pre["qpos"]),
        qvel_pre=np.array(pre["qvel"]),
        ctrl_pre=np.array(pre["ctrl"]),
        t_contact=sample["t"],
        approach_speed=math.hypot(*pre["cvel"][leg]),
    )
    b0, b1 = pre["dist_swing"], swing_height
    lam = b0 / (b0 - b1) if pre is not sample and b0 > 0 else 1.0
    q0, q1, v0, v1 = strike.qpos_pre, np.array(sample["qpos"]), strike.qvel_pre, np.array(sample["qvel"])
    strike.qpos_guard = q0 + lam * (q1 - q0)
    strike.qvel_guard = v0 + lam * (v1 - v0)
    return strike


def advance_transient(strike: FootStrike, sample: dict, transient_max: float) -> None:
    """Decide when the transient of a footstrike is over.

    It ends at the first local minimum of the new foot's contact-point speed after first
    contact, the instant the foot comes to rest. This is the moment a plastic impact idealizes.
    A soft contact comes back out of its penetration afterwards, slowly when overdamped and as
    a rebound when underdamped. The transient also ends if the speed falls below
    TRANSIENT_SPEED_FRACTION of the approach speed, or at the cap ``transient_max``.
    """
    if strike.t_transient_end is not None:
        return
    leg = strike.new_leg
    elapsed = sample["t"] - strike.t_contact
    speed = math.hypot(*sample["cvel"][leg])
    prev = strike.last_speed
    strike.last_speed = (sample["t"], speed)
    if elapsed < TRANSIENT_MIN_S or not sample["contact"][leg]:
        return
    if prev is not None and speed > prev[1]:
        strike.t_transient_end = prev[0]
    elif speed <= TRANSIENT_SPEED_FRACTION * max(strike.approach_speed, 1e-6):
        strike.t_transient_end = sample["t"]
    elif elapsed >= transient_max:
        strike.t_transient_end = sample["t"]
        strike.transient_capped = True


def fine_fields(sample: dict) -> dict:
    """What the fine log keeps of a physics-step sample (``FINE_KEYS``, in SI units)."""
    return {k: sample[k] for k in FINE_KEYS}
