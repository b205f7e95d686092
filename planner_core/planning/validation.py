"""The checks of a plan request: settings for a map, start and goal."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from planner_core.maps.clearance import point_clearances
from planner_core.maps.grid import GridMap
from planner_core.optimize import ALGORITHMS
from planner_core.planning.methods import METHODS
from planner_core.planning.settings import PlanningError, PlanSettings

__all__ = ["check_settings", "plan_work", "validate_endpoints"]

FloatArray = NDArray[np.float64]
ENDS = ("start", "goal")


def validate_endpoints(
    grid: GridMap, start: ArrayLike, goal: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """Start and goal as arrays; PlanningError naming which one is outside, blocked or equal.

    On a map inflated by a robot radius a point in a blocked cell is accepted where the
    robot's disc there keeps the radius from every obstacle of the map as given: the
    inflation is conservative by up to a cell, and a robot may stand that close to a wall.
    """
    points = {}
    for name, value in (("start", start), ("goal", goal)):
        point = np.asarray(value, dtype=np.float64).reshape(-1)
        if point.size != 2 or not np.all(np.isfinite(point)):
            raise PlanningError(f"{name} must be two finite numbers, got {value!r}", name)
        if grid.cell_of(point[0], point[1]) < 0:
            x_min, x_max, y_min, y_max = grid.extent
            raise PlanningError(
                f"{name} ({point[0]:g}, {point[1]:g}) is outside the map "
                f"[{x_min:g}, {x_max:g}) x [{y_min:g}, {y_max:g})",
                name,
            )
        if not grid.points_feasible(point[None])[0]:
            cell = int(grid.cell_of(point[0], point[1]))
            message = f"{name} ({point[0]:g}, {point[1]:g}) is in blocked cell {cell}"
            if grid.source is not None:
                room = float(point_clearances(grid.source, point[None])[0])
                if room >= grid.radius:
                    points[name] = point
                    continue
                message += (
                    f": the robot there is {room:.3g} from an obstacle, under the "
                    f"inflation_radius {grid.radius:g}"
                )
            raise PlanningError(message, name)
        points[name] = point
    if np.allclose(points["start"], points["goal"], rtol=0, atol=1e-9):
        raise PlanningError("start and goal are the same point", "goal")
    return points["start"], points["goal"]


def check_settings(settings: PlanSettings, grid: GridMap) -> None:
    """PlanningError naming the first setting out of range for this map."""
    checks = [
        (settings.method in METHODS, "method", f"one of {list(METHODS)}"),
        (
            3 <= settings.control_point_count <= settings.max_control_points,
            "control_point_count",
            f"between 3 and max_control_points ({settings.max_control_points})",
        ),
        (1 <= settings.waypoints <= 50, "waypoints", "between 1 and 50"),
        (settings.max_pieces is None or settings.max_pieces >= 1, "max_pieces", ">= 1"),
        (settings.swarm_size >= 2, "swarm_size", ">= 2"),
        (settings.iterations >= 1, "iterations", ">= 1"),
        (settings.samples is None or settings.samples >= 2, "samples", ">= 2"),
        (
            settings.search_samples is None or settings.search_samples >= 2,
            "search_samples",
            ">= 2",
        ),
        (settings.search_precision in ("single", "double"), "search_precision", "single or double"),
        (
            0 <= settings.clearance_for(grid) < grid.cell_size / 2,
            "clearance",
            f"in [0, cell_size / 2) = [0, {grid.cell_size / 2:g})",
        ),
        (settings.route_margin_for(grid) >= 0, "route_margin", ">= 0"),
        (0 <= settings.grid_fraction <= 1, "grid_fraction", "in [0, 1]"),
        (settings.grid_noise >= 0, "grid_noise", ">= 0"),
        (settings.max_attempts >= 1, "max_attempts", ">= 1"),
        (settings.degree_step >= 0, "degree_step", ">= 0"),
        (settings.penalty_growth >= 1, "penalty_growth", ">= 1"),
        (settings.bounds_margin is None or settings.bounds_margin >= 0, "bounds_margin", ">= 0"),
        (settings.tolerance > 0, "tolerance", "> 0"),
        (settings.replan_iterations >= 1, "replan_iterations", ">= 1"),
        (settings.refine_iterations >= 0, "refine_iterations", ">= 0"),
        (
            settings.path_resolution is None
            or (math.isfinite(settings.path_resolution) and settings.path_resolution > 0),
            "path_resolution",
            "> 0",
        ),
    ]
    for name in ("start_heading", "start_curvature", "goal_heading", "goal_curvature"):
        value = getattr(settings, name)
        checks.append((value is None or math.isfinite(value), name, "a finite number"))
    for ok, name, expected in checks:
        if not ok:
            raise PlanningError(f"{name} must be {expected}, got {getattr(settings, name)!r}", name)
    _check_ends(settings)
    method = METHODS[settings.method]
    method.check(settings)
    if settings.warm_start is not None:
        try:
            settings.warm_start.encoding()
        except ValueError as exc:
            raise PlanningError(f"warm_start: {exc}", "warm_start") from exc
    scale = settings.weights.length_scale
    if scale is not None and not (math.isfinite(scale) and scale > 0):
        raise PlanningError(f"length_scale must be > 0, got {scale!r}", "length_scale")
    for name in {curve.algorithm(settings) for curve in method.curve_methods()}:
        if name not in ALGORITHMS:
            raise PlanningError(
                f"algorithm must be one of {sorted(ALGORITHMS)}, got {name!r}", "algorithm"
            )
        try:
            ALGORITHMS[name].options(settings.algorithm_options)
        except ValueError as exc:
            raise PlanningError(str(exc), "algorithm_options") from exc


def _check_ends(settings: PlanSettings) -> None:
    """PlanningError for an end curvature without the heading it needs."""
    for end, condition in zip(ENDS, settings.ends, strict=True):
        if condition.heading is None and condition.curvature is not None:
            raise PlanningError(f"{end}_curvature needs {end}_heading", f"{end}_curvature")


def plan_work(settings: PlanSettings) -> int:
    """``swarm_size x iterations x search_samples x pieces x max_attempts``: a plan's size.

    Without explicit search samples the method's largest choice counts (the composite
    curve's cap).
    """
    size = METHODS[settings.method].search_size(settings)
    return settings.swarm_size * settings.iterations * size * settings.max_attempts
