"""Layer 2, maps: grid maps, the readers of map files and ROS map messages, the built-in maps,
the grid route, collision and clearance (Definition 1). Imports only
:mod:`planner_core.geometry`."""

from planner_core.maps.builtin import BUILTIN_MAPS, BuiltinMap, map_object
from planner_core.maps.formats import (
    MAP_SERVER_MODES,
    MapServerYaml,
    Occupancy,
    costmap_grid,
    map_server_occupancy,
    occupancy_grid_map,
    read_map_server,
    read_map_server_occupancy,
    read_map_server_yaml,
)
from planner_core.maps.grid import DEFAULT_MAX_CELLS, GridMap, MapError

__all__ = [
    "BUILTIN_MAPS",
    "DEFAULT_MAX_CELLS",
    "MAP_SERVER_MODES",
    "BuiltinMap",
    "GridMap",
    "MapError",
    "MapServerYaml",
    "Occupancy",
    "costmap_grid",
    "map_object",
    "map_server_occupancy",
    "occupancy_grid_map",
    "read_map_server",
    "read_map_server_occupancy",
    "read_map_server_yaml",
]
