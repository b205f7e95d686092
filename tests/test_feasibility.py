"""Feasibility: the margin field, the exact segment test and the curve verdict."""

from __future__ import annotations

import numpy as np
import pytest

from planner_core.geometry.bezier import evaluate
from planner_core.maps.clearance import clearance, nearest_obstacles, point_clearances
from planner_core.maps.collision import ObstacleField, segment_violations
from planner_core.maps.curve_check import (
    CurveCheck,
    check_disc,
    check_pieces,
    dense_sample_count,
    dense_sample_counts,
)
from planner_core.maps.grid import GridMap


def check_curve(grid: GridMap, control_points: object) -> CurveCheck:
    """The exact verdict on one Bezier curve (a single piece over t in [0, 1])."""
    points = np.asarray(control_points, dtype=np.float64)
    return check_pieces(grid, points[None], np.array([0.0, 1.0]))


def _distance_to_blocked(grid: GridMap, point: np.ndarray) -> float:
    best = np.inf
    for cell in grid.blocked_cells:
        row, col = divmod(int(cell), grid.width)
        low = np.array([col, row]) * grid.cell_size
        gap = np.maximum(np.maximum(low - point, point - (low + grid.cell_size)), 0)
        best = min(best, float(np.hypot(*gap)))
    return best


def test_field_without_margin_is_definition_1(paper_map: GridMap) -> None:
    points = np.random.default_rng(0).uniform(-20, 180, (20000, 2))
    np.testing.assert_array_equal(
        ObstacleField(paper_map).bad(points), ~paper_map.points_feasible(points)
    )


@pytest.mark.parametrize("margin", [0.3, 1.0, 4.9])
def test_field_with_margin_matches_brute_force_distance(paper_map: GridMap, margin: float) -> None:
    points = np.random.default_rng(1).uniform(-5, 165, (1500, 2))
    field = ObstacleField(paper_map, margin)
    expected = []
    for p in points:
        inside = 0 <= p[0] < 160 and 0 <= p[1] < 160
        edge = min(p[0], p[1], 160 - p[0], 160 - p[1])
        blocked = inside and paper_map.points_feasible(p[None])[0] is np.False_
        expected.append(
            not inside or blocked or edge < margin or _distance_to_blocked(paper_map, p) < margin
        )
    np.testing.assert_array_equal(field.bad(points), expected)


def test_field_rejects_margin_of_half_a_cell(paper_map: GridMap) -> None:
    with pytest.raises(ValueError):
        ObstacleField(paper_map, 5.0)


def test_segment_check_catches_a_corner_cut_that_points_miss(paper_map: GridMap) -> None:
    # Both ends are in free cells 201 and 186; the segment crosses the corner of blocked 202.
    segment = np.array([[99.5, 121.0], [101.0, 119.5]])
    assert paper_map.points_feasible(segment).all()
    violated, cells = segment_violations(paper_map, segment)
    assert violated.tolist() == [True] and cells.tolist() == [202]
    touching = np.array([[99.0, 121.0], [101.0, 119.0]])  # passes exactly through the corner
    assert segment_violations(paper_map, touching, shrink=1e-6)[0].tolist() == [False]


def test_segment_check_handles_long_segments_and_the_map_edge(paper_map: GridMap) -> None:
    violated, cells = segment_violations(paper_map, np.array([[5, 5], [155, 155.0]]))
    assert violated.tolist() == [True] and cells.tolist() == [204]
    out = segment_violations(paper_map, np.array([[5, 5], [-3, 5.0]]))
    assert out[0].tolist() == [True] and out[1].tolist() == [-1]
    clear = segment_violations(paper_map, np.array([[5, 5], [5, 55.0], [65, 55.0]]))
    assert clear[0].tolist() == [False, False]


def test_curve_verdict_agrees_with_dense_resampling(paper_map: GridMap) -> None:
    rng = np.random.default_rng(4)
    for _ in range(30):
        points = rng.uniform(0, 160, (7, 2))
        verdict = check_curve(paper_map, points)
        dense = evaluate(points, np.linspace(0, 1, 200001))
        points_ok = paper_map.points_feasible(dense).all()
        if verdict.feasible:
            assert points_ok
            assert verdict.min_clearance >= 0
        if not points_ok:
            assert not verdict.feasible and verdict.violations


