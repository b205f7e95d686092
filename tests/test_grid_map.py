"""Grid maps: Eq. 9 numbering, constructors, inflation and validation (the map files and
messages: test_map_formats.py)."""

from __future__ import annotations

import numpy as np
import pytest

from planner_core.maps import BUILTIN_MAPS, GridMap, MapError, occupancy_grid_map
from planner_core.maps.clearance import point_clearances


def test_paper_map_cells(paper_map: GridMap) -> None:
    assert paper_map.width == paper_map.height == 16
    assert paper_map.cell_size == 10
    assert paper_map.blocked_cells.size == 64
    assert paper_map.cell_of(75, 5) == 7 and 7 in paper_map.blocked_cells
    assert paper_map.cell_of(5, 5) == 0 and 0 not in paper_map.blocked_cells
    assert paper_map.cell_of(155, 155) == 255
    assert paper_map.cell_of(160, 5) == -1
    cases = BUILTIN_MAPS["paper_fig3"].cases
    assert cases["I"] == ((5, 5), (155, 155)) and cases["II"] == ((155, 5), (5, 155))


def test_points_feasible_is_definition_1(paper_map: GridMap) -> None:
    points = np.array([[75, 5], [5, 5], [-0.1, 5], [159.99, 159.99], [160, 10], [45, 25]])
    np.testing.assert_array_equal(
        paper_map.points_feasible(points), [False, True, False, True, False, False]
    )


def test_occupancy_array_and_occupancy_grid_agree(paper_map: GridMap) -> None:
    occupancy = paper_map.blocked.astype(int)
    from_array = GridMap.from_occupancy(occupancy.tolist(), 10.0)
    message = {
        "info": {
            "resolution": 10.0,
            "width": 16,
            "height": 16,
            "origin": {"position": {"x": 0, "y": 0}},
        },
        "data": (occupancy.reshape(-1) * 100).tolist(),
    }
    from_grid = occupancy_grid_map(message)
    np.testing.assert_array_equal(from_array.blocked, paper_map.blocked)
    np.testing.assert_array_equal(from_grid.blocked, paper_map.blocked)


def test_occupancy_grid_threshold_and_unknown() -> None:
    message = {"resolution": 0.5, "width": 3, "height": 1, "data": [0, 60, -1]}
    np.testing.assert_array_equal(occupancy_grid_map(message).blocked, [[False, True, True]])
    lenient = occupancy_grid_map(message, occupied_threshold=65, unknown_is_blocked=False)
    np.testing.assert_array_equal(lenient.blocked, [[False, False, False]])


def test_inflation_blocks_cells_within_radius() -> None:
    grid = GridMap.from_blocked_cells(5, 5, 1.0, [12])  # centre cell
    assert grid.inflate(0).blocked.sum() == 1
    ring = grid.inflate(0.5).blocked  # neighbours touch the square: distance 0 < 0.5
    assert ring.sum() == 9
    wider = grid.inflate(1.2).blocked  # two cells away straight: gap 1.0 < 1.2; diagonal gap 1.41
    assert wider.sum() == 9 + 12
    assert not wider[0, 0] and wider[0, 1] and wider[2, 0]


@pytest.mark.parametrize("radius", [0.22, 0.5, 1.3])
def test_inflating_at_the_centres_blocks_the_cells_whose_centre_is_near(radius: float) -> None:
    rng = np.random.default_rng(4)
    grid = GridMap(rng.random((30, 40)) < 0.03, 0.1)
    centres = np.array([grid.cell_center(cell) for cell in range(grid.blocked.size)])
    near = point_clearances(grid, centres).reshape(grid.blocked.shape) < radius
    np.testing.assert_array_equal(grid.inflate_centres(radius).blocked, near | grid.blocked)
    # looser than inflate, which keeps the robot clear anywhere in a free cell
    assert (grid.inflate_centres(radius).blocked <= grid.inflate(radius).blocked).all()


@pytest.mark.parametrize(
    ("build", "field"),
    [
        (lambda: GridMap.from_occupancy([[0, 1], [0]], 1.0), "occupancy"),
        (lambda: GridMap.from_occupancy([[0, float("nan")]], 1.0), "occupancy"),
        (lambda: GridMap.from_occupancy([[0, 2]], 1.0), "occupancy"),
        (lambda: GridMap.from_occupancy([[0, 1]], -1.0), "cell_size"),
        (lambda: GridMap.from_blocked_cells(4, 4, 1.0, [16]), "blocked"),
        (lambda: GridMap.from_blocked_cells(0, 4, 1.0, []), "width"),
        (lambda: GridMap.from_blocked_cells(100, 100, 1.0, [], max_cells=9999), "map.cells"),
        (
            lambda: occupancy_grid_map({"resolution": 1, "width": 2, "height": 2, "data": [0]}),
            "data",
        ),
    ],
)
def test_bad_maps_are_rejected_with_the_field(build, field: str) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(MapError) as error:
        build()
    assert error.value.field == field
