"""Robot poses in ROS's terms: yaw and quaternions, and a path resampled by arc length.

ROS gives orientations as unit quaternions ``(x, y, z, w)``; a planar robot's yaw ``h``
(radians, counter-clockwise from +x, as every heading here) is the rotation about +z, the
quaternion ``(0, 0, sin(h / 2), cos(h / 2))``. :func:`quaternion_yaw` reads any quaternion as
tf2's ``getYaw`` does. :func:`along_arc_length` gives the poses a ``nav_msgs/Path`` holds:
points of the curve every ``spacing`` of arc length (Nav2's planners: one per map cell) with
the curve's heading there, found exactly on the curve's Bezier pieces (in monomial form,
evaluated by Horner's rule), not interpolated between samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner_core.geometry.bezier import bernstein

__all__ = ["Pose", "along_arc_length", "quaternion_yaw", "yaw_quaternion"]

FloatArray = NDArray[np.float64]

_NODES, _WEIGHTS = np.polynomial.legendre.leggauss(8)
_INTERVALS = 64
_NEWTON_STEPS = 2


@dataclass(frozen=True)
class Pose:
    """Where a robot is: position (map units), heading (radians, ROS yaw) and the signed
    curvature of its present motion (1 / map unit, e.g. angular over linear velocity)."""

    x: float
    y: float
    heading: float | None = None
    curvature: float | None = None

    @property
    def xy(self) -> tuple[float, float]:
        return (self.x, self.y)


def yaw_quaternion(yaw: ArrayLike) -> FloatArray:
    """``(..., 4)`` unit quaternions ``(x, y, z, w)`` of rotations by ``yaw`` about +z."""
    half = 0.5 * np.asarray(yaw, dtype=np.float64)
    zeros = np.zeros_like(half)
    return np.stack([zeros, zeros, np.sin(half), np.cos(half)], axis=-1)


def quaternion_yaw(x: float, y: float, z: float, w: float) -> float:
    """The yaw of a quaternion (tf2's ``getYaw``: ``atan2(2 (w z + x y), 1 - 2 (y^2 + z^2))``).

    Raises:
        ValueError: the quaternion is not of unit length (within 1 %), e.g. all zeros.
    """
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if not math.isfinite(norm) or abs(norm - 1.0) > 0.01:
        raise ValueError(f"orientation must be a unit quaternion, its norm is {norm:g}")
    x, y, z, w = x / norm, y / norm, z / norm, w / norm
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def _power_coefficients(points: FloatArray) -> FloatArray:
    """``(P, n + 1, 2)`` monomial coefficients ``a_k`` (``P(u) = sum a_k u^k``) of Bezier
    pieces ``(P, n + 1, 2)``: ``a_k = C(n, k) sum_i (-1)^(k - i) C(k, i) p_i``."""
    degree = points.shape[1] - 1
    change = np.array(
        [
            [math.comb(degree, k) * math.comb(k, i) * (-1) ** (k - i) for i in range(degree + 1)]
            for k in range(degree + 1)
        ],
        dtype=np.float64,
    )
    return np.asarray(change @ points)


def _point(coefficients: FloatArray, piece: NDArray[np.int64], u: FloatArray) -> FloatArray:
    """Piece ``piece[m]`` of monomial ``coefficients`` ``(P, n + 1, 2)`` at ``u[m]`` (Horner)."""
    own = coefficients[piece]
    value = own[:, -1]
    for k in range(coefficients.shape[1] - 2, -1, -1):
        value = value * u[:, None] + own[:, k]
    return np.asarray(value)


def along_arc_length(pieces: ArrayLike, spacing: float) -> FloatArray:
    """``(M, 3)`` poses ``(x, y, yaw)`` every ``spacing`` of arc length along Bezier pieces.

    ``pieces`` ``(P, n + 1, 2)`` follow each other (the end of one is the start of the next).
    The poses are at arc lengths ``0, spacing, 2 spacing, ...`` and at the end. Each piece's
    arc length is integrated by 8-point Gauss-Legendre on ``_INTERVALS`` sub-intervals; each
    station's parameter is interpolated there, then refined by Newton's method on
    ``s(u) - s*`` (``ds/du = |P'(u)|``), so the points lie on the curve and their arc lengths
    are exact to rounding.
    """
    chain = np.asarray(pieces, dtype=np.float64)
    count, order = chain.shape[0], chain.shape[1] - 1
    hodograph = order * np.diff(chain, axis=1)
    edges = np.linspace(0.0, 1.0, _INTERVALS + 1)
    half = 0.5 * (edges[1] - edges[0])
    nodes = (0.5 * (edges[:-1] + edges[1:]))[:, None] + half * _NODES[None, :]
    velocity = bernstein(order - 1, nodes.reshape(-1)) @ hodograph
    speeds = np.hypot(velocity[..., 0], velocity[..., 1]).reshape(count, _INTERVALS, -1)
    lengths = ((speeds * _WEIGHTS).sum(axis=-1) * half).reshape(-1)
    cumulative = np.concatenate([[0.0], np.cumsum(lengths)])
    total = float(cumulative[-1])
    stations = np.arange(0.0, total, spacing)
    stations = np.append(stations[stations < total - 1e-9 * max(spacing, total)], total)
    cell = np.clip(np.searchsorted(cumulative, stations, side="right") - 1, 0, lengths.size - 1)
    piece, low = cell // _INTERVALS, edges[cell % _INTERVALS]
    fraction = (stations - cumulative[cell]) / np.maximum(lengths[cell], 1e-300)
    u = low + 2.0 * half * np.clip(fraction, 0.0, 1.0)
    owners = np.repeat(piece, _NODES.size)
    position, tangent = _power_coefficients(chain), _power_coefficients(hodograph)
    for _ in range(_NEWTON_STEPS):
        middle, width = 0.5 * (low + u), 0.5 * (u - low)
        inside = (middle[:, None] + width[:, None] * _NODES[None, :]).reshape(-1)
        along = _point(tangent, owners, inside).reshape(-1, _NODES.size, 2)
        covered = (np.hypot(along[..., 0], along[..., 1]) * _WEIGHTS).sum(axis=1) * width
        rate = np.hypot(*_point(tangent, piece, u).T)
        u = np.clip(u - (cumulative[cell] + covered - stations) / np.maximum(rate, 1e-300), 0, 1)
    points = _point(position, piece, u)
    heading = _point(tangent, piece, u)
    points[0], points[-1] = chain[0, 0], chain[-1, -1]
    return np.column_stack([points, np.arctan2(heading[:, 1], heading[:, 0])])
