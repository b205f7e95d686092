"""Polylines: the arc length along their vertices, and points spaced along them."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["arc_lengths", "length", "points_along", "turn_cosines"]

FloatArray = NDArray[np.float64]


def arc_lengths(points: ArrayLike) -> FloatArray:
    """``(N,)``: the arc length along the polyline at each of its ``N`` vertices (0 first)."""
    vertices = np.asarray(points, dtype=np.float64)
    legs = np.linalg.norm(np.diff(vertices, axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(legs)])


def length(points: ArrayLike) -> float:
    """The polyline's length."""
    vertices = np.asarray(points, dtype=np.float64)
    return float(np.linalg.norm(np.diff(vertices, axis=0), axis=1).sum())


def points_along(points: ArrayLike, s: ArrayLike) -> FloatArray:
    """``(len(s), 2)``: the polyline's points at arc lengths ``s`` (clamped to its ends)."""
    vertices = np.asarray(points, dtype=np.float64)
    along = arc_lengths(vertices)
    where = np.asarray(s, dtype=np.float64)
    return np.stack(
        [np.interp(where, along, vertices[:, 0]), np.interp(where, along, vertices[:, 1])], axis=-1
    )


def turn_cosines(points: ArrayLike) -> FloatArray:
    """``(N - 2,)``: the cosine of the turn at each inner vertex (1 straight on, -1 back)."""
    legs = np.diff(np.asarray(points, dtype=np.float64), axis=0)
    directions = legs / np.maximum(np.linalg.norm(legs, axis=1), 1e-300)[:, None]
    return np.clip((directions[:-1] * directions[1:]).sum(axis=1), -1.0, 1.0)
