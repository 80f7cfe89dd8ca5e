"""Bézier polynomials of degree M on s in [0, 1] (seed section 3.3).

``b(s) = sum_k alpha_k C(M, k) s^k (1 - s)^(M - k)``. Its derivative is the Bézier
polynomial of degree M - 1 with coefficients ``M (alpha_{k+1} - alpha_k)``; the seed prints
this as ``4!/(k!(4-k-1)!)`` times the differences, which is the same thing.
Coefficients may carry leading axes: ``alpha`` of shape ``(..., M + 1)``. The binomials are
floats, so M is at most 1029 here; gait files stop at ``limits.MAX_BEZIER_DEGREE`` (20), where
the control law's power form (``controller.ControlLaw``) still holds 1e-7 rad.
"""

from __future__ import annotations

from math import comb

import numpy as np

__all__ = ["bernstein", "derivative_coefficients", "evaluate"]


def bernstein(s: np.ndarray, degree: int) -> np.ndarray:
    """Bernstein basis ``(..., degree + 1)`` at s ``(...)``.

    Args:
      s: (...) phase, dimensionless (the basis is meant for s in [0, 1]).
      degree: M >= 0.
    Returns:
      (..., M + 1): ``C(M, k) s^k (1 - s)^(M - k)`` for k = 0 .. M (dimensionless).
    """
    s = np.asarray(s, dtype=float)[..., None]
    k = np.arange(degree + 1)
    binom = np.array([comb(degree, int(i)) for i in k], dtype=float)
    return binom * s**k * (1.0 - s) ** (degree - k)


def derivative_coefficients(alpha: np.ndarray) -> np.ndarray:
    """Coefficients of d b/d s, one degree lower: ``M (alpha[k+1] - alpha[k])``.

    ``alpha``: (..., M + 1) coefficients (in the polynomial's unit, e.g. rad); returns (..., M),
    in that unit per unit of s.
    """
    alpha = np.asarray(alpha, dtype=float)
    return (alpha.shape[-1] - 1) * np.diff(alpha, axis=-1)


def evaluate(alpha: np.ndarray, s: np.ndarray, order: int = 0) -> np.ndarray:
    """The ``order``-th s-derivative of the Bézier polynomial(s) ``alpha (n, M+1)`` at s.

    Returns shape ``s.shape + (n,)`` for 2-D ``alpha`` (one column per polynomial).

    Args:
      alpha: (n, M + 1) coefficients, one row per polynomial (a 1-D (M + 1,) is one row).
      s: (...) phase, dimensionless.
      order: the derivative's order, >= 0 (zero beyond the degree).
    Returns:
      ``s.shape + (n,)``, in the unit of ``alpha`` per unit of s to the ``order``.
    """
    coeffs = np.asarray(alpha, dtype=float)
    for _ in range(order):
        coeffs = derivative_coefficients(coeffs)
    degree = coeffs.shape[-1] - 1
    if degree < 0:
        return np.zeros(np.shape(s) + coeffs.shape[:-1])
    return bernstein(s, degree) @ np.swapaxes(np.atleast_2d(coeffs), -1, -2)
