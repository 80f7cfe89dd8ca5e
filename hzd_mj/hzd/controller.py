"""The seed's feedback-linearizing PD controller on the virtual constraints (seed section 4.2).

Outputs ``y = h(q) = q_b - h_d(theta)`` with ``q_b = (q2, q3)`` and ``theta = q1``. With
``dq/dt = f + g u`` (seed eq. 10-12, where ``g = D^-1 B``, not the printed ``-D^-1 B``):

    y'  = L_f h = H dq,                          H = dh/dq = [-h_d'(theta), I2]
    y'' = L_f^2 h + L_g L_f h u,                 L_f^2 h = H D^-1 (-C dq - G) - h_d'' dtheta^2
                                                 L_g L_f h = H D^-1 B

    u = (L_g L_f h)^-1 (-L_f^2 h - Kp y - Kd y')

(the seed's eq. 32-34 drop the inverse in front of the PD term). This is the one
implementation of the control law: the analytic simulation and the MuJoCo twin both call it.
All functions broadcast over leading axes of q, dq.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .. import limits
from ..errors import ParameterError
from ..model import dynamics
from ..model.params import BipedParams
from .gait import BezierGait

__all__ = ["DECOUPLING_MIN_DET", "control", "ControlLaw", "ControllerParams", "ControlOutput", "LawOutput", "outputs"]

DECOUPLING_MIN_DET = 1e-9
"""|det L_g L_f h| [1/(kg^2 m^4)] below which the decoupling matrix counts as singular; its value
for this biped is about 1 / (D22 D33) ~ 0.3, so this is nine orders of magnitude of headroom."""


@dataclass(frozen=True)
class ControllerParams:
    """PD gains on the two outputs: ``kp`` [1/s^2], ``kd`` [1/s], each (2,) for (y2, y3).

    A single number is taken for both outputs; ``ParameterError`` (a ``SpecError``) naming
    ``"kp"`` or ``"kd"`` for a negative, non-finite or out-of-range gain (``limits.BOUNDS``).
    """

    kp: tuple[float, float] = (250.0, 250.0)
    kd: tuple[float, float] = (25.0, 25.0)

    def __post_init__(self) -> None:
        for name in ("kp", "kd"):
            value = getattr(self, name)
            value = (value, value) if np.isscalar(value) else tuple(value)
            if len(value) != 2 or not all(np.isfinite(v) and v >= 0 for v in value):
                raise ParameterError(name, f"must be a non-negative number or a list of two, got {value!r}")
            for v in value:
                limits.check(float(v), f"controller.{name}", name)
            object.__setattr__(self, name, tuple(float(v) for v in value))


@dataclass(frozen=True)
class ControlOutput:
    """Everything the control law computes at one state (leading axes as q)."""

    u: np.ndarray  # (..., 2) [N m] generalized torques on (q2, q3)
    y: np.ndarray  # (..., 2) [rad]
    dy: np.ndarray  # (..., 2) [rad/s]
    decoupling_det: np.ndarray  # (...) det(L_g L_f h) [1/(kg^2 m^4)]

    @property
    def motor_torque(self) -> np.ndarray:
        """(..., 2) [N m] (stance hip, swing hip), see ``dynamics.MOTOR_FROM_U``."""
        return self.u @ dynamics.MOTOR_FROM_U.T


def outputs(gait: BezierGait, q: np.ndarray, dq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(y, y') at (q, dq): ``y = q_b - h_d(q1)``, ``y' = dq_b - h_d'(q1) dq1`` [rad], [rad/s].

    Args:
      gait: the virtual constraints h_d.
      q: (..., 3) [rad] configuration.
      dq: (..., 3) [rad/s] velocity.
    Returns:
      ``(y, dy)``, each (..., 2): y [rad], dy [rad/s].
    """
    q = np.asarray(q, dtype=float)
    dq = np.asarray(dq, dtype=float)
    theta = q[..., 0]
    y = q[..., 1:] - gait.desired(theta)
    dy = dq[..., 1:] - gait.desired(theta, 1) * dq[..., :1]
    return y, dy


