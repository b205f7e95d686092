"""The refinement's Gauss-Newton matrix, assembled per piece of the curve.

A residual at a node of the curve depends on the curve's position and derivatives there,
which are linear in the few control points of the node's Bezier piece (Eqs. 3-4):
:class:`CurveNodes` holds that local basis and adds each node's small ``J^T J`` block into
the normal matrix; :class:`PositionLayout` carries it from the control points to the
particle's positions (the free inner points one to one, the end conditions' scalars by
their exact Jacobian). :func:`gauss_nodes` and :func:`even_nodes` place the nodes.
"""

from __future__ import annotations

import functools

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import csr_array

from planner_core.geometry.curves import Encoding, bezier_basis

__all__ = ["CurveNodes", "PositionLayout", "even_nodes", "gauss_nodes"]

FloatArray = NDArray[np.float64]


class CurveNodes:
    """Parameters ``t`` of a curve with quadrature ``weights`` and the local basis there:
    node ``j`` sees the control points ``columns[j]`` (consecutive), ``basis[j, k]`` is the
    ``k``-th derivative's row over them. Nodes come in runs of ``group`` that see the same
    control points (a piece's nodes): :meth:`add` sums a run's blocks before it adds them."""

    def __init__(
        self, encoding: Encoding, t: FloatArray, weights: FloatArray, orders: int, group: int = 1
    ):
        self.t, self.weights, self.group = t, weights, group
        count = encoding.count
        # each Bezier piece's control points are a few consecutive curve control points
        # (all of them for a single curve): the basis at a node is its piece's Bernstein
        # basis (Eqs. 3-4) times the piece's matrix over those
        pieces = encoding.piece_matrix()  # (P, n + 1, K)
        magnitude = np.abs(pieces).max(axis=1)  # (P, K)
        support = magnitude > 1e-14 * float(magnitude.max())
        first = np.argmax(support, axis=1)
        last = count - 1 - np.argmax(support[:, ::-1], axis=1)
        self.width = int(np.max(last - first)) + 1
        first = np.minimum(first, count - self.width)
        local = np.take_along_axis(
            pieces, (first[:, None] + np.arange(self.width))[:, None, :], axis=2
        )  # (P, n + 1, width)
        breaks = encoding.breaks
        piece = np.clip(np.searchsorted(breaks, t, side="right") - 1, 0, len(pieces) - 1)
        span = breaks[piece + 1] - breaks[piece]
        u = (t - breaks[piece]) / span
        degree = pieces.shape[1] - 1
        self.columns = first[piece][:, None] + np.arange(self.width)  # (M, width)
        local = local[piece]  # (M, n + 1, width)
        self.basis = np.stack(
            [
                np.einsum("mi,miw->mw", bezier_basis(degree, u, k), local) / span[:, None] ** k
                for k in range(orders)
            ],
            axis=1,
        )  # (M, orders, width)
        # the unknowns (x_0, y_0, x_1, ...) of each node's control points: their x, then
        # their y (a Jacobian's columns in that order need no transposing)
        doubled = 2 * self.columns.astype(np.int64)
        self.unknowns = np.concatenate([doubled, doubled + 1], axis=1)
        # the same rows as one sparse matrix, derivative by derivative: (orders M, K)
        rows = orders * t.size
        self.matrix = csr_array(
            (
                self.basis.transpose(1, 0, 2).reshape(-1),
                np.tile(self.columns, (orders, 1)).reshape(-1),
                np.arange(0, rows * self.width + 1, self.width),
            ),
            shape=(rows, count),
        )
        self.orders = orders

    @functools.cached_property
    def places(self) -> NDArray[np.int64]:
        """The places of each run's block in the ``(2 K, 2 K)`` normal matrix."""
        runs = self.unknowns[:: self.group]
        size = 2 * self.matrix.shape[1]
        return (runs[:, :, None] * size + runs[:, None, :]).reshape(-1)

    def at(self, points: FloatArray) -> FloatArray:
        """``(orders, M, 2)``: the curve of ``points`` and its derivatives at the nodes."""
        return np.asarray(self.matrix @ points).reshape(self.orders, self.t.size, 2)

    def add(
        self,
        jacobian: FloatArray,
        residuals: FloatArray,
        normal: FloatArray,
        gradient: FloatArray,
        which: NDArray[np.intp] | None = None,
    ) -> None:
        """Add ``J^T J`` and ``J^T r`` of residuals ``(M, R)`` with Jacobians ``(M, R, 2 width)``
        in the unknowns of each node's control points (x, then y: ``unknowns``), of the nodes
        ``which`` (default all: then each run's rows are one block)."""
        if which is None:
            runs = jacobian.shape[0] // self.group
            jacobian = jacobian.reshape(runs, -1, jacobian.shape[2])
            residuals = residuals.reshape(runs, -1)
            unknowns, places = self.unknowns[:: self.group], self.places
        else:
            unknowns = self.unknowns[which]
            places = (unknowns[:, :, None] * gradient.size + unknowns[:, None, :]).reshape(-1)
        blocks = np.matmul(jacobian.transpose(0, 2, 1), jacobian)
        pulls = np.matmul(jacobian.transpose(0, 2, 1), residuals[:, :, None])[..., 0]
        normal += np.bincount(places, blocks.reshape(-1), normal.size).reshape(normal.shape)
        gradient += np.bincount(unknowns.reshape(-1), pulls.reshape(-1), gradient.size)


