"""The paper's comparison method (its reference [26]): cubic Bezier segments through way points.

Reconstruction (``docs/design.md``, "Curve methods"): a particle holds m way points
``W_1..W_m``; with ``Q_0 = start``, ``Q_{m+1} = goal`` and ``M_j`` the midpoint of leg
``Q_j Q_{j+1}``, every interior vertex ``Q_j`` gets the cubic from ``M_{j-1}`` to ``M_j`` with
inner control points ``M_{j-1} + 2/3 (Q_j - M_{j-1})`` and ``M_j + 2/3 (Q_j - M_j)`` (a degree-
elevated quadratic corner), and the two end legs are straight. The joints are G1 (tangent
continuous) but the curvature jumps there, as in the paper's Figs. 13-16.

Straight legs are written as degree-elevated cubics too, so every piece is a cubic; the
construction is linear in the vertices, which is how
:class:`planner_core.geometry.curves.CubicSegments` scores all pieces of all particles in one
batched cost call.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["segment_control_points"]

FloatArray = NDArray[np.float64]


def segment_control_points(start: ArrayLike, goal: ArrayLike, waypoints: ArrayLike) -> FloatArray:
    """Cubic control points of all pieces: ``(..., m, 2)`` way points to ``(..., m + 2, 4, 2)``."""
    way = np.asarray(waypoints, dtype=np.float64)
    batch = way.shape[:-2]
    first = np.broadcast_to(np.asarray(start, dtype=np.float64), (*batch, 1, 2))
    last = np.broadcast_to(np.asarray(goal, dtype=np.float64), (*batch, 1, 2))
    vertices = np.concatenate([first, way, last], axis=-2)
    mids = 0.5 * (vertices[..., :-1, :] + vertices[..., 1:, :])
    corner = vertices[..., 1:-1, :]
    before, after = mids[..., :-1, :], mids[..., 1:, :]
    corners = np.stack(
        [before, before + 2 / 3 * (corner - before), after + 2 / 3 * (corner - after), after],
        axis=-2,
    )

    def line(a: FloatArray, b: FloatArray) -> FloatArray:
        return np.stack([a, a + (b - a) / 3, a + 2 * (b - a) / 3, b], axis=-2)[..., None, :, :]

    head = line(vertices[..., 0, :], mids[..., 0, :])
    tail = line(mids[..., -1, :], vertices[..., -1, :])
    return np.concatenate([head, corners, tail], axis=-3)
