"""What MuJoCo's soft contact should do, in closed form (the oracles of the validation study).

MuJoCo makes a contact's normal acceleration follow the reference ``a_ref = -b v - k x`` (x the
penetration, v its rate), with impedance d scaling it (XMLreference, solref; modeling.rst,
"Solver parameters"). With constant impedance d = d0 = dwidth and solref's standard form
(timeconst tau, dampratio zeta): ``b = 2 / (d tau)`` and ``k = d / (d^2 tau^2 zeta^2)``, so the
penetration obeys the linear oscillator

    x'' + (2 / tau) x' + x / (tau zeta)^2 = 0,    natural frequency w = 1 / (tau zeta),

while the contact pushes (``b x' + k x > 0``), plus the unconstrained acceleration scaled by
(1 - d). Three consequences, each measured by a sweep (docs/validation.md):

* ``restitution(zeta)``: a foot arriving at speed v0 leaves when the force returns to zero,
  at ``e(zeta) v0`` outwards. Critical damping gives e(1) = exp(-2) = 0.135, not zero: the
  spring pushes the foot back out before the damper has stopped it. This is the "bounce" of
  MuJoCo's default contact, solref (0.02, 1).
* ``steady_penetration``: at rest under an unconstrained acceleration a_u into the ground,
  ``x = (1 - d) a_u tau^2 zeta^2`` (direct form: ``(1 - d) a_u / stiffness``).
* ``recovery_time``: an overdamped contact comes back out of its impact penetration on its
  slow mode, time constant ``1 / (w (zeta - sqrt(zeta^2 - 1)))``, about ``2 zeta^2 tau``.
* ``pivot_acceleration``: MuJoCo writes the contact constraint on ``J dv/dt`` and leaves out
  the ``(dJ/dt) v`` term for contacts (computation/index.rst: "For contacts, the term remains
  omitted"). On a stance leg pivoting at rate w about its foot, that term is the contact
  point's centripetal acceleration towards the hip, ``w^2 ((r - rho) cos a + rho)``. The
  static balance ``k x = R f`` behind ``steady_penetration`` becomes ``k x = R f - that``: where
  the pivot term is larger than R f (MuJoCo's regularization times the normal force) the
  foot has no resting penetration and hovers at the edge of contact.
"""

from __future__ import annotations

import math
from functools import lru_cache

from scipy.integrate import solve_ivp

__all__ = [
    "pivot_acceleration", "recovery_time", "restitution", "solref_stiffness", "steady_penetration",
    "stiffness",
]


@lru_cache(maxsize=256)
def restitution(dampratio: float) -> float:
    """Exit speed over approach speed of the linear soft contact above (independent of tau)."""
    z = float(dampratio)
    if not (z > 0 and math.isfinite(z)):
        raise ValueError(f"restitution: dampratio must be positive, got {dampratio!r}")
    b, k = 2.0 * z, 1.0  # time in units of 1 / w

    def force(_t, y):
        return b * y[1] + k * y[0]

    force.terminal, force.direction = True, -1  # type: ignore[attr-defined]  # solve_ivp reads an event's options as function attributes
    sol = solve_ivp(lambda _t, y: [y[1], -(b * y[1] + k * y[0])], (0.0, 50.0 * (1.0 + z * z)), [0.0, 1.0],
                    events=force, rtol=1e-12, atol=1e-14)
    if not len(sol.t_events[0]):
        return 0.0
    return float(-sol.y_events[0][0][1])


def stiffness(settings) -> float:
    """Effective stiffness d k [1/s^2] of a constant-impedance contact: 1/(tau zeta)^2, or the
    direct form's stiffness."""
    return solref_stiffness(*settings.solref)


def solref_stiffness(a: float, b: float) -> float:
    """``stiffness`` from solref's two numbers (standard form when a > 0, else direct)."""
    return 1.0 / (a * a * b * b) if a > 0 else -a


def steady_penetration(settings, a_u: float) -> float | None:
    """Resting penetration [m] under unconstrained normal acceleration a_u [m/s^2]; None if the
    impedance is not constant (d0 != dwidth)."""
    d0, dw = settings.solimp[0], settings.solimp[1]
    if abs(d0 - dw) > 1e-12:
        return None
    return (1.0 - d0) * a_u / stiffness(settings)


def recovery_time(settings) -> float | None:
    """Slow time constant [s] of the penetration of an overdamped standard-form contact."""
    tau, zeta = settings.solref
    if tau <= 0 or zeta <= 1:
        return None
    w = 1.0 / (tau * zeta)
    return 1.0 / (w * (zeta - math.sqrt(zeta * zeta - 1.0)))


def pivot_acceleration(rate: float, angle: float, r: float, rho: float) -> float:
    """Normal (upward) component [m/s^2] of the (dJ/dt) v that MuJoCo omits for the contact of a
    leg of length r, rotating at ``rate`` [rad/s] at ``angle`` from vertical, on a sphere foot of
    radius rho: the centripetal acceleration of the contact point about the hip."""
    return rate * rate * ((r - rho) * math.cos(angle) + rho)
