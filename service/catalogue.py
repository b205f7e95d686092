"""Grids kept alive by map id: the cache the API process and the workers share, and the API
process's catalogue of stored maps above the store.

:class:`GridCache` keeps :class:`~planner_core.maps.GridMap` objects alive by id, because
planner_core caches a map's derived fields (inflation, distance and obstacle fields) on the
GridMap instance: a worker that keeps the object plans repeatedly on a map without recomputing
them.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from typing import Any

import numpy as np

from planner_core.maps import GridMap
from service.metrics import ServiceMetrics
from service.stores.base import JobStore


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
