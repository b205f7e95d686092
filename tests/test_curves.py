"""Curve encodings: B-spline pieces, joint continuity, bases against finite differences."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import BSpline

from planner_core.geometry.bezier import curvature, curvature_derivative, evaluate
from planner_core.geometry.bspline import basis_matrix, bezier_piece_matrix, clamped_knots
from planner_core.geometry.curves import (
    BezierCurve,
    CompositeCurve,
    CubicSegments,
    Encoding,
    joint_jumps,
)
from planner_core.geometry.sampled import GROUP_SAMPLES, BandedBasis
from planner_core.geometry.segments import segment_control_points


def _polygon(seed: int = 0, count: int = 14) -> np.ndarray:
    steps = np.random.default_rng(seed).normal(size=(count, 2)) + [1.0, 0.0]
    return np.cumsum(steps, axis=0)


def _encodings() -> list[tuple[Encoding, np.ndarray]]:
    rng = np.random.default_rng(4)
    start, goal = np.array([5.0, 5.0]), np.array([155.0, 155.0])
    inner = rng.uniform(0, 160, (5, 2))
    bezier = BezierCurve(start, goal, 5, np.zeros((10, 2)))
    segments = CubicSegments(start, goal, 5, np.zeros((10, 2)))
    polygon = _polygon()
    composite = CompositeCurve.through(polygon, np.zeros((2 * (len(polygon) - 2), 2)))
    return [
        (bezier, bezier.control_points(inner.reshape(-1))),
        (segments, segments.control_points(inner.reshape(-1))),
        (composite, polygon),
    ]


def test_clamped_knots_follow_the_polygon() -> None:
    knots = clamped_knots(np.linspace(0, 1, 9), 5)
    assert knots.size == 9 + 6
    np.testing.assert_array_equal(knots[:6], 0.0)
    np.testing.assert_array_equal(knots[-6:], 1.0)
    assert np.all(np.diff(knots) >= 0)
    np.testing.assert_allclose(knots[6:9], [3 / 8, 4 / 8, 5 / 8])  # averages of 5 parameters
    assert clamped_knots(np.linspace(0, 1, 6), 5).size == 12  # one piece, no interior knots


def test_composite_starts_and_ends_at_its_end_control_points() -> None:
    polygon = _polygon(1)
    curve = CompositeCurve.through(polygon, np.zeros((2 * (len(polygon) - 2), 2)))
    ends = curve.evaluate(polygon, [0.0, 1.0], 0)
    np.testing.assert_allclose(ends, polygon[[0, -1]], atol=1e-12)
    tangent = curve.evaluate(polygon, [0.0], 1)[0]
    direction = polygon[1] - polygon[0]
    assert abs(tangent[0] * direction[1] - tangent[1] * direction[0]) < 1e-9  # along P0 -> P1


def test_bezier_pieces_reproduce_the_spline() -> None:
    polygon = _polygon(2)
    curve = CompositeCurve.through(polygon, np.zeros((2 * (len(polygon) - 2), 2)))
    pieces = curve.pieces(polygon)
    assert pieces.shape == (len(polygon) - 5, 6, 2)
    breaks = curve.breaks
    for j, piece in enumerate(pieces):
        u = np.linspace(0.0, 1.0, 41)
        t = breaks[j] + u * (breaks[j + 1] - breaks[j])
        np.testing.assert_allclose(evaluate(piece, u), curve.evaluate(polygon, t, 0), atol=1e-10)
    joined = pieces[:-1, -1] - pieces[1:, 0]
    np.testing.assert_allclose(joined, 0.0, atol=1e-10)


def test_composite_evaluation_is_de_boors_algorithm_to_rounding() -> None:
    first, second = _polygon(3, 20), 10.0 * _polygon(5, 20)
    curve = CompositeCurve.through(first, np.zeros((36, 2)))
    t = np.concatenate([np.linspace(0.0, 1.0, 997), curve.knots])
    for polygon in (first, second, first):  # the kept polynomials are the last curve's
        spline = BSpline(curve.knots, polygon, 5)
        for order in range(4):
            exact = spline(t, nu=order)
            scale = np.abs(exact).max()
            np.testing.assert_allclose(curve.evaluate(polygon, t, order), exact, atol=1e-12 * scale)
        derivatives = curve.derivatives(polygon, 101)
        for order in range(4):
            exact = spline(derivatives[0], nu=order)
            np.testing.assert_allclose(
                derivatives[1 + order], exact, atol=1e-12 * np.abs(exact).max()
            )


def test_basis_matrix_is_the_identity_splines_bit_for_bit() -> None:
    knots = CompositeCurve.through(_polygon(6, 17), np.zeros((30, 2))).knots
    t = np.concatenate([[-0.5, 0.0, 1.0, 1.5], knots, np.linspace(0.0, 1.0, 301)])
    identity = BSpline(knots, np.eye(17), 5, extrapolate=False)
    for order in range(7):
        expected = np.nan_to_num(identity(np.clip(t, 0.0, 1.0), nu=order))
        np.testing.assert_array_equal(basis_matrix(knots, 5, t, order), expected)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_composite_joints_are_c4_against_finite_differences(seed: int) -> None:
    """Curvature and d kappa / ds agree across every joint; so do their finite differences."""
    polygon = _polygon(seed)
    curve = CompositeCurve.through(polygon, np.zeros((2 * (len(polygon) - 2), 2)))
    kappa_jump, dkappa_jump = joint_jumps(curve.pieces(polygon))
    assert kappa_jump.size == len(polygon) - 6
    scale = np.abs(curve.profile(polygon, 2001).curvature).max()
    assert kappa_jump.max() < 1e-9 * max(scale, 1.0)
    assert dkappa_jump.max() < 1e-6 * max(scale, 1.0)
    h = 1e-6
    for joint in curve.breaks[1:-1]:
        # kappa at joint - 4h, - 2h, + 2h, + 4h; each difference of neighbours (one-sided on
        # either side, and the central one across the joint) equals the analytic d kappa / dt
        # at its midpoint, so neither kappa nor its derivative jumps at the joint
        sides = joint + h * np.array([-4.0, -2.0, 2.0, 4.0])
        middles = joint + h * np.array([-3.0, 0.0, 3.0])
        first, second = (curve.evaluate(polygon, sides, k) for k in (1, 2))
        kappa = curvature(first, second)
        numeric = np.diff(kappa) / np.diff(sides)
        d1, d2, d3 = (curve.evaluate(polygon, middles, k) for k in (1, 2, 3))
        analytic = curvature_derivative(d1, d2, d3)
        np.testing.assert_allclose(numeric, analytic, rtol=1e-4, atol=1e-4)


@pytest.mark.parametrize("index", [0, 1, 2], ids=["bezier", "cubic_segments", "composite"])
def test_basis_derivatives_match_finite_differences(index: int) -> None:
    encoding, points = _encodings()[index]
    t = np.array([0.07, 0.31, 0.52, 0.77, 0.93])
    h = 1e-6
    for order in (1, 2, 3):
        analytic = encoding.basis(t, order) @ points
        numeric = (encoding.basis(t + h, order - 1) - encoding.basis(t - h, order - 1)) @ points
        scale = max(1.0, float(np.abs(analytic).max()))
        np.testing.assert_allclose(analytic / scale, numeric / (2 * h) / scale, atol=1e-4)


@pytest.mark.parametrize("index", [0, 1, 2], ids=["bezier", "cubic_segments", "composite"])
def test_sampled_matrix_is_the_basis_and_integrates_length(index: int) -> None:
    encoding, points = _encodings()[index]
    sampled = encoding.sampled(201)
    stacked = (sampled.matrix @ points).reshape(4, sampled.samples, 2)
    interior = np.ones(sampled.samples, dtype=bool)
    if isinstance(encoding, CubicSegments):  # joints appear twice, once per piece
        interior = np.abs(sampled.t * 7 - np.round(sampled.t * 7)) > 1e-9
    for order in range(4):
        np.testing.assert_allclose(
            stacked[order][interior],
            (encoding.basis(sampled.t, order) @ points)[interior],
            atol=1e-8,
        )
    speed = np.hypot(stacked[1][:, 0], stacked[1][:, 1])
    length = encoding.profile(points, 4001).s[-1]
    assert sampled.weights @ speed == pytest.approx(length, rel=1e-4)


@pytest.mark.parametrize("samples", [GROUP_SAMPLES * 8, 301])
def test_banded_blocks_are_the_dense_product(samples: int) -> None:
    """The composite curve's banded blocks give every derivative order at every sample as
    the dense matrix does (to rounding), in one product for several coordinates and curves;
    the rows padding the last group repeat the last sample."""
    polygon = _polygon(5, 40)
    encoding = CompositeCurve.through(polygon, np.zeros((2 * (len(polygon) - 2), 2)))
    sampled = encoding.sampled(samples)
    banded = sampled.banded
    assert banded is not None and banded.rows % GROUP_SAMPLES == 0
    assert banded.blocks.shape[-1] < len(polygon) // 2  # the band, not the whole polygon
    curves = polygon[None] + np.random.default_rng(6).normal(size=(7, len(polygon), 2))
    points = np.ascontiguousarray(curves.transpose(2, 1, 0))  # (coordinate, K, curve)
    derivatives = banded.apply(points)
    dense = (sampled.matrix @ points).reshape(2, 4, samples, 7)
    for order in range(4):
        scale = np.abs(dense[:, order]).max()
        np.testing.assert_allclose(
            derivatives[:, order, :samples] / scale, dense[:, order] / scale, atol=1e-13
        )
        padded = derivatives[:, order, samples:]
        np.testing.assert_array_equal(padded, np.repeat(dense[:, order, -1:], padded.shape[1], 1))


def test_dense_bases_have_no_banded_blocks() -> None:
    """A single Bezier curve's basis is dense, and a short composite curve's band is most of
    it: both keep the dense product."""
    bezier, _ = _encodings()[0]
    assert bezier.sampled(257).banded is None
    polygon = _polygon(2, 8)
    short = CompositeCurve.through(polygon, np.zeros((2 * (len(polygon) - 2), 2)))
    assert BandedBasis.of(short.sampled(257).matrix, 257) is None


def test_cubic_segments_pieces_are_the_way_point_construction() -> None:
    encoding, points = _encodings()[1]
    expected = segment_control_points(points[0], points[-1], points[1:-1])
    np.testing.assert_allclose(encoding.pieces(points), expected, atol=1e-12)
    jumps, _ = joint_jumps(encoding.pieces(points))
    assert jumps.max() > 0  # G1 joints


def test_profile_arc_length_and_heading() -> None:
    encoding, points = _encodings()[2]
    profile = encoding.profile(points, 3001)
    chords = np.hypot(*np.diff(profile.points, axis=0).T)
    np.testing.assert_allclose(profile.s[-1], chords.sum(), rtol=1e-5)
    assert np.all(np.diff(profile.s) > 0)
    central = profile.points[2:] - profile.points[:-2]  # tangent to second order
    across = (
        np.cos(profile.heading[1:-1]) * central[:, 1]
        - np.sin(profile.heading[1:-1]) * central[:, 0]
    )
    np.testing.assert_allclose(across / np.hypot(*central.T), 0.0, atol=1e-4)


def test_piece_matrix_rows_sum_to_one() -> None:
    knots = clamped_knots(np.linspace(0, 1, 10), 5)
    matrix = bezier_piece_matrix(knots, 5)
    np.testing.assert_allclose(matrix.sum(axis=-1), 1.0, atol=1e-12)  # affine invariance
    np.testing.assert_allclose(basis_matrix(knots, 5, np.linspace(0, 1, 33)).sum(axis=1), 1.0)
