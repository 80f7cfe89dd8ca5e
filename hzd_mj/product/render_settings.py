"""The gait file's ``render`` section: the videos' size, rate, length and look (pure data)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from .. import limits
from ..errors import SpecError

__all__ = ["RenderSettings", "threaded_gl"]

def threaded_gl() -> bool:
    """Whether rendering may run in a thread: EGL and OSMesa make offscreen contexts in any
    thread; GLFW/GLX want the main one (and without a display a GLFW context in another thread
    never returns)."""
    import os

    return os.environ.get("MUJOCO_GL", "").lower() in ("egl", "osmesa")


@dataclass(frozen=True)
class RenderSettings:
    """The gait file's ``render`` section."""

    width: int = 640
    height: int = 480
    fps: int = 30
    duration_s: float | None = None  # simulated seconds to show (default: the whole walk)
    preset: str = "fast"
    slowmo: bool = True
    slowmo_factor: float = 20.0
    slowmo_strike: int | None = None  # footstrike to slow down (default: the middle one)
    ghost: bool = True
    forces: bool = True

    def __post_init__(self) -> None:
        for name, low, high in (("width", 64, 1280), ("height", 64, 720), ("fps", 1, 120)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not low <= v <= high:
                raise SpecError(f"render.{name}: must be an integer from {low} to {high}, got {v!r}")
        if self.preset not in ("fast", "quality"):
            raise SpecError(f"render.preset: must be 'fast' or 'quality', got {self.preset!r}")
        if self.duration_s is not None and not (math.isfinite(self.duration_s) and self.duration_s > 0):
            raise SpecError(f"render.duration_s: must be a positive number of seconds, got {self.duration_s!r}")
        if not (math.isfinite(self.slowmo_factor) and self.slowmo_factor >= 1):
            raise SpecError(f"render.slowmo_factor: must be at least 1, got {self.slowmo_factor!r}")
        limits.check(self.slowmo_factor, "render.slowmo_factor")
        if self.duration_s is not None:
            limits.check(self.duration_s, "render.duration_s")
