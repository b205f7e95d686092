"""``auto``, the default: the paper's single Bezier curve where the route lets one curve
follow it, the composite curve otherwise or when the single curve stays infeasible."""

from __future__ import annotations

import numpy as np

from planner_core.geometry.smoothness import sign_changes, turn_signs
from planner_core.maps.route import Route
from planner_core.planning.methods.base import AttemptContext, CurveMethod
from planner_core.planning.search import Attempt
from planner_core.planning.settings import PlanSettings

__all__ = ["AutoMethod"]

AUTO_BEZIER_ATTEMPTS = 2
AUTO_CELLS_PER_POINT = 6


class AutoMethod:
    """Tries ``single`` first (at most ``AUTO_BEZIER_ATTEMPTS`` attempts) when the taut route
    is straight, or turns no more often than the curve has control points and crosses at most
    ``AUTO_CELLS_PER_POINT`` cells per control point (the paper's map: 24 cells, 7 points);
    ``composite`` otherwise, when the single curve stays infeasible, or when it wiggles
    (:meth:`settles`). The result's ``method`` says which was used. (On real maps a route
    that turns is hundreds of cells long; one curve of 7-9 control points followed 5 of 68
    such routes with at most 7 turns, on Nav2's and synthetic maps.)"""

    name = "auto"
    follows_route = True

    def __init__(self, single: CurveMethod, composite: CurveMethod) -> None:
        self.single = single
        self.composite = composite

    def curve_methods(self) -> tuple[CurveMethod, ...]:
        return (self.single, self.composite)

    def check(self, settings: PlanSettings) -> None:
        """Whatever either curve method cannot meet."""
        for method in self.curve_methods():
            method.check(settings)

    def schedule(self, settings: PlanSettings, route: Route) -> list[tuple[CurveMethod, int]]:
        composite = (self.composite, settings.max_attempts)
        turns = len(route.polyline) - 2
        points = settings.control_point_count
        short = len(route.cells) <= AUTO_CELLS_PER_POINT * points
        if turns == 0 or (turns <= points and short):
            return [(self.single, min(AUTO_BEZIER_ATTEMPTS, settings.max_attempts)), composite]
        return [composite]

    def search_size(self, settings: PlanSettings) -> int:
        return max(method.search_size(settings) for method in self.curve_methods())

    def control_point_count(self, settings: PlanSettings) -> int | None:
        return self.single.control_point_count(settings)

    def settles(self, method: CurveMethod, attempt: Attempt, context: AttemptContext) -> bool:
        """A single curve that changes its turning direction more often than the route it
        follows does (a wiggle one curve of few control points cannot take out) is not the
        plan's while the composite curve may do better."""
        if method is not self.single or context.route is None:
            return True
        legs = np.diff(context.route.polyline, axis=0)
        needed = turn_signs(np.arctan2(legs[:, 1], legs[:, 0]))
        profile = attempt.verdict.profile
        return sign_changes(profile.s, profile.curvature) <= needed
