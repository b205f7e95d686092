"""Layer 2, maps: grid maps and their files, the built-in maps, the grid route, collision and
clearance (Definition 1). Imports only :mod:`planner_core.geometry`."""

from planner_core.maps.formats import map_object, read_map_server
from planner_core.maps.grid import BUILTIN_MAPS, DEFAULT_MAX_CELLS, BuiltinMap, GridMap, MapError

__all__ = [
    "BUILTIN_MAPS",
    "DEFAULT_MAX_CELLS",
    "BuiltinMap",
    "GridMap",
    "MapError",
    "map_object",
    "read_map_server",
]
