"""Bezier geometry: basis, derivatives, curvature and arc length against independent references."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner_core.geometry.bezier import (
    BezierBasis,
    bernstein,
    curvature,
    derivative_control_points,
    evaluate,
)
from planner_core.geometry.curves import Curve, CurveProfile


def de_casteljau(control_points: np.ndarray, t: float) -> np.ndarray:
    """Reference evaluation of one point by repeated linear interpolation."""
    points = np.array(control_points, dtype=np.float64)
    while len(points) > 1:
        points = (1.0 - t) * points[:-1] + t * points[1:]
    return points[0]


def derivative(control_points: np.ndarray, t: np.ndarray, order: int) -> np.ndarray:
    """``d^k P / dt^k`` at ``t`` from the hodograph's control points (Eqs. 3-4)."""
    return evaluate(derivative_control_points(control_points, order), t)


def profile(control_points: np.ndarray, samples: int) -> CurveProfile:
    return Curve.of("bezier", control_points).encoding().profile(control_points, samples)


def test_bernstein_matches_binomial_formula_and_sums_to_one() -> None:
    t = np.linspace(0, 1, 11)
    basis = bernstein(7, t)
    reference = np.array(
        [[math.comb(7, i) * x**i * (1 - x) ** (7 - i) for i in range(8)] for x in t]
    )
    np.testing.assert_allclose(basis, reference, atol=1e-15)
    np.testing.assert_allclose(basis.sum(axis=1), 1.0, atol=1e-14)


def test_degree_24_agrees_with_de_casteljau() -> None:
    rng = np.random.default_rng(7)
    points = rng.uniform(0, 1000, (25, 2))
    for t in (0.0, 0.013, 0.31, 0.5, 0.77, 0.999, 1.0):
        np.testing.assert_allclose(evaluate(points, [t])[0], de_casteljau(points, t), rtol=1e-12)


def test_derivatives_match_central_differences() -> None:
    rng = np.random.default_rng(3)
    points = rng.uniform(0, 100, (9, 2))
    t = np.linspace(0.05, 0.95, 19)
    h = 1e-5
    for order in (1, 2, 3):
        analytic = derivative(points, t, order)
        lower = derivative(points, t - h, order - 1)
        upper = derivative(points, t + h, order - 1)
        np.testing.assert_allclose(analytic, (upper - lower) / (2 * h), rtol=1e-5, atol=1e-4)


def test_curvature_of_a_near_circle_is_one_over_radius() -> None:
    # A degree-12 least-squares fit of a radius-50 quarter circle is circular to ~1e-9.
    radius = 50.0
    t = np.linspace(0, 1, 400)
    angle = t * np.pi / 2
    target = radius * np.stack([np.cos(angle), np.sin(angle)], axis=-1)
    points, *_ = np.linalg.lstsq(bernstein(12, t), target, rcond=None)
    samples = profile(points, 201)
    np.testing.assert_allclose(samples.curvature[5:-5], 1 / radius, rtol=1e-5)
    assert abs(samples.s[-1] - radius * np.pi / 2) < 1e-4


def test_curvature_derivative_matches_finite_differences() -> None:
    rng = np.random.default_rng(11)
    points = rng.uniform(0, 160, (7, 2))
    t = np.linspace(0.05, 0.95, 37)
    h = 1e-6

    def kappa(u: np.ndarray) -> np.ndarray:
        return curvature(derivative(points, u, 1), derivative(points, u, 2))

    numeric = (kappa(t + h) - kappa(t - h)) / (2 * h)
    basis = BezierBasis.get(6, 1001)
    samples = profile(points, 1001)
    index = np.searchsorted(basis.t, t)
    t_on_grid = basis.t[index]
    numeric = (kappa(t_on_grid + h) - kappa(t_on_grid - h)) / (2 * h)
    speed = np.linalg.norm(derivative(points, t_on_grid, 1), axis=-1)
    np.testing.assert_allclose(samples.curvature_derivative[index], numeric, rtol=1e-4, atol=1e-8)
    np.testing.assert_allclose(
        samples.curvature_derivative_ds[index], numeric / speed, rtol=1e-4, atol=1e-8
    )


def test_batched_equals_one_curve_at_a_time() -> None:
    rng = np.random.default_rng(5)
    swarm = rng.uniform(0, 160, (6, 8, 2))
    basis = BezierBasis.get(7, 257)
    batched = basis.derivatives(swarm)
    for i, points in enumerate(swarm):
        np.testing.assert_array_equal(batched[:, i], basis.derivatives(points))


def test_arc_length_of_a_straight_line_and_monotone() -> None:
    line = np.array([[0.0, 0.0], [10.0, 0.0], [20.0, 0.0], [30.0, 40.0]])
    encoding = Curve.of("bezier", line).encoding()
    length = encoding.arc_length(line, np.linspace(0, 1, 33))[-1]
    dense = np.linalg.norm(np.diff(evaluate(line, np.linspace(0, 1, 200001)), axis=0), axis=1).sum()
    assert length == pytest.approx(dense, rel=1e-9)
    s = encoding.arc_length(line, np.linspace(0, 1, 50))
    assert s[0] == 0 and np.all(np.diff(s) > 0) and s[-1] == pytest.approx(length)


def test_basis_rejects_bad_arguments() -> None:
    with pytest.raises(ValueError):
        BezierBasis.get(0, 10)
    with pytest.raises(ValueError):
        BezierBasis.get(3, 1)
