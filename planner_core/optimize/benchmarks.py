"""The paper's benchmark functions (Eqs. 20-23) with Table I's ranges, thresholds and optima.

Every function takes positions of shape ``(..., D)`` and returns ``(...)``, any D.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["FUNCTIONS", "BenchmarkFunction", "penalized_1", "rosenbrock", "schwefel_2_21", "sphere"]

FloatArray = NDArray[np.float64]


def sphere(x: FloatArray) -> FloatArray:
    """Eq. 20: ``sum x_i^2``."""
    return np.einsum("...i,...i->...", x, x)


def rosenbrock(x: FloatArray) -> FloatArray:
    """Eq. 21: ``sum_{i<D} 100 (x_{i+1} - x_i^2)^2 + (x_i - 1)^2``.

    Computed in place in three temporaries, with the operations of
    ``(100 * ridge * ridge + valley * valley).sum(-1)`` in the same order.
    """
    head, tail = x[..., :-1], x[..., 1:]
    ridge = head * head
    np.subtract(tail, ridge, out=ridge)
    valley = head - 1.0
    total = ridge * 100.0
    total *= ridge
    valley *= valley
    total += valley
    return total.sum(axis=-1)


def penalized_1(x: FloatArray) -> FloatArray:
    """Eq. 22, Penalized I, with ``y_i = 1 + (x_i + 1) / 4`` and the boundary penalty ``u``.

    ``u(x) = 100 (|x| - 10)^4`` outside ``[-10, 10]`` (``docs/design.md``; written with two
    squarings, which is about 100 times cheaper than a fourth power in numpy). When every
    ``|x_i| <= 10`` the penalty sum is exactly 0.0 and adding it changes nothing (the body is
    never -0.0), so it is skipped. Temporaries are reused in place, in the same operation order.
    """
    dimension = x.shape[-1]
    y = x + 1.0
    y /= 4.0
    y += 1.0
    sin_sq = np.multiply(y, np.pi)
    np.sin(sin_sq, out=sin_sq)
    np.square(sin_sq, out=sin_sq)
    ym1 = np.subtract(y, 1.0, out=y)
    body = 10.0 * sin_sq[..., 0]
    weight = 10.0 * sin_sq[..., 1:]
    weight += 1.0
    inner = np.square(ym1[..., :-1])
    inner *= weight
    body = body + inner.sum(axis=-1)
    body = body + ym1[..., -1] ** 2
    value = np.pi / dimension * body
    excess = np.abs(x)
    if not excess.max() <= 10.0:
        excess -= 10.0
        np.maximum(excess, 0.0, out=excess)
        np.square(excess, out=excess)
        np.square(excess, out=excess)
        value = value + 100.0 * excess.sum(axis=-1)
    return value


def schwefel_2_21(x: FloatArray) -> FloatArray:
    """Eq. 23: ``max_i |x_i|``."""
    return np.abs(x).max(axis=-1)


@dataclass(frozen=True)
class BenchmarkFunction:
    """A benchmark function with its Table I configuration."""

    name: str
    title: str
    function: Callable[[FloatArray], FloatArray]
    lower: float
    upper: float
    threshold: float
    optimum: float
    equation: str


FUNCTIONS: dict[str, BenchmarkFunction] = {
    f.name: f
    for f in (
        BenchmarkFunction("sphere", "Sphere", sphere, -100.0, 100.0, 0.01, 0.0, "Eq. 20"),
        BenchmarkFunction(
            "rosenbrock", "Rosenbrock", rosenbrock, -30.0, 30.0, 100.0, 0.0, "Eq. 21"
        ),
        BenchmarkFunction(
            "penalized_1", "Penalized I", penalized_1, -50.0, 50.0, 0.01, 0.0, "Eq. 22"
        ),
        BenchmarkFunction(
            "schwefel_2_21", "Schwefel 2.21", schwefel_2_21, -100.0, 100.0, 0.01, 0.0, "Eq. 23"
        ),
    )
}
