"""Grid routes that seed the swarm: an 8-connected cell path, pulled taut.

The cell path is an A* search (python-tcod's compiled pathfinder) on the planning grid, where
a diagonal move is allowed only when both cells beside it are free, so the path never squeezes
between two blocked cells that touch at a corner. Routes use a weighted heuristic
(``GREEDY = 1.2``): at most 20 % longer than the shortest cell path (about 1-2 % on Nav2's
benchmark fields, and the taut polyline closes most of that) for a tenth of the expanded
cells. Cells within ``margin`` of an obstacle cost ``BAND_COST`` times more to enter, so the
path keeps that margin wherever the map leaves room and comes closer only where it must (a
narrow door, a start next to a wall). The search runs in a window around start and goal that
grows until the path no longer touches its edge.

:func:`route` then pulls the path taut (string pulling): the parts outside the margin band are
pulled on the grid inflated by the margin, so the taut polyline keeps the margin there; the
parts inside the band are pulled on the planning grid itself.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import tcod.path
from numpy.typing import NDArray

from planner_core.maps.collision import segments_violations
from planner_core.maps.grid import GridMap

__all__ = ["NoGridPathError", "Route", "grid_path", "route", "shortcut_polyline", "spread_along"]

FloatArray = NDArray[np.float64]

BAND_COST = 4
GREEDY = 1.2
_CARDINAL, _DIAGONAL = 1000, 1414
_WINDOW_PAD = 64
TOUCH_GAP = 1e-3


class NoGridPathError(ValueError):
    """No chain of free cells connects the start to the goal."""


@dataclass(frozen=True)
class Route:
    """A grid route: the cell path and its taut polyline (map units).

    ``cells`` are Eq. 9 cell numbers, ``cell_points`` their centres (the first and last
    replaced by the start and the goal); ``in_band[i]`` says whether polyline vertex ``i``
    came from a stretch of the path closer than ``margin`` to an obstacle of the planning grid.
    """

    cells: list[int]
    cell_points: FloatArray
    polyline: FloatArray
    in_band: NDArray[np.bool_]
    margin: float

    @property
    def grid_length(self) -> float:
        """Length of the 8-connected cell path through ``cell_points`` (map units)."""
        return float(np.linalg.norm(np.diff(self.cell_points, axis=0), axis=1).sum())


def _step_costs(free: NDArray[np.bool_], band: NDArray[np.bool_]) -> NDArray[np.int8]:
    """Cost of entering each cell: 0 blocked, 1 free, BAND_COST near an obstacle."""
    cost = free.astype(np.int8)
    cost[free & band] = BAND_COST
    return cost


def _search(
    cost: NDArray[np.int8], start: tuple[int, int], goal: tuple[int, int], greedy: float
) -> FloatArray:
    """A* on one cost window; ``(k, 2)`` (row, col) cells from start to goal, empty if none.

    The heuristic is the octile distance times ``greedy``: 1 is exact A*; above 1 the path
    is at most ``greedy`` times the shortest and far fewer cells are expanded.
    """
    height, width = cost.shape
    free = cost > 0
    graph = tcod.path.CustomGraph((height, width))
    graph.add_edges(
        edge_map=[[0, _CARDINAL, 0], [_CARDINAL, 0, _CARDINAL], [0, _CARDINAL, 0]], cost=cost
    )
    padded = np.pad(free, 1)
    for dy in (-1, 1):
        for dx in (-1, 1):
            beside = padded[1 + dy : height + 1 + dy, 1:-1] & padded[1:-1, 1 + dx : width + 1 + dx]
            graph.add_edge((dy, dx), _DIAGONAL, cost=cost, condition=beside.view(np.int8))
    graph.set_heuristic(cardinal=round(greedy * _CARDINAL), diagonal=round(greedy * _DIAGONAL))
    finder = tcod.path.Pathfinder(graph)
    finder.add_root(start)
    path = np.asarray(finder.path_to(goal), dtype=np.int64)
    if path.size == 0 or tuple(path[0]) != start or tuple(path[-1]) != goal:
        return np.empty((0, 2), dtype=np.int64)  # type: ignore[return-value]
    return path  # type: ignore[return-value]


def grid_path(
    grid: GridMap,
    start_cell: int,
    goal_cell: int,
    band: NDArray[np.bool_] | None = None,
    greedy: float = 1.0,
) -> list[int]:
    """Cell numbers of an 8-connected free path from ``start_cell`` to ``goal_cell``.

    The shortest one with ``greedy = 1``; at most ``greedy`` times longer otherwise. ``band``
    marks free cells that cost ``BAND_COST`` to enter (None: every free cell costs 1).
    """
    width, height = grid.width, grid.height
    start = divmod(int(start_cell), width)
    goal = divmod(int(goal_cell), width)
    if grid.blocked[start] or grid.blocked[goal]:
        raise NoGridPathError("start or goal cell is blocked")
    cost = _step_costs(~grid.blocked, np.zeros_like(grid.blocked) if band is None else band)
    rows = sorted((start[0], goal[0]))
    cols = sorted((start[1], goal[1]))
    pad = max(_WINDOW_PAD, (rows[1] - rows[0] + cols[1] - cols[0]) // 4)
    while True:
        r0, r1 = max(0, rows[0] - pad), min(height, rows[1] + pad + 1)
        c0, c1 = max(0, cols[0] - pad), min(width, cols[1] + pad + 1)
        whole = r0 == 0 and c0 == 0 and r1 == height and c1 == width
        local_start, local_goal = (start[0] - r0, start[1] - c0), (goal[0] - r0, goal[1] - c0)
        path = _search(cost[r0:r1, c0:c1], local_start, local_goal, greedy)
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


def shortcut_polyline(grid: GridMap, points: FloatArray) -> FloatArray:
    """Keep only the vertices a taut string needs (string pulling by visibility splitting).

    Starting from the segment first -> last, every segment that is not clear is split at the
    vertex farthest from it (the corner the path wraps), level by level with one batched test
    per level, so the tested segments add up to about the path length times the depth; a
    second pass then removes any vertex whose neighbours see each other. Shortcuts keep
    ``TOUCH_GAP`` of a cell from every blocked cell, so the taut polyline never runs exactly
    along an obstacle's edge or through the corner point between two blocked cells.
    """
    return points[_pull_taut(points, [(0, len(points) - 1, grid)])]


def _pull_taut(points: FloatArray, runs: list[tuple[int, int, GridMap]]) -> list[int]:
    """Indices of the vertices :func:`shortcut_polyline` keeps, for consecutive runs of one
    path (``first``, ``last`` index and the grid each is pulled on; run ends are kept), all
    runs pulled together so every level costs one batched test per grid."""
    needed = np.zeros(len(points), dtype=bool)
    owner = np.zeros(len(points), dtype=np.int64)
    for number, (first, last, _) in enumerate(runs):
        needed[[first, last]] = True
        owner[first + 1 : last] = number
    grids = [grid for _, _, grid in runs]

    def blocked(
        starts: NDArray[np.int64], ends: NDArray[np.int64], run: NDArray[np.int64]
    ) -> NDArray[np.bool_]:
        """Which segments ``starts -> ends`` (of runs ``run``) are not clear on their grid."""
        result = np.zeros(starts.size, dtype=bool)
        for number in np.unique(run):
            mine = run == number
            grid = grids[number]
            result[mine], _ = segments_violations(
                grid, points[starts[mine]], points[ends[mine]], shrink=-TOUCH_GAP * grid.cell_size
            )
        return result

    pending = [(first, last, number) for number, (first, last, _) in enumerate(runs)]
    while pending:
        spans = np.array(pending, dtype=np.int64).reshape(-1, 3)
        spans = spans[spans[:, 1] - spans[:, 0] > 1]
        if not spans.size:
            break
        pending = []
        for first, last, number in spans[blocked(spans[:, 0], spans[:, 1], spans[:, 2])]:
            inner = points[first + 1 : last]
            chord = points[last] - points[first]
            offset = inner - points[first]
            distance = np.abs(chord[0] * offset[:, 1] - chord[1] * offset[:, 0])
            split = first + 1 + int(np.argmax(distance))
            needed[split] = True
            pending += [(first, split, number), (split, last, number)]
    ends = {int(i) for first, last, _ in runs for i in (first, last)}
    kept: list[int] = np.flatnonzero(needed).tolist()
    while len(kept) > 2:
        index = np.array(kept)
        middle = index[1:-1]
        movable = np.array([int(i) not in ends for i in middle], dtype=bool)
        removable = movable.copy()
        if movable.any():
            removable[movable] = ~blocked(
                index[:-2][movable], index[2:][movable], owner[middle[movable]]
            )
        if not removable.any():
            break
        drop: set[int] = set()
        for i in np.flatnonzero(removable):  # never two neighbours in one pass
            if i - 1 not in drop and i + 1 not in drop:
                drop.add(int(i))
        kept = [k for j, k in enumerate(kept) if j - 1 not in drop]
    return kept


def route(grid: GridMap, start: FloatArray, goal: FloatArray, margin: float) -> Route:
    """A margin-keeping taut route from ``start`` to ``goal`` on the planning grid ``grid``."""
    kept_clear = grid.inflate(margin) if margin > 0 else grid
    band = kept_clear.blocked & ~grid.blocked
    cells = grid_path(grid, int(grid.cell_of(*start)), int(grid.cell_of(*goal)), band, GREEDY)
    centres = _cell_centres(grid, cells)
    centres[0], centres[-1] = start, goal
    flat_band = band.reshape(-1)[np.asarray(cells)]
    breaks = np.flatnonzero(np.diff(flat_band.astype(np.int8))) + 1
    firsts = np.concatenate([[0], breaks - 1]).astype(np.int64)
    lasts = np.concatenate([breaks - 1, [len(cells) - 1]]).astype(np.int64)
    # Each run is pulled on its own grid; neighbouring runs share their junction vertex.
    runs = [
        (int(first), int(last), grid if flat_band[min(first + 1, last)] else kept_clear)
        for first, last in zip(firsts, lasts, strict=True)
        if last > first
    ]
    kept = _pull_taut(centres, runs) if runs else [0, len(cells) - 1]
    return Route(cells, centres, centres[kept], flat_band[kept], float(margin))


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
