"""A plan request into a planner call: the map, the settings, the checks against the limits.

:func:`prepare_plan` checks a :class:`~planner_core.contract.requests.PlanRequest` fully
against the :class:`Limits` and turns it into the map and the
:class:`~planner_core.planning.PlanSettings` of a :func:`~planner_core.planning.plan` call (a
``{"id": ...}`` map is looked up in the :class:`MapResolver` the caller passes). A request
that cannot be planned raises :class:`RequestError`, which names the field (``body.start``,
...) and says whether it is invalid or over a size limit; the service answers it as
problem+json, the CLI with exit status 2.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

from planner_core.contract.requests import (
    BuiltinMap,
    CurveOptions,
    MapResolver,
    MapSpec,
    OccupancyMap,
    PlanRequest,
    RosCostmap,
    RosOccupancyGrid,
    StoredMap,
    WarmStartCurve,
    WarmStartPlan,
)
from planner_core.geometry.curves import Curve
from planner_core.maps import (
    BUILTIN_MAPS,
    DEFAULT_MAX_CELLS,
    GridMap,
    MapError,
    costmap_grid,
    occupancy_grid_map,
)
from planner_core.planning import (
    METHODS,
    PlanningError,
    PlanSettings,
    check_settings,
    plan_work,
    validate_endpoints,
)
from planner_core.planning.cost import CostWeights


class RequestError(ValueError):
    """A request that cannot be planned.

    Attributes:
        field: where the fault is, as the API names it (``body.start``, ``body.map.data``).
        too_large: True when the request is over a size limit (``limit`` names it), False
            when it is invalid.
    """

    def __init__(
        self,
        message: str,
        field: str = "body",
        *,
        too_large: bool = False,
        limit: str | None = None,
    ) -> None:
        super().__init__(message)
        self.field = field
        self.too_large = too_large
        self.limit = limit


@dataclass(frozen=True)
class Limits:
    """The size limits a request is checked against (the service's settings of the same names)."""

    max_cells: int = DEFAULT_MAX_CELLS
    max_control_points: int = 25
    max_plan_work: int = 200_000_000


@dataclass(frozen=True)
class PreparedPlan:
    """A checked request: everything :func:`~planner_core.planning.planner.plan` needs, and its
    size."""

    grid: GridMap
    start: tuple[float, float]
    goal: tuple[float, float]
    settings: PlanSettings
    work: int


def _too_many_cells(cells: int, max_cells: int) -> RequestError:
    return RequestError(
        f"map has {cells} cells, over the limit of {max_cells}",
        "body.map",
        too_large=True,
        limit=f"max_cells={max_cells}",
    )


def build_map(
    spec: MapSpec, max_cells: int = DEFAULT_MAX_CELLS, maps: MapResolver | None = None
) -> GridMap:
    """The request's map as a GridMap; RequestError naming the field otherwise."""
    if isinstance(spec, StoredMap):
        grid = None if maps is None else maps.grid(spec.id)
        if grid is None:
            raise RequestError(f"there is no stored map {spec.id!r}", "body.map.id")
        if grid.width * grid.height > max_cells:
            raise _too_many_cells(grid.width * grid.height, max_cells)
        return grid
    try:
        if isinstance(spec, BuiltinMap):
            return BUILTIN_MAPS[spec.builtin].grid
        if isinstance(spec, OccupancyMap):
            rows = spec.occupancy
            if len(rows) * max((len(r) for r in rows), default=0) > max_cells:
                raise MapError(f"map has more than {max_cells} cells", "map.cells")
            return GridMap.from_occupancy(rows, spec.cell_size, max_cells=max_cells)
        if isinstance(spec, RosOccupancyGrid):
            return occupancy_grid_map(
                {"info": spec.info.model_dump(), "data": spec.data},
                occupied_threshold=spec.occupied_threshold,
                unknown_is_blocked=spec.unknown_is_blocked,
                max_cells=max_cells,
            )
        if isinstance(spec, RosCostmap):
            return costmap_grid(
                {"metadata": spec.metadata.model_dump(), "data": spec.data},
                occupied_threshold=spec.occupied_threshold,
                unknown_is_blocked=spec.unknown_is_blocked,
                max_cells=max_cells,
            )
        return GridMap.from_blocked_cells(
            spec.width, spec.height, spec.cell_size, spec.blocked, max_cells=max_cells
        )
    except MapError as exc:
        if exc.field == "map.cells":
            raise RequestError(
                str(exc), "body.map", too_large=True, limit=f"max_cells={max_cells}"
            ) from exc
        field = "body.map" if exc.field in ("map", "cells") else f"body.map.{exc.field}"
        raise RequestError(str(exc), field) from exc


def warm_curve(warm: WarmStartPlan | WarmStartCurve) -> Curve:
    """The curve a ``warm_start`` names; a plan id must have been resolved (by the service)."""
    if isinstance(warm, WarmStartPlan):
        raise RequestError(
            "a warm_start plan_id is resolved by the service; pass the previous result's "
            "method, control_points and knots instead",
            "body.warm_start.plan_id",
        )
    return Curve.of(warm.method, warm.control_points, warm.knots)


def plan_settings(request: PlanRequest) -> PlanSettings:
    """PlanSettings for a request (the paper method when ``search.paper_method``)."""
    curve, opt, search = request.curve, request.optimizer, request.search
    base = PlanSettings.paper() if search.paper_method else PlanSettings()
    # Paper mode plans with the paper's method unless the request names another.
    default = CurveOptions.model_fields["method"].default
    method = base.method if search.paper_method and curve.method == default else curve.method
    weights = request.weights.model_dump()
    for name in ("length_scale", "bending", "curvature_variation"):  # unset: the mode's default
        if weights[name] is None:
            weights[name] = getattr(base.weights, name)
    overrides: dict[str, Any] = {
        "method": method,
        "control_point_count": curve.control_points,
        "waypoints": curve.waypoints,
        "max_pieces": curve.max_pieces,
        "samples": curve.samples,
        "curvature_derivative": curve.curvature_derivative,
        "curvature_limit": curve.max_curvature,
        "swarm_size": opt.swarm_size,
        "iterations": opt.iterations,
        "algorithm": opt.algorithm,
        "algorithm_options": dict(opt.options),
        "seed": opt.seed,
        "weights": CostWeights(**weights),
        "inflation_radius": search.inflation_radius,
        "time_budget_s": request.time_budget_s,
        "replan_iterations": opt.replan_iterations,
        "path_resolution": request.ros.path_resolution,
        "frame_id": request.ros.frame_id,
    }
    for name in ("start", "goal"):
        pose = getattr(request, name)
        overrides[f"{name}_heading"], overrides[f"{name}_curvature"] = pose.heading, pose.curvature
    if request.warm_start is not None:
        overrides["warm_start"] = warm_curve(request.warm_start)
    if curve.search_samples is not None:
        overrides["search_samples"] = curve.search_samples
    optional = ("initialization", "grid_fraction", "max_attempts", "degree_step", "clearance")
    for name in (*optional, "penalty_growth", "bounds_margin", "route_margin"):
        value = getattr(search, name)
        if value is not None:
            overrides[name] = value
    if opt.refine_iterations is not None:
        overrides["refine_iterations"] = opt.refine_iterations
    if request.initial_control_points is not None:
        overrides["initial_control_points"] = tuple(
            (p.x, p.y) for p in request.initial_control_points
        )
    return replace(base, **overrides)


_REQUEST_NAMES = {"control_point_count": "control_points", "curvature_limit": "max_curvature"}
_FIELD_GROUPS = {
    "control_points": "curve",
    "max_curvature": "curve",
    "waypoints": "curve",
    "samples": "curve",
    "search_samples": "curve",
    "method": "curve",
    "max_pieces": "curve",
    "length_scale": "weights",
    "bending": "weights",
    "curvature_variation": "weights",
    "swarm_size": "optimizer",
    "iterations": "optimizer",
    "algorithm": "optimizer",
    "algorithm_options": "optimizer",
    "replan_iterations": "optimizer",
    "refine_iterations": "optimizer",
    "path_resolution": "ros",
    "frame_id": "ros",
}
_POSE_FIELDS = {
    f"{end}_{part}": f"body.{end}.{part}"
    for end in ("start", "goal")
    for part in ("heading", "curvature")
}


def _settings_field(name: str) -> str:
    """The request field of a PlanSettings name, as the API names it."""
    name = _REQUEST_NAMES.get(name, name)
    if name in ("start", "goal", "warm_start"):
        return f"body.{name}"
    if name in _POSE_FIELDS:
        return _POSE_FIELDS[name]
    if name == "algorithm_options":
        return "body.optimizer.options"
    return f"body.{_FIELD_GROUPS.get(name, 'search')}.{name}"


def prepare_plan(
    request: PlanRequest, limits: Limits | None = None, maps: MapResolver | None = None
) -> PreparedPlan:
    """Check a request fully (limits, map, settings, start and goal); RequestError if not.

    ``maps`` resolves ``{"id": ...}`` maps; without it such a request is refused.
    """
    limits = limits or Limits()
    settings = plan_settings(request)
    cap = limits.max_control_points
    requested = METHODS[settings.method].control_point_count(settings)
    if requested is not None and requested > cap:
        raise RequestError(
            f"curve.control_points {settings.control_point_count} is over the limit of {cap}",
            "body.curve.control_points",
            limit=f"max_control_points={cap}",
        )
    settings = replace(settings, max_control_points=cap)
    work = plan_work(settings)
    if work > limits.max_plan_work:
        raise RequestError(
            f"swarm_size x iterations x search_samples x attempts = {work} is over the limit "
            f"of {limits.max_plan_work}",
            "body",
            too_large=True,
            limit=f"max_plan_work={limits.max_plan_work}",
        )
    grid = build_map(request.map, limits.max_cells, maps)
    start, goal = (request.start.x, request.start.y), (request.goal.x, request.goal.y)
    try:
        check_settings(settings, grid)
        validate_endpoints(grid.inflate(settings.inflation_radius), start, goal)
    except PlanningError as exc:
        raise RequestError(str(exc), _settings_field(exc.field)) from exc
    except MapError as exc:
        raise RequestError(str(exc), "body.search.inflation_radius") from exc
    return PreparedPlan(grid, start, goal, settings, work)
