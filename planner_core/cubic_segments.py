"""The paper's comparison method (its reference [26]): cubic Bezier segments through way points.

Reconstruction of ``shared/spec/pso-variants.md`` section 5: a particle holds m way points
``W_1..W_m``; with ``Q_0 = start``, ``Q_{m+1} = goal`` and ``M_j`` the midpoint of leg
``Q_j Q_{j+1}``, every interior vertex ``Q_j`` gets the cubic from ``M_{j-1}`` to ``M_j`` with
inner control points ``M_{j-1} + 2/3 (Q_j - M_{j-1})`` and ``M_j + 2/3 (Q_j - M_j)`` (a degree-
elevated quadratic corner), and the two end legs are straight. The joints are G1 (tangent
continuous) but the curvature jumps there, as in the paper's Figs. 13-16.

Straight legs are written as degree-elevated cubics too, so every piece is a cubic and one
batched :class:`PathCost` call scores all pieces of all particles. The global parameter gives
each of the ``P = m + 2`` pieces an equal share of [0, 1], so ``d(kappa)/dt = P * d(kappa)/du``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner_core.bezier import curvature, derivative
from planner_core.cost import CostBreakdown, PathCost

__all__ = ["joint_curvature_jumps", "segment_control_points", "segment_cost"]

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


def segment_cost(cost: PathCost, pieces: FloatArray) -> CostBreakdown:
    """J of Eq. 10 for segment paths: pieces ``(..., P, 4, 2)`` scored with a degree-3 cost."""
    per_piece = cost.breakdown(pieces)
    count = pieces.shape[-3]
    scale = float(count) if cost.curvature_derivative == "dt" else 1.0
    w = cost.weights
    length = per_piece.length.sum(axis=-1)
    max_kappa = per_piece.max_curvature.max(axis=-1)
    max_dkappa = scale * per_piece.max_curvature_derivative.max(axis=-1)
    bad_length = per_piece.infeasible_length.sum(axis=-1)
    penalty = (w.penalty_ratio - 1.0) * w.length * bad_length
    total = (
        w.length * length + w.curvature * max_kappa + w.curvature_derivative * max_dkappa + penalty
    )
    return CostBreakdown(
        total=np.where(np.isnan(total), np.inf, total),
        length=length,
        max_curvature=max_kappa,
        max_curvature_derivative=max_dkappa,
        weighted_length=w.length * length,
        weighted_curvature=w.curvature * max_kappa,
        weighted_curvature_derivative=w.curvature_derivative * max_dkappa,
        penalty=penalty,
        infeasible_samples=per_piece.infeasible_samples.sum(axis=-1),
        infeasible_length=bad_length,
    )


def joint_curvature_jumps(pieces: ArrayLike) -> FloatArray:
    """``|kappa_j(1) - kappa_{j+1}(0)|`` at each of the ``P - 1`` joints of one segment path."""
    points = np.asarray(pieces, dtype=np.float64)
    ends = np.array([0.0, 1.0])
    kappa = curvature(derivative(points, ends, 1), derivative(points, ends, 2))
    return np.abs(kappa[:-1, 1] - kappa[1:, 0])