class PositionLayout:
    """``L = d (x_0, y_0, .., x_{K-1}, y_{K-1}) / d positions`` in its two parts: the free
    inner points, one to one (positions ``free`` are unknowns ``unknowns``, both a run), and
    the end conditions' scalars (``block``, by central differences: the layout is a
    polynomial of degree 2 in them, so this is exact to rounding; only this part changes
    with the positions)."""

    def __init__(self, encoding: Encoding, positions: FloatArray, step: float) -> None:
        self.encoding, self.step = encoding, step
        layout = encoding.layout  # [start scalars, free inner points, goal scalars]
        self.scalars = layout.scalar_rows
        first, free = layout.fixed_start, 2 * layout.free_points
        self.free = slice(first, first + free)
        self.unknowns = slice(2 * (1 + first), 2 * (1 + first) + free)
        self.block = self._columns(positions, self.scalars)  # (2 K, S)
        # the control points each scalar moves (the rows of its column that are not 0)
        moved = (np.abs(self.block) > 0).reshape(encoding.count, 2, -1).any(axis=1)
        self.moved, self.movers = np.nonzero(moved)
        self.size = positions.size

    def update(self, positions: FloatArray) -> None:
        """The scalars' part at ``positions``."""
        if self.scalars.size:
            self.block = self._columns(positions, self.scalars)

    def apply(self, step: FloatArray) -> FloatArray:
        """``L step``: the unknowns' change for a change ``step`` of the positions."""
        change = self.block @ step[self.scalars]
        change[self.unknowns] += step[self.free]
        return np.asarray(change)

    def pull(self, vector: FloatArray) -> FloatArray:
        """``L^T vector``."""
        pulled = np.empty(self.size)
        pulled[self.free] = vector[self.unknowns]
        pulled[self.scalars] = self.block.T @ vector
        return pulled

    def reduce(self, normal: FloatArray) -> FloatArray:
        """``L^T normal L``."""
        free, scalars, unknowns = self.free, self.scalars, self.unknowns
        reduced = np.empty((self.size, self.size))
        reduced[free, free] = normal[unknowns, unknowns]
        if scalars.size:
            across = normal @ self.block  # (2 K, S)
            reduced[free, scalars] = across[unknowns]
            reduced[scalars, free] = across[unknowns].T
            reduced[np.ix_(scalars, scalars)] = self.block.T @ across
        return reduced

    def least(self, share: FloatArray) -> FloatArray:
        """Each position's least ``share`` of the control points it moves."""
        least = np.ones(self.size)
        unknowns = self.unknowns
        least[self.free] = np.repeat(share[unknowns.start // 2 : unknowns.stop // 2], 2)
        if self.movers.size:
            np.minimum.at(least, self.scalars[self.movers], share[self.moved])
        return least

    def _columns(self, positions: FloatArray, rows: NDArray[np.int64]) -> FloatArray:
        """The columns ``rows`` of ``L``, by central differences."""
        if rows.size == 0:
            return np.zeros((2 * self.encoding.count, 0))
        h = self.step
        probes = np.repeat(positions[None], 2 * rows.size, axis=0)
        index = np.arange(rows.size)
        probes[2 * index, rows] += h
        probes[2 * index + 1, rows] -= h
        points = self.encoding.control_points(probes).reshape(rows.size, 2, -1)
        matrix = ((points[:, 0] - points[:, 1]) / (2 * h)).T
        return np.where(np.abs(matrix) > 1e-9, matrix, 0.0)


def gauss_nodes(breaks: FloatArray, count: int) -> tuple[FloatArray, FloatArray]:
    """Gauss-Legendre nodes of every piece ``[breaks[i], breaks[i + 1]]`` and their weights."""
    nodes, weights = _legendre(count)
    left, right = breaks[:-1, None], breaks[1:, None]
    half = 0.5 * (right - left)
    t = (0.5 * (left + right) + half * nodes[None, :]).reshape(-1)
    return t, (half * weights[None, :]).reshape(-1)


@functools.cache
def _legendre(count: int) -> tuple[FloatArray, FloatArray]:
    """The Gauss-Legendre rule of ``count`` nodes on [-1, 1]."""
    nodes, weights = np.polynomial.legendre.leggauss(count)
    return nodes, weights


def even_nodes(breaks: FloatArray, count: int) -> tuple[FloatArray, FloatArray]:
    """About ``count`` midpoints spread over the pieces by their share of ``t``, and the
    share of ``t`` each stands for (summing to 1)."""
    spans = np.diff(breaks)
    per_piece = np.maximum(np.ceil(count * spans).astype(np.int64), 1)
    share = np.repeat(spans / per_piece, per_piece)
    starts = np.cumsum(per_piece) - per_piece
    within = np.arange(share.size) - np.repeat(starts, per_piece)  # a node's place in its piece
    return np.repeat(breaks[:-1], per_piece) + (within + 0.5) * share, share
