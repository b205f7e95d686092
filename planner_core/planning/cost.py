"""The path cost J of Eq. 10, with the obstacle penalty, for a whole swarm in one call.

``J = w1 * L + w2 * l^2 * max|kappa| + w3 * l^2 * max|dkappa/dt| + penalty``, where ``L`` is
the arc length, ``kappa`` the curvature (Eq. 5) and ``dkappa/dt`` the curvature derivative in
the curve parameter (``"ds"`` selects ``l^3 * max|dkappa/ds|``; ``docs/design.md``). All are
taken at the samples of a :class:`~planner_core.geometry.curves.SampledCurve`, so one cost serves
every curve encoding.

Beyond Eq. 10, two integral smoothness terms (``docs/design.md``, "The cost's normalisation"):
``wb * l^2 * integral kappa^2 ds`` (bending energy) and ``wv * l^4 * integral (dkappa/ds)^2 ds``,
scale-free like the rest. Eq. 10 scores only the two peaks, so everything below them is free;
these terms score the whole profile. Their weights default per curve method (the composite
curve's many free points need them; the paper's single curve and the segments keep Eq. 10
exactly): :meth:`CostWeights.resolved`.

Scale-free (``docs/design.md``, "The cost's normalisation"): ``l`` is the length scale. The
terms are those of Eq. 10 for the curve measured in units of ``l`` (lengths divided by ``l``,
curvatures multiplied by it), multiplied back by ``l``: drawing the same map in other units
scales every term, hence J, by the same factor, and leaves the best path the same up to
scale. The paper's weights were tuned on cells 10 units wide, so ``l`` defaults to
``cell_size / 10``: 1 on the paper's map, where J is exactly Eq. 10.

Penalty (the paper gives only "ratio of penalty 30"; ``docs/design.md``, "The cost's
normalisation"): the arc length that lies in bad places counts ``penalty_ratio`` times in the
length term,

    ``penalty = (penalty_ratio - 1) * w1 * L_bad``,

where ``L_bad`` is the arc length carried by the samples that ``feasibility.ObstacleField`` marks
bad (inside a blocked cell, outside the map, or closer than ``clearance`` to either), each
sample carrying its trapezoid share ``|P'(t_i)| * w_i``. It does not depend on the sample count.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, Literal, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner_core.geometry.curves import SampledCurve
from planner_core.geometry.sampled import GROUP_SAMPLES
from planner_core.maps.collision import obstacle_field
from planner_core.maps.grid import GridMap

FloatArray = NDArray[np.float64]


class Obstacles(Protocol):
    """Which points of the samples are bad (in an obstacle, or off the map)."""

    def bad_xy(self, x: FloatArray, y: FloatArray) -> NDArray[np.bool_]: ...


__all__ = ["CostBreakdown", "CostWeights", "PathCost"]


PAPER_CELL_SIZE = 10.0


@dataclass(frozen=True)
class CostWeights:
    """Weights of Eq. 10 and the penalty ratio (paper section IV: 1, 10000, 1000 and 30).

    ``length_scale`` is ``l`` of the normalised cost (map units); None means
    ``cell_size / 10``, the paper's cells drawn 10 units wide. 1 is the paper's literal
    weighting in the map's own units. ``bending`` (``wb``) and ``curvature_variation``
    (``wv``) weight the integral smoothness terms; None is the curve method's default (0 for
    the paper's methods, so J is Eq. 10 exactly).
    """

    length: float = 1.0
    curvature: float = 10000.0
    curvature_derivative: float = 1000.0
    penalty_ratio: float = 30.0
    length_scale: float | None = None
    bending: float | None = None
    curvature_variation: float | None = None

    def resolved(self, bending: float, curvature_variation: float) -> CostWeights:
        """These weights with the integral terms left unset (None) given their defaults."""
        return replace(
            self,
            bending=bending if self.bending is None else self.bending,
            curvature_variation=(
                curvature_variation
                if self.curvature_variation is None
                else self.curvature_variation
            ),
        )

    def scale_for(self, grid: GridMap) -> float:
        """``l`` on ``grid``."""
        if self.length_scale is not None:
            return float(self.length_scale)
        return grid.cell_size / PAPER_CELL_SIZE


@dataclass(frozen=True)
class CostBreakdown:
    """Every term of J for a batch of curves (arrays of the batch shape).

    ``total = weighted_length + weighted_curvature + weighted_curvature_derivative
    + weighted_bending + weighted_curvature_variation + penalty``.
    """

    total: FloatArray
    length: FloatArray
    max_curvature: FloatArray
    max_curvature_derivative: FloatArray
    weighted_length: FloatArray
    weighted_curvature: FloatArray
    weighted_curvature_derivative: FloatArray
    weighted_bending: FloatArray
    weighted_curvature_variation: FloatArray
    penalty: FloatArray
    infeasible_samples: NDArray[np.int64]
    infeasible_length: FloatArray


class PathCost:
    """Scores batches of curves of one encoding on one map (Eq. 10 plus the penalty).

    Args:
        grid: the map.
        curve: the encoding's samples: ``curve.matrix`` maps ``K`` control points to
            positions and derivatives.
        weights: Eq. 10 weights, the penalty ratio and the length scale.
        clearance: distance from obstacles and the map edge below which a sample counts as
            infeasible (0 is Definition 1 exactly).
        curvature_derivative: ``"dt"`` for ``d(kappa)/dt`` or ``"ds"`` for ``d(kappa)/ds``.
        dtype: precision of the arithmetic (float32 is about 1.7x faster).
        curvature_limit: when set, the arc length where |kappa| exceeds it is penalised
            like the length in obstacles, ``(penalty_ratio - 1) * w1 * L_tight``, so the
            search steers below the limit (search only; the result reports whether it holds).
        obstacles: which samples are bad (default: the :class:`ObstacleField` of ``grid``
            and ``clearance``; the result's cost uses the robot's disc on the map as given).
        reversal: when set, ``reversal * L`` for each curve whose tangent turns by more than
            90 degrees between neighbouring samples: a cusp, where the curve stops and turns
            back (search only: with end conditions the search would otherwise meet a heading
            that points away from the route by a tiny step along it and a turn on the spot;
            ``docs/design.md``, "Poses and replanning").
    """

    def __init__(
        self,
        grid: GridMap,
        curve: SampledCurve,
        weights: CostWeights | None = None,
        clearance: float = 0.0,
        curvature_derivative: Literal["dt", "ds"] = "dt",
        dtype: type[np.floating[Any]] = np.float64,
        curvature_limit: float | None = None,
        obstacles: Obstacles | None = None,
        reversal: float | None = None,
    ) -> None:
        if curvature_derivative not in ("dt", "ds"):
            raise ValueError(
                f"curvature_derivative must be 'dt' or 'ds', got {curvature_derivative!r}"
            )
        self.grid = grid
        self.curve = curve
        self.samples = curve.samples
        self.count = int(curve.matrix.shape[1])
        self.weights = weights or CostWeights()
        self.length_scale = self.weights.scale_for(grid)
        self._bending = float(self.weights.bending or 0.0)
        self._variation = float(self.weights.curvature_variation or 0.0)
        self.curvature_derivative = curvature_derivative
        self.curvature_limit = curvature_limit
        self.reversal = reversal
        self.field = obstacle_field(grid, float(clearance)) if obstacles is None else obstacles
        self.dtype = np.dtype(dtype)
        self._matrix = curve.matrix.astype(self.dtype)
        banded = curve.banded
        self._banded = None if banded is None else banded.astype(self.dtype)
        self._rows = self.samples if banded is None else banded.rows
        self._trapezoid = np.zeros(self._rows, dtype=self.dtype)
        self._trapezoid[: self.samples] = curve.weights
        self._counted = (np.arange(self._rows) < self.samples).astype(self.dtype)
        self._fold = max(f for f in range(1, GROUP_SAMPLES + 1) if self._rows % f == 0)
        self._buffers: dict[int, dict[str, FloatArray]] = {}

    def _workspace(self, count: int) -> dict[str, FloatArray]:
        """Preallocated buffers for ``count`` curves (reused: allocating them per call costs
        more than the arithmetic, see ``docs/design.md``, "Numerical facts")."""
        work = self._buffers.get(count)
        if work is None:
            shape = (self._rows, count)
            work = {
                name: np.empty(shape, dtype=self.dtype)
                for name in ("speed_sq", "speed", "cross", "power", "numerator", "scratch")
            }
            work["xy"] = np.empty((2, 4, self._rows, count), dtype=self.dtype)
            if len(self._buffers) > 8:
                self._buffers.clear()
            self._buffers[count] = work
        return work

    def _derivatives(self, flat: FloatArray, out: FloatArray) -> FloatArray:
        """Position and derivatives ``(2, 4, rows, N)`` of every sample of ``N`` curves
        ``(N, K, 2)``, laid out (coordinate, order, sample, curve) so each operand of the
        cost is contiguous: the banded blocks' product where the curve has them (the
        composite curve's), else one dense product per coordinate."""
        if self._banded is not None:
            points = np.ascontiguousarray(flat.transpose(2, 1, 0), dtype=self.dtype)
            return self._banded.apply(points, out)
        rows = out.reshape(2, 4 * self._rows, -1)
        np.matmul(self._matrix, flat[:, :, 0].T.astype(self.dtype), out=rows[0])
        np.matmul(self._matrix, flat[:, :, 1].T.astype(self.dtype), out=rows[1])
        return out

    def _peak(self, values: FloatArray) -> FloatArray:
        """The largest of ``values`` ``(rows, N)`` over the samples, for each curve: a max
        down the long axis of ``(rows / fold, fold N)`` first (numpy reduces a short inner
        axis slowly, 10 against 38 us at 640 x 50), ``fold`` the largest divisor of ``rows``
        up to ``GROUP_SAMPLES`` (the banded rows' group size)."""
        count = values.shape[1]
        folded = values.reshape(-1, self._fold * count).max(axis=0)
        return np.asarray(folded.reshape(self._fold, count).max(axis=0))

    def __call__(self, control_points: ArrayLike) -> FloatArray:
        """Total cost J for control points of shape ``(..., K, 2)``."""
        return self.breakdown(control_points).total

    def breakdown(self, control_points: ArrayLike) -> CostBreakdown:
        """All terms of J for control points of shape ``(..., K, 2)``."""
        points = np.asarray(control_points, dtype=np.float64)
        if points.shape[-2:] != (self.count, 2):
            raise ValueError(
                f"expected control points of shape (..., {self.count}, 2), got {points.shape}"
            )
        batch = points.shape[:-2]
        flat = points.reshape(-1, self.count, 2)
        count = flat.shape[0]
        work = self._workspace(count)
        xs, ys = self._derivatives(flat, work["xy"])
        x0, x1, x2, x3 = xs
        y0, y1, y2, y3 = ys
        speed_sq, speed, cross = work["speed_sq"], work["speed"], work["cross"]
        power, numerator, scratch = work["power"], work["numerator"], work["scratch"]

        np.multiply(x1, x1, out=speed_sq)
        np.multiply(y1, y1, out=scratch)
        speed_sq += scratch
        np.sqrt(speed_sq, out=speed)
        np.multiply(x1, y2, out=cross)
        np.multiply(y1, x2, out=scratch)
        cross -= scratch
        with np.errstate(divide="ignore", invalid="ignore"):
            np.multiply(speed_sq, speed, out=power)  # |P'|^3
            np.abs(cross, out=scratch)
            scratch /= power
            max_kappa = self._peak(scratch)  # Eq. 5
            bending = None
            if self._bending:
                np.multiply(scratch, scratch, out=power)
                power *= speed
                bending = self._trapezoid @ power
            tight_length = None
            if self.curvature_limit is not None:
                np.multiply(scratch > self.curvature_limit, speed, out=power)
                tight_length = self._trapezoid @ power
            np.multiply(x1, y3, out=numerator)
            np.multiply(y1, x3, out=scratch)
            numerator -= scratch
            numerator *= speed_sq
            np.multiply(x1, x2, out=scratch)
            np.multiply(y1, y2, out=power)
            scratch += power
            scratch *= cross
            scratch *= 3.0
            numerator -= scratch
            np.multiply(speed_sq, speed_sq, out=power)
            power *= speed  # |P'|^5
            if self.curvature_derivative == "ds":
                power *= speed
            numerator /= power
            variation = None
            if self._variation:  # (dkappa/ds)^2 |P'|: dkappa/dt^2 / |P'| or dkappa/ds^2 |P'|
                np.multiply(numerator, numerator, out=scratch)
                if self.curvature_derivative == "ds":
                    scratch *= speed
                else:
                    scratch /= speed
                variation = self._trapezoid @ scratch
        np.abs(numerator, out=numerator)
        max_dkappa = self._peak(numerator)
        length = self._trapezoid @ speed
        bad = self.field.bad_xy(x0, y0)
        np.multiply(bad, speed, out=scratch)
        bad_length = self._trapezoid @ scratch

        w = self.weights
        scale = self.length_scale
        weighted_length = w.length * length
        weighted_curvature = w.curvature * scale**2 * max_kappa
        dkappa_scale = scale**3 if self.curvature_derivative == "ds" else scale**2
        weighted_dkappa = w.curvature_derivative * dkappa_scale * max_dkappa
        weighted_bending = np.zeros_like(length)
        if bending is not None:
            weighted_bending = self._bending * scale**2 * bending
        weighted_variation = np.zeros_like(length)
        if variation is not None:
            weighted_variation = self._variation * scale**4 * variation
        penalty = (w.penalty_ratio - 1.0) * w.length * bad_length
        total = weighted_length + weighted_curvature + weighted_dkappa + penalty
        total = total + weighted_bending + weighted_variation
        if tight_length is not None:
            total = total + (w.penalty_ratio - 1.0) * w.length * tight_length
        if self.reversal is not None:
            turned = (x1[:-1] * x1[1:] + y1[:-1] * y1[1:] < 0).any(axis=0)
            total = total + np.where(turned, self.reversal * length, 0.0)
        total = np.where(np.isnan(total), np.inf, total)

        def shaped(values: NDArray[Any]) -> NDArray[Any]:
            return values.reshape(batch)

        return CostBreakdown(
            total=shaped(total),
            length=shaped(length),
            max_curvature=shaped(max_kappa),
            max_curvature_derivative=shaped(max_dkappa),
            weighted_length=shaped(weighted_length),
            weighted_curvature=shaped(weighted_curvature),
            weighted_curvature_derivative=shaped(weighted_dkappa),
            weighted_bending=shaped(weighted_bending),
            weighted_curvature_variation=shaped(weighted_variation),
            penalty=shaped(penalty),
            infeasible_samples=shaped((self._counted @ bad).astype(np.int64)),
            infeasible_length=shaped(bad_length),
        )
