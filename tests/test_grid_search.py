"""Grid routes: A* cell paths, the taut polyline and the margin it keeps."""

from __future__ import annotations

import heapq
import math

import numpy as np
import pytest

from planner_core.maps.clearance import point_clearances
from planner_core.maps.collision import segment_violations
from planner_core.maps.grid import GridMap
from planner_core.maps.route import GREEDY, NoGridPathError, grid_path, route, shortcut_polyline


def _field(seed: int, size: int = 60, share: float = 0.25) -> GridMap:
    rng = np.random.default_rng(seed)
    blocked = rng.random((size, size)) < share
    blocked[:2, :2] = blocked[-2:, -2:] = False
    return GridMap(blocked, 1.0)


def _shortest(grid: GridMap, start: int, goal: int) -> float:
    """Reference Dijkstra on the same moves (diagonal only between two free side cells)."""
    width = grid.width
    best = {divmod(start, width): 0.0}
    frontier = [(0.0, divmod(start, width))]
    while frontier:
        cost, (row, col) = heapq.heappop(frontier)
        if (row, col) == divmod(goal, width):
            return cost
        if cost > best[(row, col)]:
            continue
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                r, c = row + dr, col + dc
                if (dr, dc) == (0, 0) or not (0 <= r < grid.height and 0 <= c < width):
                    continue
                if grid.blocked[r, c] or (
                    dr and dc and (grid.blocked[row, c] or grid.blocked[r, col])
                ):
                    continue
                step = cost + (math.sqrt(2) if dr and dc else 1.0)
                if step < best.get((r, c), math.inf):
                    best[(r, c)] = step
                    heapq.heappush(frontier, (step, (r, c)))
    return math.inf


def _length(grid: GridMap, cells: list[int]) -> float:
    rows, cols = np.divmod(np.asarray(cells), grid.width)
    return float(np.hypot(np.diff(rows), np.diff(cols)).sum())


@pytest.mark.parametrize("seed", range(6))
def test_cell_paths_are_valid_and_near_shortest(seed: int) -> None:
    grid = _field(seed)
    start, goal = 0, grid.width * grid.height - 1
    reference = _shortest(grid, start, goal)
    if math.isinf(reference):
        with pytest.raises(NoGridPathError):
            grid_path(grid, start, goal)
        return
    exact = grid_path(grid, start, goal)
    assert _length(grid, exact) == pytest.approx(reference)
    greedy = grid_path(grid, start, goal, greedy=GREEDY)
    assert reference <= _length(grid, greedy) <= GREEDY * reference + 1e-9
    for cells in (exact, greedy):
        rows, cols = np.divmod(np.asarray(cells), grid.width)
        assert not grid.blocked[rows, cols].any() and cells[0] == start and cells[-1] == goal
        steps = np.stack([np.diff(rows), np.diff(cols)], axis=-1)
        assert np.abs(steps).max() == 1
        diagonal = (steps != 0).all(axis=1)
        assert not grid.blocked[rows[1:][diagonal], cols[:-1][diagonal]].any()
        assert not grid.blocked[rows[:-1][diagonal], cols[1:][diagonal]].any()


def test_taut_polyline_is_clear_and_shorter() -> None:
    grid = _field(3, share=0.2)
    cells = grid_path(grid, 0, grid.width * grid.height - 1)
    rows, cols = np.divmod(np.asarray(cells), grid.width)
    centres = np.stack([cols + 0.5, rows + 0.5], axis=-1)
    taut = shortcut_polyline(grid, centres)
    assert len(taut) < len(centres)
    assert not segment_violations(grid, taut, shrink=-1e-4)[0].any()
    taut_length = np.linalg.norm(np.diff(taut, axis=0), axis=1).sum()
    assert taut_length <= _length(grid, cells) + 1e-9


def test_route_keeps_its_margin_where_the_map_leaves_room() -> None:
    blocked = np.zeros((40, 40), dtype=bool)
    blocked[10:30, 18:22] = True  # a pillar between start and goal
    grid = GridMap(blocked, 1.0)
    found = route(grid, np.array([5.5, 20.5]), np.array([35.5, 20.5]), margin=3.0)
    assert not found.in_band.any()
    samples = np.concatenate(
        [
            np.linspace(a, b, 50)
            for a, b in zip(found.polyline[:-1], found.polyline[1:], strict=True)
        ]
    )
    assert point_clearances(grid, samples).min() >= 3.0 - 1e-9
    assert found.cells[0] == grid.cell_of(5.5, 20.5) and found.grid_length > 30


def test_route_comes_close_only_where_it_must() -> None:
    blocked = np.zeros((30, 30), dtype=bool)
    blocked[14:16, :] = True
    blocked[14:16, 14:16] = False  # a gap 2 cells wide
    grid = GridMap(blocked, 1.0)
    found = route(grid, np.array([15.0, 3.5]), np.array([15.0, 26.5]), margin=3.0)
    assert found.in_band.any() and not found.in_band.all()
    assert not segment_violations(grid, found.polyline)[0].any()
