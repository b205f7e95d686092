"""Grid maps of square cells (paper section III.A, Eq. 9).

Conventions, stated once for the whole library: world coordinates are in map units, x points
right and y points up. The map's lower-left corner is at ``origin`` (``(0, 0)`` unless a ROS map
says otherwise). Cell ``(row, col)`` covers ``[col*size, (col+1)*size) x [row*size, (row+1)*size)``
relative to the origin, row 0 is the bottom row, and its number is ``row * width + col``, so that
a point's cell is ``floor(y / size) * width + floor(x / size)`` (Eq. 9). ``blocked[row, col]`` is
True for an obstacle cell.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Hashable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["BUILTIN_MAPS", "DEFAULT_MAX_CELLS", "BuiltinMap", "GridMap", "MapError"]

DEFAULT_MAX_CELLS = 4_000_000
MAX_DERIVED = 16

T = TypeVar("T")


class MapError(ValueError):
    """A map that cannot be built, with the field at fault in ``field``."""

    def __init__(self, message: str, field: str = "map") -> None:
        super().__init__(message)
        self.field = field


def _check_size(value: float, name: str) -> float:
    number = float(value)
    if not math.isfinite(number) or number <= 0.0:
        raise MapError(f"{name} must be a positive finite number, got {value!r}", name)
    return number


def _check_dims(width: int, height: int, max_cells: int) -> None:
    for name, value in (("width", width), ("height", height)):
        if int(value) != value or value < 1:
            raise MapError(f"{name} must be a positive integer, got {value!r}", name)
    if width * height > max_cells:
        raise MapError(
            f"map has {width * height} cells, over the limit of {max_cells}", "map.cells"
        )


@dataclass(frozen=True, eq=False)
class GridMap:
    """An occupancy grid: ``width x height`` cells of ``cell_size`` units, row 0 at the bottom."""

    blocked: NDArray[np.bool_]
    cell_size: float = 1.0
    origin: tuple[float, float] = (0.0, 0.0)
    name: str | None = None
    source: GridMap | None = field(default=None, repr=False, compare=False)
    """For a map inflated by a robot radius, the map it was inflated from."""
    radius: float = 0.0
    """For a map inflated by a robot radius, that radius (0 for a map as given)."""
    _blocked_flat: NDArray[np.bool_] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        blocked = np.array(self.blocked, dtype=bool)
        if blocked.ndim != 2 or blocked.size == 0:
            raise MapError("blocked must be a non-empty 2-D array of rows", "blocked")
        blocked.setflags(write=False)
        object.__setattr__(self, "blocked", blocked)
        object.__setattr__(self, "cell_size", _check_size(self.cell_size, "cell_size"))
        origin = tuple(float(v) for v in self.origin)
        if len(origin) != 2 or not all(math.isfinite(v) for v in origin):
            raise MapError(f"origin must be two finite numbers, got {self.origin!r}", "origin")
        object.__setattr__(self, "origin", origin)
        object.__setattr__(self, "_blocked_flat", blocked.reshape(-1))

    @property
    def width(self) -> int:
        """Number of cell columns."""
        return int(self.blocked.shape[1])

    @property
    def height(self) -> int:
        """Number of cell rows."""
        return int(self.blocked.shape[0])

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """``(x_min, x_max, y_min, y_max)`` of the map in world units."""
        x0, y0 = self.origin
        return (x0, x0 + self.width * self.cell_size, y0, y0 + self.height * self.cell_size)

    def __getstate__(self) -> dict[str, Any]:
        """Pickled without the derived values (a worker rebuilds what it needs)."""
        return {k: v for k, v in self.__dict__.items() if k != "_derived"}

    def derived(self, key: Hashable, build: Callable[[], T]) -> T:
        """A value derived from this map (a field, an inflated copy), built once and kept.

        Maps are immutable, so whatever is built from one stays valid as long as the map does;
        a caller that keeps a map (a worker's cache of stored maps) keeps its fields too. At
        most ``MAX_DERIVED`` values are kept; the oldest goes first.
        """
        cache: dict[Hashable, Any] = self.__dict__.setdefault("_derived", {})
        if key in cache:
            return cache[key]  # type: ignore[no-any-return]
        value = build()
        while len(cache) >= MAX_DERIVED:
            cache.pop(next(iter(cache)))
        cache[key] = value
        return value

    @property
    def blocked_cells(self) -> NDArray[np.int64]:
        """Sorted numbers (Eq. 9) of the blocked cells."""
        return np.flatnonzero(self._blocked_flat)

    # -- construction ---------------------------------------------------------------------

    @classmethod
    def from_blocked_cells(
        cls,
        width: int,
        height: int,
        cell_size: float,
        blocked: Iterable[int],
        *,
        max_cells: int = DEFAULT_MAX_CELLS,
        name: str | None = None,
    ) -> GridMap:
        """Build from a list of blocked cell numbers (Eq. 9 numbering)."""
        _check_dims(width, height, max_cells)
        cells = np.asarray(list(blocked), dtype=np.int64)
        bad = cells[(cells < 0) | (cells >= width * height)]
        if bad.size:
            raise MapError(
                f"blocked cell {int(bad[0])} is outside 0..{width * height - 1}", "blocked"
            )
        grid = np.zeros(width * height, dtype=bool)
        grid[cells] = True
        return cls(grid.reshape(height, width), cell_size, name=name)

    @classmethod
    def from_occupancy(
        cls,
        occupancy: ArrayLike | Sequence[Sequence[float]],
        cell_size: float = 1.0,
        *,
        max_cells: int = DEFAULT_MAX_CELLS,
        origin: tuple[float, float] = (0.0, 0.0),
        name: str | None = None,
    ) -> GridMap:
        """Build from a 2-D 0/1 occupancy array whose row 0 is the bottom of the map."""
        if isinstance(occupancy, Sequence):
            rows = list(occupancy)
            lengths = {len(row) if isinstance(row, Sequence) else -1 for row in rows}
            if len(lengths) > 1:
                raise MapError(
                    f"occupancy rows have different lengths {sorted(lengths)}", "occupancy"
                )
        array = np.asarray(occupancy, dtype=np.float64)
        if array.ndim != 2 or array.size == 0:
            raise MapError("occupancy must be a non-empty rectangular 2-D array", "occupancy")
        _check_dims(array.shape[1], array.shape[0], max_cells)
        if not np.all(np.isfinite(array)):
            raise MapError("occupancy contains NaN or infinite values", "occupancy")
        if not np.all((array == 0) | (array == 1)):
            raise MapError("occupancy values must be 0 (free) or 1 (blocked)", "occupancy")
        return cls(array == 1, cell_size, origin=origin, name=name)

    @classmethod
    def from_occupancy_grid(
        cls,
        message: Mapping[str, Any],
        *,
        occupied_threshold: int = 50,
        unknown_is_blocked: bool = True,
        max_cells: int = DEFAULT_MAX_CELLS,
    ) -> GridMap:
        """Build from a ROS ``nav_msgs/OccupancyGrid``-shaped dict.

        Accepts ``{"info": {"resolution", "width", "height", "origin"}, "data": [...]}`` or the
        same keys flattened. ``data`` is row-major from the bottom row, values 0..100 or -1
        (unknown). A cell is blocked when its value is >= ``occupied_threshold``, or unknown and
        ``unknown_is_blocked``. ``origin`` is a ``geometry_msgs/Pose`` dict or an ``[x, y]``
        pair; rotated origins are rejected.
        """
        info = message.get("info", message)
        try:
            width, height = int(info["width"]), int(info["height"])
            resolution = info["resolution"]
            data = message["data"]
        except (KeyError, TypeError, ValueError) as exc:
            raise MapError(f"occupancy grid is missing or has a bad field: {exc}", "map") from exc
        _check_dims(width, height, max_cells)
        resolution = _check_size(resolution, "resolution")
        values = np.asarray(data, dtype=np.float64).reshape(-1)
        if values.size != width * height:
            raise MapError(
                f"data has {values.size} values, width*height is {width * height}", "data"
            )
        if not np.all(np.isfinite(values)) or np.any((values < -1) | (values > 100)):
            raise MapError("data values must be -1 (unknown) or 0..100", "data")
        origin = _ros_origin(info.get("origin", (0.0, 0.0)))
        grid = values >= occupied_threshold
        if unknown_is_blocked:
            grid |= values < 0
        return cls(grid.reshape(height, width), resolution, origin=origin)

    @classmethod
    def from_map_server(
        cls,
        yaml_text: str,
        image: bytes,
        *,
        unknown_is_blocked: bool = True,
        max_cells: int = DEFAULT_MAX_CELLS,
    ) -> GridMap:
        """Build from a ROS map_server pair: the YAML text and the image file's bytes.

        Follows map_server's trinary mode: ``p = (255 - v) / 255`` (``v / 255`` when
        ``negate``), occupied when ``p > occupied_thresh``, free when ``p < free_thresh``,
        unknown otherwise. Image row 0 is the top of the map, so rows are flipped. PGM (P2/P5)
        is read natively; PNG needs Pillow.
        """
        meta = _parse_flat_yaml(yaml_text)
        try:
            resolution = _check_size(float(meta["resolution"]), "resolution")
            origin = _ros_origin(meta.get("origin", [0.0, 0.0, 0.0]))
            occupied = float(meta.get("occupied_thresh", 0.65))
            free = float(meta.get("free_thresh", 0.196))
            negate = bool(int(meta.get("negate", 0)))
        except (KeyError, TypeError, ValueError) as exc:
            raise MapError(f"map YAML is missing or has a bad field: {exc}", "yaml") from exc
        pixels = _read_image(image)
        _check_dims(pixels.shape[1], pixels.shape[0], max_cells)
        scaled = pixels.astype(np.float64) / 255.0
        probability = scaled if negate else 1.0 - scaled
        blocked = probability > occupied
        if unknown_is_blocked:
            blocked |= (probability >= free) & ~blocked
        return cls(blocked[::-1].copy(), resolution, origin=origin)

    # -- geometry -------------------------------------------------------------------------

    def cell_of(self, x: ArrayLike, y: ArrayLike) -> NDArray[np.int64]:
        """Cell numbers of points (Eq. 9); -1 where a point lies outside the map."""
        col, row, inside = self._indices(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        return np.where(inside, row * self.width + col, -1)

    def _indices(
        self, x: NDArray[np.float64], y: NDArray[np.float64]
    ) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.bool_]]:
        x0, y0 = self.origin
        with np.errstate(invalid="ignore"):
            fx = np.floor((x - x0) / self.cell_size)
            fy = np.floor((y - y0) / self.cell_size)
            inside = (fx >= 0) & (fx < self.width) & (fy >= 0) & (fy < self.height)
        col = np.where(inside, fx, 0).astype(np.int64)
        row = np.where(inside, fy, 0).astype(np.int64)
        return col, row, inside

    def is_blocked_cell(self, cell: int) -> bool:
        """True when cell number ``cell`` (Eq. 9) is an obstacle cell."""
        return bool(self._blocked_flat[cell])

    def points_feasible(self, points: ArrayLike) -> NDArray[np.bool_]:
        """Definition 1, vectorised: inside the map and not in a blocked cell. ``(..., 2)``."""
        xy = np.asarray(points, dtype=np.float64)
        col, row, inside = self._indices(xy[..., 0], xy[..., 1])
        return inside & ~self._blocked_flat[row * self.width + col]

    def cell_center(self, cell: int) -> tuple[float, float]:
        """World coordinates of the centre of cell number ``cell``."""
        row, col = divmod(int(cell), self.width)
        x0, y0 = self.origin
        return (x0 + (col + 0.5) * self.cell_size, y0 + (row + 0.5) * self.cell_size)

    def inflate(self, radius: float) -> GridMap:
        """A copy in which every cell within ``radius`` units of a blocked cell is blocked.

        A free cell becomes blocked when the distance between its square and a blocked square
        is below ``radius`` (so a point robot of that radius anywhere in a free cell is clear).
        """
        radius = float(radius)
        if not math.isfinite(radius) or radius < 0:
            raise MapError(f"inflation radius must be >= 0, got {radius}", "inflation_radius")
        if radius == 0:
            return self
        return self.derived(("inflate", radius), lambda: self._inflated(radius))

    def _inflated(self, radius: float) -> GridMap:
        reach = math.ceil(radius / self.cell_size)
        grown = self.blocked.copy()
        height, width = self.blocked.shape
        for dy in range(-reach, reach + 1):
            for dx in range(-reach, reach + 1):
                gap_x = max(abs(dx) - 1, 0) * self.cell_size
                gap_y = max(abs(dy) - 1, 0) * self.cell_size
                if (dx == 0 and dy == 0) or math.hypot(gap_x, gap_y) >= radius:
                    continue
                src = self.blocked[
                    max(0, -dy) : height - max(0, dy), max(0, -dx) : width - max(0, dx)
                ]
                grown[max(0, dy) : height - max(0, -dy), max(0, dx) : width - max(0, -dx)] |= src
        return GridMap(
            grown, self.cell_size, origin=self.origin, name=self.name, source=self, radius=radius
        )


def _ros_origin(origin: Any) -> tuple[float, float]:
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


def _parse_flat_yaml(text: str) -> dict[str, Any]:
    """The flat ``key: value`` YAML of map_server files (values: numbers, strings, [lists])."""
    result: dict[str, Any] = {}
    for raw in text.splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        key, sep, value = line.partition(":")
        if not sep:
            raise MapError(f"cannot read map YAML line {raw!r}", "yaml")
        value = value.strip().strip("'\"")
        if value.startswith("["):
            result[key.strip()] = [float(v) for v in value.strip("[]").split(",") if v.strip()]
        else:
            result[key.strip()] = value
    return result


def _read_image(data: bytes) -> NDArray[np.uint8]:
    """Grey levels of a PGM (P2 or P5, 8-bit) or, with Pillow installed, a PNG image."""
    if data[:2] in (b"P2", b"P5"):
        return _read_pgm(data)
    if data[:8] == b"\x89PNG\r\n\x1a\n":
        try:
            from PIL import Image
        except ImportError as exc:  # pragma: no cover - depends on the environment
            raise MapError("PNG maps need Pillow installed", "image") from exc
        import io

        with Image.open(io.BytesIO(data)) as img:
            return np.asarray(img.convert("L"), dtype=np.uint8)
    raise MapError("map image must be PGM (P2/P5) or PNG", "image")


def _read_pgm(data: bytes) -> NDArray[np.uint8]:
    tokens: list[bytes] = []
    position = 2
    pattern = re.compile(rb"\s*(#[^\n]*\n\s*)*(\S+)")
    while len(tokens) < 3:
        match = pattern.match(data, position)
        if match is None:
            raise MapError("truncated PGM header", "image")
        tokens.append(match.group(2))
        position = match.end()
    width, height, maxval = (int(tok) for tok in tokens)
    if maxval <= 0 or maxval > 255:
        raise MapError(f"only 8-bit PGM images are supported (maxval {maxval})", "image")
    body: NDArray[Any]
    if data[:2] == b"P5":
        body = np.frombuffer(data, dtype=np.uint8, count=width * height, offset=position + 1)
    else:
        body = np.array(data[position:].split(), dtype=np.int64)[: width * height]
    if body.size != width * height:
        raise MapError("PGM image has fewer pixels than its header says", "image")
    scaled = body.astype(np.float64) * (255.0 / maxval)
    return np.round(scaled).astype(np.uint8).reshape(height, width)


@dataclass(frozen=True)
class BuiltinMap:
    """A named map with its reference start/goal cases."""

    name: str
    description: str
    grid: GridMap
    cases: dict[str, tuple[tuple[float, float], tuple[float, float]]]


_PAPER_FIG3_BLOCKED = (
    [7, 8, 23, 24, 36, 37, 38, 39, 40, 55, 56, 71, 72, 76, 77, 78, 79, 87, 88, 92, 93, 94, 95]
    + [98, 99, 114, 115, 124, 130, 131, 140, *range(144, 152), 156, *range(160, 168), 172]
    + [188, 196, 197, *range(202, 208), 212, 213, 228, 229, 244, 245]
)

BUILTIN_MAPS: dict[str, BuiltinMap] = {
    "paper_fig3": BuiltinMap(
        name="paper_fig3",
        description="The paper's Fig. 3 workspace: 16 x 16 cells of 10 x 10 units, 64 blocked.",
        grid=GridMap.from_blocked_cells(16, 16, 10.0, _PAPER_FIG3_BLOCKED, name="paper_fig3"),
        cases={"I": ((5.0, 5.0), (155.0, 155.0)), "II": ((155.0, 5.0), (5.0, 155.0))},
    )
}
