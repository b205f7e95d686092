"""The path cost of Eq. 10: terms, penalty and batching."""

from __future__ import annotations

import numpy as np
import pytest

from planner_core.geometry.bezier import BezierBasis
from planner_core.geometry.curves import CompositeCurve, Curve, CurveProfile, SampledCurve
from planner_core.maps.grid import GridMap
from planner_core.planning.cost import CostWeights, PathCost


def _bezier(degree: int, samples: int) -> SampledCurve:
    basis = BezierBasis.get(degree, samples)
    weights = np.full(samples, 1.0 / (samples - 1))
    weights[[0, -1]] *= 0.5
    return SampledCurve(basis.t, basis.matrix, weights)


def _swarm(seed: int = 0, count: int = 12) -> np.ndarray:
    points = np.random.default_rng(seed).uniform(0, 160, (count, 7, 2))
    points[:, 0] = (5, 5)
    points[:, -1] = (155, 155)
    return points


def test_breakdown_terms_sum_to_total(paper_map: GridMap) -> None:
    cost = PathCost(paper_map, _bezier(6, 501), clearance=0.5)
    b = cost.breakdown(_swarm())
    np.testing.assert_allclose(
        b.weighted_length + b.weighted_curvature + b.weighted_curvature_derivative + b.penalty,
        b.total,
    )
    np.testing.assert_allclose(b.weighted_curvature, 10000 * b.max_curvature)
    np.testing.assert_allclose(b.penalty, 29 * b.infeasible_length)


def _profiles(swarm: np.ndarray, samples: int) -> list[CurveProfile]:
    """Each particle's curve profile, one curve at a time."""
    return [Curve.of("bezier", points).encoding().profile(points, samples) for points in swarm]


def test_terms_match_the_sampled_geometry(paper_map: GridMap) -> None:
    points = _swarm(1, 3)
    b = PathCost(paper_map, _bezier(6, 1001)).breakdown(points)
    samples = _profiles(points, 1001)
    np.testing.assert_allclose(b.length, [p.s[-1] for p in samples], rtol=1e-5)
    np.testing.assert_allclose(
        b.max_curvature, [np.abs(p.curvature).max() for p in samples], rtol=1e-12
    )
    np.testing.assert_allclose(
        b.max_curvature_derivative,
        [np.abs(p.curvature_derivative).max() for p in samples],
        rtol=1e-10,
    )
    ds = PathCost(paper_map, _bezier(6, 1001), curvature_derivative="ds").breakdown(points)
    np.testing.assert_allclose(
        ds.max_curvature_derivative,
        [np.abs(p.curvature_derivative_ds).max() for p in samples],
        rtol=1e-10,
    )


def test_batched_cost_equals_one_particle_at_a_time(paper_map: GridMap) -> None:
    cost = PathCost(paper_map, _bezier(6, 301), clearance=1.0)
    swarm = _swarm(2, 9)
    batched = cost(swarm)
    singles = np.array([cost(p[None])[0] for p in swarm])
    np.testing.assert_allclose(batched, singles, rtol=1e-13)
    assert cost(swarm.reshape(3, 3, 7, 2)).shape == (3, 3)


def test_penalty_counts_blocked_length(paper_map: GridMap) -> None:
    # The straight diagonal crosses blocked cell 204 for 10*sqrt(2) units.
    line = np.linspace([5.0, 5.0], [155.0, 155.0], 7)[None]
    b = PathCost(paper_map, _bezier(6, 20001), CostWeights(penalty_ratio=30)).breakdown(line)
    assert b.max_curvature[0] == pytest.approx(0, abs=1e-12)
    assert b.infeasible_length[0] == pytest.approx(10 * np.sqrt(2), abs=0.02)
    assert b.total[0] == pytest.approx(150 * np.sqrt(2) + 29 * 10 * np.sqrt(2), abs=0.6)


def test_degenerate_curve_costs_infinity(paper_map: GridMap) -> None:
    flat = np.full((1, 7, 2), 5.0)
    assert np.isinf(PathCost(paper_map, _bezier(6, 11))(flat)[0])


def test_shape_is_checked(paper_map: GridMap) -> None:
    with pytest.raises(ValueError):
        PathCost(paper_map, _bezier(6, 11))(np.zeros((2, 5, 2)))


