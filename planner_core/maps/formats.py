"""Map files on disk as a plan request's ``map`` object (the CLI's ``--map``).

A ROS map_server map (YAML + PGM/PNG) becomes the ``nav_msgs/OccupancyGrid`` that map_server
itself publishes in trinary mode (0 free, 100 occupied, -1 unknown), so a request built from it
is plain API JSON: the same object the web page sends after reading the files in the browser,
and ``map.unknown_is_blocked`` still decides what unknown space is.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from planner_core.maps.grid import (
    BUILTIN_MAPS,
    DEFAULT_MAX_CELLS,
    GridMap,
    MapError,
    _parse_flat_yaml,
)

MAP_SERVER_SUFFIXES = (".yaml", ".yml")


def occupancy_grid(occupied: GridMap, unknown: NDArray[np.bool_]) -> dict[str, Any]:
    """The OccupancyGrid object of a map: ``occupied`` cells 100, ``unknown`` cells -1, else 0."""
    data = np.where(occupied.blocked, 100, np.where(unknown, -1, 0))
    return {
        "info": {
            "resolution": occupied.cell_size,
            "width": occupied.width,
            "height": occupied.height,
            "origin": {"x": occupied.origin[0], "y": occupied.origin[1]},
        },
        "data": data.reshape(-1).tolist(),
    }


def read_map_server(yaml_path: Path, max_cells: int = DEFAULT_MAX_CELLS) -> dict[str, Any]:
    """A map_server YAML and the image it names (relative to the YAML) as an OccupancyGrid.

    Raises MapError (``field`` ``yaml`` or ``image``) for a file that cannot be read.
    """
    text = yaml_path.read_text()
    image_name = _parse_flat_yaml(text).get("image")
    if not isinstance(image_name, str) or not image_name:
        raise MapError(f"{yaml_path} names no image", "yaml")
    image_path = yaml_path.parent / image_name
    try:
        image = image_path.read_bytes()
    except OSError as exc:
        raise MapError(f"cannot read the map image {image_path}: {exc.strerror}", "image") from exc
    occupied = GridMap.from_map_server(text, image, unknown_is_blocked=False, max_cells=max_cells)
    blocked = GridMap.from_map_server(text, image, unknown_is_blocked=True, max_cells=max_cells)
    return occupancy_grid(occupied, blocked.blocked & ~occupied.blocked)


def map_object(argument: str, max_cells: int = DEFAULT_MAX_CELLS) -> dict[str, Any]:
    """The request's ``map`` object for ``--map``: a built-in name, a map_server YAML, or JSON.

    A ``.json`` file holds a request's ``map`` object as it is (checked later by the schema);
    any other argument without one of these suffixes is a built-in map name.

    Raises MapError for a file that cannot be read or is not a map object.
    """
    path = Path(argument)
    if path.suffix.lower() in MAP_SERVER_SUFFIXES:
        try:
            return read_map_server(path, max_cells)
        except OSError as exc:
            raise MapError(f"cannot read {path}: {exc.strerror}", "yaml") from exc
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
