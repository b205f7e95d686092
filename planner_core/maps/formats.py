"""Map formats: ROS map_server maps (YAML + image), ``nav_msgs/OccupancyGrid`` and
``nav2_msgs/Costmap`` messages, read into :class:`~planner_core.maps.grid.GridMap`.

**map_server** (as nav2_map_server's ``map_io.cpp`` reads a map): the YAML is read with PyYAML's
``safe_load`` and must hold ``image`` (relative to the YAML, or absolute), ``resolution``,
``origin`` ``[x, y, yaw]``, ``occupied_thresh``, ``free_thresh`` and ``negate`` (0/1 or a
boolean); ``mode`` is ``trinary`` (the default), ``scale`` or ``raw``. The image is read with
Pillow (PGM, PNG, BMP, JPEG, TIFF, GIF: what map_server's image library reads). A pixel's
``shade`` is the mean of its red, green and blue levels on 0..1 (in trinary mode the alpha level
joins the mean when the image has one), and ``occ = shade`` with ``negate``, else ``1 - shade``.
Each pixel becomes an OccupancyGrid value:

* trinary: 100 when ``occ > occupied_thresh``, 0 when ``occ < free_thresh``, else -1 (unknown);
* scale: -1 where the pixel is not opaque, 100 and 0 as in trinary, values between the
  thresholds linearly to 0..100 (``rint((occ - free) / (occupied - free) * 100)``);
* raw: ``round(shade * 255)`` itself where it is 0..100, else -1 (``negate`` is not applied).

Image row 0 is the top of the map, so rows are flipped (row 0 of the grid is the bottom).

**From OccupancyGrid values to a grid** (for a map_server map exactly as for a
``nav_msgs/OccupancyGrid`` a request sends): a cell is blocked when its value is at least
``occupied_threshold`` (50), or unknown (-1) and ``unknown_is_blocked``.

**nav2_msgs/Costmap** (``metadata``: ``size_x``, ``size_y``, ``resolution``, ``origin`` pose;
``data`` row-major from the bottom row, 0..255): 254 (lethal) and 253 (inscribed: the robot's
centre there makes it touch a lethal cell) are blocked, and so is any cost at or above
``occupied_threshold`` (253 by default); 255 (no information) is blocked when
``unknown_is_blocked``; 0 (free) and the inflation costs 1..252 below the threshold are free.
A costmap is inflated already, so ``search.inflation_radius`` can stay 0 on one.
"""

from __future__ import annotations

import base64
import binascii
import io
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import yaml
from numpy.typing import ArrayLike, NDArray
from PIL import Image, UnidentifiedImageError

from planner_core.maps.grid import (
    DEFAULT_MAX_CELLS,
    GridMap,
    MapError,
    check_dimensions,
    check_positive,
)

__all__ = [
    "MAP_SERVER_MODES",
    "MapServerYaml",
    "Occupancy",
    "costmap_grid",
    "map_server_occupancy",
    "occupancy_grid_map",
    "read_map_server",
    "read_map_server_occupancy",
    "read_map_server_yaml",
    "ros_origin",
]

MAP_SERVER_MODES = ("trinary", "scale", "raw")
MapServerMode = Literal["trinary", "scale", "raw"]
UNKNOWN = -1
COSTMAP_INSCRIBED, COSTMAP_UNKNOWN = 253, 255  # 254 (lethal) is above the inscribed cost
SIXTEEN_BIT_MODES = ("I;16", "I;16B", "I;16L", "I;16N", "I")


@dataclass(frozen=True)
class Occupancy:
    """OccupancyGrid values of a map: ``values[row, col]`` 0..100 or -1, row 0 at the bottom."""

    values: NDArray[np.int8]
    resolution: float
    origin: tuple[float, float] = (0.0, 0.0)

    def grid(
        self,
        occupied_threshold: int = 50,
        unknown_is_blocked: bool = True,
        name: str | None = None,
    ) -> GridMap:
        """The grid: blocked where the value is >= ``occupied_threshold``, or unknown and
        ``unknown_is_blocked``."""
        blocked = self.values >= occupied_threshold
        if unknown_is_blocked:
            blocked |= self.values == UNKNOWN
        return GridMap(blocked, self.resolution, origin=self.origin, name=name)

    def message(self) -> dict[str, Any]:
        """The ``nav_msgs/OccupancyGrid`` object of a request's ``map`` (``info`` and ``data``)."""
        height, width = self.values.shape
        return {
            "info": {
                "resolution": self.resolution,
                "width": width,
                "height": height,
                "origin": {"x": self.origin[0], "y": self.origin[1]},
            },
            "data": self.values.reshape(-1).tolist(),
        }

    def trinary_png(self) -> bytes:
        """The map as map_saver writes a trinary image (its thresholds 0.65 and 0.196): 0 where
        occupied, 254 where free, 205 where unknown or between; a pixel per cell, north up (a
        trinary map reads back as the same values)."""
        free = (self.values >= 0) & (self.values <= 19)
        grey = np.where(self.values >= 65, 0, np.where(free, 254, 205))
        buffer = io.BytesIO()
        Image.fromarray(grey[::-1].astype(np.uint8)).save(buffer, format="PNG", optimize=True)
        return buffer.getvalue()


