"""Clearance: the exact distance from points to the nearest blocked cell of a map.

A k-d tree of the boundary cells' centres is built once per map (``GridMap.derived``); a
blocked square can be nearer a point than its nearest centre's square only if its centre lies
within half a cell diagonal more, so only those few are measured exactly.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from planner_core.maps.grid import GridMap

__all__ = ["clearance", "point_clearances"]

FloatArray = NDArray[np.float64]


def _boundary_tree(grid: GridMap) -> tuple[cKDTree | None, FloatArray]:
    """A k-d tree of the centres of blocked cells with a free 4-neighbour (or of all blocked)."""
    ring = np.pad(~grid.blocked, 1, constant_values=False)
    free_next = ring[:-2, 1:-1] | ring[2:, 1:-1] | ring[1:-1, :-2] | ring[1:-1, 2:]
    rows, cols = np.nonzero(grid.blocked & free_next)
    if rows.size == 0:
        rows, cols = np.nonzero(grid.blocked)
    if rows.size == 0:
        return None, np.empty((0, 2))
    x0, y0 = grid.origin
    size = grid.cell_size
    lows = np.stack([x0 + cols * size, y0 + rows * size], axis=-1)
    return cKDTree(lows + 0.5 * size), lows


def _square_distance(points: FloatArray, lows: FloatArray, size: float) -> FloatArray:
    """Distance from each point to the square ``[low, low + size]^2`` paired with it."""
    gap = np.maximum(np.maximum(lows - points, points - (lows + size)), 0.0)
    return np.asarray(np.hypot(gap[..., 0], gap[..., 1]))


def point_clearances(grid: GridMap, points: ArrayLike, cap: float = math.inf) -> FloatArray:
    """Distance from each point to the nearest blocked cell (0 inside one), up to ``cap``.

    Exact below ``cap``: the k-d tree of boundary cells (built once per map) gives each
    point's nearest cell centre; a blocked square can be nearer than that cell's square only
    if its centre lies within half a cell diagonal more, so only those are measured.
    """
    xy = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    tree, lows = grid.derived("boundary_tree", lambda: _boundary_tree(grid))
    if tree is None or xy.size == 0:
        return np.full(xy.shape[0], math.inf)
    size = grid.cell_size
    reach = size * math.sqrt(0.5)
    _, nearest = tree.query(xy)
    best = np.minimum(_square_distance(xy, lows[nearest], size), cap)
    neighbours = tree.query_ball_point(xy, best + reach)
    counts = np.fromiter((len(n) for n in neighbours), dtype=np.int64, count=len(neighbours))
    owners = np.repeat(np.arange(xy.shape[0]), counts)
    cells = np.concatenate([np.asarray(n, dtype=np.int64) for n in neighbours])
    np.minimum.at(best, owners, _square_distance(xy[owners], lows[cells], size))
    inside = grid.cell_of(xy[:, 0], xy[:, 1]) >= 0
    best[inside & ~grid.points_feasible(xy)] = 0.0
    return best


def clearance(grid: GridMap, points: ArrayLike) -> float:
    """Smallest distance from the points to a blocked cell (0 when a point is inside one).

    Exact, as :func:`point_clearances`, but only the points that may hold the minimum are
    measured in full.
    """
    xy = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    tree, lows = grid.derived("boundary_tree", lambda: _boundary_tree(grid))
    if tree is None or xy.size == 0:
        return math.inf
    inside = grid.cell_of(xy[:, 0], xy[:, 1]) >= 0
    if np.any(inside & ~grid.points_feasible(xy)):
        return 0.0
    reach = grid.cell_size * math.sqrt(0.5)
    centre_distance, nearest = tree.query(xy)
    best = float(_square_distance(xy, lows[nearest], grid.cell_size).min())
    contenders = xy[centre_distance - reach <= best]
    return min(best, float(point_clearances(grid, contenders, best).min(initial=best)))
