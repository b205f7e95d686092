"""The exact verdict on a curve: a chain of Bezier pieces against a grid map.

:func:`check_pieces` is Definition 1 made exact for a continuous curve: it samples densely
enough that the curve stays within ``tolerance / 2`` of its polyline (a bound from the second
derivative's control polygon) and tests that polyline against the blocked squares shrunk
accordingly, so "feasible" means the curve never reaches more than ``tolerance`` into a
blocked cell or outside the map. :func:`check_disc` is the same for a disc (the robot)
moving along the curve on the map as given: feasible means the curve keeps at least the
radius from every blocked cell (``docs/design.md``, "Feasible").
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner_core.geometry.bezier import bernstein, derivative_control_points, evaluate
from planner_core.maps.clearance import clearance, segment_clearances
from planner_core.maps.collision import segment_violations, segments_violations
from planner_core.maps.grid import GridMap

__all__ = [
    "CurveCheck",
    "check_curve",
    "check_disc",
    "check_pieces",
    "dense_sample_count",
    "dense_sample_counts",
]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class CurveCheck:
    """The exact verdict on one curve.

    Attributes:
        feasible: the curve never enters a blocked cell (deeper than the tolerance) nor leaves
            the map.
        samples: how many samples the dense check used.
        violations: ``(t_start, t_end, cell)`` for each run of offending segments; ``cell``
            is -1 for the map edge.
        min_clearance: smallest distance from the curve to a blocked cell (0 when it enters).
    """

    feasible: bool
    samples: int
    violations: list[tuple[float, float, int]]
    min_clearance: float


def dense_sample_counts(control_points: ArrayLike, chord_tolerance: float) -> NDArray[np.int64]:
    """Samples each curve ``(..., n + 1, 2)`` needs so that it stays within
    ``chord_tolerance`` of its polyline.

    Between samples ``dt`` apart a curve deviates from its chord by at most
    ``dt^2 / 8 * max|P''|``, and ``max|P''|`` is bounded by the largest second-derivative
    control point (convex hull property).
    """
    second = derivative_control_points(np.asarray(control_points, dtype=np.float64), 2)
    bound = np.max(np.linalg.norm(second, axis=-1), axis=-1)
    with np.errstate(divide="ignore"):
        steps = np.ceil(1.0 / np.sqrt(8.0 * chord_tolerance / bound)) + 1
    return np.where(bound == 0.0, 2, np.clip(steps, 2, 4_000_001)).astype(np.int64)


def dense_sample_count(control_points: ArrayLike, chord_tolerance: float) -> int:
    """:func:`dense_sample_counts` of one curve ``(n + 1, 2)``."""
    return int(dense_sample_counts(control_points, chord_tolerance))


def check_pieces(
    grid: GridMap,
    pieces: ArrayLike,
    breaks: ArrayLike,
    tolerance: float = 1e-6,
    coarse_chord: float | None = None,
) -> CurveCheck:
    """Exact feasibility verdict for a chain of Bezier pieces ``(P, n + 1, 2)``.

    Piece ``j`` covers the global parameters ``breaks[j] .. breaks[j + 1]``. Two levels: a
    coarse polyline whose chords stay within ``coarse_chord`` of each piece (default 1 % of a
    cell) is tested against blocked squares grown by that much; the intervals it cannot clear
    are re-sampled finely enough (chord error ``tolerance / 2``) and tested against squares
    shrunk by ``tolerance / 2``, so the curve is reported infeasible exactly when it reaches
    more than ``tolerance`` into a blocked cell or beyond the map edge. Violations are given
    in the global parameter, located to about 1/40 of a cell (samples are also at most half
    a cell apart, and a twentieth in the re-sampled intervals).
    """
    chord = 0.5 * tolerance
    coarse = _Coarse(grid, pieces, breaks, coarse_chord)
    unsure, _ = segments_violations(grid, coarse.starts, coarse.ends, shrink=-coarse.chord)

    def fine(points: FloatArray) -> tuple[NDArray[np.bool_], NDArray[np.int64]]:
        return segment_violations(grid, points, shrink=tolerance - chord)

    def first_named(cells: NDArray[np.int64]) -> int:
        named = cells[cells >= 0]
        return int(named[0]) if named.size else -1

    merged, samples = coarse.resampled(unsure, chord, fine, first_named)
    distance = 0.0 if merged else clearance(grid, coarse.points)
    return CurveCheck(not merged, samples, merged, distance)


def check_curve(
    grid: GridMap, pieces: ArrayLike, breaks: ArrayLike, tolerance: float = 1e-6
) -> CurveCheck:
    """The verdict on a planning grid: on a map inflated by a robot radius, the disc of that
    radius on the map it was inflated from (the inflated map is only an approximation for
    the search, conservative by up to a cell); on a map as given, Definition 1."""
    if grid.source is None:
        return check_pieces(grid, pieces, breaks, tolerance)
    return check_disc(grid.source, pieces, breaks, grid.radius, tolerance)


def check_disc(
    grid: GridMap,
    pieces: ArrayLike,
    breaks: ArrayLike,
    radius: float,
    tolerance: float = 1e-6,
    coarse_chord: float | None = None,
) -> CurveCheck:
    """Exact verdict for a disc of ``radius`` moving along a chain of Bezier pieces on the
    map as given: feasible when the curve keeps at least ``radius`` from every blocked cell
    and stays on the map (``docs/design.md``, "Feasible").

    As :func:`check_pieces`: a coarse polyline within ``coarse_chord`` of the curve (default
    1 % of a cell, and at most half a cell between samples) is measured against the blocked
    squares exactly (:func:`~planner_core.maps.clearance.segment_clearances`); the segments
    nearer than ``radius + coarse_chord`` are re-sampled to a chord error of ``tolerance / 2``
    and the curve is infeasible where a fine segment comes nearer than ``radius - tolerance /
    2``: so it is reported infeasible exactly when it comes more than ``tolerance`` inside the
    radius of an obstacle, or more than that off the map.
    """
    chord = 0.5 * tolerance
    coarse = _Coarse(grid, pieces, breaks, coarse_chord)
    reach = radius + coarse.chord + 4 * grid.cell_size
    distance, _ = segment_clearances(grid, coarse.starts, coarse.ends, reach)
    off_map = _off_map(grid, coarse.starts, coarse.ends, -coarse.chord)
    unsure = (distance < radius + coarse.chord) | off_map

    def fine(points: FloatArray) -> tuple[NDArray[np.bool_], NDArray[np.int64]]:
        near, cells = segment_clearances(grid, points[:-1], points[1:], radius)
        outside = _off_map(grid, points[:-1], points[1:], tolerance - chord)
        cells = np.where(outside & (near >= radius - chord), -1, cells)
        return (near < radius - chord) | outside, cells

    def largest(cells: NDArray[np.int64]) -> int:
        return int(cells.max())

    merged, samples = coarse.resampled(unsure, chord, fine, largest)
    least = float(distance.min()) if distance.size else math.inf
    if not math.isfinite(least):
        least = clearance(grid, coarse.points)
    return CurveCheck(not merged, samples, merged, 0.0 if merged else least)


class _Coarse:
    """The first level of both checks: each piece sampled so that its polyline stays within
    ``coarse_chord`` of it (default 1 % of a cell) and its samples at most half a cell apart;
    :meth:`resampled` is the second."""

    def __init__(
        self, grid: GridMap, pieces: ArrayLike, breaks: ArrayLike, coarse_chord: float | None
    ) -> None:
        self.pieces = np.asarray(pieces, dtype=np.float64)
        self.breaks = np.asarray(breaks, dtype=np.float64)
        self.chord = 0.01 * grid.cell_size if coarse_chord is None else coarse_chord
        polygon = np.linalg.norm(np.diff(self.pieces, axis=-2), axis=-1).sum(axis=-1)
        self.steps = np.ceil(polygon / (0.5 * grid.cell_size)).astype(np.int64) + 1
        counts = np.maximum(dense_sample_counts(self.pieces, self.chord), self.steps)
        # every piece's parameters 0, 1 / (n - 1), .., 1 in one array, piece by piece (as
        # np.linspace makes them)
        owner = np.repeat(np.arange(counts.size), counts)
        index = np.arange(owner.size) - np.repeat(np.cumsum(counts) - counts, counts)
        u = index * (1.0 / (counts - 1))[owner]
        last = np.cumsum(counts) - 1  # each piece's last sample starts no segment
        u[last] = 1.0
        degree = self.pieces.shape[1] - 1
        self.points = np.einsum("mi,mid->md", bernstein(degree, u), self.pieces[owner])  # Eq. 1
        segment = np.ones(owner.size, dtype=bool)
        segment[last] = False
        self.starts = self.points[segment]
        self.ends = self.points[np.flatnonzero(segment) + 1]
        self.owner = owner[segment]
        self.left = u[segment]
        self.right = u[np.flatnonzero(segment) + 1]
        self.count = int(owner.size)

    def resampled(
        self,
        unsure: NDArray[np.bool_],
        chord: float,
        fine: Callable[[FloatArray], tuple[NDArray[np.bool_], NDArray[np.int64]]],
        cell_of_run: Callable[[NDArray[np.int64]], int],
    ) -> tuple[list[tuple[float, float, int]], int]:
        """The ``unsure`` coarse segments re-sampled to a chord error of ``chord`` (and a
        twentieth of the coarse spacing) and tested by ``fine`` (which segments of the
        points violate, and the cell each meets): the merged violation runs, in the global
        parameter, each named by ``cell_of_run`` of its segments' cells, and the samples
        used in all."""
        samples = self.count
        runs: list[tuple[float, float, int]] = []
        for piece in np.unique(self.owner[unsure]):
            mine = unsure & (self.owner == piece)
            points = self.pieces[piece]
            fine_count = max(dense_sample_count(points, chord), int(20 * self.steps[piece]))
            lo, hi = self.left[mine], self.right[mine]
            per = np.maximum(2, np.ceil((hi - lo) * (fine_count - 1)).astype(np.int64) + 1)
            interval = np.repeat(np.arange(per.size), per)
            step = np.arange(interval.size) - np.repeat(np.cumsum(per) - per, per)
            u = lo[interval] + (hi - lo)[interval] * step / (per[interval] - 1)
            violated, cells = fine(evaluate(points, u))
            violated &= interval[:-1] == interval[1:]  # no segment joins two separate intervals
            samples += int(u.size)
            if not violated.any():
                continue
            t = self.breaks[piece] + u * (self.breaks[piece + 1] - self.breaks[piece])
            flags = np.concatenate([[False], violated, [False]])
            for first, end in zip(
                np.flatnonzero(~flags[:-1] & flags[1:]),
                np.flatnonzero(flags[:-1] & ~flags[1:]),
                strict=True,
            ):
                runs.append((float(t[first]), float(t[end]), cell_of_run(cells[first:end])))
        return _merged(runs), samples  # runs of neighbouring intervals are one collision


def _off_map(grid: GridMap, a: FloatArray, b: FloatArray, margin: float) -> NDArray[np.bool_]:
    """Segments with an end more than ``margin`` off the map (a segment between two ends on
    the map stays on it)."""
    x_min, x_max, y_min, y_max = grid.extent
    ends = np.stack([a, b])
    out = (
        (ends[..., 0] < x_min - margin)
        | (ends[..., 0] > x_max + margin)
        | (ends[..., 1] < y_min - margin)
        | (ends[..., 1] > y_max + margin)
    )
    return np.asarray(out.any(axis=0))


def _merged(runs: list[tuple[float, float, int]]) -> list[tuple[float, float, int]]:
    """Violation runs sorted, those that touch merged into one collision."""
    merged: list[tuple[float, float, int]] = []
    for run in sorted(runs):
        if merged and run[0] <= merged[-1][1] + 1e-12:
            merged[-1] = (merged[-1][0], max(merged[-1][1], run[1]), merged[-1][2])
        else:
            merged.append(run)
    return merged
