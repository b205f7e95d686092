"""What the two way-point methods share: particles that are free points in the map, seeded
along the grid route (and around a warm start's curve)."""

from __future__ import annotations

from abc import abstractmethod

import numpy as np
from numpy.typing import NDArray

from planner_core.geometry.bezier import evaluate
from planner_core.geometry.curves import BezierCurve, CubicSegments, Encoding
from planner_core.geometry.polyline import arc_lengths, length
from planner_core.planning.methods.base import AttemptContext, CurveMethod, map_bounds, noisy_copies

__all__ = ["WayPointMethod"]

FloatArray = NDArray[np.float64]
WAYPOINT_SEARCH_SAMPLES = 256


def _polyline_samples(polyline: FloatArray, count: int = 200) -> tuple[FloatArray, FloatArray]:
    """``count`` points evenly spaced by arc length along a polyline, with their fractions."""
    t = np.linspace(0.0, 1.0, count)
    fraction = arc_lengths(polyline) / max(length(polyline), 1e-300)
    points = np.stack(
        [np.interp(t, fraction, polyline[:, 0]), np.interp(t, fraction, polyline[:, 1])], axis=-1
    )
    return points, t


def _warm_target(
    curve: FloatArray, start: FloatArray, goal: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Samples of a warm-start curve with its ends moved to the new start and goal."""
    t = np.linspace(0.0, 1.0, 200)
    target = evaluate(curve, t)
    target = target + (1 - t)[:, None] * (start - curve[0]) + t[:, None] * (goal - curve[-1])
    return target, t


class WayPointMethod(CurveMethod):
    """Shared seeding of the two methods whose particles are free points in the map."""

    encoding_type: type[BezierCurve] | type[CubicSegments]
    refines = False
    """The paper's methods are scored by Eq. 10, which the refinement raises on the paper's map
    (case I: median J 465 -> 586) for little smoothness (the single curve's wiggles stay where
    few control points cannot take them out; ``auto`` then takes the composite curve)."""

    def _encoding(
        self, context: AttemptContext, inner: int, reference: FloatArray | None = None
    ) -> Encoding:
        """The method's curve of ``inner`` free points between the context's ends."""
        return self.encoding_type(
            context.start,
            context.goal,
            inner,
            map_bounds(context, inner),
            context.ends,
            floor=context.floor,
            reference=reference,
        )

    @abstractmethod
    def _inner_guess(self, encoding: Encoding, target: FloatArray, t: FloatArray) -> FloatArray:
        """The inner points of a curve of ``encoding`` near ``target`` (at parameters ``t``)."""

    def seeds(
        self,
        encoding: Encoding,
        context: AttemptContext,
        rng: np.random.Generator,
        swarm_size: int,
        grid_fraction: float,
        grid_noise: float,
    ) -> FloatArray | None:
        """Warm-start particles (a quarter of the swarm), then grid-route particles."""
        seeds: list[FloatArray] = []
        size = context.grid.cell_size
        if context.warm_start is not None:
            target, t = _warm_target(context.warm_start, encoding.start, encoding.goal)
            guess = self._particle(encoding, target, t)
            seeds.append(noisy_copies(guess, max(1, swarm_size // 4), 0.25 * size, rng))
        count = min(swarm_size - sum(len(s) for s in seeds), round(grid_fraction * swarm_size))
        if count > 0:
            target, t = _polyline_samples(context.path.polyline)
            guess = self._particle(encoding, target, t)
            seeds.append(noisy_copies(guess, count, grid_noise * size, rng))
        if not seeds:
            return None
        return np.clip(np.concatenate(seeds), encoding.bounds[:, 0], encoding.bounds[:, 1])

    def _particle(self, encoding: Encoding, target: FloatArray, t: FloatArray) -> FloatArray:
        """The particle of the inner points fitted to ``target``, projected onto the ends."""
        inner = self._inner_guess(encoding, target, t)
        return encoding.positions(np.vstack([encoding.start, inner, encoding.goal]))

    def search_samples(self, encoding: Encoding, context: AttemptContext) -> int:
        return WAYPOINT_SEARCH_SAMPLES
