"""A smooth clearance estimate for gradient methods: distance to the nearest blocked square.

:class:`DistanceField` holds, at every cell centre, the distance from the centre to the nearest
blocked square (negative inside a blocked cell: minus the distance to the nearest free square),
capped at ``reach`` cells, with the outside of the map counted as blocked. The field at a point
is the uniform cubic B-spline with those values as coefficients: twice continuously
differentiable, so a barrier built on it has a continuous gradient for a quasi-Newton method
(a bilinear interpolation's gradient jumps at every cell edge). The spline smooths the
distance by a small fraction of a cell where it bends (near corners and between obstacles);
it is an estimate for a barrier, and the exact verdict stays
:func:`~planner_core.maps.collision.check_pieces`.

The values are built lazily in tiles of ``TILE`` x ``TILE`` cells (scipy's Euclidean feature
transform on the tile grown by the reach, so the capped values are exact at the centres): a
path touches only the tiles along it, so a 2000 x 2000 map costs milliseconds instead of the
whole map's 0.4 s. Kept per map object (:func:`distance_field`, on
:meth:`~planner_core.maps.grid.GridMap.derived`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage

from planner_core.maps.grid import GridMap

__all__ = ["REACH_CELLS", "DistanceField", "distance_field"]

FloatArray = NDArray[np.float64]

TILE = 32
REACH_CELLS = 4
_OFFSETS = np.arange(-1, 3)


def distance_field(grid: GridMap, reach: int = REACH_CELLS) -> DistanceField:
    """The :class:`DistanceField` of a map capped at ``reach`` cells, built once per map
    object and reach."""
    return grid.derived(("distance_field", reach), lambda: DistanceField(grid, reach))


def _square_distance(free: NDArray[np.bool_]) -> FloatArray:
    """For every True cell, the distance (cells) from its centre to the nearest False square:
    the nearest False centre by the feature transform, measured to its square."""
    nearest = ndimage.distance_transform_edt(free, return_distances=False, return_indices=True)
    rows, cols = np.indices(free.shape)
    gap_y = np.maximum(np.abs(rows - nearest[0]) - 0.5, 0.0)
    gap_x = np.maximum(np.abs(cols - nearest[1]) - 0.5, 0.0)
    return np.asarray(np.hypot(gap_x, gap_y))


def _cubic_weights(fraction: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Uniform cubic B-spline weights of the four coefficients around ``fraction`` in [0, 1)
    and their derivatives, ``(M, 4)`` each."""
    f = fraction[:, None]
    g = 1.0 - f
    weights = np.hstack([g**3, 3 * f**3 - 6 * f**2 + 4, -3 * f**3 + 3 * f**2 + 3 * f + 1, f**3])
    slopes = np.hstack([-3 * g**2, 9 * f**2 - 12 * f, -9 * f**2 + 6 * f + 3, 3 * f**2])
    return weights / 6.0, slopes / 6.0


class DistanceField:
    """Signed clearance to the blocked squares, capped at ``reach`` cells (module docstring)."""

    def __init__(self, grid: GridMap, reach: int = REACH_CELLS) -> None:
        self.grid = grid
        self.reach = int(reach)
        self.pad = self.reach + 3
        self._blocked = np.pad(grid.blocked, self.pad, constant_values=True)
        height, width = self._blocked.shape
        self._values = np.zeros((height, width))
        self._tiles = (-(-height // TILE), -(-width // TILE))
        self._built = np.zeros(self._tiles, dtype=bool)

    def clearance(self, points: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """The field at points ``(M, 2)`` (map units) and its gradient ``(M, 2)``."""
        xy = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        size = self.grid.cell_size
        height, width = self._blocked.shape
        u = (xy[:, 0] - self.grid.origin[0]) / size - 0.5 + self.pad
        v = (xy[:, 1] - self.grid.origin[1]) / size - 0.5 + self.pad
        u = np.clip(u, 1.0, width - 2.000001)
        v = np.clip(v, 1.0, height - 2.000001)
        col, row = np.floor(u).astype(np.intp), np.floor(v).astype(np.intp)
        self._ensure(row, col)
        weight_u, slope_u = _cubic_weights(u - col)
        weight_v, slope_v = _cubic_weights(v - row)
        rows = (row[:, None] + _OFFSETS)[:, :, None]
        cols = (col[:, None] + _OFFSETS)[:, None, :]
        patch = self._values[rows, cols]
        across = np.einsum("mij,mj->mi", patch, weight_u)
        field = np.einsum("mi,mi->m", weight_v, across) * size
        gradient_x = np.einsum("mi,mij,mj->m", weight_v, patch, slope_u)
        gradient_y = np.einsum("mi,mi->m", slope_v, across)
        return field, np.stack([gradient_x, gradient_y], axis=-1)

    def _ensure(self, row: NDArray[np.intp], col: NDArray[np.intp]) -> None:
        """Build the tiles that hold the 4 x 4 coefficients around every point."""
        for dr, dc in ((-1, -1), (2, 2), (-1, 2), (2, -1)):
            tile_row, tile_col = (row + dr) // TILE, (col + dc) // TILE
            missing = ~self._built[tile_row, tile_col]
            if missing.any():
                numbers = np.unique(tile_row[missing] * self._tiles[1] + tile_col[missing])
                for number in numbers:
                    self._build(*divmod(int(number), self._tiles[1]))

    def _build(self, tile_row: int, tile_col: int) -> None:
        """Fill one tile's centres from the distance transform of the tile grown by the reach."""
        height, width = self._blocked.shape
        grow = self.reach + 1
        r0, c0 = tile_row * TILE, tile_col * TILE
        r1, c1 = min(r0 + TILE, height), min(c0 + TILE, width)
        w0, v0 = max(r0 - grow, 0), max(c0 - grow, 0)
        window = self._blocked[w0 : min(r1 + grow, height), v0 : min(c1 + grow, width)]
        if not window.any():
            values = np.full(window.shape, float(self.reach))
        elif window.all():
            values = np.full(window.shape, -float(self.reach))
        else:
            values = np.where(window, -_square_distance(window), _square_distance(~window))
        inside = values[r0 - w0 : r1 - w0, c0 - v0 : c1 - v0]
        self._values[r0:r1, c0:c1] = np.clip(inside, -self.reach, self.reach)
        self._built[tile_row, tile_col] = True
