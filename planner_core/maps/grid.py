"""Grid maps of square cells (paper section III.A, Eq. 9).

Conventions, stated once for the whole library: world coordinates are in map units, x points
right and y points up. The map's lower-left corner is at ``origin`` (``(0, 0)`` unless a ROS map
says otherwise). Cell ``(row, col)`` covers ``[col*size, (col+1)*size) x [row*size, (row+1)*size)``
relative to the origin, row 0 is the bottom row, and its number is ``row * width + col``, so that
a point's cell is ``floor(y / size) * width + floor(x / size)`` (Eq. 9). ``blocked[row, col]`` is
True for an obstacle cell.

The readers of map files and ROS messages are in :mod:`planner_core.maps.formats`, the built-in
maps in :mod:`planner_core.maps.builtin`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Hashable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["DEFAULT_MAX_CELLS", "GridMap", "MapError", "check_dimensions", "check_positive"]

DEFAULT_MAX_CELLS = 4_000_000
MAX_DERIVED = 16

T = TypeVar("T")


class MapError(ValueError):
    """A map that cannot be built, with the field at fault in ``field``."""

    def __init__(self, message: str, field: str = "map") -> None:
        super().__init__(message)
        self.field = field


def check_positive(value: float, name: str) -> float:
    """``value`` as a float; MapError naming ``name`` unless it is positive and finite."""
    number = float(value)
    if not math.isfinite(number) or number <= 0.0:
        raise MapError(f"{name} must be a positive finite number, got {value!r}", name)
    return number


def check_dimensions(width: int, height: int, max_cells: int) -> None:
    """MapError unless width and height are positive integers within ``max_cells`` cells."""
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
        object.__setattr__(self, "cell_size", check_positive(self.cell_size, "cell_size"))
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
        check_dimensions(width, height, max_cells)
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
        check_dimensions(array.shape[1], array.shape[0], max_cells)
        if not np.all(np.isfinite(array)):
            raise MapError("occupancy contains NaN or infinite values", "occupancy")
        if not np.all((array == 0) | (array == 1)):
            raise MapError("occupancy values must be 0 (free) or 1 (blocked)", "occupancy")
        return cls(array == 1, cell_size, origin=origin, name=name)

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
        return self._inflation("inflate", radius, 1.0)

    def inflate_centres(self, radius: float) -> GridMap:
        """A copy in which every cell whose centre is within ``radius`` units of a blocked
        cell is blocked: a robot of that radius fits at each free cell's centre, not
        anywhere in it as with :meth:`inflate`, so a passage up to a cell wider than the robot
        that :meth:`inflate` closes stays open (the route through it is then only nearly
        right: the exact verdict decides)."""
        return self._inflation("inflate_centres", radius, 0.5)

    def _inflation(self, kind: str, radius: float, slack: float) -> GridMap:
        """The map inflated by ``radius`` with ``slack`` (:meth:`_inflated`), built once."""
        radius = float(radius)
        if not math.isfinite(radius) or radius < 0:
            raise MapError(f"inflation radius must be >= 0, got {radius}", "inflation_radius")
        if radius == 0:
            return self
        return self.derived((kind, radius), lambda: self._inflated(radius, slack))

    def _inflated(self, radius: float, slack: float) -> GridMap:
        """Blocked where a blocked square lies within ``radius`` of the cell's square
        (``slack`` 1) or of its centre (``slack`` 0.5)."""
        reach = math.ceil(radius / self.cell_size)
        grown = self.blocked.copy()
        height, width = self.blocked.shape
        for dy in range(-reach, reach + 1):
            for dx in range(-reach, reach + 1):
                gap_x = max(abs(dx) - slack, 0) * self.cell_size
                gap_y = max(abs(dy) - slack, 0) * self.cell_size
                if (dx == 0 and dy == 0) or math.hypot(gap_x, gap_y) >= radius:
                    continue
                src = self.blocked[
                    max(0, -dy) : height - max(0, dy), max(0, -dx) : width - max(0, dx)
                ]
                grown[max(0, dy) : height - max(0, -dy), max(0, dx) : width - max(0, -dx)] |= src
        return GridMap(
            grown, self.cell_size, origin=self.origin, name=self.name, source=self, radius=radius
        )