def test_clearance_of_points(paper_map: GridMap) -> None:
    # Cell 7 spans x 70..80, y 0..10; a point at (65, 5) is 5 units from it.
    assert clearance(paper_map, np.array([[65.0, 5.0]])) == pytest.approx(5.0)
    assert clearance(paper_map, np.array([[75.0, 5.0]])) == 0.0


def test_the_edge_between_two_blocked_cells_is_inside_the_obstacle(paper_map: GridMap) -> None:
    # y = 100 runs between blocked rows 144-151 and 160-167: inside their union, not touching.
    assert not check_curve(paper_map, [[5.0, 100.0], [155.0, 100.0]]).feasible
    assert not check_curve(paper_map, [[5.0, 100.5], [155.0, 100.5]]).feasible
    # x = 70 between free cell 54 and blocked cell 55: touching an obstacle's edge is allowed
    assert check_curve(paper_map, [[70.0, 31.0], [70.0, 39.0]]).feasible
    # y = 40 between blocked cells 55 and 71
    along, cells = segment_violations(paper_map, np.array([[72.0, 40.0], [78.0, 40.0]]))
    assert along.tolist() == [True] and cells[0] in (55, 71)


def test_point_clearances_match_brute_force(paper_map: GridMap) -> None:
    rng = np.random.default_rng(11)
    points = rng.uniform(-5, 165, (400, 2))
    rows, cols = np.nonzero(paper_map.blocked)
    low = np.stack([cols * 10.0, rows * 10.0], axis=-1)
    gap = np.maximum(np.maximum(low[None] - points[:, None], points[:, None] - (low[None] + 10)), 0)
    brute = np.hypot(gap[..., 0], gap[..., 1]).min(axis=1)
    inside = paper_map.cell_of(points[:, 0], points[:, 1]) >= 0
    blocked = inside & ~paper_map.points_feasible(points)
    brute[blocked] = 0.0
    np.testing.assert_allclose(point_clearances(paper_map, points), brute, atol=1e-12)
    assert clearance(paper_map, points) == pytest.approx(brute.min(), abs=1e-12)


def test_clearances_inside_a_ring_match_brute_force() -> None:
    """Near the centre of a round room dozens of wall cells are about as near: more than the
    nearest centres measured first, so the exact fallback decides."""
    size, n = 0.1, 41
    rows, cols = np.mgrid[0:n, 0:n]
    radius = np.hypot(cols + 0.5 - n / 2, rows + 0.5 - n / 2)
    ring = GridMap((radius > 15) & (radius < 17), size)
    points = np.random.default_rng(3).normal(n * size / 2, 0.05, (300, 2))
    rows, cols = np.nonzero(ring.blocked)
    low = np.stack([cols * size, rows * size], axis=-1)
    gap = np.maximum(
        np.maximum(low[None] - points[:, None], points[:, None] - (low[None] + size)), 0
    )
    brute = np.hypot(gap[..., 0], gap[..., 1])
    np.testing.assert_allclose(point_clearances(ring, points), brute.min(axis=1), atol=1e-12)
    distance, closest = nearest_obstacles(ring, points, 10.0)
    np.testing.assert_allclose(distance, brute.min(axis=1), atol=1e-12)
    np.testing.assert_allclose(np.hypot(*(closest - points).T), distance, atol=1e-12)


