"""``cubic_segments``, the paper's comparison method [26]: cubic corner pieces through
``waypoints`` way points (one more at each restart), seeded along the grid route, optimised
by MDPSO by default; the curvature jumps at the joints and the end legs are straight."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from planner_core.geometry.curves import CubicSegments, Curve, Encoding
from planner_core.maps.route import spread_along
from planner_core.planning.methods.base import AttemptContext, moved
from planner_core.planning.methods.waypoint import WAYPOINT_SEARCH_SAMPLES, WayPointMethod
from planner_core.planning.search import Attempt
from planner_core.planning.settings import PlanningError, PlanSettings

__all__ = ["SegmentsMethod"]

FloatArray = NDArray[np.float64]
ENDS = ("start", "goal")


class SegmentsMethod(WayPointMethod):
    """The paper's comparison method: cubic segments through way points, one more each restart."""

    name = "cubic_segments"
    default_algorithm = "mdpso"
    encoding_type = CubicSegments

    def check(self, settings: PlanSettings) -> None:
        """Straight end legs: no end curvature but 0, and a way point per end heading."""
        for end, condition in zip(ENDS, settings.ends, strict=True):
            if condition.curvature:
                raise PlanningError(
                    f"{end}_curvature {condition.curvature:g} cannot be met by cubic_segments, "
                    f"whose end legs are straight (curvature 0)",
                    f"{end}_curvature",
                )
        headings = sum(condition.heading is not None for condition in settings.ends)
        if settings.waypoints < headings:
            raise PlanningError(
                f"waypoints must be at least {headings} for the end headings, "
                f"got {settings.waypoints}",
                "waypoints",
            )

    def search_size(self, settings: PlanSettings) -> int:
        """Every one of the ``waypoints + 2`` pieces is sampled on its own."""
        return (settings.search_samples or WAYPOINT_SEARCH_SAMPLES) * (settings.waypoints + 2)

    def encoding(self, context: AttemptContext, attempt: int, previous: Attempt | None) -> Encoding:
        return self._encoding(context, context.waypoints + attempt)

    def _inner_guess(self, encoding: Encoding, target: FloatArray, t: FloatArray) -> FloatArray:
        return spread_along(target, encoding.inner)

    def resume(self, context: AttemptContext, tail: Curve) -> tuple[Encoding, FloatArray]:
        """The tail's way points, respread along its polyline when fewer remain than the
        end conditions fix."""
        points = moved(tail.points, context)
        needed = sum(condition.heading is not None for condition in context.ends)
        if len(points) - 2 < max(needed, 1):
            inner = spread_along(points, max(needed, 1))
            points = np.vstack([points[0], inner, points[-1]])
        encoding = self._encoding(context, len(points) - 2, reference=points)
        return encoding, encoding.positions(points)
