"""Clearance: the exact distance from points to the nearest blocked cell of a map.

A k-d tree of the boundary cells' centres is built once per map (``GridMap.derived``); a
blocked square can be nearer a point than its nearest centre's square only if its centre lies
within half a cell diagonal more, so only those few are measured exactly (``_nearest_squares``).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from planner_core.maps.grid import GridMap

__all__ = [
    "DiscField",
    "NearbyObstacles",
    "clearance",
    "nearest_obstacles",
    "point_clearances",
    "segment_clearances",
]

FloatArray = NDArray[np.float64]

NEAREST_CENTRES = 8
FAR_LISTS = 4.0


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


def _nearest_squares(
    tree: cKDTree, lows: FloatArray, xy: FloatArray, size: float, reach: float
) -> tuple[FloatArray, NDArray[np.int64]]:
    """For each point, the distance to the nearest boundary square and its index (``inf`` and
    -1 when none is within ``reach``), exact.

    The nearest square's centre lies at most half a cell diagonal farther than that square:
    the ``NEAREST_CENTRES`` nearest centres are measured; a point for which more centres may
    lie within that band (its last centre is not beyond the best square and the half
    diagonal) is measured again against every centre in the band.
    """
    half_diagonal = size * math.sqrt(0.5)
    count = min(NEAREST_CENTRES, tree.n)
    centres, index = tree.query(xy, k=count, distance_upper_bound=reach + half_diagonal)
    centres, index = centres.reshape(len(xy), count), index.reshape(len(xy), count)
    found = np.isfinite(centres)
    gaps = np.full(centres.shape, math.inf)
    rows, cols = np.nonzero(found)
    gaps[rows, cols] = _square_distance(xy[rows], lows[index[rows, cols]], size)
    pick = np.argmin(gaps, axis=1)
    distance = gaps[np.arange(len(xy)), pick]
    nearest = np.where(np.isfinite(distance), index[np.arange(len(xy)), pick], -1)
    open_ = found[:, -1] & (centres[:, -1] <= np.minimum(distance, reach) + half_diagonal)
    again = np.flatnonzero(open_)  # a dense cluster of boundary cells: rare
    if again.size:
        bands = tree.query_ball_point(xy[again], distance[again] + half_diagonal)
        counts = np.fromiter(map(len, bands), dtype=np.int64, count=again.size)
        owners = np.repeat(again, counts)
        cells = np.concatenate([np.asarray(band, dtype=np.int64) for band in bands])
        band_gaps = _square_distance(xy[owners], lows[cells], size)
        order = np.lexsort((band_gaps, owners))  # each point's nearest first
        first = order[np.concatenate([[True], owners[order][1:] != owners[order][:-1]])]
        distance[owners[first]], nearest[owners[first]] = band_gaps[first], cells[first]
    far = distance >= reach
    distance[far], nearest[far] = math.inf, -1
    return distance, nearest


def point_clearances(grid: GridMap, points: ArrayLike, cap: float = math.inf) -> FloatArray:
    """Distance from each point to the nearest blocked cell (0 inside one), up to ``cap``.

    Exact below ``cap`` (:func:`_nearest_squares` on the k-d tree of boundary cells, built
    once per map).
    """
    xy = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    tree, lows = grid.derived("boundary_tree", lambda: _boundary_tree(grid))
    if tree is None or xy.size == 0:
        return np.full(xy.shape[0], math.inf)
    best, _ = _nearest_squares(tree, lows, xy, grid.cell_size, cap)
    best = np.minimum(best, cap)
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


_CORNERS = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])


def segment_clearances(
    grid: GridMap, starts: ArrayLike, ends: ArrayLike, reach: float
) -> tuple[FloatArray, NDArray[np.int64]]:
    """The distance from each segment ``starts[i] -> ends[i]`` to the nearest blocked cell
    (0 where it meets one), exact where it is below ``reach`` (``inf`` beyond), and that
    cell's number (-1 beyond the reach).

    Between a segment and a square that do not meet, the least distance is from an end of
    one to the other: the segment's ends to the square, or the square's corners to the
    segment. The squares looked at are the boundary cells (a blocked cell with a free
    neighbour) whose centre lies within ``reach`` plus half the segment and half a cell
    diagonal of the segment's midpoint, with a blocked end of a segment counted as 0.
    """
    a = np.asarray(starts, dtype=np.float64).reshape(-1, 2)
    b = np.asarray(ends, dtype=np.float64).reshape(-1, 2)
    distance = np.full(a.shape[0], math.inf)
    cells = np.full(a.shape[0], -1, dtype=np.int64)
    tree, lows = grid.derived("boundary_tree", lambda: _boundary_tree(grid))
    if tree is None or a.size == 0:
        return distance, cells
    size = grid.cell_size
    middle = 0.5 * (a + b)
    bound = reach + 0.5 * np.hypot(*(b - a).T) + size * math.sqrt(0.5)
    centre, _ = tree.query(middle, distance_upper_bound=float(bound.max()))
    candidates = np.flatnonzero(centre <= bound)
    if candidates.size:
        neighbours = tree.query_ball_point(middle[candidates], bound[candidates])
        counts = np.fromiter((len(n) for n in neighbours), dtype=np.int64, count=candidates.size)
        owners = np.repeat(candidates, counts)
        near = np.concatenate([np.asarray(n, dtype=np.int64) for n in neighbours])
        gaps = _segment_square_distance(a[owners], b[owners], lows[near], size)
        order = np.lexsort((gaps, owners))
        first = order[np.concatenate([[True], owners[order][1:] != owners[order][:-1]])]
        kept = first[gaps[first] < reach]
        distance[owners[kept]] = gaps[kept]
        x0, y0 = grid.origin
        column = np.floor((lows[near[kept], 0] - x0) / size + 0.5).astype(np.int64)
        row = np.floor((lows[near[kept], 1] - y0) / size + 0.5).astype(np.int64)
        cells[owners[kept]] = row * grid.width + column
    for end in (a, b):  # an end deep inside an obstacle has no boundary cell near it
        inside = grid.cell_of(end[:, 0], end[:, 1]) >= 0
        blocked = inside & ~grid.points_feasible(end)
        distance[blocked] = 0.0
        cells[blocked] = grid.cell_of(end[blocked, 0], end[blocked, 1])
    return distance, cells


def _segment_square_distance(
    a: FloatArray, b: FloatArray, lows: FloatArray, size: float
) -> FloatArray:
    """Distance between segments ``a -> b`` and the squares ``[low, low + size]^2`` paired
    with them (0 where they meet)."""
    ends = np.minimum(_square_distance(a, lows, size), _square_distance(b, lows, size))
    corners = lows[:, None, :] + size * _CORNERS  # (N, 4, 2)
    along = b - a
    length_sq = np.maximum(np.einsum("nc,nc->n", along, along), 1e-300)
    u = np.einsum("nkc,nc->nk", corners - a[:, None], along) / length_sq[:, None]
    foot = a[:, None] + np.clip(u, 0.0, 1.0)[..., None] * along[:, None]
    gap = corners - foot
    to_corners = np.sqrt(np.einsum("nkc,nkc->nk", gap, gap)).min(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (lows - a) / along
        t2 = (lows + size - a) / along
    flat = along == 0
    within = (a >= lows) & (a <= lows + size)
    near_t = np.where(flat, np.where(within, -np.inf, np.inf), np.minimum(t1, t2))
    far_t = np.where(flat, np.where(within, np.inf, -np.inf), np.maximum(t1, t2))
    enter, leave = near_t.max(axis=1), far_t.min(axis=1)
    meets = (enter <= leave) & (leave >= 0.0) & (enter <= 1.0)
    return np.where(meets, 0.0, np.minimum(ends, to_corners))


def nearest_obstacles(
    grid: GridMap, points: ArrayLike, reach: float
) -> tuple[FloatArray, FloatArray]:
    """The distance from each point to the nearest blocked cell and that cell's nearest
    point, exact where the distance is below ``reach``; beyond it the distance is ``inf`` and
    the nearest point the point itself. A point inside a blocked cell has distance 0 and
    its own position as the nearest point."""
    xy = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    distance = np.full(xy.shape[0], math.inf)
    closest = xy.copy()
    tree, lows = grid.derived("boundary_tree", lambda: _boundary_tree(grid))
    if tree is None or xy.size == 0:
        return distance, closest
    size = grid.cell_size
    distance, nearest = _nearest_squares(tree, lows, xy, size, reach)
    who = np.flatnonzero(nearest >= 0)
    low = lows[nearest[who]]
    closest[who] = np.clip(xy[who], low, low + size)
    inside = grid.cell_of(xy[:, 0], xy[:, 1]) >= 0
    blocked = inside & ~grid.points_feasible(xy)
    distance[blocked] = 0.0
    closest[blocked] = xy[blocked]
    return distance, closest


class NearbyObstacles:
    """:func:`nearest_obstacles` within a fixed ``reach`` for points that keep to a small part
    of the map (a curve being refined), asked about again and again; and a lower bound of
    the distance beyond the reach.

    The map is cut into square buckets of ``bucket`` map units, with a ring of them round it
    at least ``reach`` wide (a point beyond that is beyond the reach). A bucket is filled
    the first time a point falls in it, with the buckets around it (all a call needs
    together, two queries of the map's k-d tree): with a lower bound of the clearance of its
    centre and the boundary squares whose centre lies within ``reach``, half the bucket's
    diagonal and half a cell's diagonal of its centre. Every square within ``reach`` of a
    point in the bucket is among those, so the point's nearest obstacle is the nearest of
    them, exact.
    """

    def __init__(self, grid: GridMap, reach: float, bucket: float) -> None:
        self.grid, self.reach, self.bucket = grid, reach, bucket
        self.tree, self.lows = grid.derived("boundary_tree", lambda: _boundary_tree(grid))
        x_min, x_max, y_min, y_max = grid.extent
        ring = math.ceil(reach / bucket)  # buckets beyond the map on each side
        self.corner = np.array([x_min - ring * bucket, y_min - ring * bucket])
        self.shape = (
            math.ceil((y_max - y_min) / bucket) + 2 * ring,
            math.ceil((x_max - x_min) / bucket) + 2 * ring,
        )
        self.last = np.array([self.shape[1] - 1.0, self.shape[0] - 1.0])  # (column, row)
        self.rows = np.array([1.0, self.shape[1]])  # bucket (column, row) is (column, row) @ rows
        # the blocked cells with a ring of free ones round the map, flat: cell (column, row)
        # is padded[(column, row) @ strides + inner], the ring at -1 and (width, height)
        height, width = grid.blocked.shape
        self.padded = grid.derived(
            "blocked_in_free_ring", lambda: np.pad(grid.blocked, 1).reshape(-1)
        )
        self.beyond = np.array([width, height], dtype=np.float64)
        self.strides = np.array([1.0, width + 2.0])
        self.inner = width + 3
        # every square within ``listed`` of a bucket's centre is in its list
        self.listed = reach + bucket * math.sqrt(0.5)
        # bucket b's squares are squares[first[b] : first[b] + counts[b]] (counts 0: not
        # filled yet; zeros, so that only the pages of buckets filled are ever touched), the
        # last of them a sentinel at infinity (squares[0] for a bucket with no others);
        # clear[b] bounds its centre's clearance from below
        self.first = np.zeros(self.shape[0] * self.shape[1], dtype=np.int64)
        self.counts = np.zeros_like(self.first)
        self.clear = np.zeros(self.first.size)
        self.squares = np.full((1, 2), math.inf)

    def __call__(
        self, points: FloatArray, reach: float
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The distance from each point to the nearest blocked cell and that cell's nearest
        point, as :func:`nearest_obstacles` (``reach`` at most the one given at
        construction); and a lower bound of the distance, the distance itself where that is
        below the reach."""
        given = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        if self.tree is None or given.size == 0:
            return (
                np.full(given.shape[0], math.inf),
                given.copy(),
                np.full(given.shape[0], math.inf),
            )
        xy = np.where(np.isfinite(given), given, -1e300)  # a degenerate point: far off the map
        place = (xy - self.corner) / self.bucket
        # a point beyond the ring of buckets round the map is beyond the reach: any bucket
        # near it does
        cell = np.minimum(np.maximum(np.floor(place), 0.0), self.last)
        buckets = (cell @ self.rows).astype(np.int64)
        missing = self.counts[buckets] == 0
        if missing.any():  # and the buckets around them, where the curve may go next
            self._fill(self._around(np.unique(buckets[missing])))
        offset = self.bucket * np.hypot(*(place - cell - 0.5).T)
        nearest, closest = self._nearest(buckets, xy)
        # a square not in the bucket's list is farther than ``listed`` from its centre
        unlisted = self.listed - offset
        distance = np.where(nearest <= unlisted, nearest, math.inf)
        lower = np.maximum(np.minimum(nearest, unlisted), self.clear[buckets] - offset)
        lower = np.where(np.isinf(distance), np.maximum(lower, self.reach), lower)
        # a point inside a blocked cell (not only a boundary one) is at 0
        spot = np.floor((xy - self.grid.origin) / self.grid.cell_size)
        spot = np.minimum(np.maximum(spot, -1.0), self.beyond)  # off the map: on the ring
        blocked = np.flatnonzero(self.padded[(spot @ self.strides).astype(np.int64) + self.inner])
        if blocked.size:
            distance[blocked], closest[blocked], lower[blocked] = 0.0, xy[blocked], 0.0
        far = distance >= reach
        distance = np.where(far, math.inf, distance)
        return distance, np.where(far[:, None], given, closest), lower

    def _around(self, buckets: NDArray[np.int64]) -> NDArray[np.int64]:
        """The buckets not filled yet of the 3 x 3 blocks around ``buckets``."""
        rows, cols = np.divmod(buckets, self.shape[1])
        steps = np.arange(-1, 2)
        rows = np.minimum(
            np.maximum(rows[:, None, None] + steps[None, :, None], 0), self.shape[0] - 1
        )
        cols = np.minimum(
            np.maximum(cols[:, None, None] + steps[None, None, :], 0), self.shape[1] - 1
        )
        block = np.unique(rows * self.shape[1] + cols)
        return block[self.counts[block] == 0]

    def _centres(self, buckets: NDArray[np.int64]) -> FloatArray:
        """The centres of ``buckets``."""
        rows, cols = np.divmod(buckets, self.shape[1])
        return self.corner + (np.stack([cols, rows], axis=-1) + 0.5) * self.bucket

    def _nearest(self, buckets: NDArray[np.int64], xy: FloatArray) -> tuple[FloatArray, FloatArray]:
        """The nearest of the squares of each point's bucket: its distance and nearest point."""
        counts = self.counts[buckets]
        ends = np.cumsum(counts)
        starts = ends - counts
        owners = np.repeat(np.arange(xy.shape[0]), counts)
        pairs = np.arange(ends[-1])
        index = pairs + np.repeat(self.first[buckets] - starts, counts)
        size = self.grid.cell_size
        gaps = _square_distance(xy[owners], self.squares[index], size)
        distance = np.minimum.reduceat(gaps, starts)
        # the first square at that distance
        hits = np.minimum.reduceat(np.where(gaps == distance[owners], pairs, pairs.size), starts)
        low = self.squares[index[hits]]
        closest = np.where(np.isfinite(low), np.minimum(np.maximum(xy, low), low + size), xy)
        return distance, closest

    def _fill(self, buckets: NDArray[np.int64]) -> None:
        """The lists of ``buckets`` (not filled yet)."""
        if buckets.size == 0:
            return
        assert self.tree is not None
        centres = self._centres(buckets)
        half_diagonal = self.grid.cell_size * math.sqrt(0.5)
        # a square is within half a diagonal of its centre; a centre farther than
        # ``FAR_LISTS`` lists from every one is bounded by that (the query stops sooner)
        bound = FAR_LISTS * self.listed
        nearest, _ = self.tree.query(centres, distance_upper_bound=bound)
        self.clear[buckets] = np.minimum(nearest, bound) - half_diagonal
        self.first[buckets], self.counts[buckets] = 0, 1
        near = np.flatnonzero(nearest - half_diagonal < self.listed)
        if near.size == 0:
            return
        lists = self.tree.query_ball_point(centres[near], self.listed + half_diagonal)
        counts = np.fromiter(map(len, lists), dtype=np.int64, count=near.size) + 1
        cells = np.concatenate([np.asarray(found + [-1], dtype=np.int64) for found in lists])
        lows = np.where((cells >= 0)[:, None], self.lows[cells], math.inf)
        self.first[buckets[near]] = self.squares.shape[0] + np.cumsum(counts) - counts
        self.counts[buckets[near]] = counts
        self.squares = np.concatenate([self.squares, lows])


class DiscField:
    """Which points are bad for a robot's disc of ``radius`` on ``grid`` (the map as given):
    nearer than the radius to a blocked cell, or off the map; exact, by the clearance of
    each point (the interface of :class:`~planner_core.maps.collision.ObstacleField`)."""

    def __init__(self, grid: GridMap, radius: float) -> None:
        self.grid = grid
        self.radius = float(radius)

    def bad_xy(self, x: FloatArray, y: FloatArray) -> NDArray[np.bool_]:
        """True where the point ``(x, y)`` is nearer than the radius to an obstacle or off
        the map."""
        xy = np.stack([np.ravel(x), np.ravel(y)], axis=-1).astype(np.float64)
        x_min, x_max, y_min, y_max = self.grid.extent
        off = (xy[:, 0] < x_min) | (xy[:, 0] > x_max) | (xy[:, 1] < y_min) | (xy[:, 1] > y_max)
        near = point_clearances(self.grid, xy, cap=self.radius) < self.radius
        return np.asarray(off | near).reshape(np.shape(x))
