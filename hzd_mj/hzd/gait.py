"""Bézier virtual constraints, the gait they define, and its impact invariance (seed 3.1, 3.3).

A gait is the pair of outputs ``y = (q2 - h2(s), q3 - h3(s))`` driven to zero, with the phase
``s = (q1 - theta_plus) / (theta_minus - theta_plus)`` (seed eq. 16-18): s = 0 just after an
impact, s = 1 at the designed end of the step. ``theta = q1`` is the phase variable; it
decreases while the biped walks forward (+x).

On the zero-dynamics manifold the configuration is ``Phi(theta) = (theta, h2, h3)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from ..model import impact, kinematics
from ..model.params import BipedParams
from . import bezier

__all__ = [
    "IMPACT_INVARIANCE_TOL", "BezierGait", "complete_impact_invariant", "complete_with_impact", "from_seed_f",
    "from_step_length", "impact_invariance_residual", "pre_impact_configuration",
]

IMPACT_INVARIANCE_TOL = 1e-9
"""Residual [rad, dimensionless slope] under which a gait counts as impact invariant; well above
the ~1e-15 round-off of completing the coefficients, well below any physical effect."""


@dataclass(frozen=True)
class BezierGait:
    """Explicit Bézier virtual constraints of degree M >= 3.

    Attributes:
      theta_plus: q1 at s = 0 [rad].
      theta_minus: q1 at s = 1 [rad].
      alpha: ``(2, M + 1)`` coefficients [rad]; row 0 for q2, row 1 for q3 (stored read-only).

    Raises ``ParameterError`` (a ``SpecError``) naming the coefficient (``"bezier.q2"``,
    ``"bezier.theta_minus"``) when alpha is not (2, M + 1) with M >= 3, a value is not finite, or
    ``|theta_minus - theta_plus| < 1e-6`` rad.
    """

    theta_plus: float
    theta_minus: float
    alpha: np.ndarray

    def __post_init__(self) -> None:
        alpha = np.array(self.alpha, dtype=float)
        if alpha.ndim != 2 or alpha.shape[0] != 2:
            raise ParameterError("bezier", "q2 and q3 must be two lists of coefficients")
        if alpha.shape[1] < 4:
            raise ParameterError(
                "bezier.q2", f"Bézier degree must be at least 3 (4 coefficients), got {alpha.shape[1]} coefficients"
            )
        for name, value in (("theta_plus", self.theta_plus), ("theta_minus", self.theta_minus)):
            if not math.isfinite(value):
                raise ParameterError(f"bezier.{name}", f"must be a finite number of radians, got {value!r}")
        if not np.all(np.isfinite(alpha)):
            raise ParameterError("bezier.q2/q3", "every coefficient must be a finite number of radians")
        if abs(self.theta_minus - self.theta_plus) < 1e-6:
            raise ParameterError(
                "bezier.theta_minus", "must differ from theta_plus (the phase s divides by their difference)"
            )
        alpha.setflags(write=False)
        object.__setattr__(self, "alpha", alpha)
        object.__setattr__(self, "theta_plus", float(self.theta_plus))
        object.__setattr__(self, "theta_minus", float(self.theta_minus))

    @property
    def degree(self) -> int:
        """M, the Bézier degree of both outputs."""
        return self.alpha.shape[1] - 1

    @property
    def delta_theta(self) -> float:
        """theta_minus - theta_plus [rad] (negative when walking forward)."""
        return self.theta_minus - self.theta_plus

    def phase(self, theta: np.ndarray) -> np.ndarray:
        """s(theta) (seed eq. 16), dimensionless: ``theta`` (...) [rad] -> s (...)."""
        return (np.asarray(theta, dtype=float) - self.theta_plus) / self.delta_theta

    def theta(self, s: np.ndarray) -> np.ndarray:
        """theta(s) [rad]: ``s`` (...) dimensionless -> theta (...) [rad]."""
        return self.theta_plus + np.asarray(s, dtype=float) * self.delta_theta

    def desired(self, theta: np.ndarray, order: int = 0) -> np.ndarray:
        """``d^order h_d / d theta^order`` at theta, shape ``theta.shape + (2,)`` [rad / rad^order].

        Args:
          theta: (...) [rad] stance-leg angle q1.
          order: the derivative's order, >= 0.
        Returns:
          ``theta.shape + (2,)``: (h2, h3) or their derivatives [rad / rad^order].
        """
        return bezier.evaluate(self.alpha, self.phase(theta), order) / self.delta_theta**order

    def configuration(self, theta: np.ndarray) -> np.ndarray:
        """Phi(theta) = (theta, h2, h3), ``theta.shape + (3,)`` [rad]; ``theta`` (...) [rad]."""
        theta = np.asarray(theta, dtype=float)
        return np.concatenate([theta[..., None], self.desired(theta)], axis=-1)

    def configuration_derivative(self, theta: np.ndarray, order: int = 1) -> np.ndarray:
        """``d^order Phi / d theta^order``, ``theta.shape + (3,)``.

        Args:
          theta: (...) [rad].
          order: >= 1.
        Returns:
          ``theta.shape + (3,)`` [rad / rad^order]: first entry 1 for order 1 and 0 above, then
          ``desired(theta, order)``.
        """
        theta = np.asarray(theta, dtype=float)
        first = np.ones_like(theta) if order == 1 else np.zeros_like(theta)
        return np.concatenate([first[..., None], self.desired(theta, order)], axis=-1)

    def to_json(self) -> dict:
        """``{"theta_plus", "theta_minus"}`` [rad] and the coefficient lists ``"q2"``, ``"q3"`` (M + 1 floats each) [rad]."""
        return {
            "theta_plus": self.theta_plus,
            "theta_minus": self.theta_minus,
            "q2": [float(x) for x in self.alpha[0]],
            "q3": [float(x) for x in self.alpha[1]],
        }


def pre_impact_configuration(gait: BezierGait) -> np.ndarray:
    """q- = Phi(theta_minus) (3,) [rad]."""
    return gait.configuration(np.asarray(gait.theta_minus))


def complete_impact_invariant(
    theta_minus: float, q2_tail: np.ndarray, q3_tail: np.ndarray, params: BipedParams
) -> BezierGait:
    """Fill in the first two coefficients of each output so that the gait is impact invariant.

    Seed section 3.3.1: given the last ``M - 1`` coefficients of each output (so ``q- =
    (theta_minus, a_M, g_M)`` and the pre-impact slope), ``q+ = R q-`` fixes theta_plus, a_0 and
    g_0, and the direction of ``dq+ = Delta_dq(q-) Phi'(theta_minus)`` fixes a_1 and g_1.

    Args:
      theta_minus: q1 at s = 1 [rad].
      q2_tail: (M - 1,) coefficients alpha_2 .. alpha_M of q2 [rad] (at least 2).
      q3_tail: (M - 1,) the same for q3 [rad].
      params: the biped.
    Returns:
      The impact-invariant ``BezierGait`` of degree M. Raises ``ParameterError`` (a ``SpecError``)
      about the gait as a whole (``parameter`` "") when the step has no length or the impact
      stops the stance leg.
    """
    return complete_with_impact(theta_minus, q2_tail, q3_tail, params)[0]


def complete_with_impact(
    theta_minus: float, q2_tail: np.ndarray, q3_tail: np.ndarray, params: BipedParams
) -> tuple[BezierGait, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """``complete_impact_invariant`` that also returns ``impact.impact_matrices(q-)``.

    Args: as ``complete_impact_invariant``.
    Returns:
      ``(gait, (Delta_dq (3, 3), Delta_F (2, 3), Delta_e (5, 3)))`` at q- = Phi(theta_minus).
    """
    tail = np.array([q2_tail, q3_tail], dtype=float)
    if tail.shape[1] < 2:
        raise ParameterError("", "at least the last two coefficients of each output are needed")
    degree = tail.shape[1] + 1
    q_minus = np.array([theta_minus, tail[0, -1], tail[1, -1]])
    q_plus = impact.relabel(q_minus)
    theta_plus = float(q_plus[0])
    d_theta = theta_minus - theta_plus
    if abs(d_theta) < 1e-6:
        raise ParameterError("", "the step has no length (theta_plus equals theta_minus); q2 at s = 1 must be non-zero")
    slope_minus = degree * (tail[:, -1] - tail[:, -2]) / d_theta  # dh/dtheta at s = 1
    dq_minus = np.concatenate([[1.0], slope_minus])
    matrices = impact.impact_matrices(q_minus, params)
    dq_plus = matrices[0] @ dq_minus
    if abs(dq_plus[0]) < 1e-12:
        raise ParameterError("", "the impact stops the stance leg (dq1+ = 0), so no impact-invariant gait exists")
    slope_plus = dq_plus[1:] / dq_plus[0]
    first = q_plus[1:]
    second = first + d_theta / degree * slope_plus
    alpha = np.column_stack([first, second, tail])
    return BezierGait(theta_plus=theta_plus, theta_minus=float(theta_minus), alpha=alpha), matrices


def impact_invariance_residual(gait: BezierGait, params: BipedParams) -> float:
    """How far the impact throws the manifold's end point off the manifold's start.

    ``max(|R q- - Phi(theta+)|, |slope of dq+ - Phi'(theta+)[1:]|)``; zero for an impact
    invariant gait (Westervelt et al. 2003, Theorem 3).

    Args:
      gait: the gait.
      params: the biped.
    Returns:
      The residual [rad for the configuration, dimensionless for the slope]; inf when the
      impact stops the stance leg (dq1+ = 0).
    """
    q_minus = pre_impact_configuration(gait)
    q_plus = impact.relabel(q_minus)
    pos = np.max(np.abs(q_plus - gait.configuration(np.asarray(gait.theta_plus))))
    delta_dq, _, _ = impact.impact_matrices(q_minus, params)
    dq_plus = delta_dq @ gait.configuration_derivative(np.asarray(gait.theta_minus))
    if abs(dq_plus[0]) < 1e-12:
        return math.inf
    vel = np.max(np.abs(dq_plus[1:] / dq_plus[0] - gait.desired(np.asarray(gait.theta_plus), 1)))
    return float(max(pos, vel))


def from_seed_f(f: np.ndarray, params: BipedParams) -> tuple[BezierGait, float]:
    """The seed's vector ``f = [q1-, dq1-, a2, a3, a4, g2, g3, g4]`` (seed section 4.1).

    Returns the impact-invariant degree-4 gait and the nominal pre-impact velocity dq1- [rad/s].

    Args:
      f: (8,) ``[q1- [rad], dq1- [rad/s], a2, a3, a4 [rad], g2, g3, g4 [rad]]``.
      params: the biped.
    Returns:
      ``(gait, dq1-)``: the ``BezierGait`` and dq1- [rad/s].
    """
    f = np.asarray(f, dtype=float)
    gait = complete_impact_invariant(float(f[0]), f[2:5], f[5:8], params)
    return gait, float(f[1])


def from_step_length(
    step_length: float,
    q3_minus: float,
    dq1_minus: float,
    dq2_minus: float,
    dq3_minus: float,
    q2_mid: tuple[float, ...],
    q3_mid: tuple[float, ...],
    params: BipedParams,
) -> BezierGait:
    """The seed's step-length parameterization (section 3.3.2) with consistent formulas.

    The feet are ``step_length`` apart at impact, both on the ground, so with legs of length r
    the stance leg is at ``q1- = -asin(a / 2r)`` and the swing leg at ``q2- = -2 q1-`` (the
    seed's ``theta = acos(a/2r)``, ``q1- = theta - pi/2``, ``q2- = pi - 2 theta``). The
    pre-impact velocities set the last-but-one coefficients through ``dq_b- = h'(theta-) dq1-``:
    ``alpha_{M-1} = alpha_M - (theta- - theta+)/M * dq_b- / dq1-`` (the seed's ``alpha_4 =
    alpha_5 - dq_b-/M`` mixes radians and rad/s, and its ``dq2- = pi - |dq1|`` has no physical
    basis). ``q2_mid``/``q3_mid`` are the free middle coefficients ``alpha_2 .. alpha_{M-2}``,
    and the first two of each output follow from impact invariance.

    Args:
      step_length: distance between the feet at impact [m], in (0, 2 r).
      q3_minus: torso angle q3 at impact [rad].
      dq1_minus, dq2_minus, dq3_minus: pre-impact velocities [rad/s] (dq1_minus non-zero,
        negative to walk forward).
      q2_mid, q3_mid: the middle coefficients alpha_2 .. alpha_{M-2} [rad], one length, at least 1.
      params: the biped.
    Returns:
      The impact-invariant ``BezierGait`` of degree M = len(q2_mid) + 3. Raises ``ParameterError``
      (a ``SpecError``) naming the argument (``"step_length.dq1_minus"``) for one out of range,
      and as ``complete_impact_invariant`` does.
    """
    if not 0.0 < step_length < 2.0 * params.r:
        raise ParameterError(
            "step_length.step_length", f"must be between 0 and 2 r = {2 * params.r:g} m, got {step_length!r}"
        )
    if dq1_minus == 0.0:
        raise ParameterError("step_length.dq1_minus", "must be non-zero (negative to walk forward) [rad/s]")
    if len(q2_mid) != len(q3_mid) or len(q2_mid) < 1:
        raise ParameterError("step_length.q2_mid", "q2_mid and q3_mid need the same length, at least 1")
    theta_minus = -math.asin(step_length / (2.0 * params.r))
    q2_minus = kinematics.swing_foot_ground_configuration(theta_minus)
    theta_plus = theta_minus + q2_minus
    degree = len(q2_mid) + 3
    d_theta = theta_minus - theta_plus
    a_last = np.array([q2_minus, q3_minus])
    a_before = a_last - d_theta / degree * np.array([dq2_minus, dq3_minus]) / dq1_minus
    tail2 = [*q2_mid, a_before[0], a_last[0]]
    tail3 = [*q3_mid, a_before[1], a_last[1]]
    return complete_impact_invariant(theta_minus, np.array(tail2), np.array(tail3), params)
