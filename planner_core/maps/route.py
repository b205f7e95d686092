"""Grid routes that seed the swarm: an 8-connected cell path, pulled taut.

The cell path is an A* search (python-tcod's compiled pathfinder) on the planning grid, where
a diagonal move is allowed only when both cells beside it are free, so the path never squeezes
between two blocked cells that touch at a corner. The search runs in a window around start and
goal that grows until the path no longer touches its edge. A window of up to
``HIERARCHY_CELLS`` cells is searched with a weighted heuristic (``GREEDY = 1.2``): at most
20 % costlier than the cheapest cell path for a tenth of the expanded cells. A bigger one
(a route across a big map) is searched coarse to fine: the cheapest path of ``COARSE`` x
``COARSE`` blocks (a block free when one of its cells is, its cost the mean of its free
cells'), then the cheapest cell path in a corridor ``CORRIDOR`` blocks either side of it,
both exact A* (a consistent heuristic expands each cell once; tcod's weighted search
re-expands cells, about nine times each on Nav2's 2000 x 2000 benchmark fields). On those
fields that is 0.63x the route's time and 4 % cheaper (the weighted search's path is about
4 % costlier than the cheapest); where the corridor holds no path (a wall of cells touching
at their corners, whose blocks all hold free cells) the whole window is searched as a small
one.

The cost of entering a cell grows with its proximity to obstacles, as in Nav2's cost-aware
planners (its inflation layer's cost ``252 exp(-cost_scaling_factor (d - r))``, which Smac
Planner 2D adds to a step's length times ``cost_travel_multiplier``): a step costs its length
times ``1 + PROXIMITY_COST exp(-c / (DECAY margin))``, ``c`` the distance from the cell's
centre to the nearest blocked square of the planning grid (already inflated by the robot
radius). Next to an obstacle a step costs 3 times its length, one margin away 1.5 times, two
margins away 1.14 times: the path keeps away from obstacles where the room allows, and a
corridor costs at most three times its length, so the route goes round it only when the way
round is shorter than that. (A flat factor of 4 for every cell within the margin made routes
go round corridors whenever the way round was less than four times as long, and left them
indifferent to clearance beyond the margin.)

:func:`route` then pulls the path taut (string pulling by visibility splitting): a shortcut
never meets a blocked cell, and all along it (every half cell) keeps within
``TOLERANCE_CELLS`` the clearance the cell path had near the place it replaces (the least
within ``NEARBY_CELLS`` cells, capped at the margin), so the taut polyline keeps the
clearance the search chose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import tcod.path
from numpy.typing import NDArray
from scipy import ndimage

from planner_core.maps.grid import GridMap

__all__ = [
    "PROXIMITY_COST",
    "NoGridPathError",
    "Route",
    "RouteField",
    "grid_path",
    "route",
    "route_field",
    "shortcut_polyline",
    "spread_along",
]

FloatArray = NDArray[np.float64]

PROXIMITY_COST = 2.0
DECAY = 0.75
GREEDY = 1.2
TOUCH_GAP = 1e-3
TILE = 128
_UNIT = 10  # the integer cost of a free step far from obstacles
_CARDINAL, _DIAGONAL = 169, 239  # 239 / 169 = sqrt(2) to 1e-5
_DIAGONALS = ((-1, -1), (-1, 1), (1, -1), (1, 1))
_WINDOW_PAD = 64
_WINDOW_SPREAD = 8  # the first window reaches 1/8 of |drow| + |dcol| beyond start and goal
TOLERANCE_CELLS = 0.25
NEARBY_CELLS = 4
# how far a route looks for a free cell from a start or goal its grid blocks (an inflated
# map is conservative by up to a cell and a half, its square against the disc)
ENDPOINT_REACH_CELLS = 3
COARSE = 4
CORRIDOR = 1
HIERARCHY_CELLS = 1 << 16


class NoGridPathError(ValueError):
    """No chain of free cells connects the start to the goal."""


@dataclass(frozen=True)
class Route:
    """A grid route: the cell path and its taut polyline (map units).

    ``cells`` are Eq. 9 cell numbers, ``cell_points`` their centres (the first and last
    replaced by the start and the goal), ``clearance[i]`` the distance from cell ``i``'s centre
    to the nearest blocked square of the planning grid (capped at the field's reach);
    ``polyline`` keeps the vertices ``kept`` of ``cell_points``.
    """

    cells: list[int]
    cell_points: FloatArray
    polyline: FloatArray
    clearance: FloatArray
    kept: NDArray[np.int64]
    margin: float

    @property
    def grid_length(self) -> float:
        """Length of the 8-connected cell path through ``cell_points`` (map units)."""
        return float(np.linalg.norm(np.diff(self.cell_points, axis=0), axis=1).sum())


def route_field(grid: GridMap, margin: float) -> RouteField:
    """The :class:`RouteField` of a planning grid for a margin, built once per map and margin."""
    return grid.derived(("route_field", float(margin)), lambda: RouteField(grid, margin))


class RouteField:
    """Per cell of a planning grid: its clearance and the cost of entering it, built lazily.

    ``clearance`` is the distance from a cell's centre to the nearest blocked square, about
    (the Euclidean distance transform of the cell centres less half a cell), capped at
    ``reach``; blocked cells and the ring of cells around the map hold -inf. ``cost`` is the
    A* step cost ``round(_UNIT (1 + PROXIMITY_COST exp(-clearance / (DECAY margin))))`` (0
    where blocked; 1 everywhere with no margin); ``reach`` is where that has fallen to
    ``_UNIT``, and two cells more (it is above the margin). Both are filled a tile (``TILE``
    cells a side, or four reaches with a wide margin) at a time, from the distance transform
    of the tile grown by the reach, when a search window first covers them: a route touches a
    fraction of a big map, and a whole 2000 x 2000 map costs about 0.25 s.
    """

    def __init__(self, grid: GridMap, margin: float) -> None:
        self.grid = grid
        self.margin = float(margin)
        size = grid.cell_size
        if self.margin > 0:
            self.reach = DECAY * self.margin * math.log(2 * _UNIT * PROXIMITY_COST) + 2 * size
        else:
            self.reach = 2.0 * size
        self._grow = math.ceil(self.reach / size) + 1
        height, width = grid.blocked.shape
        self.clearance = np.full((height + 2, width + 2), -np.inf, dtype=np.float32)
        self.cost = np.zeros((height, width), dtype=np.int8)
        self.diagonals = np.zeros((len(_DIAGONALS), height, width), dtype=np.int8)
        coarse = (-(-height // COARSE), -(-width // COARSE))
        self.coarse_cost = np.zeros(coarse, dtype=np.int8)
        self.coarse_diagonals = np.zeros((len(_DIAGONALS), *coarse), dtype=np.int8)
        self._tile = max(TILE, 4 * self._grow)  # the grown tile at most 2.25 times the tile
        self._built = np.zeros((-(-height // self._tile), -(-width // self._tile)), dtype=bool)

    def window(self, r0: int, r1: int, c0: int, c1: int) -> NDArray[np.int8]:
        """The cost of rows ``r0:r1`` and columns ``c0:c1`` (built where still missing)."""
        tile = self._tile
        tiles = self._built[r0 // tile : -(-r1 // tile), c0 // tile : -(-c1 // tile)]
        for tile_row, tile_col in np.argwhere(~tiles):
            self._build(int(tile_row) + r0 // tile, int(tile_col) + c0 // tile)
        return self.cost[r0:r1, c0:c1]

    def diagonal_window(self, r0: int, r1: int, c0: int, c1: int) -> NDArray[np.int8]:
        """``(4, r1 - r0, c1 - c0)``: 1 where the diagonal move ``_DIAGONALS[k]`` from a cell
        has both cells beside it free (of a window :meth:`window` has built).

        Taken from the whole map, it differs from the window's own only at its edge, for
        moves that leave the window, which its search drops anyway.
        """
        return self.diagonals[:, r0:r1, c0:c1]

    def coarse_window(
        self, r0: int, r1: int, c0: int, c1: int
    ) -> tuple[NDArray[np.int8], NDArray[np.int8]]:
        """The coarse cells (``COARSE`` x ``COARSE`` cells each) over a window :meth:`window`
        has built: their cost, the mean of their free cells' (0 when none is free), and their
        diagonal moves (as :meth:`diagonal_window`, a coarse cell free when one of its cells
        is)."""
        q0, q1, p0, p1 = r0 // COARSE, -(-r1 // COARSE), c0 // COARSE, -(-c1 // COARSE)
        return self.coarse_cost[q0:q1, p0:p1], self.coarse_diagonals[:, q0:q1, p0:p1]

    def _build(self, tile_row: int, tile_col: int) -> None:
        blocked = self.grid.blocked
        height, width = blocked.shape
        r0, c0 = tile_row * self._tile, tile_col * self._tile
        r1, c1 = min(r0 + self._tile, height), min(c0 + self._tile, width)
        w0, v0 = max(r0 - self._grow, 0), max(c0 - self._grow, 0)
        around = blocked[w0 : min(r1 + self._grow, height), v0 : min(c1 + self._grow, width)]
        size = self.grid.cell_size
        if around.any():
            distance = ndimage.distance_transform_edt(~around)[r0 - w0 : r1 - w0, c0 - v0 : c1 - v0]
            clearance = np.minimum((distance - 0.5) * size, self.reach)
        else:
            clearance = np.full((r1 - r0, c1 - c0), self.reach)
        free = ~blocked[r0:r1, c0:c1]
        self.clearance[r0 + 1 : r1 + 1, c0 + 1 : c1 + 1] = np.where(free, clearance, -np.inf)
        if self.margin > 0:
            extra = np.rint(_UNIT * PROXIMITY_COST * np.exp(-clearance / (DECAY * self.margin)))
            self.cost[r0:r1, c0:c1] = np.where(free, _UNIT + extra, 0)
        else:
            self.cost[r0:r1, c0:c1] = free
        self.diagonals[:, r0:r1, c0:c1] = _diagonal_moves(_free_around(blocked, r0, r1, c0, c1, 1))
        blocks = _blocks(self.cost[r0:r1, c0:c1], COARSE)
        total = blocks.sum(axis=3, dtype=np.int16).sum(axis=1)
        count = (blocks > 0).sum(axis=3, dtype=np.int16).sum(axis=1)
        q0, q1, p0, p1 = r0 // COARSE, -(-r1 // COARSE), c0 // COARSE, -(-c1 // COARSE)
        self.coarse_cost[q0:q1, p0:p1] = np.rint(total / np.maximum(count, 1))
        around = _free_around(blocked, r0, r1, c0, c1, COARSE)  # whole blocks: the tile's are
        coarse_free = np.any(np.any(_blocks(around, COARSE), axis=3), axis=1)
        self.coarse_diagonals[:, q0:q1, p0:p1] = _diagonal_moves(coarse_free)
        self._built[tile_row, tile_col] = True


def _free_around(
    blocked: NDArray[np.bool_], r0: int, r1: int, c0: int, c1: int, ring: int
) -> NDArray[np.bool_]:
    """The free cells of rows ``r0 - ring : r1 + ring`` and columns likewise, those outside
    the map not free."""
    height, width = blocked.shape
    free = np.zeros((r1 - r0 + 2 * ring, c1 - c0 + 2 * ring), dtype=bool)
    top, left = max(r0 - ring, 0), max(c0 - ring, 0)
    bottom, right = min(r1 + ring, height), min(c1 + ring, width)
    free[top - r0 + ring : bottom - r0 + ring, left - c0 + ring : right - c0 + ring] = ~blocked[
        top:bottom, left:right
    ]
    return free


def _blocks(cells: NDArray[Any], size: int) -> NDArray[Any]:
    """``(rows, size, cols, size)``: the array cut in ``size`` x ``size`` blocks, padded with
    zeros (False) to whole blocks."""
    height, width = cells.shape
    if height % size or width % size:
        padded = np.zeros((-(-height // size) * size, -(-width // size) * size), cells.dtype)
        padded[:height, :width] = cells
        cells = padded
    return cells.reshape(cells.shape[0] // size, size, cells.shape[1] // size, size)


def _diagonal_moves(padded_free: NDArray[np.bool_]) -> NDArray[np.int8]:
    """``(4, rows, cols)``: 1 where the diagonal move ``_DIAGONALS[k]`` from a cell has both
    cells beside it free, given the free cells with a ring of blocked ones around them."""
    rows, cols = padded_free.shape[0] - 2, padded_free.shape[1] - 2
    moves = np.zeros((len(_DIAGONALS), rows, cols), dtype=np.int8)
    for k, (dy, dx) in enumerate(_DIAGONALS):
        moves[k] = (
            padded_free[1 + dy : 1 + dy + rows, 1 : 1 + cols]
            & padded_free[1:-1, 1 + dx : 1 + dx + cols]
        )
    return moves


def _search(
    cost: NDArray[np.int8],
    diagonals: NDArray[np.int8],
    start: tuple[int, int],
    goal: tuple[int, int],
    greedy: float,
    unit: int,
) -> NDArray[np.int64]:
    """A* on one cost window; ``(k, 2)`` (row, col) cells from start to goal, empty if none.

    ``diagonals[k]`` allows the diagonal move ``_DIAGONALS[k]`` from a cell. The heuristic is
    the octile distance times ``greedy`` times the cheapest step ``unit``: 1 is exact A*;
    above 1 the path costs at most ``greedy`` times the cheapest and far fewer cells are
    expanded.
    """
    height, width = cost.shape
    graph = tcod.path.CustomGraph((height, width))
    graph.add_edges(
        edge_map=[[0, _CARDINAL, 0], [_CARDINAL, 0, _CARDINAL], [0, _CARDINAL, 0]], cost=cost
    )
    for move, allowed in zip(_DIAGONALS, diagonals, strict=True):
        graph.add_edge(move, _DIAGONAL, cost=cost, condition=allowed)
    graph.set_heuristic(
        cardinal=round(greedy * unit * _CARDINAL), diagonal=round(greedy * unit * _DIAGONAL)
    )
    finder = tcod.path.Pathfinder(graph)
    finder.add_root(start)
    path = np.asarray(finder.path_to(goal), dtype=np.int64)
    if path.size == 0 or tuple(path[0]) != start or tuple(path[-1]) != goal:
        return np.empty((0, 2), dtype=np.int64)
    return path


def _coarse_to_fine(
    field: RouteField,
    window: tuple[int, int, int, int],
    start: tuple[int, int],
    goal: tuple[int, int],
    greedy: float,
    unit: int,
) -> NDArray[np.int64]:
    """The cell path in a window (rows ``r0:r1``, columns ``c0:c1``) from ``start`` to
    ``goal`` (window cells): on a window of more than ``HIERARCHY_CELLS`` cells, the cheapest
    path (exact A*) in a corridor along the cheapest path of the coarse cells (exact A* on
    ``COARSE`` x ``COARSE`` blocks, ``CORRIDOR`` coarse cells either side); else, or when the
    corridor holds no path, the weighted search of the whole window (:func:`_search`)."""
    r0, r1, c0, c1 = window
    cost = field.window(r0, r1, c0, c1)
    diagonals = field.diagonal_window(r0, r1, c0, c1)
    if cost.size > HIERARCHY_CELLS:
        coarse_cost, coarse_diagonals = field.coarse_window(r0, r1, c0, c1)
        q0, p0 = r0 // COARSE, c0 // COARSE
        ends = [((r0 + r) // COARSE - q0, (c0 + c) // COARSE - p0) for r, c in (start, goal)]
        guide = _search(coarse_cost, coarse_diagonals, ends[0], ends[1], 1.0, unit)
        if guide.size:
            reach = np.arange(-CORRIDOR * COARSE, (CORRIDOR + 1) * COARSE)
            rows = ((guide[:, 0] + q0) * COARSE - r0)[:, None, None] + reach[None, :, None]
            cols = ((guide[:, 1] + p0) * COARSE - c0)[:, None, None] + reach[None, None, :]
            rows, cols = np.broadcast_arrays(rows, cols)
            inside = (rows >= 0) & (rows < r1 - r0) & (cols >= 0) & (cols < c1 - c0)
            rows, cols = rows[inside], cols[inside]
            top, left = int(rows.min()), int(cols.min())
            box = np.s_[top : int(rows.max()) + 1, left : int(cols.max()) + 1]
            corridor = np.zeros_like(cost[box])
            corridor[rows - top, cols - left] = cost[rows, cols]
            inner_start, inner_goal = (
                (start[0] - top, start[1] - left),
                (goal[0] - top, goal[1] - left),
            )
            path = _search(corridor, diagonals[:, *box], inner_start, inner_goal, 1.0, unit)
            if path.size:
                return path + np.array([top, left], dtype=np.int64)
    return _search(cost, diagonals, start, goal, greedy, unit)


def grid_path(
    grid: GridMap,
    start_cell: int,
    goal_cell: int,
    margin: float = 0.0,
    greedy: float = 1.0,
) -> list[int]:
    """Cell numbers of an 8-connected free path from ``start_cell`` to ``goal_cell``.

    With ``margin = 0`` every free cell costs the same: the shortest path with ``greedy = 1``,
    at most ``greedy`` times longer otherwise. With a margin, the cheapest by the proximity
    cost of the module docstring (at most ``greedy`` times the cheapest). A window of more
    than ``HIERARCHY_CELLS`` cells gives the cheapest path in the corridor of its coarse path
    instead (module docstring), whatever ``greedy``: no bound holds there, but on Nav2's
    benchmark fields it is cheaper than the weighted search's.
    """
    width, height = grid.width, grid.height
    start = divmod(int(start_cell), width)
    goal = divmod(int(goal_cell), width)
    if grid.blocked[start] or grid.blocked[goal]:
        raise NoGridPathError("start or goal cell is blocked")
    field = route_field(grid, margin)
    unit = _UNIT if margin > 0 else 1
    rows = sorted((start[0], goal[0]))
    cols = sorted((start[1], goal[1]))
    pad = max(_WINDOW_PAD, (rows[1] - rows[0] + cols[1] - cols[0]) // _WINDOW_SPREAD)
    while True:
        r0, r1 = max(0, rows[0] - pad), min(height, rows[1] + pad + 1)
        c0, c1 = max(0, cols[0] - pad), min(width, cols[1] + pad + 1)
        whole = r0 == 0 and c0 == 0 and r1 == height and c1 == width
        local_start, local_goal = (start[0] - r0, start[1] - c0), (goal[0] - r0, goal[1] - c0)
        path = _coarse_to_fine(field, (r0, r1, c0, c1), local_start, local_goal, greedy, unit)
        touches = path.size and (
            (r0 > 0 and path[:, 0].min() == 0)
            or (c0 > 0 and path[:, 1].min() == 0)
            or (r1 < height and path[:, 0].max() == r1 - r0 - 1)
            or (c1 < width and path[:, 1].max() == c1 - c0 - 1)
        )
        if (path.size and not touches) or whole:
            break
        pad *= 2
    if path.size == 0:
        raise NoGridPathError(
            f"no free 8-connected cell path from cell {start_cell} to cell {goal_cell}"
        )
    return ((path[:, 0] + r0) * width + path[:, 1] + c0).tolist()


def _meets_blocked(
    field: RouteField, a: FloatArray, b: FloatArray
) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
    """Which chords ``a[i] -> b[i]`` (cell units, the map's corner at 0) meet a blocked cell
    or the outside of the map: the chords owning the cells met, and whether each is blocked.

    The cells met are those of the chord's ends and, at every crossing of a line
    ``TOUCH_GAP`` of a cell to either side of a cell edge, the 2 x 2 cells around the
    crossing: every cell whose square, grown by ``TOUCH_GAP``, the chord meets.
    """
    gap = TOUCH_GAP
    owners: list[NDArray[np.int64]] = []
    columns: list[NDArray[np.int64]] = []
    rows: list[NDArray[np.int64]] = []
    for axis in (0, 1):
        other = 1 - axis
        low = np.minimum(a[:, axis], b[:, axis])
        high = np.maximum(a[:, axis], b[:, axis])
        span = b[:, axis] - a[:, axis]
        for side in (-gap, gap):
            first = np.ceil(low - side).astype(np.int64)
            count = np.maximum(np.floor(high - side).astype(np.int64) - first + 1, 0)
            count[span == 0] = 0
            owner = np.repeat(np.arange(a.shape[0]), count)
            line = first[owner] + np.arange(owner.size) - np.repeat(np.cumsum(count) - count, count)
            t = (line + side - a[owner, axis]) / span[owner]
            across = a[owner, other] + t * (b[owner, other] - a[owner, other])
            for cell_axis in (line - 1, line):
                for offset in (-gap, gap):
                    owners.append(owner)
                    cell_other = np.floor(across + offset).astype(np.int64)
                    (columns if axis == 0 else rows).append(cell_axis)
                    (rows if axis == 0 else columns).append(cell_other)
    for end in (a, b):
        for du in (-gap, gap):
            for dv in (-gap, gap):
                owners.append(np.arange(a.shape[0]))
                columns.append(np.floor(end[:, 0] + du).astype(np.int64))
                rows.append(np.floor(end[:, 1] + dv).astype(np.int64))
    col = np.clip(np.concatenate(columns), -1, field.grid.width) + 1
    row = np.clip(np.concatenate(rows), -1, field.grid.height) + 1
    return np.concatenate(owners), np.isneginf(field.clearance[row, col])


def _violations(
    field: RouteField,
    points: FloatArray,
    starts: NDArray[np.int64],
    ends: NDArray[np.int64],
    required: FloatArray | None,
) -> NDArray[np.bool_]:
    """Which chords ``points[starts] -> points[ends]`` are not clear.

    A chord is not clear when it meets a blocked cell or leaves the map
    (:func:`_meets_blocked`, exact), or when the clearance at one of its points every half
    cell (interpolated between cell centres) falls more than ``TOLERANCE_CELLS`` below the
    ``required`` clearance of the path it replaces, taken at the same fraction of the
    stretch (``required`` interpolated at ``starts + t (ends - starts)``).
    """
    grid = field.grid
    size = grid.cell_size
    uv = (points - np.asarray(grid.origin)) / size
    a, b = uv[starts], uv[ends]
    failed = np.zeros(starts.size, dtype=bool)
    if required is not None:  # the sampled test first: most chords a split tests fail it
        count = np.ceil(2.0 * np.abs(b - a).max(axis=1) - 1e-6).astype(np.int64) + 1
        owner = np.repeat(np.arange(starts.size), count)
        step = np.arange(owner.size) - np.repeat(np.cumsum(count) - count, count)
        t = step / np.maximum(count[owner] - 1, 1)
        at = a[owner] + t[:, None] * (b - a)[owner] + 0.5  # from the centre of cell (-1, -1)
        corner = np.clip(np.floor(at).astype(np.int64), 0, [grid.width, grid.height])
        fx, fy = (at - corner).T
        x0, y0 = corner[:, 0], corner[:, 1]

        def value(rows: NDArray[np.int64], cols: NDArray[np.int64]) -> FloatArray:
            return np.maximum(field.clearance[rows, cols], -size)  # blocked: just inside

        clearance = (1 - fy) * ((1 - fx) * value(y0, x0) + fx * value(y0, x0 + 1)) + fy * (
            (1 - fx) * value(y0 + 1, x0) + fx * value(y0 + 1, x0 + 1)
        )
        position = starts[owner] + t * (ends - starts)[owner]
        need = np.interp(position, np.arange(required.size), required)
        short = clearance < need - TOLERANCE_CELLS * size
        failed = np.bincount(owner[short], minlength=starts.size) > 0
    open_ = np.flatnonzero(~failed)
    if open_.size:
        owner, blocked = _meets_blocked(field, a[open_], b[open_])
        failed[open_] = np.bincount(owner[blocked], minlength=open_.size) > 0
    return failed


def shortcut_polyline(grid: GridMap, points: FloatArray) -> FloatArray:
    """Keep only the vertices a taut string needs (string pulling by visibility splitting).

    Starting from the segment first -> last, every segment that is not clear is split at the
    vertex farthest from it (the corner the path wraps), level by level with one batched test
    per level, so the tested segments add up to about the path length times the depth; a
    second pass then removes any vertex whose neighbours see each other. Shortcuts keep
    ``TOUCH_GAP`` of a cell from every blocked cell, so the taut polyline never runs exactly
    along an obstacle's edge or through the corner point between two blocked cells.
    """
    field = route_field(grid, 0.0)
    field.window(0, grid.height, 0, grid.width)
    return points[_pull_taut(field, points, None)]


def _pull_taut(field: RouteField, points: FloatArray, required: FloatArray | None) -> list[int]:
    """Indices of the vertices :func:`shortcut_polyline` keeps, a shortcut being clear when
    :func:`_violations` finds no cell below the ``required`` clearance of the vertices it
    replaces (the ends are always kept)."""
    last_index = len(points) - 1
    needed = np.zeros(len(points), dtype=bool)
    needed[[0, last_index]] = True

    def blocked(starts: NDArray[np.int64], ends: NDArray[np.int64]) -> NDArray[np.bool_]:
        return _violations(field, points, starts, ends, required)

    pending = [(0, last_index)]
    while pending:
        spans = np.array(pending, dtype=np.int64).reshape(-1, 2)
        spans = spans[spans[:, 1] - spans[:, 0] > 1]
        if not spans.size:
            break
        pending = []
        for first, last in spans[blocked(spans[:, 0], spans[:, 1])]:
            inner = points[first + 1 : last]
            chord = points[last] - points[first]
            offset = inner - points[first]
            distance = np.abs(chord[0] * offset[:, 1] - chord[1] * offset[:, 0])
            # in cells, rounded, so that equally far vertices tie on every scale of map
            scaled = np.round(distance / (field.grid.cell_size * np.hypot(*chord)), 6)
            split = first + 1 + int(np.argmax(scaled))
            needed[split] = True
            pending += [(first, split), (split, last)]
    kept: list[int] = np.flatnonzero(needed).tolist()
    while len(kept) > 2:
        index = np.array(kept)
        removable = ~blocked(index[:-2], index[2:])
        if not removable.any():
            break
        drop: set[int] = set()
        for i in np.flatnonzero(removable):  # never two neighbours in one pass
            if i - 1 not in drop and i + 1 not in drop:
                drop.add(int(i))
        kept = [k for j, k in enumerate(kept) if j - 1 not in drop]
    return kept


def route(grid: GridMap, start: FloatArray, goal: FloatArray, margin: float) -> Route:
    """A clearance-keeping taut route from ``start`` to ``goal`` on the planning grid ``grid``
    (module docstring)."""
    cells = grid_path(grid, _free_cell(grid, start), _free_cell(grid, goal), margin, GREEDY)
    field = route_field(grid, margin)
    centres = _cell_centres(grid, cells)
    centres[0], centres[-1] = start, goal
    rows, cols = np.divmod(np.asarray(cells, dtype=np.int64), grid.width)
    # the tiles every chord reads (two cells round the path), whatever earlier routes built
    field.window(
        max(int(rows.min()) - 2, 0),
        min(int(rows.max()) + 3, grid.height),
        max(int(cols.min()) - 2, 0),
        min(int(cols.max()) + 3, grid.width),
    )
    clearance = field.clearance[rows + 1, cols + 1].astype(np.float64)
    nearby = ndimage.minimum_filter1d(clearance, size=2 * NEARBY_CELLS + 1, mode="nearest")
    required = np.minimum(margin, nearby) if margin > 0 else None
    kept = np.asarray(_pull_taut(field, centres, required), dtype=np.int64)
    return Route(cells, centres, centres[kept], clearance, kept, float(margin))


def _free_cell(grid: GridMap, point: FloatArray) -> int:
    """The cell of ``point``; where the grid blocks it (on an inflated map a robot may stand
    in a cell the inflation blocks, up to a cell too conservative), the free cell within
    ``ENDPOINT_REACH_CELLS`` whose centre is nearest, if one is."""
    cell = int(grid.cell_of(*point))
    row, col = divmod(cell, grid.width)
    if not grid.blocked[row, col]:
        return cell
    reach = ENDPOINT_REACH_CELLS
    r0, c0 = max(row - reach, 0), max(col - reach, 0)
    window = grid.blocked[r0 : row + reach + 1, c0 : col + reach + 1]
    free = np.argwhere(~window) + [r0, c0]
    if free.size == 0:
        return cell
    centres = _cell_centres(grid, (free[:, 0] * grid.width + free[:, 1]).tolist())
    nearest = free[int(np.argmin(np.hypot(*(centres - point).T)))]
    return int(nearest[0] * grid.width + nearest[1])


def _cell_centres(grid: GridMap, cells: list[int]) -> FloatArray:
    rows, cols = np.divmod(np.asarray(cells, dtype=np.int64), grid.width)
    x0, y0 = grid.origin
    return np.stack(
        [x0 + (cols + 0.5) * grid.cell_size, y0 + (rows + 0.5) * grid.cell_size], axis=-1
    )


def spread_along(polyline: FloatArray, count: int) -> FloatArray:
    """``count`` points at equal arc-length steps strictly inside the polyline."""
    legs = np.linalg.norm(np.diff(polyline, axis=0), axis=1)
    cumulative = np.concatenate([[0.0], np.cumsum(legs)])
    targets = cumulative[-1] * np.arange(1, count + 1) / (count + 1)
    x = np.interp(targets, cumulative, polyline[:, 0])
    y = np.interp(targets, cumulative, polyline[:, 1])
    return np.stack([x, y], axis=-1)
