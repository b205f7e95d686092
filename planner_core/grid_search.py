"""Shortest cell paths on a grid map (A*, 8-connected), used to seed the swarm.

A diagonal move is allowed only when both cells beside it are free, so the path never squeezes
between two blocked cells that touch at a corner.
"""

from __future__ import annotations

import heapq
import math

import numpy as np
from numpy.typing import NDArray

from planner_core.feasibility import segments_violations
from planner_core.grid_map import GridMap

__all__ = ["NoGridPathError", "grid_path", "shortcut_polyline", "spread_along"]

_MOVES = [(dx, dy) for dx in (-1, 0, 1) for dy in (-1, 0, 1) if dx or dy]


class NoGridPathError(ValueError):
    """No chain of free cells connects the start to the goal."""


def grid_path(grid: GridMap, start_cell: int, goal_cell: int) -> list[int]:
    """Cell numbers of a shortest 8-connected free path from ``start_cell`` to ``goal_cell``."""
    width, height = grid.width, grid.height
    blocked = grid.blocked
    goal = divmod(goal_cell, width)
    start = divmod(start_cell, width)
    if blocked[start] or blocked[goal]:
        raise NoGridPathError("start or goal cell is blocked")

    def heuristic(row: int, col: int) -> float:
        dr, dc = abs(row - goal[0]), abs(col - goal[1])
        return max(dr, dc) + (math.sqrt(2) - 1) * min(dr, dc)

    best = {start: 0.0}
    parent: dict[tuple[int, int], tuple[int, int]] = {}
    frontier = [(heuristic(*start), 0.0, start)]
    while frontier:
        _, cost, node = heapq.heappop(frontier)
        if node == goal:
            path = [node]
            while path[-1] in parent:
                path.append(parent[path[-1]])
            return [row * width + col for row, col in reversed(path)]
        if cost > best.get(node, math.inf):
            continue
        row, col = node
        for dx, dy in _MOVES:
            r, c = row + dy, col + dx
            if not (0 <= r < height and 0 <= c < width) or blocked[r, c]:
                continue
            if dx and dy and (blocked[row, c] or blocked[r, col]):
                continue
            step = math.sqrt(2) if dx and dy else 1.0
            new_cost = cost + step
            if new_cost < best.get((r, c), math.inf):
                best[(r, c)] = new_cost
                parent[(r, c)] = node
                heapq.heappush(frontier, (new_cost + heuristic(r, c), new_cost, (r, c)))
    raise NoGridPathError(
        f"no free 8-connected cell path from cell {start_cell} to cell {goal_cell}"
    )


def shortcut_polyline(grid: GridMap, points: NDArray[np.float64]) -> NDArray[np.float64]:
    """Drop vertices while the segment that replaces them stays feasible (string pulling).

    From each kept vertex, one vectorised test of the segments to every later vertex picks
    the farthest one in clear view (the next vertex is always kept as a fallback).
    """
    kept = [0]
    while kept[-1] < len(points) - 1:
        anchor = kept[-1]
        later = np.arange(anchor + 1, len(points))
        blocked, _ = segments_violations(
            grid, np.repeat(points[anchor][None], later.size, 0), points[later]
        )
        clear = later[~blocked]
        kept.append(int(clear.max()) if clear.size else anchor + 1)
    return points[kept]


def spread_along(polyline: NDArray[np.float64], count: int) -> NDArray[np.float64]:
    """``count`` points at equal arc-length steps strictly inside the polyline."""
    legs = np.linalg.norm(np.diff(polyline, axis=0), axis=1)
    cumulative = np.concatenate([[0.0], np.cumsum(legs)])
    targets = cumulative[-1] * np.arange(1, count + 1) / (count + 1)
    x = np.interp(targets, cumulative, polyline[:, 0])
    y = np.interp(targets, cumulative, polyline[:, 1])
    return np.stack([x, y], axis=-1)
