"""Feasibility of points, polylines and whole Bezier curves on a grid map (Definition 1).

Three levels, from fast to exact:

* :class:`ObstacleField` answers, for many points at once, "is this point closer than
  ``margin`` to a blocked cell or to the map edge?"; with ``margin = 0`` it is exactly
  Definition 1. The path cost uses it on every sample of every particle.
* :func:`segment_violations` tests every segment of a polyline against the blocked squares
  (the cells each segment crosses), so a segment that cuts a cell's corner between two
  feasible samples is caught.
* :func:`check_pieces` gives the verdict on a continuous curve (its Bezier pieces): it
  samples densely enough that the curve stays within ``tolerance / 2`` of its polyline (a
  bound from the second derivative's control polygon) and tests that polyline against
  squares shrunk accordingly,
  so "feasible" means the curve never reaches more than ``tolerance`` into a blocked cell or
  outside the map (``docs/design.md``, "Feasible").
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner_core.maps.grid import GridMap

__all__ = [
    "ObstacleField",
    "obstacle_field",
    "segment_violations",
    "segments_violations",
]

FloatArray = NDArray[np.float64]

_GOOD, _CORNER, _MIXED, _BAD = 0, 1, 2, 3
_FINE_CELLS = 1 << 20
_JOIN = 1e-9


def _padded_blocked(grid: GridMap) -> NDArray[np.bool_]:
    """The blocked array with a ring of blocked cells around it (outside the map)."""
    return np.pad(grid.blocked, 1, constant_values=True)


def obstacle_field(grid: GridMap, margin: float) -> ObstacleField:
    """The :class:`ObstacleField` of a map for a margin, built once per map and margin."""
    return grid.derived(("obstacle_field", margin), lambda: ObstacleField(grid, margin))


class ObstacleField:
    """Vectorised test "closer than ``margin`` to an obstacle or the map edge".

    Each cell is split into 3 x 3 regions by lines ``margin`` from its sides. A point in a free
    cell is bad when it lies in a side region next to a blocked neighbour, or in a corner
    region within ``margin`` of a blocked diagonal neighbour's corner. Outside the map counts
    as blocked. The answer is exact for ``0 <= margin < cell_size / 2``.

    For speed a finer raster (about 16 x 16 per cell, fewer on big maps) is classified once as
    all-good, all-bad or mixed; a point costs one look-up there, and only points in mixed fine
    cells (those a region line or a corner circle crosses) take the exact 3 x 3 test. Only free
    cells next to a blocked one can be mixed, so only they get a 3 x 3 table: building the
    field costs a few passes over the map plus work proportional to the obstacles' boundary.
    """

    def __init__(self, grid: GridMap, margin: float = 0.0) -> None:
        margin = float(margin)
        if not 0.0 <= margin < grid.cell_size / 2:
            raise ValueError(
                f"clearance margin must be in [0, cell_size/2) = [0, {grid.cell_size / 2}), "
                f"got {margin}"
            )
        self.grid = grid
        self.margin = margin
        padded = _padded_blocked(grid)
        height, width = padded.shape
        self._shape = (height, width)

        def neighbour(dy: int, dx: int) -> NDArray[np.bool_]:
            return padded[1 + dy : height - 1 + dy, 1 + dx : width - 1 + dx]

        near = np.zeros(grid.blocked.shape, dtype=bool)
        if margin > 0:
            for dy in (-1, 0, 1):
                for dx in (-1, 0, 1):
                    if dy or dx:
                        near |= neighbour(dy, dx)
            near &= ~grid.blocked
        rows, cols = np.nonzero(near)
        table = np.empty((rows.size, 3, 3), dtype=np.int8)
        table[:, 1, 1] = _GOOD
        for ry, dy in ((0, -1), (1, 0), (2, 1)):
            for rx, dx in ((0, -1), (1, 0), (2, 1)):
                if dy == 0 and dx == 0:
                    continue
                if dy == 0 or dx == 0:
                    table[:, ry, rx] = np.where(padded[rows + 1 + dy, cols + 1 + dx], _BAD, _GOOD)
                    continue
                sides = padded[rows + 1 + dy, cols + 1] | padded[rows + 1, cols + 1 + dx]
                corner = np.where(padded[rows + 1 + dy, cols + 1 + dx], _CORNER, _GOOD)
                table[:, ry, rx] = np.where(sides, _BAD, corner)
        self._table = table.reshape(-1)
        self._slot = np.full((height, width), -1, dtype=np.int64)
        self._slot[rows + 1, cols + 1] = np.arange(rows.size)
        self._factor = self._fine_factor(height * width)
        k = self._factor
        fine = np.empty((height, k, width, k), dtype=np.int8)
        fine[...] = np.where(padded, _BAD, _GOOD)[:, None, :, None]
        fine[rows + 1, :, cols + 1, :] = self._classify_fine(table)
        self._fine = fine.reshape(-1)
        self._fine_width = width * k
        self._fine_height = height * k
        self._buffers: dict[tuple[tuple[int, ...], str], tuple[NDArray[Any], ...]] = {}

    def _fine_factor(self, cells: int) -> int:
        """Fine cells per cell side: about 16, chosen so the margin lines fall on fine-cell
        edges when possible (then only fine cells on corner arcs are mixed)."""
        cap = max(1, min(40, int(math.sqrt(_FINE_CELLS / cells))))
        preferred = min(cap, 16)
        if self.margin == 0.0:
            return 1
        for factor in [*range(preferred, cap + 1), *range(preferred - 1, 0, -1)]:
            steps = self.margin * factor / self.grid.cell_size
            if abs(steps - round(steps)) < 1e-9:
                return factor
        return preferred

    def _classify_fine(self, table: NDArray[np.int8]) -> NDArray[np.int8]:
        """Fine codes ``(n, k, k)`` of the tabled cells: _GOOD, _BAD, or _MIXED where the exact
        test is needed.

        A fine cell overlaps a block of the 3 x 3 regions (rows ``first..last`` of the
        regions, columns likewise): it is _BAD or _GOOD when the whole block is, and a fine
        cell inside one corner region that holds a corner circle is decided by the circle.
        Each block that occurs is reduced once for all tabled cells.
        """
        k, size, m = self._factor, self.grid.cell_size, self.margin
        lower = np.arange(k) * (size / k)
        upper = lower + size / k
        first = (lower >= m).astype(int) + (lower >= size - m)
        last = (upper > m).astype(int) + (upper > size - m)
        pairs = list(zip(first.tolist(), last.tolist(), strict=True))
        spans = sorted(set(pairs))
        bad, good = table == _BAD, table == _GOOD
        blocks = np.empty((table.shape[0], len(spans), len(spans)), dtype=np.int8)
        for row, (r0, r1) in enumerate(spans):
            for col, (c0, c1) in enumerate(spans):
                pure = np.where(bad[:, r0 : r1 + 1, c0 : c1 + 1].all(axis=(1, 2)), _BAD, _MIXED)
                blocks[:, row, col] = np.where(
                    good[:, r0 : r1 + 1, c0 : c1 + 1].all(axis=(1, 2)), _GOOD, pure
                )
        span = np.array([spans.index(pair) for pair in pairs])
        fine = blocks[:, span[:, None], span[None, :]]
        single = first == last
        at_corner = single & (first != 1)
        rows, cols = np.nonzero(at_corner[:, None] & at_corner[None, :])
        if rows.size:
            cx = np.where(first[cols] == 0, 0.0, size)
            cy = np.where(first[rows] == 0, 0.0, size)
            near_x = np.maximum(np.maximum(0.0, lower[cols] - cx), cx - upper[cols])
            near_y = np.maximum(np.maximum(0.0, lower[rows] - cy), cy - upper[rows])
            far_x = np.maximum(np.abs(lower[cols] - cx), np.abs(upper[cols] - cx))
            far_y = np.maximum(np.abs(lower[rows] - cy), np.abs(upper[rows] - cy))
            corner = np.where(
                far_x**2 + far_y**2 < m * m,
                _BAD,
                np.where(near_x**2 + near_y**2 >= m * m, _GOOD, _MIXED),
            ).astype(np.int8)
            holds = table[:, first[rows], first[cols]] == _CORNER
            fine[:, rows, cols] = np.where(holds, corner, fine[:, rows, cols])
        return fine

    def bad(self, points: ArrayLike) -> NDArray[np.bool_]:
        """True where a point ``(..., 2)`` is within ``margin`` of an obstacle or the map edge."""
        xy = np.asarray(points, dtype=np.float64)
        return self.bad_xy(xy[..., 0], xy[..., 1])

    def bad_xy(self, x: FloatArray, y: FloatArray) -> NDArray[np.bool_]:
        """:meth:`bad` for coordinates given as two arrays of the same shape."""
        u, v, row, column, index = self._scratch(np.shape(x), np.result_type(x, y))
        scale = self._factor / self.grid.cell_size
        np.multiply(x, scale, out=u)
        u += self._factor - self.grid.origin[0] * scale
        np.multiply(y, scale, out=v)
        v += self._factor - self.grid.origin[1] * scale
        np.clip(u, 0.0, self._fine_width - 1, out=u)
        np.clip(v, 0.0, self._fine_height - 1, out=v)
        # The fine cell's flat index in 32-bit integers where the raster allows (converting
        # floats to them is 5x faster than to 64-bit ones), widened once for the look-up.
        np.copyto(row, v, casting="unsafe")
        row *= self._fine_width
        np.copyto(column, u, casting="unsafe")
        row += column
        np.copyto(index, row)
        code = self._fine.take(index)
        bad = code == _BAD
        maybe = code == _MIXED
        if maybe.any():
            mixed = np.flatnonzero(maybe)
            bad.reshape(-1)[mixed] = self._exact(np.ravel(x)[mixed], np.ravel(y)[mixed])
        return bad

    def _scratch(self, shape: tuple[int, ...], dtype: np.dtype[Any]) -> tuple[NDArray[Any], ...]:
        """Reusable buffers for one input shape and precision (allocating them per call is
        slower)."""
        key = (shape, dtype.str)
        buffers = self._buffers.get(key)
        if buffers is None:
            if len(self._buffers) > 8:
                self._buffers.clear()
            narrow = np.int32 if self._fine.size < 2**31 else np.intp
            buffers = (
                np.empty(shape, dtype=dtype),
                np.empty(shape, dtype=dtype),
                np.empty(shape, dtype=narrow),
                np.empty(shape, dtype=narrow),
                np.empty(shape, dtype=np.intp),
            )
            self._buffers[key] = buffers
        return buffers

    def _exact(self, x: FloatArray, y: FloatArray) -> NDArray[np.bool_]:
        """The 3 x 3 region test, for points the fine raster leaves open (all in tabled cells)."""
        size = self.grid.cell_size
        height, width = self._shape
        with np.errstate(invalid="ignore"):
            u = (x - self.grid.origin[0]) / size + 1.0
            v = (y - self.grid.origin[1]) / size + 1.0
            col = np.clip(np.floor(u), 0, width - 1)
            row = np.clip(np.floor(v), 0, height - 1)
        fx = (u - col) * size
        fy = (v - row) * size
        m = self.margin
        rx = (fx >= m).astype(np.int64) + (fx >= size - m)
        ry = (fy >= m).astype(np.int64) + (fy >= size - m)
        slot = self._slot[row.astype(np.int64), col.astype(np.int64)]
        code = self._table[(slot * 3 + ry) * 3 + rx]
        cx = fx - (rx == 2) * size
        cy = fy - (ry == 2) * size
        near_corner = cx * cx + cy * cy < m * m
        return (code + near_corner) >= 2


def _split_long_segments(
    a: FloatArray, b: FloatArray, max_step: float
) -> tuple[FloatArray, FloatArray, NDArray[np.int64]]:
    """Pieces of segments ``a[i] -> b[i]``, none longer than ``max_step`` per axis.

    Also returns, for every piece, the index of the segment it belongs to.
    """
    length = np.max(np.abs(b - a), axis=-1)
    pieces = np.maximum(1, np.ceil(length / max_step)).astype(np.int64)
    owner = np.repeat(np.arange(a.shape[0]), pieces)
    if owner.size == a.shape[0]:
        return a, b, owner
    offsets = np.arange(owner.size) - np.repeat(np.cumsum(pieces) - pieces, pieces)
    frac0 = (offsets / pieces[owner])[:, None]
    frac1 = ((offsets + 1) / pieces[owner])[:, None]
    delta = b[owner] - a[owner]
    return a[owner] + frac0 * delta, a[owner] + frac1 * delta, owner


def segment_violations(
    grid: GridMap, points: ArrayLike, shrink: float = 0.0
) -> tuple[NDArray[np.bool_], NDArray[np.int64]]:
    """Which segments of a polyline enter a blocked cell or leave the map.

    See :func:`segments_violations`; this is it for ``points[:-1] -> points[1:]``.
    """
    xy = np.asarray(points, dtype=np.float64)
    return segments_violations(grid, xy[:-1], xy[1:], shrink)


def segments_violations(
    grid: GridMap, starts: ArrayLike, ends: ArrayLike, shrink: float = 0.0
) -> tuple[NDArray[np.bool_], NDArray[np.int64]]:
    """Which segments ``starts[i] -> ends[i]`` enter a blocked cell or leave the map.

    A segment violates when it meets the open square of a blocked cell shrunk by ``shrink`` on
    every side, or when one of its points lies more than ``shrink`` outside the map. A negative
    ``shrink`` grows the squares and shrinks the map instead (a conservative test). Returns the
    per-segment flag and the first offending cell number per segment (-1 for outside the map
    or no violation). Segments longer than half a cell are split internally, so every piece
    meets at most the 2 x 2 cells of its bounding box.
    """
    first = np.asarray(starts, dtype=np.float64).reshape(-1, 2)
    last = np.asarray(ends, dtype=np.float64).reshape(-1, 2)
    size = grid.cell_size
    x_min, x_max, y_min, y_max = grid.extent

    def outside(xy: FloatArray) -> NDArray[np.bool_]:
        return (
            (xy[:, 0] < x_min - shrink)
            | (xy[:, 0] > x_max + shrink)
            | (xy[:, 1] < y_min - shrink)
            | (xy[:, 1] > y_max + shrink)
        )

    n_segments = first.shape[0]
    violated = outside(first) | outside(last)
    cells = np.full(n_segments, -1, dtype=np.int64)

    a, b, owner = _split_long_segments(first, last, 0.5 * size)
    reach = max(-shrink, 0.0) / size
    if reach > 0.25:
        raise ValueError("a negative shrink (grown squares) must stay below a quarter cell")
    # A piece is at most half a cell long per axis, so each of its points lies within
    # 0.36 cells of an end: ends in cells that keep that much (plus the growth) from every
    # blocked square clear the piece at once, and only the rest take the exact slab test.
    roomy = grid.inflate(size * (0.36 + reach))
    clear = roomy.points_feasible(a) & roomy.points_feasible(b)
    # A piece that starts deep inside a blocked cell meets it: no need for the slab test.
    deep, deep_cell = _deep_inside(grid, a, max(shrink, 0.0))
    unsure = np.flatnonzero(~clear & ~deep)
    hit_any = deep.copy()
    hit_cell = np.where(deep, deep_cell, -1)
    if unsure.size:
        hit_any[unsure], hit_cell[unsure] = _pieces_meet_blocked(
            grid, a[unsure], b[unsure], shrink, reach
        )
    piece_violated = np.zeros(n_segments, dtype=bool)
    np.logical_or.at(piece_violated, owner, hit_any)
    first_cell = np.full(n_segments, -1, dtype=np.int64)
    order = np.flatnonzero(hit_any)[::-1]
    first_cell[owner[order]] = hit_cell[order]
    cells = np.where(piece_violated, first_cell, cells)
    return violated | piece_violated, cells


def _deep_inside(
    grid: GridMap, points: FloatArray, shrink: float
) -> tuple[NDArray[np.bool_], NDArray[np.int64]]:
    """Points inside a blocked cell and more than ``shrink`` (plus a hair) from its sides."""
    size = grid.cell_size
    col, row, inside = grid._indices(points[:, 0], points[:, 1])
    number = row * grid.width + col
    x0, y0 = grid.origin
    fx = points[:, 0] - (x0 + col * size)
    fy = points[:, 1] - (y0 + row * size)
    edge = shrink + _JOIN * size
    away = (fx > edge) & (fx < size - edge) & (fy > edge) & (fy < size - edge)
    deep = inside & grid.blocked.reshape(-1)[number] & away
    return deep, np.where(deep, number, -1)


def _join_codes(grid: GridMap) -> NDArray[np.uint8]:
    """Per padded cell, which of its sides face a blocked neighbour: bits left, right, below,
    above (the outside of the map counts as blocked)."""
    padded = grid.derived("padded_blocked", lambda: _padded_blocked(grid))
    ring = np.pad(padded, 1, constant_values=True)
    codes = ring[1:-1, :-2].astype(np.uint8)
    codes |= ring[1:-1, 2:].astype(np.uint8) << 1
    codes |= ring[:-2, 1:-1].astype(np.uint8) << 2
    codes |= ring[2:, 1:-1].astype(np.uint8) << 3
    return codes


def _pieces_meet_blocked(
    grid: GridMap, a: FloatArray, b: FloatArray, shrink: float, reach: float
) -> tuple[NDArray[np.bool_], NDArray[np.int64]]:
    """Exact test of short pieces against the 2 x 2 cells of their (grown) bounding boxes.

    The obstacle is the union of the blocked cells (and the outside of the map): a side that
    a blocked square shares with a blocked neighbour is inside that union, so there the box
    reaches a hair past the side instead of being shrunk, and a piece running exactly along
    the edge between two blocked cells meets it.
    """
    size = grid.cell_size
    padded = grid.derived("padded_blocked", lambda: _padded_blocked(grid))
    joins = grid.derived("join_codes", lambda: _join_codes(grid))
    height, width = padded.shape
    origin = np.array(grid.origin)
    local_a = (a - origin) / size + 1.0
    local_b = (b - origin) / size + 1.0
    base = np.floor(np.minimum(local_a, local_b) - reach)
    top = np.floor(np.maximum(local_a, local_b) + reach)
    direction = b - a
    # how far each side of a box moves in: shrink where the neighbour is free, out by a hair
    # where it is blocked, indexed by the side's bit
    inset = np.array([shrink, -_JOIN * size])
    hit_any = np.zeros(a.shape[0], dtype=bool)
    hit_cell = np.full(a.shape[0], -1, dtype=np.int64)
    named = np.zeros(a.shape[0], dtype=bool)
    for ox in (0, 1):
        for oy in (0, 1):
            col = base[:, 0] + ox
            row = base[:, 1] + oy
            ci = np.clip(col, 0, width - 1).astype(np.int64)
            ri = np.clip(row, 0, height - 1).astype(np.int64)
            candidate = np.flatnonzero((col <= top[:, 0]) & (row <= top[:, 1]) & padded[ri, ci])
            if not candidate.size:
                continue
            r, c = ri[candidate], ci[candidate]
            code = joins[r, c]
            low = np.stack([c - 1.0, r - 1.0], axis=-1) * size + origin
            lower = low + np.stack([inset[code & 1], inset[(code >> 2) & 1]], axis=-1)
            upper = low + size - np.stack([inset[(code >> 1) & 1], inset[(code >> 3) & 1]], axis=-1)
            start, step = a[candidate], direction[candidate]
            hit = _segment_meets_box(start, step, lower, upper)
            if not hit.any():
                continue
            hits = candidate[hit]
            inside_map = (c >= 1) & (c <= width - 2) & (r >= 1) & (r <= height - 2)
            number = np.where(inside_map, (r - 1) * grid.width + (c - 1), -1)[hit]
            # name the cell a piece enters itself rather than one whose shared side it grazes
            own = _segment_meets_box(
                start[hit], step[hit], low[hit] + shrink, low[hit] + size - shrink
            )
            rename = (own & ~named[hits]) | ~hit_any[hits]
            hit_cell[hits[rename]] = number[rename]
            named[hits] |= own
            hit_any[hits] = True
    return hit_any, hit_cell


def _segment_meets_box(
    start: FloatArray, direction: FloatArray, low: FloatArray, high: FloatArray
) -> NDArray[np.bool_]:
    """Slab test: does segment ``start + u * direction``, u in [0, 1], meet the open box?"""
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (low - start) / direction
        t2 = (high - start) / direction
    flat = direction == 0
    inside_slab = (start > low) & (start < high)
    t_near = np.where(flat, np.where(inside_slab, -np.inf, np.inf), np.minimum(t1, t2))
    t_far = np.where(flat, np.where(inside_slab, np.inf, -np.inf), np.maximum(t1, t2))
    enter = np.max(t_near, axis=-1)
    leave = np.min(t_far, axis=-1)
    return (enter < leave) & (leave > 0.0) & (enter < 1.0) & (high > low).all(axis=-1)
