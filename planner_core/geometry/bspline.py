"""Clamped B-splines: knots, basis matrices and their Bezier pieces (the composite curve).

A clamped B-spline of degree ``p`` with control points ``Q_0 .. Q_{N-1}`` and knots
``0 = u_0 = ... = u_p < u_{p+1} <= ... < u_N = ... = u_{N+p} = 1`` starts at ``Q_0``, ends at
``Q_{N-1}`` and is ``C^{p-1}`` at every simple interior knot. With ``p = 5`` it is ``C^4``:
position, tangent, curvature and ``d kappa / ds`` are continuous by construction (the speed
never vanishes on a regular curve). Between two knots it is one polynomial of degree ``p``,
i.e. one Bezier piece, so the curve is a chain of ``N - p`` Bezier pieces joined with ``C^4``
continuity.

Everything here is linear in the control points: a basis matrix maps ``Q`` to positions (or
derivatives) at given parameters, and another maps ``Q`` to the Bezier control points of every
piece. scipy's ``BSpline`` evaluates the basis (de Boor's algorithm, compiled).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import BSpline

from planner_core.geometry.bezier import bernstein
from planner_core.geometry.polyline import arc_lengths

__all__ = ["basis_matrix", "bezier_piece_matrix", "clamped_knots", "control_parameters"]

FloatArray = NDArray[np.float64]


def control_parameters(control_points: ArrayLike) -> FloatArray:
    """Parameters in [0, 1] of the control points by the chord length of their polygon."""
    cumulative = arc_lengths(control_points)
    return cumulative / max(float(cumulative[-1]), 1e-300)


def clamped_knots(parameters: ArrayLike, degree: int) -> FloatArray:
    """Clamped knot vector by de Boor's averaging of ``degree`` consecutive control parameters.

    With ``N`` control parameters the vector has ``N + degree + 1`` knots; the interior ones
    are ``mean(params[j+1 .. j+degree])``, so every knot span follows the control polygon's
    arc length and the curve's parameter is close to its normalised arc length.
    """
    params = np.asarray(parameters, dtype=np.float64)
    count = params.size
    if count < degree + 1:
        raise ValueError(f"a degree-{degree} B-spline needs at least {degree + 1} control points")
    interior = np.empty(0)
    if count > degree + 1:
        interior = np.lib.stride_tricks.sliding_window_view(params[1:-1], degree).mean(axis=1)
    return np.concatenate([np.zeros(degree + 1), interior, np.ones(degree + 1)])


def basis_matrix(knots: ArrayLike, degree: int, t: ArrayLike, order: int = 0) -> FloatArray:
    """``(len(t), N)`` matrix ``B`` with ``B @ Q`` the ``order``-th derivative at ``t``.

    At any ``t`` only the ``degree + 1`` basis functions of its knot span are non-zero, and
    they have different indices modulo ``degree + 1``; so a spline whose coefficient ``i`` is
    the unit vector ``i mod (degree + 1)`` yields each of them in a column of its own, at a
    ``(degree + 1) / N`` share of the cost of evaluating the identity's ``N`` columns (and the
    same values: each is one basis function times 1).
    """
    knot_vector = np.asarray(knots, dtype=np.float64)
    count = knot_vector.size - degree - 1
    width = degree + 1
    residue = np.eye(width)[np.arange(count) % width]
    spline = BSpline(knot_vector, residue, degree, extrapolate=False)
    x = np.clip(np.asarray(t, dtype=np.float64).reshape(-1), 0.0, 1.0)
    values = np.nan_to_num(np.asarray(spline(x, nu=order), dtype=np.float64))
    span = np.searchsorted(knot_vector, x, side="right") - 1
    span = np.clip(span, degree, count - 1)
    columns = span[:, None] - degree + np.arange(width)
    matrix = np.zeros((x.size, count))
    flat = (np.arange(x.size)[:, None] * count + columns).reshape(-1)
    matrix.reshape(-1)[flat] = np.take_along_axis(values, columns % width, axis=1).reshape(-1)
    return matrix


def bezier_piece_matrix(knots: ArrayLike, degree: int) -> FloatArray:
    """``(P, degree + 1, N)`` matrices: piece ``j``'s Bezier control points are ``M[j] @ Q``.

    Piece ``j`` is the spline on its ``j``-th knot span, reparameterised to [0, 1]. It is one
    polynomial of degree ``degree``, so interpolating it at ``degree + 1`` Chebyshev nodes inside
    the span with the Bernstein basis recovers its Bezier control points exactly (up to
    rounding); inside the span, the basis evaluation cannot pick a neighbouring span's piece.
    """
    knot_vector = np.asarray(knots, dtype=np.float64)
    breaks = np.unique(knot_vector[degree:-degree])
    k = np.arange(degree + 1)
    u = 0.5 - 0.5 * np.cos(np.pi * (2 * k + 1) / (2 * degree + 2))
    inverse = np.linalg.inv(bernstein(degree, u))
    left, right = breaks[:-1], breaks[1:]
    nodes = left[:, None] + (right - left)[:, None] * u[None, :]
    values = basis_matrix(knot_vector, degree, nodes.reshape(-1))
    values = values.reshape(left.size, degree + 1, -1)
    return np.asarray(inverse @ values, dtype=np.float64)