# -- map_server ---------------------------------------------------------------------------


@dataclass(frozen=True)
class MapServerYaml:
    """The fields of a map_server YAML that map_server reads."""

    image: str | None
    resolution: float
    origin: tuple[float, float]
    occupied_thresh: float
    free_thresh: float
    negate: bool
    mode: MapServerMode


def _yaml_number(meta: Mapping[str, Any], key: str, source: str) -> float:
    if key not in meta:
        raise MapError(f"{source}: the map YAML has no {key!r} (map_server needs it)", "yaml")
    value = meta[key]
    try:
        if isinstance(value, bool):
            raise TypeError
        number = float(value)
    except (TypeError, ValueError):
        raise MapError(f"{source}: {key} must be a number, got {value!r}", "yaml") from None
    if not math.isfinite(number):
        raise MapError(f"{source}: {key} must be finite, got {value!r}", "yaml")
    return number


def read_map_server_yaml(text: str, source: str = "map YAML") -> MapServerYaml:
    """The map_server fields of a YAML document (``safe_load``); MapError (field ``yaml``)
    naming ``source`` and the key for a document map_server would not load."""
    try:
        meta = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise MapError(f"{source} is not valid YAML: {exc}", "yaml") from exc
    if not isinstance(meta, dict):
        raise MapError(f"{source} must be a YAML mapping of map_server's keys", "yaml")
    image = meta.get("image")
    if image is not None and (not isinstance(image, str) or not image):
        raise MapError(f"{source}: image must be a file name, got {image!r}", "yaml")
    resolution = _yaml_number(meta, "resolution", source)
    if resolution <= 0:
        raise MapError(f"{source}: resolution must be positive, got {resolution!r}", "yaml")
    origin = meta.get("origin")
    if not isinstance(origin, list) or len(origin) != 3:
        raise MapError(f"{source}: origin must be a list [x, y, yaw], got {origin!r}", "yaml")
    x, y, yaw = (_yaml_number({"origin": v}, "origin", source) for v in origin)
    if yaw != 0.0:
        raise MapError(f"{source}: rotated map origins (yaw {yaw}) are not supported", "yaml")
    negate = meta.get("negate")
    flag = negate if isinstance(negate, bool) else _yaml_number(meta, "negate", source) != 0
    mode = meta.get("mode", "trinary")
    if mode not in MAP_SERVER_MODES:
        raise MapError(f"{source}: mode must be one of {MAP_SERVER_MODES}, got {mode!r}", "yaml")
    return MapServerYaml(
        image=image,
        resolution=resolution,
        origin=(x, y),
        occupied_thresh=_yaml_number(meta, "occupied_thresh", source),
        free_thresh=_yaml_number(meta, "free_thresh", source),
        negate=flag,
        mode=mode,
    )


