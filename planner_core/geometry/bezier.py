"""Bezier curves of any degree: basis, derivatives and curvature (paper Eqs. 1-5).

All functions are batched: control points have shape ``(..., n + 1, 2)`` and every result
keeps the leading axes, so one call serves a whole swarm. The Bernstein basis is built by the
de Casteljau recurrence ``B[i, m] = (1 - t) B[i, m-1] + t B[i-1, m-1]``, which never forms a
binomial coefficient and stays accurate at high degree (n = 24 and beyond).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

__all__ = [
    "BezierBasis",
    "bernstein",
    "curvature",
    "curvature_derivative",
    "derivative_control_points",
    "evaluate",
]


def bernstein(degree: int, t: ArrayLike) -> FloatArray:
    """Bernstein basis ``B[i, n](t)`` (Eq. 2) as an array of shape ``(len(t), n + 1)``."""
    if degree < 0:
        raise ValueError(f"degree must be >= 0, got {degree}")
    t = np.asarray(t, dtype=np.float64).reshape(-1)
    one_minus_t = 1.0 - t
    # B[i, m] = (1 - t) B[i, m - 1] + t B[i - 1, m - 1], degree by degree, a row per i
    basis = np.ones((1, t.size))
    for m in range(1, degree + 1):
        grown = np.empty((m + 1, t.size))
        np.multiply(one_minus_t, basis, out=grown[:m])
        grown[m] = 0.0
        grown[1:] += t * basis
        basis = grown
    return np.ascontiguousarray(basis.T)


def derivative_control_points(control_points: ArrayLike, order: int = 1) -> FloatArray:
    """Control points of the ``order``-th derivative curve (Eqs. 3-4 generalised).

    ``P^(k)(t) = n! / (n - k)! * sum_i B[i, n-k](t) * Delta^k p_i``.
    """
    points = np.asarray(control_points, dtype=np.float64)
    degree = points.shape[-2] - 1
    if order < 0:
        raise ValueError(f"derivative order must be >= 0, got {order}")
    if order > degree:
        return np.zeros(points.shape[:-2] + (1, points.shape[-1]))
    scale = math.perm(degree, order)
    return scale * np.diff(points, n=order, axis=-2)


def evaluate(control_points: ArrayLike, t: ArrayLike) -> FloatArray:
    """Points ``P(t)`` (Eq. 1): shape ``(..., len(t), 2)``."""
    points = np.asarray(control_points, dtype=np.float64)
    return bernstein(points.shape[-2] - 1, t) @ points


def curvature(first: FloatArray, second: FloatArray) -> FloatArray:
    """Signed curvature (Eq. 5) from ``P'`` and ``P''`` arrays of shape ``(..., 2)``."""
    cross = first[..., 0] * second[..., 1] - first[..., 1] * second[..., 0]
    speed_sq = first[..., 0] ** 2 + first[..., 1] ** 2
    # |P'|^3 by a square root, not a power: exact under a power-of-two change of unit
    with np.errstate(divide="ignore", invalid="ignore"):
        return cross / (speed_sq * np.sqrt(speed_sq))


def curvature_derivative(first: FloatArray, second: FloatArray, third: FloatArray) -> FloatArray:
    """Analytic ``d(kappa)/dt`` from ``P'``, ``P''`` and ``P'''``.

    ``dk/dt = [(x'y''' - y'x''') |P'|^2 - 3 (x'y'' - y'x'') (x'x'' + y'y'')] / |P'|^5``.
    Divide by ``|P'|`` for ``d(kappa)/ds``.
    """
    x1, y1 = first[..., 0], first[..., 1]
    x2, y2 = second[..., 0], second[..., 1]
    x3, y3 = third[..., 0], third[..., 1]
    speed_sq = x1**2 + y1**2
    cross12 = x1 * y2 - y1 * x2
    cross13 = x1 * y3 - y1 * x3
    dot12 = x1 * x2 + y1 * y2
    with np.errstate(divide="ignore", invalid="ignore"):
        return (cross13 * speed_sq - 3.0 * cross12 * dot12) / (speed_sq**2 * np.sqrt(speed_sq))


@dataclass(frozen=True)
class BezierBasis:
    """Cached stacked basis for degree ``degree`` on ``samples`` uniform t values in [0, 1].

    ``matrix`` has shape ``(4 * samples, degree + 1)``: rows ``k*M:(k+1)*M`` map control points
    directly to ``d^k P / dt^k`` for k = 0..3, so one matrix product gives position and the
    three derivatives for a whole swarm.
    """

    degree: int
    samples: int
    t: FloatArray
    matrix: FloatArray

    @staticmethod
    @lru_cache(maxsize=128)
    def get(degree: int, samples: int) -> BezierBasis:
        """The basis for this degree and sample count (built once, then cached)."""
        if degree < 1:
            raise ValueError(f"a curve needs degree >= 1, got {degree}")
        if samples < 2:
            raise ValueError(f"at least 2 samples are needed, got {samples}")
        t = np.linspace(0.0, 1.0, samples)
        blocks = []
        for order in range(4):
            if order > degree:
                blocks.append(np.zeros((samples, degree + 1)))
                continue
            reduced = bernstein(degree - order, t)
            difference = np.eye(degree + 1)
            for _ in range(order):
                difference = np.diff(difference, axis=0)
            blocks.append(math.perm(degree, order) * reduced @ difference)
        matrix = np.ascontiguousarray(np.vstack(blocks))
        t.setflags(write=False)
        matrix.setflags(write=False)
        return BezierBasis(degree, samples, t, matrix)

    def derivatives(self, control_points: ArrayLike) -> FloatArray:
        """Stacked ``(4, ..., M, 2)``: position, first, second and third derivative."""
        points = np.asarray(control_points, dtype=np.float64)
        stacked = self.matrix @ points
        shape = points.shape[:-2] + (4, self.samples, 2)
        return np.moveaxis(stacked.reshape(shape), -3, 0)
