"""Exception hierarchy of hzd_mj: every error a user can cause is an ``HzdError``.

The CLI turns any ``HzdError`` into one line on stderr; anything else is a bug.
"""

__all__ = [
    "HzdError", "InfeasibleImpactError", "NoFixedPointError", "OptimizationError", "OutputGone", "SpecError",
    "UnsupportedEngineError",
]


class HzdError(Exception):
    """Root of every error hzd_mj raises on purpose."""


class SpecError(HzdError, ValueError):
    """A gait file or a parameter is invalid. The message names the field and the fix."""


class NoFixedPointError(HzdError):
    """The gait has no periodic orbit (zero dynamics or full-order Newton)."""


class OptimizationError(HzdError):
    """Gait optimization did not converge; carries scipy's message."""


class InfeasibleImpactError(HzdError):
    """The impact map has no physical solution (singular contact, pulling impulse)."""


class UnsupportedEngineError(HzdError):
    """The installed MuJoCo is missing or outside the supported range (hzd_mj.engine.versions)."""


class OutputGone(FileNotFoundError):
    """The folder a command was writing was removed (or replaced) by someone else meanwhile: the
    output could not be written (exit 5, like a full disk), not a bug. ``filename`` is the folder."""