def test_cost_is_scale_free(paper_map: GridMap) -> None:
    """The same map and curves drawn in units 10x smaller: every term, and J, scale by 1/10."""
    small = GridMap(paper_map.blocked, 1.0)
    swarm = _swarm(5, 6)
    for derivative in ("dt", "ds"):
        big = PathCost(paper_map, _bezier(6, 501), curvature_derivative=derivative)
        tiny = PathCost(small, _bezier(6, 501), curvature_derivative=derivative)
        a, b = big.breakdown(swarm), tiny.breakdown(swarm / 10)
        for name in ("total", "weighted_length", "weighted_curvature", "penalty"):
            np.testing.assert_allclose(getattr(b, name), getattr(a, name) / 10, rtol=1e-9)
        np.testing.assert_allclose(
            b.weighted_curvature_derivative, a.weighted_curvature_derivative / 10, rtol=1e-9
        )
        np.testing.assert_allclose(b.max_curvature, a.max_curvature * 10, rtol=1e-9)


def test_paper_map_keeps_the_literal_weights(paper_map: GridMap) -> None:
    swarm = _swarm(6, 4)
    default = PathCost(paper_map, _bezier(6, 301)).breakdown(swarm)
    literal = PathCost(paper_map, _bezier(6, 301), CostWeights(length_scale=1.0)).breakdown(swarm)
    np.testing.assert_array_equal(default.total, literal.total)  # l = cell_size / 10 = 1
    np.testing.assert_allclose(default.weighted_curvature, 10000 * default.max_curvature)
    scaled = PathCost(paper_map, _bezier(6, 301), CostWeights(length_scale=2.0)).breakdown(swarm)
    np.testing.assert_allclose(scaled.weighted_curvature, 4 * default.weighted_curvature)


def test_curvature_limit_steers_the_search(paper_map: GridMap) -> None:
    swarm = _swarm(7, 5)
    free = PathCost(paper_map, _bezier(6, 301)).breakdown(swarm)
    limit = float(np.median(free.max_curvature))
    limited = PathCost(paper_map, _bezier(6, 301), curvature_limit=limit).breakdown(swarm)
    first = BezierBasis.get(6, 301).derivatives(swarm)[1]
    curvature = np.array([p.curvature for p in _profiles(swarm, 301)])
    tight = (np.abs(curvature) > limit) * np.hypot(first[..., 0], first[..., 1])
    weights = np.full(301, 1 / 300)
    weights[[0, -1]] /= 2
    np.testing.assert_allclose(limited.total - free.total, 29 * tight @ weights, rtol=1e-7)
    assert np.any(free.max_curvature > limit) and np.any(free.max_curvature <= limit)


class _Dense(SampledCurve):
    """A sampled curve that offers no banded blocks, so the cost takes the dense product."""

    @property
    def banded(self) -> None:
        return None


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_banded_cost_equals_the_dense_one(paper_map: GridMap, dtype: type) -> None:
    """The composite curve's cost through its banded blocks (padded rows included) is the
    dense product's: every term to rounding, the same samples counted infeasible, the same
    curves penalised for turning back."""
    polygon = np.linspace([5.0, 5.0], [155.0, 155.0], 40)
    encoding = CompositeCurve.through(polygon, np.zeros((2 * 38, 2)))
    sampled = encoding.sampled(301)
    assert sampled.banded is not None
    dense = _Dense(sampled.t, sampled.matrix, sampled.weights)
    swarm = polygon + np.random.default_rng(8).normal(0, 6, (20, 40, 2))
    swarm[:, [0, -1]] = polygon[[0, -1]]
    weights = CostWeights(bending=40.0, curvature_variation=1.6e6)
    options = {"clearance": 0.5, "dtype": dtype, "curvature_limit": 0.05, "reversal": 29.0}
    banded = PathCost(paper_map, sampled, weights, **options).breakdown(swarm)
    reference = PathCost(paper_map, dense, weights, **options).breakdown(swarm)
    plain = PathCost(paper_map, dense, weights, clearance=0.5, dtype=dtype, curvature_limit=0.05)
    turned = reference.total - plain.breakdown(swarm).total > 0
    assert 0 < turned.sum() < len(swarm)  # the reversal penalty is exercised, both ways
    rtol = 1e-9 if dtype == np.float64 else 1e-4
    for name in ("total", "length", "max_curvature", "max_curvature_derivative"):
        np.testing.assert_allclose(getattr(banded, name), getattr(reference, name), rtol=rtol)
    for name in ("weighted_bending", "weighted_curvature_variation", "infeasible_length"):
        np.testing.assert_allclose(getattr(banded, name), getattr(reference, name), rtol=rtol)
    # float32 positions round differently in the two products: a sample on a cell's edge
    # may fall either side of it.
    miscounted = np.abs(banded.infeasible_samples - reference.infeasible_samples)
    assert miscounted.max() <= (0 if dtype == np.float64 else 1)
    assert np.all(reference.infeasible_samples > 0) and np.all(reference.infeasible_length > 0)
