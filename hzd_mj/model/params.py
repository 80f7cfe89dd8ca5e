"""Physical parameters of the seed's three-link biped (seed Figure 3).

Point masses: ``m`` at the midpoint of each leg, ``Mh`` at the hip, ``Mt`` on the torso at
distance ``l`` from the hip. Legs have length ``r``. SI units throughout.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from .. import limits
from ..errors import ParameterError

__all__ = ["COORDINATES", "PARAM_DOC", "BipedParams"]

COORDINATES = (("q1", "stance leg (abs)"), ("q2", "swing leg (rel)"), ("q3", "torso (rel)"))
"""The seed coordinates q of the pinned model, in order, each with what it measures (a second
robot names its own; figures and reports read them from here)."""

PARAM_DOC = {
    "r": "leg length [m]",
    "l": "hip-to-torso-mass distance [m]",
    "m": "mass of each leg, at its midpoint [kg]",
    "Mh": "hip mass [kg]",
    "Mt": "torso mass [kg]",
    "g": "gravitational acceleration [m/s^2]",
}


@dataclass(frozen=True)
class BipedParams:
    """Masses [kg], lengths [m] and gravity [m/s^2] of the biped; all positive and finite.

    Attributes:
      r: leg length [m].
      l: hip-to-torso-mass distance [m].
      m: mass of each leg, at its midpoint [kg].
      Mh: hip mass [kg].
      Mt: torso mass [kg].
      g: gravitational acceleration [m/s^2].

    Raises ``ParameterError`` (a ``SpecError``) naming the field (``"m"``) for a value that is not
    a number, not positive and finite, or outside ``limits.BOUNDS``; ints are stored as floats.
    """

    r: float = 1.0
    l: float = 0.5
    m: float = 5.0
    Mh: float = 15.0
    Mt: float = 10.0
    g: float = 9.81

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ParameterError(f.name, f"expected a number ({PARAM_DOC[f.name]}), got {value!r}")
            if not math.isfinite(value) or value <= 0.0:
                raise ParameterError(f.name, f"must be a positive finite number ({PARAM_DOC[f.name]}), got {value!r}")
            limits.check(value, f"model.{f.name}", f.name)
            object.__setattr__(self, f.name, float(value))

    @property
    def total_mass(self) -> float:
        """Total mass 2 m + Mh + Mt [kg]."""
        return 2.0 * self.m + self.Mh + self.Mt

    def as_dict(self) -> dict[str, float]:
        """The parameters by field name (r, l [m]; m, Mh, Mt [kg]; g [m/s^2])."""
        return {f.name: getattr(self, f.name) for f in fields(self)}
