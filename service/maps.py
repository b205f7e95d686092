"""Maps as the service keeps them: a storable grid with a content id, and grids cached by id.

A map is stored as its normalised grid (shape, cell size, origin, blocked cells as packed
bits), whatever form it came in; its id is a hash of exactly that, so the same map sent twice,
in any form, is one map. :class:`GridCache` keeps :class:`~planner_core.maps.grid.GridMap`
objects alive by id, because planner_core caches a map's derived fields (inflation, distance
and obstacle fields) on the GridMap instance: a worker that keeps the object plans repeatedly on
a map without recomputing them.
"""

from __future__ import annotations

import functools
import hashlib
import io
import threading
from collections import OrderedDict
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from planner_core.maps.grid import GridMap

if TYPE_CHECKING:
    from service.metrics import ServiceMetrics
    from service.store import JobStore


@dataclass(frozen=True)
class EncodedGrid:
    """A grid's storable form; ``bits`` are the blocked flags, row-major from the bottom row."""

    width: int
    height: int
    cell_size: float
    origin: tuple[float, float]
    bits: bytes

    @classmethod
    def of(cls, grid: GridMap) -> EncodedGrid:
        bits = np.packbits(grid.blocked.reshape(-1)).tobytes()
        return cls(grid.width, grid.height, grid.cell_size, grid.origin, bits)

    @functools.cached_property
    def id(self) -> str:
        """The content hash: the same grid, cell size and origin give the same id."""
        header = f"{self.width}x{self.height};{self.cell_size!r};{self.origin[0]!r},"
        header += f"{self.origin[1]!r};"
        return hashlib.sha256(header.encode() + self.bits).hexdigest()[:32]

    @functools.cached_property
    def blocked(self) -> np.ndarray:
        cells = self.width * self.height
        flat = np.unpackbits(np.frombuffer(self.bits, dtype=np.uint8), count=cells)
        return flat.astype(bool).reshape(self.height, self.width)

    @property
    def blocked_cells(self) -> int:
        return int(np.count_nonzero(self.blocked))

    def grid(self) -> GridMap:
        return GridMap(self.blocked, self.cell_size, origin=self.origin)


def preview_png(grid: EncodedGrid) -> bytes:
    """A 1-bit PNG of the map, one pixel per cell: blocked black, free white, north up."""
    from PIL import Image

    image = Image.fromarray(np.ascontiguousarray(~grid.blocked[::-1]))
    buffer = io.BytesIO()
    image.save(buffer, format="PNG", optimize=True)
    return buffer.getvalue()


def png_size(data: bytes) -> tuple[int, int] | None:
    """Width and height from a PNG header (before decoding it), None if not a PNG."""
    if data[:8] != b"\x89PNG\r\n\x1a\n" or data[12:16] != b"IHDR" or len(data) < 24:
        return None
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


def footprint(value: Any, depth: int = 3, seen: set[int] | None = None) -> int:
    """Bytes held by the arrays reachable from ``value`` (its attributes, dicts, sequences)."""
    seen = set() if seen is None else seen
    if isinstance(value, np.ndarray):
        owner = value if value.base is None else value.base  # a view shares its base's bytes
        if id(owner) in seen:
            return 0
        seen.add(id(owner))
        return int(value.nbytes)
    if id(value) in seen or depth < 0:
        return 0
    seen.add(id(value))
    if isinstance(value, dict):
        items: Any = value.values()
    elif isinstance(value, list | tuple):
        items = value
    elif hasattr(value, "__dict__"):
        items = vars(value).values()
    else:
        return 0
    return sum(footprint(item, depth - 1, seen) for item in items)


class GridCache:
    """GridMaps by map id, least recently used out first, bounded by their footprint in bytes.

    The footprint counts the fields planner_core has cached on each GridMap so far; call
    :meth:`measure` after using a grid so that its grown fields count. The most recently used
    grid stays even when it alone is over the bound.
    """

    def __init__(self, max_bytes: int) -> None:
        self.max_bytes = max_bytes
        self._grids: OrderedDict[str, tuple[GridMap, int]] = OrderedDict()

    def get(self, map_id: str) -> GridMap | None:
        entry = self._grids.get(map_id)
        if entry is None:
            return None
        self._grids.move_to_end(map_id)
        return entry[0]

    def put(self, map_id: str, grid: GridMap) -> None:
        self._grids[map_id] = (grid, footprint(grid))
        self._grids.move_to_end(map_id)
        self._evict()

    def measure(self, map_id: str) -> None:
        """Re-measure a grid (its derived fields may have grown) and evict if over the bound."""
        entry = self._grids.get(map_id)
        if entry is not None:
            self._grids[map_id] = (entry[0], footprint(entry[0]))
            self._evict()

    def discard(self, map_id: str) -> None:
        self._grids.pop(map_id, None)

    @property
    def bytes(self) -> int:
        return sum(size for _, size in self._grids.values())

    def _evict(self) -> None:
        while len(self._grids) > 1 and self.bytes > self.max_bytes:
            self._grids.popitem(last=False)


class MapCatalogue:
    """The API process's stored maps as GridMaps (the MapResolver of plan requests).

    Only listed maps resolve; grids are cached by id (validating a plan on a large stored map
    does not decode it again). Safe to use from the request threads.
    """

    def __init__(self, store: JobStore, cache_bytes: int, metrics: ServiceMetrics) -> None:
        self.store = store
        self.metrics = metrics
        self._cache = GridCache(cache_bytes)
        self._lock = threading.Lock()

    def grid(self, map_id: str) -> GridMap | None:
        if not self.store.is_listed(map_id):
            return None
        with self._lock:
            grid = self._cache.get(map_id)
        self.metrics.map_cache.labels("api", "miss" if grid is None else "hit").inc()
        if grid is not None:
            return grid
        encoded = self.store.grid(map_id)
        if encoded is None:
            return None
        grid = encoded.grid()
        with self._lock:
            self._cache.put(map_id, grid)
        return grid

    def measure(self, map_id: str) -> None:
        """Count the fields a validation derived on a cached grid (see GridCache.measure)."""
        with self._lock:
            self._cache.measure(map_id)

    def forget(self, map_id: str) -> None:
        with self._lock:
            self._cache.discard(map_id)
