"""A fourth engine for the registry's tests: MuJoCo's own physics behind the one-step interface
under another name ("mirror"), with a settings record of its own. It is the whole of what adding
an engine takes (tests/test_registry.py registers it for the duration of a test): its settings,
its ``ContactSim`` and its ``Engine`` entry; nothing in hzd_mj names it.

Its own setting ``timeconst`` is the contact's solref time constant [s] (damping ratio 10 as
the validation preset's), so a sweep over ``mirror_timeconst`` changes the walk's physics; at
the preset's values (timestep 2.5e-5 s, timeconst 1 ms, friction 1, foot radius 2 mm) the
mirror is the validation preset exactly, which is what the tests hold it to.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from hzd_mj.engine import registry
from hzd_mj.errors import SpecError

__all__ = ["MIRROR", "MirrorSettings", "MirrorSim"]


@dataclass(frozen=True)
class MirrorSettings:
    """The mirror's settings (SI): the three every engine has, and the contact's time constant."""

    timestep: float = 2.5e-5
    friction: float = 1.0
    foot_radius: float = 0.002
    timeconst: float = 0.001

    def __post_init__(self) -> None:
        for name in ("timestep", "friction", "foot_radius", "timeconst"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
                raise SpecError(f"mirror.{name}: must be a positive number, got {v!r}")
        if self.timeconst < 2 * self.timestep:
            raise SpecError(f"mirror.timeconst: at least two timesteps ({2 * self.timestep:g} s), got {self.timeconst:g} s")


def MirrorSim(params, settings: MirrorSettings):
    """MuJoCo's ``MujocoSim`` at the mirror's settings (the validation preset's contact otherwise)."""
    from hzd_mj.engine.contact.contact_sim import MujocoSim
    from hzd_mj.engine.settings import settings_from

    sim = MujocoSim(params, settings_from("validation", timestep=settings.timestep, friction=settings.friction,
                                          foot_radius=settings.foot_radius, solref=(settings.timeconst, 10.0)))
    sim.engine = "mirror"
    sim.version = f"mirror over {sim.version}"
    return sim


MIRROR = registry.Engine(
    name="mirror", label="Mirror", family="MuJoCo's soft contact under another name", settings=MirrorSettings,
    keys=(*registry.COMMON_KEYS, registry.Setting("timeconst", "positive", "the contact's solref time constant [s]")),
    sim=MirrorSim, probe=None, version=lambda: "mirror 1.0",
    ladder="the pinned rung is MuJoCo's pinned chain; the contact rungs and the walk on the mirror",
    doc="Mirror: MuJoCo under another name (a test's engine)",
)