def _shade_codes(
    picture: Image.Image, mode: MapServerMode
) -> tuple[NDArray[np.integer[Any]], int, NDArray[np.bool_] | None]:
    """Per pixel an integer whose ratio to ``full`` is map_server's shade: the mean of the red,
    green and blue levels, with the alpha level in the mean in trinary mode; and where the
    pixel is opaque (None for an image without alpha)."""
    if picture.mode in SIXTEEN_BIT_MODES:
        grey = np.clip(np.asarray(picture, dtype=np.int64), 0, 65535)
        return grey, 65535, None
    has_alpha = "A" in picture.getbands() or "transparency" in picture.info
    if picture.mode in ("1", "L", "LA"):
        levels = np.asarray(picture.convert("LA" if has_alpha else "L"))
        colour, weight = (levels[..., 0] if has_alpha else levels), 3  # grey = each of R, G, B
    else:
        levels = np.asarray(picture.convert("RGBA" if has_alpha else "RGB"))
        colour, weight = levels[..., :3].sum(axis=-1, dtype=np.int64), 1
    alpha = levels[..., -1].astype(np.int64) if has_alpha else None
    opaque = None if alpha is None else alpha == 255
    if mode == "trinary" and alpha is not None:
        return colour.astype(np.int64) * weight + alpha, 4 * 255, opaque
    return colour, 255 * (3 // weight), opaque


def _values_of_shades(meta: MapServerYaml, shade: NDArray[np.float64]) -> NDArray[np.int8]:
    """OccupancyGrid values of shades 0..1 in map_io.cpp's three modes (opacity aside)."""
    if meta.mode == "raw":
        level = np.floor(shade * 255.0 + 0.5)
        return np.where(level <= 100, level, UNKNOWN).astype(np.int8)
    occ = shade if meta.negate else 1.0 - shade
    occupied, free = meta.occupied_thresh, meta.free_thresh
    values = np.full(shade.shape, UNKNOWN, dtype=np.int8)
    if meta.mode == "scale":
        between = np.rint((occ - free) / (occupied - free) * 100.0)
        middle = (occ >= free) & (occ <= occupied)
        values[middle] = between[middle].astype(np.int8)
    values[occ > occupied] = 100
    values[occ < free] = 0
    return values


def _pixel_values(
    meta: MapServerYaml,
    codes: NDArray[np.integer[Any]],
    full: int,
    opaque: NDArray[np.bool_] | None,
) -> NDArray[np.int8]:
    """OccupancyGrid values of the pixels, image rows as they are: each possible shade is
    read once (a table of ``full + 1`` values), then looked up."""
    table = _values_of_shades(meta, np.arange(full + 1, dtype=np.float64) / full)
    values = table[codes]
    if meta.mode == "scale" and opaque is not None:
        values[~opaque] = UNKNOWN  # scale mode: a pixel that is not opaque is unknown
    return values


def map_server_occupancy(
    yaml_text: str,
    image: bytes,
    *,
    source: str = "map YAML",
    max_cells: int = DEFAULT_MAX_CELLS,
) -> Occupancy:
    """The OccupancyGrid values map_server publishes for a YAML and its image file's bytes.

    The image's size is checked against ``max_cells`` before it is decoded. MapError names
    ``source`` and the field (``yaml`` or ``image``, or ``map.cells`` over the limit).
    """
    meta = read_map_server_yaml(yaml_text, source)
    try:
        with Image.open(io.BytesIO(image)) as picture:
            check_dimensions(*picture.size, max_cells)
            codes, full, opaque = _shade_codes(picture, meta.mode)
    except Image.DecompressionBombError as exc:
        raise MapError(f"{source}: the image is too large: {exc}", "map.cells") from exc
    except (UnidentifiedImageError, OSError, ValueError) as exc:
        if isinstance(exc, MapError):
            raise
        name = meta.image or "the image"
        raise MapError(f"{source}: cannot read {name} as an image: {exc}", "image") from exc
    values = _pixel_values(meta, codes, full, opaque)
    return Occupancy(np.ascontiguousarray(values[::-1]), meta.resolution, meta.origin)


def read_map_server(yaml_path: Path, max_cells: int = DEFAULT_MAX_CELLS) -> dict[str, Any]:
    """A map_server YAML and the image it names as the OccupancyGrid map_server publishes
    (``info`` and ``data``: 0 free, 100 occupied, -1 unknown in trinary mode).

    Raises MapError (``field`` ``yaml`` or ``image``) naming the file that cannot be read.
    """
    return read_map_server_occupancy(yaml_path, max_cells).message()


def read_map_server_occupancy(yaml_path: Path, max_cells: int = DEFAULT_MAX_CELLS) -> Occupancy:
    """The OccupancyGrid values of a map_server YAML file and the image it names."""
    try:
        text = yaml_path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) else str(exc)
        raise MapError(f"cannot read {yaml_path}: {reason}", "yaml") from exc
    meta = read_map_server_yaml(text, str(yaml_path))
    if meta.image is None:
        raise MapError(f"{yaml_path}: the map YAML has no 'image' (map_server needs it)", "yaml")
    image_path = yaml_path.parent / meta.image
    try:
        image = image_path.read_bytes()
    except OSError as exc:
        reason = exc.strerror
        raise MapError(
            f"{yaml_path}: cannot read its image {image_path}: {reason}", "image"
        ) from exc
    return map_server_occupancy(text, image, source=str(yaml_path), max_cells=max_cells)


# -- ROS messages -------------------------------------------------------------------------


