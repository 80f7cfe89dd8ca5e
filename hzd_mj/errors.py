"""Exception hierarchy of hzd_mj: every error a user can cause is an ``HzdError``.

The CLI turns any ``HzdError`` into one line on stderr; anything else is a bug.
"""

__all__ = [
    "HzdError", "InfeasibleImpactError", "NoFixedPointError", "OptimizationError", "OutputGone", "ParameterError",
    "SpecError", "UnsupportedEngineError",
]


class HzdError(Exception):
    """Root of every error hzd_mj raises on purpose."""


class SpecError(HzdError, ValueError):
    """A gait file or a parameter is invalid. The message names the field and the fix."""


class ParameterError(SpecError):
    """A parameter of a model or theory object is invalid, named as that object names it.

    The layers below the product know no files: they name the value by their own parameter
    (``"steps"``, ``"bezier.q2"``, ``"mu"``), and the product, which knows the section of the file
    that held it, re-raises the error at its path there (``at``): ``steps`` of the gait file's
    ``simulation`` section is ``simulation.steps``. Being a ``SpecError``, it is one line on
    the command line either way.

    Attributes:
      parameter: the parameter's own dotted name; "" when the reason is about the object as a
        whole (the gait has no impact-invariant completion, say).
      reason: the message without any name: what is wrong and how to fix it.

    ``str()`` is ``"parameter: reason"`` (``reason`` alone when ``parameter`` is "").
    """

    def __init__(self, parameter: str, reason: str) -> None:
        super().__init__(f"{parameter}: {reason}" if parameter else reason)
        self.parameter = parameter
        self.reason = reason

    def __reduce__(self) -> tuple[type, tuple[str, str]]:  # pickled by its two fields (to and from a worker)
        return type(self), (self.parameter, self.reason)

    def at(self, section: str) -> SpecError:
        """The same error named by its path in a file: ``section.parameter: reason``.

        Args:
          section: the dotted path of the section that held the object's parameters
            (``"simulation"``, ``"gait.optimize"``).
        Returns:
          A ``SpecError`` (not a ``ParameterError``: its name is final), for ``raise ... from None``.
        """
        path = f"{section}.{self.parameter}" if self.parameter else section
        return SpecError(f"{path}: {self.reason}")


class NoFixedPointError(HzdError):
    """The gait has no periodic orbit (zero dynamics or full-order Newton)."""


class OptimizationError(HzdError):
    """Gait optimization did not converge; carries scipy's message."""


class InfeasibleImpactError(HzdError):
    """The impact map has no physical solution (singular contact, pulling impulse)."""


class UnsupportedEngineError(HzdError):
    """The installed MuJoCo is missing or outside the supported range (hzd_mj.engine.versions), or
    the engine a run asks for (Drake, DART) is not installed (``engine.api.engine_problem``)."""


class OutputGone(FileNotFoundError):
    """The folder a command was writing was removed (or replaced) by someone else meanwhile: the
    output could not be written (exit 5, like a full disk), not a bug. ``filename`` is the folder."""