def control(
    gait: BezierGait, gains: ControllerParams, q: np.ndarray, dq: np.ndarray, params: BipedParams
) -> ControlOutput:
    """The feedback-linearizing PD law at state (q [rad], dq [rad/s]).

    Args:
      gait: the virtual constraints.
      gains: the PD gains.
      q: (..., 3) [rad] configuration.
      dq: (..., 3) [rad/s] velocity.
      params: the biped.
    Returns:
      ``ControlOutput`` with the leading axes of q: u (..., 2) [N m] and y, dy, decoupling_det.
    """
    q = np.asarray(q, dtype=float)
    dq = np.asarray(dq, dtype=float)
    theta, dtheta = q[..., 0], dq[..., 0]
    dh = gait.desired(theta, 1)  # (..., 2)
    ddh = gait.desired(theta, 2)
    y = q[..., 1:] - gait.desired(theta)
    dy = dq[..., 1:] - dh * dtheta[..., None]
    d = dynamics.mass_matrix(q, params)
    rhs = np.concatenate([-dynamics.bias(q, dq, params)[..., None], np.broadcast_to(dynamics.B, q.shape[:-1] + (3, 2))], axis=-1)
    sol = np.linalg.solve(d, rhs)  # (..., 3, 3): [D^-1(-C dq - G), D^-1 B]
    # H = [-dh, I]: H @ X = X[1:] - dh * X[0]
    hx = sol[..., 1:, :] - dh[..., :, None] * sol[..., :1, :]
    lf2h = hx[..., 0] - ddh * (dtheta**2)[..., None]
    lglfh = hx[..., 1:]
    v = -lf2h - np.asarray(gains.kp) * y - np.asarray(gains.kd) * dy
    u = np.linalg.solve(lglfh, v[..., None])[..., 0]
    return ControlOutput(u=u, y=y, dy=dy, decoupling_det=np.linalg.det(lglfh))


def _monomial(alpha: np.ndarray) -> np.ndarray:
    """Power-basis coefficients ``(n, M+1)`` (lowest first) of Bézier rows ``alpha (n, M+1)``."""
    from math import comb

    alpha = np.asarray(alpha, dtype=float)
    degree = alpha.shape[-1] - 1
    conv = np.zeros((degree + 1, degree + 1))  # conv[k, j]: Bernstein k -> s^j
    for k in range(degree + 1):
        for j in range(k, degree + 1):
            conv[k, j] = comb(degree, k) * comb(degree - k, j - k) * (-1.0) ** (j - k)
    return alpha @ conv


class LawOutput(NamedTuple):
    """What ``ControlLaw.evaluate`` computes at one state, in SI units.

    Each field is a float for one state, or an array (n,) of states from ``evaluate_many``
    (entry k is the scalar law's value at state k). A tuple still: it unpacks in this order.

    Fields:
        u2, u3: generalized torques on q2 and q3 [N m] (the law's input ``u``).
        ddq1, ddq2, ddq3: accelerations of the pinned model under that input [rad/s^2].
        y2, y3: the virtual-constraint outputs ``y = q_b - h_d(theta)`` [rad].
        dy2, dy3: their time derivatives ``y' = L_f h`` [rad/s].
        det: determinant of the decoupling matrix ``L_g L_f h`` [1/(kg^2 m^4)]; singular below
            ``DECOUPLING_MIN_DET`` in magnitude.
    """

    u2: float
    u3: float
    ddq1: float
    ddq2: float
    ddq3: float
    y2: float
    y3: float
    dy2: float
    dy3: float
    det: float


