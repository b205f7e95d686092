"""Grid routes: A* cell paths, the taut polyline and the margin it keeps."""

from __future__ import annotations

import heapq
import itertools
import math

import numpy as np
import pytest

from planner_core.maps.clearance import point_clearances
from planner_core.maps.collision import segment_violations
from planner_core.maps.grid import GridMap
from planner_core.maps.route import (
    GREEDY,
    HIERARCHY_CELLS,
    NoGridPathError,
    grid_path,
    route,
    shortcut_polyline,
)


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
        _assert_moves(grid, cells, start, goal)


def _assert_moves(grid: GridMap, cells: list[int], start: int, goal: int) -> None:
    """Free cells from start to goal, 8-connected, diagonal steps only between free cells."""
    rows, cols = np.divmod(np.asarray(cells), grid.width)
    assert not grid.blocked[rows, cols].any() and cells[0] == start and cells[-1] == goal
    steps = np.stack([np.diff(rows), np.diff(cols)], axis=-1)
    assert np.abs(steps).max() == 1
    diagonal = (steps != 0).all(axis=1)
    assert not grid.blocked[rows[1:][diagonal], cols[:-1][diagonal]].any()
    assert not grid.blocked[rows[:-1][diagonal], cols[1:][diagonal]].any()


def test_a_big_window_is_searched_coarse_to_fine_near_the_shortest() -> None:
    grid = _field(7, size=260, share=0.2)  # 67600 cells: searched through 4 x 4 blocks
    assert grid.width * grid.height > HIERARCHY_CELLS
    start, goal = 0, grid.width * grid.height - 1
    cells = grid_path(grid, start, goal, greedy=GREEDY)
    _assert_moves(grid, cells, start, goal)
    assert _length(grid, cells) <= GREEDY * _shortest(grid, start, goal) + 1e-9


def test_a_coarse_path_through_a_wall_falls_back_to_the_whole_window() -> None:
    """Blocks on a diagonal wall of cells touching at their corners all hold free cells, so
    the coarse path crosses it; no fine path does (a diagonal step needs both cells beside it
    free), so the corridor holds none and the whole window is searched: round the wall's end."""
    size = 300
    blocked = np.eye(size, dtype=bool)
    blocked[size - 20 :, size - 20 :] = False  # the wall ends 20 cells before the corner
    grid = GridMap(blocked, 1.0)
    start, goal = 50 * size + 250, 250 * size + 50  # (row 50, col 250), (row 250, col 50)
    cells = grid_path(grid, start, goal, margin=2.0, greedy=GREEDY)
    _assert_moves(grid, cells, start, goal)
    rows, cols = np.divmod(np.asarray(cells), size)
    crossing = np.flatnonzero(np.diff(np.sign(rows - cols)) != 0)
    assert crossing.size and (rows[crossing] >= size - 21).all()  # through the gap only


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


def _samples(polyline: np.ndarray) -> np.ndarray:
    return np.concatenate([np.linspace(a, b, 50) for a, b in itertools.pairwise(polyline)])


def _taut_shortest(grid: GridMap, start: np.ndarray, goal: np.ndarray) -> float:
    cells = grid_path(grid, int(grid.cell_of(*start)), int(grid.cell_of(*goal)))
    rows, cols = np.divmod(np.asarray(cells), grid.width)
    centres = np.stack([cols + 0.5, rows + 0.5], axis=-1)
    centres[0], centres[-1] = start, goal
    return float(np.linalg.norm(np.diff(shortcut_polyline(grid, centres), axis=0), axis=1).sum())


def test_route_keeps_its_margin_where_the_map_leaves_room() -> None:
    blocked = np.zeros((40, 40), dtype=bool)
    blocked[10:30, 18:22] = True  # a pillar between start and goal
    grid = GridMap(blocked, 1.0)
    found = route(grid, np.array([5.5, 20.5]), np.array([35.5, 20.5]), margin=3.0)
    # the proximity cost keeps the cell path beyond the margin here, and shortcuts keep it
    # within a quarter cell
    assert found.clearance.min() >= 3.0
    assert point_clearances(grid, _samples(found.polyline)).min() >= 3.0 - 0.25
    assert found.cells[0] == grid.cell_of(5.5, 20.5) and found.grid_length > 30


def test_route_comes_close_only_where_it_must() -> None:
    blocked = np.zeros((30, 30), dtype=bool)
    blocked[14:16, :] = True
    blocked[14:16, 14:16] = False  # a gap 2 cells wide
    grid = GridMap(blocked, 1.0)
    found = route(grid, np.array([15.0, 3.5]), np.array([15.0, 26.5]), margin=3.0)
    assert not segment_violations(grid, found.polyline, shrink=-1e-4)[0].any()
    close = found.cell_points[found.clearance < 3.0]
    assert close.size and np.abs(close[:, 1] - 15.0).max() <= 4.0  # only at the gap


def test_route_takes_a_narrow_corridor_rather_than_a_long_way_round() -> None:
    """A corridor 3 cells wide and 20 long through a wall, or round the wall's end, 60 %
    longer: a flat cost of 4 for every cell within the margin (3 cells) went round."""
    blocked = np.zeros((60, 80), dtype=bool)
    blocked[:50, 30:50] = True
    blocked[20:23, 30:50] = False
    grid = GridMap(blocked, 1.0)
    start, goal = np.array([10.5, 21.5]), np.array([70.5, 21.5])
    found = route(grid, start, goal, margin=3.0)
    length = np.linalg.norm(np.diff(found.polyline, axis=0), axis=1).sum()
    assert length <= 1.05 * _taut_shortest(grid, start, goal)
    assert found.cell_points[:, 1].max() < 25  # not round the end of the wall


def test_route_keeps_clear_of_a_corner_the_shortest_path_hugs() -> None:
    blocked = np.ones((50, 50), dtype=bool)
    blocked[5:17, 5:45] = False  # an L-shaped corridor 12 cells wide
    blocked[5:45, 33:45] = False
    grid = GridMap(blocked, 1.0)
    start, goal = np.array([8.5, 11.5]), np.array([39.5, 41.5])
    found = route(grid, start, goal, margin=3.0)
    samples = _samples(found.polyline)
    assert point_clearances(grid, samples).min() >= 3.0 - 0.25
    assert not segment_violations(grid, found.polyline, shrink=-1e-4)[0].any()
    length = np.linalg.norm(np.diff(found.polyline, axis=0), axis=1).sum()
    assert length <= 1.15 * _taut_shortest(grid, start, goal)
