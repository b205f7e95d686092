"""The refinement's clearance (:class:`~planner_core.maps.clearance.NearbyObstacles`, buckets of
nearby boundary squares) against the exact clearance of the map's k-d tree."""

from __future__ import annotations

import numpy as np

from planner_core.maps.clearance import NearbyObstacles, nearest_obstacles, point_clearances
from planner_core.maps.grid import GridMap


def _rooms() -> GridMap:
    """6 m x 4 m at 0.1 m: walls round it, a wall with a door, a solid block (cells inside
    it have no free neighbour) and a few single cells."""
    occupancy = np.zeros((40, 60))
    occupancy[[0, -1]] = 1
    occupancy[:, [0, -1]] = 1
    occupancy[:25, 20:22] = 1
    occupancy[30:, 20:22] = 1
    occupancy[10:30, 35:50] = 1
    occupancy[[5, 33, 20], [10, 28, 55]] = 1
    return GridMap.from_occupancy(occupancy, 0.1)


def test_nearby_obstacles_match_the_exact_clearance_as_the_points_move() -> None:
    grid = _rooms()
    reach = 0.35
    nearby = NearbyObstacles(grid, reach, 0.8)
    rng = np.random.default_rng(7)
    points = rng.uniform([-1.5, -1.5], [7.5, 5.5], (500, 2))  # on, near and off the map
    for _ in range(6):  # a curve moving: its buckets are filled as it goes
        points = points + rng.normal(0.0, 0.15, points.shape)
        for asked in (reach, 0.1):
            distance, closest, lower = nearby(points, asked)
            exact, _ = nearest_obstacles(grid, points, asked)
            np.testing.assert_array_equal(np.isinf(distance), np.isinf(exact))
            finite = np.isfinite(exact)
            np.testing.assert_allclose(distance[finite], exact[finite], rtol=0, atol=1e-12)
            # the nearest point is on the nearest obstacle; the point itself where none is near
            gap = np.hypot(*(closest - points).T)
            np.testing.assert_allclose(gap[finite], exact[finite], rtol=0, atol=1e-12)
            np.testing.assert_array_equal(closest[~finite], points[~finite])
            # the lower bound holds everywhere and is the distance where that is known
            truth = point_clearances(grid, points)
            assert np.all(lower <= truth + 1e-12)
            assert np.all(lower[finite] == distance[finite])
            assert np.all(lower[~finite] >= asked - 1e-12)
    inside = np.array([[4.2, 2.0], [3.6, 1.2]])  # in the block, far from its boundary
    distance, closest, lower = nearby(inside, reach)
    np.testing.assert_array_equal(distance, [0.0, 0.0])
    np.testing.assert_array_equal(lower, [0.0, 0.0])
    degenerate = np.array([[np.nan, 1.0], [np.inf, 2.0], [-1e9, 3.0]])  # a trial gone wrong
    distance, closest, lower = nearby(degenerate, reach)
    np.testing.assert_array_equal(distance, [np.inf] * 3)
    np.testing.assert_array_equal(closest, degenerate)