def test_chain_verdict_maps_violations_to_the_global_parameter(paper_map: GridMap) -> None:
    line = np.linspace([5.0, 5.0], [155.0, 155.0], 7)  # crosses blocked cell 204
    halves = np.stack([line, line])  # the same segment twice, as two pieces of a chain
    halves[0] = np.linspace([5.0, 5.0], [80.0, 80.0], 7)
    halves[1] = np.linspace([80.0, 80.0], [155.0, 155.0], 7)
    check = check_pieces(paper_map, halves, np.array([0.0, 0.25, 1.0]))
    assert not check.feasible and [v[2] for v in check.violations] == [204]
    t_start, t_end, _ = check.violations[0]
    # cell 204 spans x 120-130, i.e. 40/75 .. 50/75 of the second piece (t from 0.25 to 1)
    assert t_start == pytest.approx(0.25 + 0.75 * 40 / 75, abs=1e-3)
    assert t_end == pytest.approx(0.25 + 0.75 * 50 / 75, abs=1e-3)


def test_disc_verdict_matches_dense_clearance(paper_map: GridMap) -> None:
    """A disc of radius r along a curve is feasible exactly when the curve keeps r from every
    blocked cell (and stays on the map): checked against dense samples of random curves."""
    rng = np.random.default_rng(5)
    radius = 4.0
    decided = 0
    for _ in range(60):
        points = np.vstack([[5.0, 5.0], rng.uniform(0, 160, (3, 2)), [155.0, 155.0]])
        pieces = np.stack([points[:3], points[2:]])  # two quadratic pieces
        pieces = np.stack(
            [np.vstack([p[0], (p[0] + 2 * p[1]) / 3, (2 * p[1] + p[2]) / 3, p[2]]) for p in pieces]
        )
        verdict = check_disc(paper_map, pieces, np.array([0.0, 0.5, 1.0]), radius)
        u = np.linspace(0.0, 1.0, 20001)
        dense = np.concatenate([evaluate(p, u) for p in pieces])
        on_map = bool(np.all((dense >= 0.0) & (dense <= 160.0)))
        least = float(point_clearances(paper_map, dense).min())
        if on_map and least >= radius + 1e-3:
            assert verdict.feasible and verdict.min_clearance == pytest.approx(least, abs=0.05)
            decided += 1
        elif least <= radius - 1e-3 or not on_map:
            assert not verdict.feasible and verdict.violations
            cells = [cell for _, _, cell in verdict.violations if cell >= 0]
            assert all(paper_map.blocked.reshape(-1)[cells])
            decided += 1
    assert decided >= 55
    free_line = np.array([[[65.0, 2.0], [65.0, 8.0]]])  # 5 from blocked cell 7 (x 70-80)
    assert check_disc(paper_map, free_line, np.array([0.0, 1.0]), 4.9).feasible
    assert not check_disc(paper_map, free_line, np.array([0.0, 1.0]), 5.1).feasible


def test_the_sample_counts_keep_every_piece_within_the_chord_of_its_polyline() -> None:
    """Taken for many pieces at once, each piece's samples keep it within the chord
    tolerance of its polyline (measured at 9 points inside every segment); a straight piece
    needs 2; one piece alone gets the same count."""
    rng = np.random.default_rng(4)
    pieces = rng.normal(size=(12, 6, 2)) * rng.uniform(0.01, 10.0, size=(12, 1, 1))
    pieces[3] = np.linspace([0.0, 0.0], [5.0, 1.0], 6)  # a segment: no second derivative
    for chord in (1e-3, 0.01, 1.0):
        counts = dense_sample_counts(pieces, chord)
        assert counts[3] == 2
        for piece, count in zip(pieces, counts, strict=True):
            assert dense_sample_count(piece, chord) == count
            u = np.linspace(0.0, 1.0, count)
            ends = evaluate(piece, u)
            inside = np.linspace(0.0, 1.0, 11)[1:-1]
            between = u[:-1, None] + np.diff(u)[:, None] * inside  # (segments, 9)
            points = evaluate(piece, between.reshape(-1)).reshape(*between.shape, 2)
            start, direction = ends[:-1, None], (ends[1:] - ends[:-1])[:, None]
            along = np.sum((points - start) * direction, axis=-1) / np.maximum(
                np.sum(direction * direction, axis=-1), 1e-300
            )
            nearest = start + np.clip(along, 0.0, 1.0)[..., None] * direction
            gap = np.linalg.norm(points - nearest, axis=-1)
            assert gap.max() <= chord * (1 + 1e-9)