def ros_origin(origin: Any) -> tuple[float, float]:
    """``(x, y)`` of a ``geometry_msgs/Pose`` (or a ``{"x", "y"}`` point, or ``[x, y(, yaw)]``);
    rotated origins are rejected."""
    if isinstance(origin, Mapping):
        position = origin.get("position", origin)
        orientation = origin.get("orientation", {})
        if any(abs(float(orientation.get(k, 0.0))) > 1e-9 for k in ("x", "y", "z")):
            raise MapError("rotated map origins are not supported", "origin")
        return (float(position.get("x", 0.0)), float(position.get("y", 0.0)))
    values = [float(v) for v in origin]
    if len(values) < 2:
        raise MapError(f"origin needs x and y, got {origin!r}", "origin")
    if len(values) > 2 and abs(values[2]) > 1e-9:
        raise MapError("rotated map origins (yaw != 0) are not supported", "origin")
    return (values[0], values[1])


def _message_values(data: ArrayLike, width: int, height: int) -> NDArray[np.float64]:
    values = np.asarray(data, dtype=np.float64).reshape(-1)
    if values.size != width * height:
        raise MapError(f"data has {values.size} values, width*height is {width * height}", "data")
    if not np.all(np.isfinite(values)):
        raise MapError("data contains NaN or infinite values", "data")
    return values


def occupancy_grid_map(
    message: Mapping[str, Any],
    *,
    occupied_threshold: int = 50,
    unknown_is_blocked: bool = True,
    max_cells: int = DEFAULT_MAX_CELLS,
) -> GridMap:
    """A ROS ``nav_msgs/OccupancyGrid``-shaped dict as a grid.

    Accepts ``{"info": {"resolution", "width", "height", "origin"}, "data": [...]}`` or the
    same keys flattened. ``data`` is row-major from the bottom row, values 0..100 or -1
    (unknown), read as :meth:`Occupancy.grid` reads them. ``origin`` is a ``geometry_msgs/Pose``
    dict or an ``[x, y]`` pair; rotated origins are rejected.
    """
    info = message.get("info", message)
    try:
        width, height = int(info["width"]), int(info["height"])
        resolution = info["resolution"]
        data = message["data"]
    except (KeyError, TypeError, ValueError) as exc:
        raise MapError(f"occupancy grid is missing or has a bad field: {exc}", "map") from exc
    check_dimensions(width, height, max_cells)
    resolution = check_positive(resolution, "resolution")
    values = _message_values(data, width, height)
    if np.any((values < -1) | (values > 100) | (values != np.round(values))):
        raise MapError("data values must be -1 (unknown) or 0..100", "data")
    origin = ros_origin(info.get("origin", (0.0, 0.0)))
    occupancy = Occupancy(values.astype(np.int8).reshape(height, width), resolution, origin)
    return occupancy.grid(occupied_threshold, unknown_is_blocked)


def costmap_values(data: str | ArrayLike) -> ArrayLike:
    """A costmap's ``data``: a list of 0..255, or the base64 text rosbridge sends a uint8[] as."""
    if not isinstance(data, str):
        return data
    try:
        return np.frombuffer(base64.b64decode(data, validate=True), dtype=np.uint8)
    except (binascii.Error, ValueError) as exc:
        raise MapError(f"data is neither a list of costs nor base64: {exc}", "data") from exc


def costmap_grid(
    message: Mapping[str, Any],
    *,
    occupied_threshold: int = COSTMAP_INSCRIBED,
    unknown_is_blocked: bool = True,
    max_cells: int = DEFAULT_MAX_CELLS,
) -> GridMap:
    """A ``nav2_msgs/Costmap``-shaped dict (``metadata`` and ``data``) as a grid (module
    docstring: lethal and inscribed blocked, no-information per ``unknown_is_blocked``)."""
    try:
        metadata = message["metadata"]
        width, height = int(metadata["size_x"]), int(metadata["size_y"])
        resolution = metadata["resolution"]
        data = message["data"]
    except (KeyError, TypeError, ValueError) as exc:
        raise MapError(f"costmap is missing or has a bad field: {exc}", "map") from exc
    check_dimensions(width, height, max_cells)
    resolution = check_positive(resolution, "metadata.resolution")
    values = _message_values(costmap_values(data), width, height)
    if np.any((values < 0) | (values > 255) | (values != np.round(values))):
        raise MapError("costmap data values must be integers 0..255", "data")
    origin = ros_origin(metadata.get("origin", (0.0, 0.0)))
    blocked = (values >= occupied_threshold) & (values != COSTMAP_UNKNOWN)
    if unknown_is_blocked:
        blocked |= values == COSTMAP_UNKNOWN
    return GridMap(blocked.reshape(height, width), resolution, origin=origin)
