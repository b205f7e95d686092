"""The grid codec: a map as the service stores and sends it, with its content id.

A map is stored as its normalised grid (shape, cell size, origin, blocked cells as packed
bits), whatever form it came in; its id is a hash of exactly that, so the same map sent twice,
in any form, is one map. The store, the workers and the routes all read this form; it imports
nothing of the service.
"""

from __future__ import annotations

import functools
import hashlib
import io
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from planner_core.maps import GridMap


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


# Where a worker loads a stored map's grid by id on a cache miss (None: no longer stored).
GridSource = Callable[[str], EncodedGrid | None]
