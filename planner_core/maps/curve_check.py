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
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner_core.geometry.bezier import derivative_control_points, evaluate
from planner_core.maps.clearance import clearance, segment_clearances
from planner_core.maps.collision import segment_violations, segments_violations
from planner_core.maps.grid import GridMap

__all__ = ["CurveCheck", "check_curve", "check_disc", "check_pieces", "dense_sample_count"]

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


def dense_sample_count(control_points: ArrayLike, chord_tolerance: float) -> int:
    """Samples needed so that the curve stays within ``chord_tolerance`` of its polyline.

    Between samples ``dt`` apart a curve deviates from its chord by at most
    ``dt^2 / 8 * max|P''|``, and ``max|P''|`` is bounded by the largest second-derivative
    control point (convex hull property).
    """
    second = derivative_control_points(control_points, 2)
    bound = float(np.max(np.linalg.norm(second, axis=-1)))
    if bound == 0.0:
        return 2
    dt = math.sqrt(8.0 * chord_tolerance / bound)
    return int(min(4_000_001, max(2, math.ceil(1.0 / dt) + 1)))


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
    chain = np.asarray(pieces, dtype=np.float64)
    spans = np.asarray(breaks, dtype=np.float64)
    chord = 0.5 * tolerance
    coarse_tol = 0.01 * grid.cell_size if coarse_chord is None else coarse_chord
    polygon = np.linalg.norm(np.diff(chain, axis=-2), axis=-1).sum(axis=-1)
    steps = np.ceil(polygon / (0.5 * grid.cell_size)).astype(np.int64) + 1
    coarse_u = [
        np.linspace(0.0, 1.0, max(dense_sample_count(p, coarse_tol), int(n)))
        for p, n in zip(chain, steps, strict=True)
    ]
    coarse = [evaluate(p, u) for p, u in zip(chain, coarse_u, strict=True)]
    owner = np.concatenate([np.full(u.size - 1, j) for j, u in enumerate(coarse_u)])
    left = np.concatenate([u[:-1] for u in coarse_u])
    right = np.concatenate([u[1:] for u in coarse_u])
    unsure, _ = segments_violations(
        grid,
        np.concatenate([c[:-1] for c in coarse]),
        np.concatenate([c[1:] for c in coarse]),
        shrink=-coarse_tol,
    )
    samples = sum(u.size for u in coarse_u)
    runs: list[tuple[float, float, int]] = []
    for piece in np.unique(owner[unsure]):
        mine = unsure & (owner == piece)
        fine_count = max(dense_sample_count(chain[piece], chord), int(20 * steps[piece]))
        lo, hi = left[mine], right[mine]
        per = np.maximum(2, np.ceil((hi - lo) * (fine_count - 1)).astype(np.int64) + 1)
        interval = np.repeat(np.arange(per.size), per)
        step = np.arange(interval.size) - np.repeat(np.cumsum(per) - per, per)
        u = lo[interval] + (hi - lo)[interval] * step / (per[interval] - 1)
        violated, cells = segment_violations(
            grid, evaluate(chain[piece], u), shrink=tolerance - chord
        )
        violated &= interval[:-1] == interval[1:]  # no segment joins two separate intervals
        samples += int(u.size)
        if not violated.any():
            continue
        t = spans[piece] + u * (spans[piece + 1] - spans[piece])
        flags = np.concatenate([[False], violated, [False]])
        for first, end in zip(
            np.flatnonzero(~flags[:-1] & flags[1:]),
            np.flatnonzero(flags[:-1] & ~flags[1:]),
            strict=True,
        ):
            named = cells[first:end][cells[first:end] >= 0]
            runs.append((float(t[first]), float(t[end]), int(named[0]) if named.size else -1))
    merged = _merged(runs)  # runs of neighbouring intervals are one collision
    distance = 0.0 if merged else clearance(grid, np.concatenate(coarse))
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
    chain = np.asarray(pieces, dtype=np.float64)
    spans = np.asarray(breaks, dtype=np.float64)
    chord = 0.5 * tolerance
    coarse_tol = 0.01 * grid.cell_size if coarse_chord is None else coarse_chord
    polygon = np.linalg.norm(np.diff(chain, axis=-2), axis=-1).sum(axis=-1)
    steps = np.ceil(polygon / (0.5 * grid.cell_size)).astype(np.int64) + 1
    coarse_u = [
        np.linspace(0.0, 1.0, max(dense_sample_count(p, coarse_tol), int(n)))
        for p, n in zip(chain, steps, strict=True)
    ]
    coarse = [evaluate(p, u) for p, u in zip(chain, coarse_u, strict=True)]
    starts = np.concatenate([c[:-1] for c in coarse])
    ends = np.concatenate([c[1:] for c in coarse])
    owner = np.concatenate([np.full(u.size - 1, j) for j, u in enumerate(coarse_u)])
    left = np.concatenate([u[:-1] for u in coarse_u])
    right = np.concatenate([u[1:] for u in coarse_u])
    reach = radius + coarse_tol + 4 * grid.cell_size
    distance, _ = segment_clearances(grid, starts, ends, reach)
    off_map = _off_map(grid, starts, ends, -coarse_tol)
    unsure = (distance < radius + coarse_tol) | off_map
    samples = sum(u.size for u in coarse_u)
    runs: list[tuple[float, float, int]] = []
    for piece in np.unique(owner[unsure]):
        mine = unsure & (owner == piece)
        fine_count = max(dense_sample_count(chain[piece], chord), int(20 * steps[piece]))
        lo, hi = left[mine], right[mine]
        per = np.maximum(2, np.ceil((hi - lo) * (fine_count - 1)).astype(np.int64) + 1)
        interval = np.repeat(np.arange(per.size), per)
        step = np.arange(interval.size) - np.repeat(np.cumsum(per) - per, per)
        u = lo[interval] + (hi - lo)[interval] * step / (per[interval] - 1)
        points = evaluate(chain[piece], u)
        near, cells = segment_clearances(grid, points[:-1], points[1:], radius)
        outside = _off_map(grid, points[:-1], points[1:], tolerance - chord)
        cells = np.where(outside & (near >= radius - chord), -1, cells)
        violated = ((near < radius - chord) | outside) & (interval[:-1] == interval[1:])
        samples += int(u.size)
        if not violated.any():
            continue
        t = spans[piece] + u * (spans[piece + 1] - spans[piece])
        flags = np.concatenate([[False], violated, [False]])
        for first, end in zip(
            np.flatnonzero(~flags[:-1] & flags[1:]),
            np.flatnonzero(flags[:-1] & ~flags[1:]),
            strict=True,
        ):
            runs.append((float(t[first]), float(t[end]), int(cells[first:end].max())))
    merged = _merged(runs)
    least = float(distance.min()) if distance.size else math.inf
    if not math.isfinite(least):
        least = clearance(grid, np.concatenate(coarse))
    return CurveCheck(not merged, samples, merged, 0.0 if merged else least)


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