class ControlLaw:
    """The same control law as ``control``, specialised for one state at a time.

    The analytic integrator and the MuJoCo twin call it thousands of times per second of walk,
    where numpy's per-call overhead on 3x3 arrays dominates; this evaluates the identical
    formulas on Python floats (closed-form inverse of D, whose (2,3) entry is zero, and the
    Bézier polynomials in power form), about 20x faster. ``tests/test_bezier_gait.py``
    (``test_scalar_control_law_equals_vectorized``) checks it against ``control`` to round-off.

    Args (constructor):
      gait: the virtual constraints.
      gains: the PD gains.
      params: the biped.
    """

    __slots__ = ("gait", "gains", "params", "_c2", "_c3", "_tp", "_inv_dt", "_kp", "_kd")

    def __init__(self, gait: BezierGait, gains: ControllerParams, params: BipedParams):
        self.gait, self.gains, self.params = gait, gains, params
        mono = _monomial(gait.alpha)
        self._c2 = [float(c) for c in mono[0][::-1]]  # highest power first for Horner
        self._c3 = [float(c) for c in mono[1][::-1]]
        self._tp = gait.theta_plus
        self._inv_dt = 1.0 / gait.delta_theta
        self._kp, self._kd = gains.kp, gains.kd

    @staticmethod
    def _horner(coeffs, s):
        p = dp = ddp = 0.0
        for c in coeffs:
            ddp = ddp * s + 2.0 * dp
            dp = dp * s + p
            p = p * s + c
        return p, dp, ddp

    def _pinned(self, q1, q2, q3, w1, w2, w3, sin=math.sin, cos=math.cos):
        """Entries of D^-1 (symmetric: i11 i12 i13 i22 i23 i33) and f = D^-1 (-C dq - G)."""
        params = self.params
        a, b, c, d, e = dynamics.mass_matrix_entries(cos(q2), cos(q3), params)
        n1, n2, n3 = dynamics.bias_entries(sin(q1), sin(q1 + q2), sin(q1 + q3), sin(q2), sin(q3), w1, w2, w3, params)
        det = a * d * e - b * b * e - c * c * d
        i11, i12, i13 = d * e / det, -b * e / det, -c * d / det
        i22, i23, i33 = (a * e - c * c) / det, b * c / det, (a * d - b * b) / det
        f1 = -(i11 * n1 + i12 * n2 + i13 * n3)
        f2 = -(i12 * n1 + i22 * n2 + i23 * n3)
        f3 = -(i13 * n1 + i23 * n2 + i33 * n3)
        return (i12, i13, i22, i23, i33), (f1, f2, f3)

    def accelerations(self, q1, q2, q3, w1, w2, w3, u2, u3):
        """ddq (3 floats) of the pinned model under a given input (u2, u3) (zero-order hold).

        Args:
          q1, q2, q3: configuration [rad].
          w1, w2, w3: velocity [rad/s].
          u2, u3: generalized torques on q2, q3 [N m].
        Returns:
          ``(ddq1, ddq2, ddq3)`` [rad/s^2].
        """
        (i12, i13, i22, i23, i33), (f1, f2, f3) = self._pinned(q1, q2, q3, w1, w2, w3)
        return f1 + i12 * u2 + i13 * u3, f2 + i22 * u2 + i23 * u3, f3 + i23 * u2 + i33 * u3

    def evaluate(self, q1, q2, q3, w1, w2, w3, sin=math.sin, cos=math.cos) -> LawOutput:
        """The law's ``LawOutput`` (u2, u3, ddq1, ddq2, ddq3, y2, y3, dy2, dy3, det) at one state:
        angles ``q1, q2, q3`` [rad] and rates ``w1, w2, w3`` [rad/s], floats, SI units.

        With ``sin=np.sin, cos=np.cos`` the same formulas run elementwise on arrays of states
        (``evaluate_many``): the batched MuJoCo walker evaluates every simulation at once.
        """
        s = (q1 - self._tp) * self._inv_dt
        k = self._inv_dt
        h2, dh2, ddh2 = self._horner(self._c2, s)
        h3, dh3, ddh3 = self._horner(self._c3, s)
        dh2, dh3, ddh2, ddh3 = dh2 * k, dh3 * k, ddh2 * k * k, ddh3 * k * k
        y2, y3 = q2 - h2, q3 - h3
        dy2, dy3 = w2 - dh2 * w1, w3 - dh3 * w1
        (i12, i13, i22, i23, i33), (f1, f2, f3) = self._pinned(q1, q2, q3, w1, w2, w3, sin, cos)
        # L_g L_f h = H D^-1 B with H = [-dh, I]; D^-1 B = columns 2, 3 of D^-1
        m11, m12 = i22 - dh2 * i12, i23 - dh2 * i13
        m21, m22 = i23 - dh3 * i12, i33 - dh3 * i13
        l2 = f2 - dh2 * f1 - ddh2 * w1 * w1
        l3 = f3 - dh3 * f1 - ddh3 * w1 * w1
        v2 = -l2 - self._kp[0] * y2 - self._kd[0] * dy2
        v3 = -l3 - self._kp[1] * y3 - self._kd[1] * dy3
        ddet = m11 * m22 - m12 * m21
        u2 = (m22 * v2 - m12 * v3) / ddet
        u3 = (-m21 * v2 + m11 * v3) / ddet
        ddq1 = f1 + i12 * u2 + i13 * u3
        ddq2 = f2 + i22 * u2 + i23 * u3
        ddq3 = f3 + i23 * u2 + i33 * u3
        return LawOutput(u2, u3, ddq1, ddq2, ddq3, y2, y3, dy2, dy3, ddet)

    def evaluate_many(self, q1, q2, q3, w1, w2, w3) -> LawOutput:
        """``evaluate`` on arrays (n,) of states: a ``LawOutput`` of arrays (n,), by elementwise
        IEEE arithmetic, so each entry is bit-identical to ``evaluate`` on that state alone
        (numpy's sin/cos equal math's here; tests/test_fleet.py checks it)."""
        return self.evaluate(q1, q2, q3, w1, w2, w3, np.sin, np.cos)

    def __call__(self, q, dq) -> tuple[float, float]:
        """(u2, u3) [N m] at one state (q (3,), dq (3,))."""
        out = self.evaluate(q[0], q[1], q[2], dq[0], dq[1], dq[2])
        return out.u2, out.u3
