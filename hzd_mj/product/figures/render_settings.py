"""The gait file's ``render`` section: the videos' size, rate, length and look (pure data); and
what the environment (``MUJOCO_GL``) says about rendering, read before mujoco is imported."""

from __future__ import annotations

import math
from dataclasses import dataclass

from ... import limits
from ...errors import SpecError

__all__ = ["RenderSettings", "offscreen_problem", "threaded_gl"]

_GL_OFF = ("disable", "disabled", "off", "false", "0")
_OSMESA = ("OSMesa", "libOSMesa.so.8", "libOSMesa.so.6", "libOSMesa.so")


def offscreen_problem() -> str | None:
    """Why the MUJOCO_GL this process was given cannot render the videos here, when that is
    known before mujoco is imported (no OSMesa library, a window system without a display,
    rendering turned off), or None; the video stage finds the rest. Imports no GL module (it may
    load the OSMesa library, to see that it is there)."""
    import ctypes.util
    import os
    import sys

    gl = os.environ.get("MUJOCO_GL", "").lower().strip()
    if gl in _GL_OFF:
        return f"MUJOCO_GL={gl} turns MuJoCo's rendering off; set MUJOCO_GL=egl for offscreen rendering"
    if gl == "osmesa" and not any(ctypes.util.find_library(n) or _loads(n) for n in _OSMESA):
        return ("MUJOCO_GL=osmesa, and the OSMesa library is not installed; install it (Debian, Ubuntu: apt install"
                " libosmesa6) or set MUJOCO_GL=egl")
    if gl not in ("egl", "osmesa") and sys.platform.startswith("linux") and not (
            os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        return (f"MUJOCO_GL={gl or '(empty)'} renders through a window system, and there is no display (DISPLAY is not"
                " set); set MUJOCO_GL=egl for offscreen rendering")
    return None


def _loads(name: str) -> bool:
    if not name.startswith("lib"):
        return False
    import ctypes

    try:
        ctypes.CDLL(name)
    except OSError:
        return False
    return True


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
