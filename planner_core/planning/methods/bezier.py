"""``bezier``, the paper's method: one high-degree Bezier curve (P0 = start, Pn = goal) of
``control_points`` points, more at each restart (``degree_step``); half of the swarm is
seeded along the grid route, fitted by least squares."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from planner_core.geometry.bezier import bernstein
from planner_core.geometry.curves import BezierCurve, Curve, Encoding
from planner_core.planning.methods.base import AttemptContext, fixed_scalars, moved
from planner_core.planning.methods.waypoint import WAYPOINT_SEARCH_SAMPLES, WayPointMethod
from planner_core.planning.search import Attempt
from planner_core.planning.settings import PlanningError, PlanSettings

__all__ = [
    "MIN_WIDE_ITERATIONS",
    "PEAK_ROUTE_SHARE",
    "PEAK_SWARM_SHARE",
    "PEAK_SWARM_WIDTH",
    "BezierMethod",
]

PEAK_SWARM_WIDTH = 2
PEAK_SWARM_SHARE = 0.4
PEAK_ROUTE_SHARE = 0.2
MIN_WIDE_ITERATIONS = 30

FloatArray = NDArray[np.float64]


def _fit_inner_points(
    target: FloatArray, t: FloatArray, start: FloatArray, goal: FloatArray, count: int
) -> FloatArray:
    """Least-squares inner control points (``count`` of them) of a Bezier curve through
    ``target`` (``target[i]`` wanted at ``t[i]``; the ends fixed)."""
    basis = bernstein(count + 1, t)
    rhs = target - np.outer(basis[:, 0], start) - np.outer(basis[:, -1], goal)
    inner, *_ = np.linalg.lstsq(basis[:, 1:-1], rhs, rcond=None)
    return np.asarray(inner, dtype=np.float64)


class BezierMethod(WayPointMethod):
    """The paper's single high-degree Bezier curve, with more control points at each restart."""

    name = "bezier"
    encoding_type = BezierCurve
    lowers_peaks = True

    def check(self, settings: PlanSettings) -> None:
        """The curve needs an inner control point for each scalar the end conditions fix."""
        fixed = fixed_scalars(settings.ends)
        if settings.control_point_count - 2 < fixed:
            raise PlanningError(
                f"control_point_count must be at least {fixed + 2} for the end conditions, which "
                f"fix {fixed} inner control points; got {settings.control_point_count}",
                "control_point_count",
            )

    def swarm_size(self, settings: PlanSettings) -> int:
        """``PEAK_SWARM_WIDTH`` times ``swarm_size`` where the swarm is widened
        (:meth:`widened`), else ``swarm_size``."""
        if self.widened(settings):
            return PEAK_SWARM_WIDTH * settings.swarm_size
        return settings.swarm_size

    def swarm_iterations(self, settings: PlanSettings) -> int:
        """``PEAK_SWARM_SHARE`` of ``iterations`` where the swarm is widened, twice that where
        Eq. 10's peaks are lowered after a swarm too short to widen, all of them in paper mode:
        80 % of the evaluations of ``swarm_size`` particles for ``iterations``, the rest
        paying for the polish."""
        if self.widened(settings):
            return max(1, round(PEAK_SWARM_SHARE * settings.iterations))
        if settings.refine_iterations > 0:
            return max(1, round(PEAK_SWARM_WIDTH * PEAK_SWARM_SHARE * settings.iterations))
        return settings.iterations

    def grid_fraction(self, settings: PlanSettings) -> float:
        """``PEAK_ROUTE_SHARE`` of ``grid_fraction`` where the swarm is widened (a tenth of the
        wider swarm by default): particles seeded at random find the curves of lower J that
        the route's neighbourhood does not hold (``docs/design.md``, "The peaks")."""
        if self.widened(settings):
            return PEAK_ROUTE_SHARE * settings.grid_fraction
        return settings.grid_fraction

    def widened(self, settings: PlanSettings) -> bool:
        """Whether the swarm is widened: where Eq. 10's peaks are lowered after it
        (``refine_iterations > 0``; not in paper mode) and it still runs at least
        ``MIN_WIDE_ITERATIONS`` iterations. The polish does the fine-tuning, so the swarm's
        evaluations go to breadth, more basins, rather than to its last iterations; a
        shorter swarm barely converges (headings held, S = 30 and 40 iterations: 15 of 20
        seeds feasible widened, 18 not)."""
        wide = round(PEAK_SWARM_SHARE * settings.iterations)
        return settings.refine_iterations > 0 and wide >= MIN_WIDE_ITERATIONS

    def search_size(self, settings: PlanSettings) -> int:
        return settings.search_samples or WAYPOINT_SEARCH_SAMPLES

    def control_point_count(self, settings: PlanSettings) -> int | None:
        return settings.control_point_count

    def encoding(self, context: AttemptContext, attempt: int, previous: Attempt | None) -> Encoding:
        points = context.control_point_count + attempt * context.degree_step
        return self._encoding(context, min(points, context.max_control_points) - 2)

    def _inner_guess(self, encoding: Encoding, target: FloatArray, t: FloatArray) -> FloatArray:
        return _fit_inner_points(target, t, encoding.start, encoding.goal, encoding.inner)

    def resume(self, context: AttemptContext, tail: Curve) -> tuple[Encoding, FloatArray]:
        """The tail is a Bezier curve of the same degree: its ends moved to the new ones."""
        points = moved(tail.points, context)
        encoding = self._encoding(context, len(points) - 2, reference=points)
        return encoding, encoding.positions(points)
