"""The verdict on a curve: collision-free (Definition 1, exact), within the curvature limit,
moving forward; judged once, at the samples the result reports, so the attempt ranked best
is the one the result calls feasible."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from planner_core.geometry.curves import CurveProfile, Encoding
from planner_core.maps.curve_check import CurveCheck, check_curve
from planner_core.maps.grid import GridMap
from planner_core.planning.settings import PlanSettings

__all__ = ["OUTPUT_SPACING_CELLS", "Verdict", "judge", "output_samples", "turns_back"]

FloatArray = NDArray[np.float64]
OUTPUT_SPACING_CELLS = 0.5
MAX_OUTPUT_SAMPLES = 100_001


@dataclass(frozen=True)
class Verdict:
    """One curve judged: its exact collision check, its profile at the result's samples
    (``samples``, as the encoding counts them), and whether that profile keeps the curvature
    limit and never turns back (``reversals``, only looked for where end conditions hold the
    curve; the search avoids them elsewhere)."""

    check: CurveCheck
    samples: int
    profile: CurveProfile
    within: bool
    reversals: list[float]

    @property
    def acceptable(self) -> bool:
        """Collision-free, within the curvature limit and moving forward."""
        return self.check.feasible and self.within and not self.reversals


def judge(
    grid: GridMap, encoding: Encoding, positions: FloatArray, settings: PlanSettings
) -> Verdict:
    """The verdict on the curve of particle ``positions`` on ``grid``."""
    points = encoding.control_points(positions)
    check = check_curve(grid, encoding.pieces(points), encoding.breaks, settings.tolerance)
    knots = np.unique(np.concatenate([encoding.breaks, np.linspace(0.0, 1.0, 33)]))
    length = float(encoding.arc_length(points, knots)[-1])
    samples = encoding.profile_samples(output_samples(settings, grid, length))
    profile = encoding.profile(points, samples)
    limit = settings.curvature_limit
    within = limit is None or float(np.max(np.abs(profile.curvature))) <= limit
    reversals: list[float] = []
    if encoding.layout.constrained:
        window = OUTPUT_SPACING_CELLS * grid.cell_size
        reversals = turns_back(profile.t, profile.s, profile.heading, window)
    return Verdict(check, samples, profile, within, reversals)


def output_samples(settings: PlanSettings, grid: GridMap, length: float) -> int:
    """The requested count, or 1001 and at least one sample per half cell of path."""
    if settings.samples is not None:
        return settings.samples
    dense = math.ceil(length / (OUTPUT_SPACING_CELLS * grid.cell_size)) + 1
    return int(min(MAX_OUTPUT_SAMPLES, max(1001, dense)))


def turns_back(t: FloatArray, s: FloatArray, heading: FloatArray, window: float) -> list[float]:
    """Where the heading turns by more than 90 degrees within ``window`` of arc length: a
    cusp (the tangent flips) or a loop of radius below ``2 window / pi``, a turn on the spot
    at that scale. Measured along the arc length, so a turn inside a slow stretch of the
    parameter (samples uniform in t bunch up there) is found too; ``t`` of each run's start."""
    unwrapped = np.unwrap(heading)
    ahead = np.interp(np.minimum(s + window, s[-1]), s, unwrapped)
    turned = np.abs(ahead - unwrapped) > 0.5 * math.pi
    starts = np.flatnonzero(turned & ~np.concatenate([[False], turned[:-1]]))
    return [float(t[i]) for i in starts]
