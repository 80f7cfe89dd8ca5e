"""Bézier virtual constraints for any planar biped (Westervelt, Grizzle & Koditschek 2003).

With ``n`` coordinates, one of them unactuated (index ``N``: the one the motors do not drive,
``B[N] = 0``), and a phase variable ``theta = c q`` monotonic along a step (the robot
description's ``phase``), the outputs are the other ``n - 1`` coordinates against Bézier
polynomials of the phase ``s = (theta - theta+) / (theta- - theta+)``:

    y = H0 q - h_d(theta),    h_d(theta) = sum_k alpha_k b_k(s)    (``alpha``: (n - 1, M + 1))

so the zero-dynamics manifold is ``q = Phi(theta) = S (h_d(theta), theta)`` with
``S = [H0; c]^-1``. For the seed's biped (theta = q1, outputs q2, q3) this is
``hzd.gait.BezierGait`` exactly (tests/test_robot_hzd.py).

Impact invariance (Westervelt et al. 2003, Theorem 3) fixes ``alpha_0`` and ``alpha_1`` from
the rest: ``q- = Phi(theta-)`` is set by ``alpha_M`` and ``theta-``, ``q+ = R q-`` gives
``theta+ = c q+`` and ``alpha_0 = H0 q+``, and the direction of ``dq+ = Delta_dq(q-) Phi'(theta-)``
gives ``alpha_1`` (``complete_impact_invariant``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from ..model.planar import PlanarModel
from . import bezier

__all__ = ["Outputs", "RobotGait", "complete_impact_invariant", "impact_invariance_residual", "outputs_of"]


@dataclass(frozen=True, eq=False)
class Outputs:
    """Which coordinates are controlled and the phase variable, for one robot."""

    unactuated: int
    """N: the coordinate no motor drives (B's zero row)."""
    H0: np.ndarray
    """(n - 1, n): selects the controlled coordinates (every coordinate but N, in order)."""
    c: np.ndarray
    """(n,): theta = c q."""
    S: np.ndarray
    """(n, n): [H0; c]^-1, q = S (H0 q, theta)."""


def outputs_of(model: PlanarModel) -> Outputs:
    """The outputs and the phase variable of a robot's model (its description's ``phase``).

    Raises ``ValueError`` when the motors leave no single coordinate undriven, when that
    coordinate is not an absolute angle (shifting it must turn the whole robot, so that the
    kinetic energy does not depend on it and its momentum obeys ``dsigma/dt = -dV/dq_N``), or when
    the phase variable does not involve it.
    """
    n = model.n
    zero = [i for i in range(n) if np.all(model.B[i] == 0.0)]
    if len(zero) != 1:
        raise ValueError(f"{model.robot.name}: the motors must leave exactly one coordinate undriven; rows of B at zero: {zero}")
    N = zero[0]
    if not np.allclose(model.A[:, N], 1.0, atol=1e-12):
        raise ValueError(f"{model.robot.name}: the undriven coordinate {model.robot.coordinates[N].name} must turn the whole robot "
                         "(an absolute angle: every link angle's coefficient on it 1)")
    names = [c.name for c in model.robot.coordinates]
    c = np.zeros(n)
    for name, coef in model.robot.phase or ((names[N], 1.0),):
        c[names.index(name)] += coef
    if c[N] == 0.0:
        raise ValueError(f"{model.robot.name}: the phase variable must involve the undriven coordinate {names[N]}")
    H0 = np.eye(n)[[i for i in range(n) if i != N]]
    return Outputs(N, H0, c, np.linalg.inv(np.vstack([H0, c])))


@dataclass(frozen=True, eq=False)
class RobotGait:
    """Bézier virtual constraints of degree M >= 3 for a robot's ``Outputs``.

    Attributes:
      outputs: the controlled coordinates and the phase variable.
      theta_plus, theta_minus: the phase at s = 0 and s = 1 [rad].
      alpha: (n - 1, M + 1) coefficients [rad], one row per controlled coordinate.
    """

    outputs: Outputs
    theta_plus: float
    theta_minus: float
    alpha: np.ndarray

    def __post_init__(self) -> None:
        alpha = np.array(self.alpha, dtype=float)
        n = self.outputs.c.shape[0]
        if alpha.ndim != 2 or alpha.shape[0] != n - 1 or alpha.shape[1] < 4:
            raise ParameterError("bezier", f"{n - 1} rows of at least 4 coefficients (degree >= 3), got shape {alpha.shape}")
        if not np.all(np.isfinite(alpha)) or not (math.isfinite(self.theta_plus) and math.isfinite(self.theta_minus)):
            raise ParameterError("bezier", "every coefficient and both phase limits must be finite numbers of radians")
        if abs(self.theta_minus - self.theta_plus) < 1e-6:
            raise ParameterError("bezier.theta_minus", "must differ from theta_plus (the phase s divides by their difference)")
        alpha.setflags(write=False)
        object.__setattr__(self, "alpha", alpha)
        object.__setattr__(self, "theta_plus", float(self.theta_plus))
        object.__setattr__(self, "theta_minus", float(self.theta_minus))

    @property
    def degree(self) -> int:
        return self.alpha.shape[1] - 1

    @property
    def delta_theta(self) -> float:
        """theta- - theta+ [rad]."""
        return self.theta_minus - self.theta_plus

    def phase(self, theta: np.ndarray) -> np.ndarray:
        return (np.asarray(theta, dtype=float) - self.theta_plus) / self.delta_theta

    def theta(self, s: np.ndarray) -> np.ndarray:
        return self.theta_plus + np.asarray(s, dtype=float) * self.delta_theta

    def theta_of(self, q: np.ndarray) -> np.ndarray:
        """The phase variable of a configuration, ``(...)`` [rad]."""
        return np.asarray(q, dtype=float) @ self.outputs.c

    def desired(self, theta: np.ndarray, order: int = 0) -> np.ndarray:
        """``d^order h_d / d theta^order``, ``theta.shape + (n - 1,)``."""
        return bezier.evaluate(self.alpha, self.phase(theta), order) / self.delta_theta**order

    def configuration(self, theta: np.ndarray) -> np.ndarray:
        """Phi(theta), ``theta.shape + (n,)`` [rad]."""
        theta = np.asarray(theta, dtype=float)
        z = np.concatenate([self.desired(theta), theta[..., None]], axis=-1)
        return np.einsum("ij,...j->...i", self.outputs.S, z)

    def configuration_derivative(self, theta: np.ndarray, order: int = 1) -> np.ndarray:
        """``d^order Phi / d theta^order``, ``theta.shape + (n,)``."""
        theta = np.asarray(theta, dtype=float)
        last = np.ones_like(theta) if order == 1 else np.zeros_like(theta)
        z = np.concatenate([self.desired(theta, order), last[..., None]], axis=-1)
        return np.einsum("ij,...j->...i", self.outputs.S, z)

    def output(self, q: np.ndarray, dq: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(y, dy, dy/dq, h_d'' dtheta^2)`` at (q, dq): y (n - 1,) [rad], dy [rad/s], the
        output Jacobian (n - 1, n), and the velocity term of ``ddy = (dy/dq) ddq - h_d'' dtheta^2``."""
        theta = float(q @ self.outputs.c)
        dtheta = float(dq @ self.outputs.c)
        h = self.desired(np.asarray(theta))
        dh = self.desired(np.asarray(theta), 1)
        jac = self.outputs.H0 - np.outer(dh, self.outputs.c)
        return self.outputs.H0 @ q - h, jac @ dq, jac, self.desired(np.asarray(theta), 2) * dtheta**2

    def to_json(self) -> dict:
        return {"theta_plus": self.theta_plus, "theta_minus": self.theta_minus, "alpha": [[float(x) for x in r] for r in self.alpha]}


def complete_impact_invariant(model: PlanarModel, outputs: Outputs, theta_minus: float, tail: np.ndarray) -> RobotGait:
    """The impact-invariant gait with ``alpha_2 .. alpha_M`` = ``tail`` ((n - 1, M - 1)) and
    phase ``theta_minus`` at s = 1 (module docstring); ParameterError when the step has no
    length or the impact stops the phase."""
    tail = np.asarray(tail, dtype=float)
    degree = tail.shape[1] + 1
    q_minus = outputs.S @ np.concatenate([tail[:, -1], [theta_minus]])
    q_plus = model.relabel(q_minus)
    theta_plus = float(outputs.c @ q_plus)
    d_theta = theta_minus - theta_plus
    if abs(d_theta) < 1e-6:
        raise ParameterError("", "the step has no length (theta_plus equals theta_minus)")
    dphi_minus = outputs.S @ np.concatenate([degree * (tail[:, -1] - tail[:, -2]) / d_theta, [1.0]])
    dq_plus = model.impact_matrices(q_minus)[0] @ dphi_minus
    rate = float(outputs.c @ dq_plus)
    if abs(rate) < 1e-12:
        raise ParameterError("", "the impact stops the phase variable (dtheta+ = 0), so no impact-invariant gait exists")
    first = outputs.H0 @ q_plus
    second = first + d_theta / degree * (outputs.H0 @ dq_plus) / rate
    return RobotGait(outputs, theta_plus, float(theta_minus), np.column_stack([first, second, tail]))


def impact_invariance_residual(model: PlanarModel, gait: RobotGait) -> float:
    """``max(|R q- - Phi(theta+)|, |slope of dq+ - h_d'(theta+)|)`` (0 for an invariant gait)."""
    q_minus = gait.configuration(np.asarray(gait.theta_minus))
    q_plus = model.relabel(q_minus)
    pos = float(np.max(np.abs(q_plus - gait.configuration(np.asarray(gait.theta_plus)))))
    dq_plus = model.impact_matrices(q_minus)[0] @ gait.configuration_derivative(np.asarray(gait.theta_minus))
    rate = float(gait.outputs.c @ dq_plus)
    if abs(rate) < 1e-12:
        return math.inf
    slope = gait.outputs.H0 @ dq_plus / rate
    return max(pos, float(np.max(np.abs(slope - gait.desired(np.asarray(gait.theta_plus), 1)))))
