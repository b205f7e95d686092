"""The built-in maps, and a ``--map`` argument as a request's ``map`` object.

``paper_fig3`` is the paper's Fig. 3 workspace. The others are Nav2's maps, shipped as
map_server files in ``planner_core/maps/data`` (origin and licence in its README.md) and read,
on first use only, as map_server reads them (:mod:`planner_core.maps.formats`): unknown cells
blocked. Each map has reference start/goal cases and the robot radius they are planned with.
On the ROS maps the case ``nav2`` is the first start/goal pair drawn as Nav2's planner benchmark
draws them (``nav2_pairs`` of ``bench/real_maps.py`` with ``random.Random(33)`` fresh for each
map), with Nav2's default robot radius.
"""

from __future__ import annotations

import functools
import json
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from planner_core.maps.formats import (
    Occupancy,
    read_map_server,
    read_map_server_occupancy,
)
from planner_core.maps.grid import DEFAULT_MAX_CELLS, GridMap, MapError

__all__ = ["BUILTIN_MAPS", "DATA", "BuiltinMap", "map_object"]

DATA = Path(__file__).parent / "data"
MAP_SERVER_SUFFIXES = (".yaml", ".yml")
NAV2_ROBOT_RADIUS = 0.22
NAV2_SOURCE = "Nav2 (ros-navigation/navigation2), Apache-2.0"

Case = tuple[tuple[float, float], tuple[float, float]]


@dataclass(frozen=True, eq=False)
class BuiltinMap:
    """A named map with its reference start/goal cases and robot radius (map units).

    ``load`` makes the map's OccupancyGrid values; it runs once, when ``occupancy`` or ``grid``
    is first asked for. ``yaml`` is the shipped map_server file, where there is one.
    """

    name: str
    description: str
    cases: Mapping[str, Case]
    load: Callable[[], Occupancy] = field(repr=False)
    robot_radius: float = 0.0
    source: str = ""
    yaml: Path | None = None

    @functools.cached_property
    def occupancy(self) -> Occupancy:
        """The map's OccupancyGrid values (0 free, 100 occupied, -1 unknown)."""
        return self.load()

    @functools.cached_property
    def grid(self) -> GridMap:
        """The map as plans see it: occupied and unknown cells blocked."""
        return self.occupancy.grid(name=self.name)


def _from_blocked_cells(width: int, height: int, size: float, blocked: list[int]) -> Occupancy:
    values = np.zeros(width * height, dtype=np.int8)
    values[blocked] = 100
    return Occupancy(values.reshape(height, width), size)


def _map_server(name: str, description: str, case: Case) -> BuiltinMap:
    yaml = DATA / f"{name}.yaml"
    return BuiltinMap(
        name=name,
        description=description,
        cases={"nav2": case},
        load=lambda: read_map_server_occupancy(yaml),
        robot_radius=NAV2_ROBOT_RADIUS,
        source=NAV2_SOURCE,
        yaml=yaml,
    )


_PAPER_FIG3_BLOCKED = (
    [7, 8, 23, 24, 36, 37, 38, 39, 40, 55, 56, 71, 72, 76, 77, 78, 79, 87, 88, 92, 93, 94, 95]
    + [98, 99, 114, 115, 124, 130, 131, 140, *range(144, 152), 156, *range(160, 168), 172]
    + [188, 196, 197, *range(202, 208), 212, 213, 228, 229, 244, 245]
)

BUILTIN_MAPS: dict[str, BuiltinMap] = {
    builtin.name: builtin
    for builtin in (
        BuiltinMap(
            name="paper_fig3",
            description="The paper's Fig. 3 workspace: 16 x 16 cells of 10 x 10 units, 64 blocked.",
            cases={"I": ((5.0, 5.0), (155.0, 155.0)), "II": ((155.0, 5.0), (5.0, 155.0))},
            load=lambda: _from_blocked_cells(16, 16, 10.0, _PAPER_FIG3_BLOCKED),
            source="the paper, Fig. 3",
        ),
        _map_server(
            "tb3_sandbox",
            "Nav2's TurtleBot3 sandbox (nav2_bringup): 384 x 384 cells of 0.05 m, an arena with "
            "pillars in unknown space.",
            ((-0.775, 1.875), (-1.025, -1.725)),
        ),
        _map_server(
            "100by100_10",
            "Nav2's planner benchmark field (tools/planner_benchmarking): 2000 x 2000 cells of "
            "0.05 m, 10 % obstacles.",
            ((92.325, 81.875), (38.425, 27.425)),
        ),
        _map_server(
            "100by100_15",
            "Nav2's planner benchmark field (tools/planner_benchmarking): 2000 x 2000 cells of "
            "0.05 m, 15 % obstacles.",
            ((49.275, 86.475), (89.175, 28.725)),
        ),
    )
}


def map_object(argument: str, max_cells: int = DEFAULT_MAX_CELLS) -> dict[str, Any]:
    """The request's ``map`` object for ``--map``: a built-in name, a map_server YAML, or JSON.

    A map_server YAML becomes the OccupancyGrid map_server publishes
    (:func:`~planner_core.maps.formats.read_map_server`); a ``.json`` file holds a request's
    ``map`` object as it is (an OccupancyGrid, a Costmap, a cell list ...: checked later by the
    schema); any other argument without a suffix is a built-in map name.

    Raises MapError for a file that cannot be read or is not a map object.
    """
    path = Path(argument)
    if path.suffix.lower() in MAP_SERVER_SUFFIXES:
        return read_map_server(path, max_cells)
    if path.suffix.lower() == ".json":
        try:
            value = json.loads(path.read_text())
        except OSError as exc:
            raise MapError(f"cannot read {path}: {exc.strerror}", "json") from exc
        except json.JSONDecodeError as exc:
            raise MapError(f"{path} is not valid JSON: {exc}", "json") from exc
        if not isinstance(value, dict):
            raise MapError(f"{path} must hold a JSON object (a request's map)", "json")
        if "start" in value or "map" in value:
            raise MapError(f"{path} is a whole plan request: pass it with --request", "json")
        return value
    if argument not in BUILTIN_MAPS and (path.suffix or path.exists()):
        raise MapError(
            f"{argument}: not a built-in map ({', '.join(BUILTIN_MAPS)}), a map_server "
            ".yaml or a .json map object",
            "map",
        )
    return {"builtin": argument}
