"""The MuJoCo versions hzd_mj supports, and the check every run makes before it starts.

The range is the one pyproject.toml pins (``mujoco>=4.0.1,<4.3``; a test keeps the two equal),
and CI tests both of its ends: the newest release the pin allows, and the oldest supported
versions of every dependency (``ci/oldest.txt``). A minor release above the range is untested:
MuJoCo 4.1.0 removed ``MjsGeom.solmix``, which broke hzd_mj's model builder on the day it came
out (docs/mujoco.md, "MuJoCo versions").

The check reads the installed version from the package metadata, without importing mujoco, so
it answers in one line even where the import itself would fail.
"""

from __future__ import annotations

from importlib import metadata

from ..errors import UnsupportedEngineError

__all__ = [
    "MUJOCO_BELOW", "MUJOCO_MIN", "MUJOCO_TESTED", "check_mujoco", "installed_mujoco", "release", "supported",
    "supported_range",
]

MUJOCO_MIN = "4.0.1"
"""Oldest supported MuJoCo (inclusive): the version CI's oldest-dependency run installs."""
MUJOCO_BELOW = "4.3"
"""First unsupported MuJoCo (exclusive): the next minor release, not yet tested."""
MUJOCO_TESTED = ("4.0.1", "4.1.0", "4.2.0")
"""The releases CI has run the whole test suite on."""


def release(version: str) -> tuple[int, ...]:
    """The numeric release part of a version string: '4.1.0' -> (4, 1, 0), '4.2.0rc1' -> (4, 2, 0)."""
    parts = []
    for piece in version.split("."):
        digits = ""
        for ch in piece:
            if not ch.isdigit():
                break
            digits += ch
        if not digits:
            break
        parts.append(int(digits))
        if len(digits) < len(piece):  # '0rc1': the release part ends here
            break
    return tuple(parts)


def _padded(v: tuple[int, ...], n: int = 3) -> tuple[int, ...]:
    return v + (0,) * (n - len(v))


def supported(version: str) -> bool:
    """True when ``version`` lies in [MUJOCO_MIN, MUJOCO_BELOW)."""
    v = _padded(release(version))
    return _padded(release(MUJOCO_MIN)) <= v < _padded(release(MUJOCO_BELOW))


def supported_range() -> str:
    """The supported range as a pip specifier: ">=MUJOCO_MIN,<MUJOCO_BELOW"."""
    return f">={MUJOCO_MIN},<{MUJOCO_BELOW}"


def installed_mujoco() -> str | None:
    """The installed MuJoCo's version (package metadata), or None when it is not installed."""
    try:
        return metadata.version("mujoco")
    except metadata.PackageNotFoundError:
        return None


def check_mujoco() -> str:
    """The installed MuJoCo's version; an ``UnsupportedEngineError`` (one line) when it is
    missing or outside the supported range."""
    version = installed_mujoco()
    fix = f"pip install 'mujoco{supported_range()}'"
    if version is None:
        raise UnsupportedEngineError(f"MuJoCo is not installed; hzd_mj supports mujoco{supported_range()}: {fix}")
    if not supported(version):
        raise UnsupportedEngineError(
            f"MuJoCo {version} is installed; hzd_mj supports mujoco{supported_range()}"
            f" (tested: {', '.join(MUJOCO_TESTED)}): {fix}"
        )
    return version
