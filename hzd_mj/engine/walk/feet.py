"""The feet's contacts in one simulation's model, switched during a walk.

The swing foot's contact is off (contype = conaffinity = 0) until it has passed the stance
foot and is above the ground: the analytic model ignores the straight-legged mid-stance scuff,
and every dip of the disabled foot below the ground is counted as a graze. The old stance
foot is released (switched off) when it lifts after a footstrike, and the diagnostic switch
``old_foot_frictionless`` makes its contact normal-only meanwhile. A foot is in contact when
it is enabled and its sphere is below the ground: the condition under which MuJoCo generates
the contact (margin 0), decided before the physics step.
"""

from __future__ import annotations

import mujoco

from ..mujoco.mjcf import Indices

__all__ = ["Feet"]


class Feet:
    """The feet's contacts in one simulation's model: which are enabled (contype and
    conaffinity switched off and back), the diagnostic condim switch of the old stance foot,
    and the grazes of the disabled swing foot."""

    def __init__(self, model: mujoco.MjModel, idx: Indices, swing_enabled: bool):
        self.model, self.idx = model, idx
        self.contype0 = model.geom_contype.copy()
        self.conaff0 = model.geom_conaffinity.copy()
        self.condim0 = model.geom_condim.copy()
        self.enabled = [True, bool(swing_enabled)]
        self.enable(0, True)
        self.enable(1, self.enabled[1])
        self.grazes: list[dict] = []
        self._graze: dict | None = None

    def enable(self, leg: int, on: bool) -> None:
        """Switch leg ``leg``'s (0: a, 1: b) foot contact on (its compiled contype and
        conaffinity) or off (both 0)."""
        g = self.idx.foot_geom[leg]
        self.model.geom_contype[g] = self.contype0[g] if on else 0
        self.model.geom_conaffinity[g] = self.conaff0[g] if on else 0
        self.enabled[leg] = on

    def frictionless(self, leg: int, on: bool) -> None:
        """The old stance foot's contact normal-only (condim 1) while it is released."""
        g = self.idx.foot_geom[leg]
        self.model.geom_condim[g] = 1 if on else self.condim0[g]

    def restore(self) -> None:
        """Put every geom's contype, conaffinity and condim back as compiled (after a walk)."""
        self.model.geom_contype[:], self.model.geom_conaffinity[:] = self.contype0, self.conaff0
        self.model.geom_condim[:] = self.condim0

    def touching(self, fk, leg: int) -> bool:
        """An enabled foot whose sphere is below the ground: MuJoCo's contact condition."""
        return self.enabled[leg] and fk[leg][0] < 0.0

    def watch_swing(self, fk, stance: int, swing: int, t: float, step: int) -> None:
        """Count the disabled swing foot's dips below the ground; enable it once it has passed
        the stance foot and is above the ground."""
        below = fk[swing][0] < 0.0
        if below:
            depth = -fk[swing][0]
            if self._graze is None:
                self._graze = {"step": step, "t_start": t, "depth_m": depth}
                self.grazes.append(self._graze)
            self._graze["depth_m"] = max(self._graze["depth_m"], depth)
        else:
            self._graze = None
        if fk[swing][1] > fk[stance][1] and not below:
            self.enable(swing, True)
