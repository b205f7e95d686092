"""The JSON contract of a plan: request and result models, shared by the HTTP API and the CLI.

``PlanRequest`` is what a client sends (``POST /v1/plans`` or ``pathplan plan --request``);
:func:`prepare_plan` checks it fully against the limits and turns it into the map and the
:class:`~planner_core.planning.planner.PlanSettings` of a
:func:`~planner_core.planning.planner.plan` call (a ``{"id": ...}`` map is looked up in the
:class:`MapResolver` the caller passes); :func:`plan_result_json` turns the outcome into the
``PlanResult`` JSON, with ``null`` where a number is not finite (JSON has no infinity). A request
that cannot be planned raises :class:`RequestError`, which names the field (``body.start``, ...) and
says whether it is invalid or over a size limit; the service answers it as problem+json, the CLI
with exit status 2.

Start and goal are poses: ``{"x", "y"}`` with an optional ``heading`` (and ``curvature``), or
a ROS ``geometry_msgs/Pose`` ``{"position", "orientation"}``, read as the planar pose whose
heading is its yaw (the normalised request holds that form). The result carries its path as a
ROS ``nav_msgs/Path`` too (:func:`nav_msgs_path`). A request's ``warm_start`` is a previous
curve (``{"method", "control_points", "knots"}``) or, in the service only, ``{"plan_id"}``,
which the service replaces by that plan's curve before :func:`prepare_plan`
(``docs/design.md``, "Poses and replanning").
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import asdict, dataclass, replace
from typing import Annotated, Any, Literal, Protocol, get_args, get_origin, get_type_hints

import numpy as np
from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Discriminator,
    Field,
    Tag,
    create_model,
    model_validator,
)

from planner_core.geometry.curves import Curve
from planner_core.geometry.kinematics import wheel_profile
from planner_core.geometry.poses import quaternion_yaw, yaw_quaternion
from planner_core.maps import (
    BUILTIN_MAPS,
    DEFAULT_MAX_CELLS,
    GridMap,
    MapError,
    costmap_grid,
    occupancy_grid_map,
)
from planner_core.optimize import ALGORITHMS
from planner_core.planning import (
    METHODS,
    AttemptReport,
    PlanningError,
    PlanSettings,
    check_settings,
    plan_work,
    validate_endpoints,
)
from planner_core.planning import PlanResult as PlannedPath
from planner_core.planning.cost import CostWeights

AlgorithmName = Literal["improved_pso", "fopso", "pso_ldiw", "pso_tvac", "sdpso", "mdpso"]
BuiltinName = Literal["paper_fig3", "tb3_sandbox", "100by100_10", "100by100_15"]

assert set(AlgorithmName.__args__) == set(ALGORITHMS)  # type: ignore[attr-defined]
assert set(BuiltinName.__args__) == set(BUILTIN_MAPS)  # type: ignore[attr-defined]

Finite = Annotated[float, Field(allow_inf_nan=False)]
Positive = Annotated[float, Field(gt=0, allow_inf_nan=False)]


class Strict(BaseModel):
    """Base: unknown fields, NaN, infinity and wrong JSON types (no coercion) are rejected."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, strict=True)


class Point(Strict):
    """A point in map units (x right, y up)."""

    x: Finite
    y: Finite


class PlanarPose(Strict):
    """A pose in map units: the point, and optionally the path's heading and curvature there."""

    x: Finite
    y: Finite
    heading: Finite | None = Field(
        None,
        description="radians, ROS yaw (counter-clockwise from +x): the path leaves the start "
        "(reaches the goal) along it; none leaves it free",
    )
    curvature: Finite | None = Field(
        None,
        description="signed path curvature there, 1 / map unit (positive turning left, e.g. "
        "angular / linear velocity); needs heading",
    )


class RosPoint(Strict):
    """``geometry_msgs/Point`` (z is ignored)."""

    x: Finite
    y: Finite
    z: Finite = 0.0


class RosQuaternion(Strict):
    """``geometry_msgs/Quaternion``, a unit quaternion (within 1 %)."""

    x: Finite
    y: Finite
    z: Finite
    w: Finite

    @model_validator(mode="after")
    def _unit(self) -> RosQuaternion:
        quaternion_yaw(self.x, self.y, self.z, self.w)
        return self


class RosPose(Strict):
    """A ROS ``geometry_msgs/Pose`` as rosbridge sends it; its yaw is the heading."""

    position: RosPoint
    orientation: RosQuaternion
    curvature: Finite | None = Field(
        None, description="signed path curvature there, 1 / map unit (not part of the ROS type)"
    )


def _planar(value: Any) -> Any:
    """A ``geometry_msgs/Pose`` object as the planar pose it means (heading: its yaw)."""
    if not isinstance(value, dict) or "position" not in value:
        return value
    pose = RosPose.model_validate(value)
    q = pose.orientation
    return {
        "x": pose.position.x,
        "y": pose.position.y,
        "heading": quaternion_yaw(q.x, q.y, q.z, q.w),
        "curvature": pose.curvature,
    }


EndPose = Annotated[
    PlanarPose, BeforeValidator(_planar, json_schema_input_type=PlanarPose | RosPose)
]


class BuiltinMap(Strict):
    """A built-in map by name (see ``GET /v1/maps``): the paper's Fig. 3, Nav2's tb3_sandbox
    and its planner benchmark fields 100by100_10 and 100by100_15 (ROS maps, unknown blocked)."""

    builtin: BuiltinName


class CellListMap(Strict):
    """A ``width x height`` grid of ``cell_size`` cells with the blocked cells listed by number.

    Cell number = floor(y / cell_size) * width + floor(x / cell_size) (paper Eq. 9).
    """

    width: int = Field(ge=1)
    height: int = Field(ge=1)
    cell_size: Positive = 1.0
    blocked: list[int] = Field(default_factory=list)


class OccupancyMap(Strict):
    """A 0/1 occupancy array, one list per row, row 0 at the bottom of the map."""

    occupancy: list[list[int]] = Field(min_length=1)
    cell_size: Positive = 1.0


class RosOrigin(Strict):
    x: Finite = 0.0
    y: Finite = 0.0


class RosInfo(Strict):
    """``nav_msgs/MapMetaData``: resolution (m/cell), width, height, origin (x, y)."""

    resolution: Positive
    width: int = Field(ge=1)
    height: int = Field(ge=1)
    origin: RosOrigin = Field(default_factory=RosOrigin)


class RosOccupancyGrid(Strict):
    """A ROS ``nav_msgs/OccupancyGrid``: row-major ``data`` from the bottom row, 0..100, -1."""

    info: RosInfo
    data: list[int]
    occupied_threshold: int = Field(50, ge=1, le=100)
    unknown_is_blocked: bool = True


# -- nav2_msgs/Costmap (planner_core.maps.formats.costmap_grid reads it) ----------------


class CostmapPosition(Strict):
    x: Finite = 0.0
    y: Finite = 0.0
    z: Finite = 0.0


class CostmapOrientation(Strict):
    x: Finite = 0.0
    y: Finite = 0.0
    z: Finite = 0.0
    w: Finite = 1.0


class CostmapOrigin(Strict):
    """``geometry_msgs/Pose`` of the costmap's cell (0, 0) corner; a rotated one is refused."""

    position: CostmapPosition = Field(default_factory=CostmapPosition)
    orientation: CostmapOrientation = Field(default_factory=CostmapOrientation)


class CostmapTime(Strict):
    sec: int = 0
    nanosec: int = 0


class CostmapHeader(Strict):
    stamp: CostmapTime = Field(default_factory=CostmapTime)
    frame_id: str = ""


class CostmapMetaData(Strict):
    """``nav2_msgs/CostmapMetaData``: size_x x size_y cells of ``resolution`` m, origin pose."""

    resolution: Positive
    size_x: int = Field(ge=1)
    size_y: int = Field(ge=1)
    origin: CostmapOrigin = Field(default_factory=CostmapOrigin)
    layer: str = ""
    map_load_time: CostmapTime | None = None
    update_time: CostmapTime | None = None


class RosCostmap(Strict):
    """A Nav2 ``nav2_msgs/Costmap``: ``data`` row-major from the bottom row, 0..255 (a list, or
    base64 as rosbridge sends uint8[]). 254 lethal and 253 inscribed are blocked, and any cost
    >= ``occupied_threshold``; 255 (no information) per ``unknown_is_blocked``; lower costs
    are free. Costmaps are inflated already: ``search.inflation_radius`` may stay 0."""

    header: CostmapHeader | None = None
    metadata: CostmapMetaData
    data: list[int] | str
    occupied_threshold: int = Field(253, ge=1, le=254)
    unknown_is_blocked: bool = True


# -- end of nav2_msgs/Costmap -----------------------------------------------------------------


class StoredMap(Strict):
    """A map stored with ``POST /v1/maps``, by its id (the content hash of the grid)."""

    id: str = Field(pattern=r"^[0-9a-f]{32}$", description="the id POST /v1/maps answered")


def _map_kind(value: Any) -> str | None:
    if isinstance(value, BaseModel):
        tags = {
            BuiltinMap: "builtin",
            StoredMap: "stored",
            CellListMap: "cells",
            OccupancyMap: "occupancy",
            RosCostmap: "costmap",
        }
        return tags.get(type(value), "ros")
    if isinstance(value, dict):
        for key, tag in (
            ("builtin", "builtin"),
            ("id", "stored"),
            ("occupancy", "occupancy"),
            ("info", "ros"),
            ("metadata", "costmap"),
        ):
            if key in value:
                return tag
        return "cells"
    return None


MapSpec = Annotated[
    Annotated[BuiltinMap, Tag("builtin")]
    | Annotated[StoredMap, Tag("stored")]
    | Annotated[CellListMap, Tag("cells")]
    | Annotated[OccupancyMap, Tag("occupancy")]
    | Annotated[RosOccupancyGrid, Tag("ros")]
    | Annotated[RosCostmap, Tag("costmap")],
    Discriminator(_map_kind),
]


class MapResolver(Protocol):
    """Where ``{"id": ...}`` maps are looked up (the service's map store)."""

    def grid(self, map_id: str) -> GridMap | None:
        """The stored map with this id, or None when there is none."""
        ...


class CurveOptions(Strict):
    """The curve: its size and how densely it is sampled."""

    method: Literal["auto", "bezier", "composite", "cubic_segments"] = Field(
        "auto",
        description="auto: the single Bezier curve where it is feasible, else the composite "
        "curve; bezier: one high-degree Bezier curve (the paper's method); composite: a chain "
        "of quintic Bezier pieces with continuous curvature and d kappa/ds; cubic_segments: "
        "the paper's comparison method [26]",
    )
    control_points: int = Field(7, ge=3, description="n + 1 control points (paper: 7)")
    waypoints: int = Field(5, ge=1, le=50, description="way points of the cubic-segments method")
    max_pieces: int = Field(64, ge=1, le=500, description="most pieces of a composite curve")
    samples: int | None = Field(
        None,
        ge=2,
        le=100_001,
        description="samples of the returned path (default 1001, or one per half cell of path)",
    )
    search_samples: int | None = Field(
        None,
        ge=16,
        le=10_001,
        description="samples during the search (single curve 256, paper method 1001, composite "
        "about one per 1.5 cells of route)",
    )
    curvature_derivative: Literal["dt", "ds"] = "dt"
    max_curvature: Positive | None = Field(None, description="limit on max |curvature|")


class OptimizerOptions(Strict):
    """The swarm optimiser (see ``GET /v1/algorithms`` for each algorithm's options)."""

    algorithm: AlgorithmName | None = Field(
        None, description="default improved_pso (mdpso for cubic segments)"
    )
    swarm_size: int = Field(50, ge=2, le=10_000)
    iterations: int = Field(100, ge=1, le=1_000_000)
    replan_iterations: int = Field(
        20,
        ge=1,
        le=1_000_000,
        description="iterations repairing a warm_start's remaining part where it collides",
    )
    seed: int | None = Field(None, ge=0, le=2**63 - 1, description="echoed in the result")
    options: dict[str, Any] = Field(default_factory=dict, description="algorithm options")


class Weights(Strict):
    """Eq. 10 weights and the obstacle penalty ratio (paper: 1, 10000, 1000, 30)."""

    length: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 1.0
    curvature: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 10000.0
    curvature_derivative: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 1000.0
    penalty_ratio: Annotated[float, Field(ge=1, allow_inf_nan=False)] = 30.0
    length_scale: Positive | None = Field(
        None,
        description="the cost's length scale l in map units (curvature terms weigh w2 l^2 and "
        "w3 l^2, so J scales with the map's unit); default cell_size / 10, the paper's cells "
        "drawn 10 units wide; paper_method uses 1",
    )


class SearchOptions(Strict):
    """Robustness beyond the paper; ``paper_method: true`` switches all of it off."""

    paper_method: bool = Field(False, description="the paper's exact method: no extras")
    initialization: Literal["grid_path", "random"] | None = None
    grid_fraction: Annotated[float, Field(ge=0, le=1)] | None = None
    max_attempts: int | None = Field(None, ge=1, le=20)
    degree_step: int | None = Field(None, ge=0, le=10)
    penalty_growth: Annotated[float, Field(ge=1, le=1000, allow_inf_nan=False)] | None = Field(
        None, description="each restart multiplies the penalty ratio by this (default 3)"
    )
    clearance: Annotated[float, Field(ge=0, allow_inf_nan=False)] | None = Field(
        None, description="search margin from obstacles, map units (default 5 % of a cell)"
    )
    bounds_margin: Annotated[float, Field(ge=0, allow_inf_nan=False)] | None = None
    route_margin: Annotated[float, Field(ge=0, allow_inf_nan=False)] | None = Field(
        None, description="how far the grid route keeps from obstacles where it can (2 cells)"
    )
    inflation_radius: float = Field(
        0.0, ge=0, allow_inf_nan=False, description="robot radius, map units (metres on ROS maps)"
    )


class WarmStartPlan(Strict):
    """A previous plan of this service to continue, by its job id (the service only)."""

    plan_id: str = Field(pattern=r"^[0-9a-f]{32}$", description="a succeeded plan job's id")


class WarmStartCurve(Strict):
    """A previous curve to continue: a plan result's ``method``, ``control_points`` and
    ``knots``."""

    method: Literal["bezier", "composite", "cubic_segments"]
    control_points: list[Annotated[list[Finite], Field(min_length=2, max_length=2)]] = Field(
        min_length=2
    )
    knots: list[Finite] | None = Field(None, description="the composite curve's knot vector")


def _warm_kind(value: Any) -> str | None:
    if isinstance(value, BaseModel):
        return "plan" if isinstance(value, WarmStartPlan) else "curve"
    if isinstance(value, dict):
        return "plan" if "plan_id" in value else "curve"
    return None


WarmStart = Annotated[
    Annotated[WarmStartPlan, Tag("plan")] | Annotated[WarmStartCurve, Tag("curve")],
    Discriminator(_warm_kind),
]


class RosOutput(Strict):
    """The result's ``nav_msgs/Path``: its frame and the spacing of its poses."""

    frame_id: str = Field(
        "map", pattern=r"^[A-Za-z0-9_./-]{1,256}$", description="header.frame_id of the path"
    )
    path_resolution: Positive | None = Field(
        None,
        description="arc length between the poses, map units (default: the map's cell size, "
        "one pose per cell as Nav2's planners)",
    )


class KinematicsOptions(Strict):
    """Differential drive: wheel speeds along the path (Eqs. 6-8, usual form of Eq. 6)."""

    wheel_base: Positive
    speed: Positive
    max_wheel_speed: Positive | None = None


PAPER_CASE_I: dict[str, Any] = {
    "map": {"builtin": "paper_fig3"},
    "start": {"x": 5, "y": 5},
    "goal": {"x": 155, "y": 155},
    "optimizer": {"seed": 1},
}
PAPER_CASE_II: dict[str, Any] = {
    "map": {"builtin": "paper_fig3"},
    "start": {"x": 155, "y": 5},
    "goal": {"x": 5, "y": 155},
    "curve": {"control_points": 7},
    "optimizer": {"algorithm": "improved_pso", "swarm_size": 50, "iterations": 100, "seed": 2},
    "weights": {"length": 1, "curvature": 10000, "curvature_derivative": 1000, "penalty_ratio": 30},
}


class PlanRequest(Strict):
    """A planning request. Defaults are the paper's (7 control points, S = 50, 100 iterations)."""

    model_config = ConfigDict(
        extra="forbid",
        allow_inf_nan=False,
        strict=True,
        json_schema_extra={"examples": [PAPER_CASE_I, PAPER_CASE_II]},
    )

    map: MapSpec
    start: EndPose
    goal: EndPose
    curve: CurveOptions = Field(default_factory=CurveOptions)
    optimizer: OptimizerOptions = Field(default_factory=OptimizerOptions)
    weights: Weights = Field(default_factory=Weights)
    search: SearchOptions = Field(default_factory=SearchOptions)
    initial_control_points: list[Point] | None = Field(
        None,
        min_length=2,
        description="a shape hint seeding a quarter of the swarm (read as a Bezier curve's "
        "control points); warm_start continues a previous plan instead",
    )
    warm_start: WarmStart | None = Field(
        None,
        description="replanning: continue this previous plan's curve from the point nearest "
        "the start (only where it collides is a fresh plan made)",
    )
    ros: RosOutput = Field(default_factory=RosOutput)
    kinematics: KinematicsOptions | None = None
    time_budget_s: Positive | None = Field(None, description="stop with the best curve so far")


NOT_FINITE = "null where the value is not finite (an infinite curvature at a cusp, an overflow)"

MaybeFloat = Annotated[float | None, Field(description=NOT_FINITE)]
Floats = Annotated[list[float | None], Field(description=NOT_FINITE)]


def _nullable(hint: Any) -> tuple[Any, bool]:
    """``hint`` with float replaced by ``float | None`` (recursively); whether it changed."""
    if hint is float:
        return float | None, True
    if get_origin(hint) is list:
        item, changed = _nullable(get_args(hint)[0])
        return list[item], changed  # type: ignore[valid-type]
    if dataclasses.is_dataclass(hint):
        return finite_or_null(hint), False  # type: ignore[arg-type]
    return hint, False


@functools.cache
def finite_or_null(source: type[Any]) -> type[BaseModel]:
    """A response model of dataclass ``source`` whose floats may be null (where not finite).

    Derived from the dataclass's fields, so fields added to it appear in the model too.
    """
    hints = get_type_hints(source)
    definitions: dict[str, Any] = {}
    for item in dataclasses.fields(source):
        hint, changed = _nullable(hints[item.name])
        extra: dict[str, Any] = {"description": NOT_FINITE} if changed else {}
        if item.default is not dataclasses.MISSING:
            definitions[item.name] = (hint, Field(item.default, **extra))
        elif item.default_factory is not dataclasses.MISSING:
            definitions[item.name] = (hint, Field(default_factory=item.default_factory, **extra))
        else:
            definitions[item.name] = (hint, Field(..., **extra))
    model: type[BaseModel] = create_model(  # type: ignore[call-overload]
        source.__name__, __doc__=source.__doc__, **definitions
    )
    return model


Attempt = finite_or_null(AttemptReport)


class Cost(BaseModel):
    """J of Eq. 10 for the returned curve and each of its terms (null where not finite)."""

    total: MaybeFloat
    length: MaybeFloat
    max_curvature: MaybeFloat
    max_curvature_derivative: MaybeFloat
    weighted_length: MaybeFloat
    weighted_curvature: MaybeFloat
    weighted_curvature_derivative: MaybeFloat
    penalty: MaybeFloat
    infeasible_length: MaybeFloat
    infeasible_samples: int


class Path(BaseModel):
    """The sampled path: curve parameter, position, arc length and heading (radians)."""

    t: Floats
    x: Floats
    y: Floats
    s: Floats
    heading: Floats


class Violation(BaseModel):
    t_start: float
    t_end: float
    cell: int = Field(description="blocked cell number, -1 for the map edge")


class RosTime(BaseModel):
    """``builtin_interfaces/Time``."""

    sec: int
    nanosec: int


class RosHeader(BaseModel):
    """``std_msgs/Header``: the stamp is 0 (the latest transform), the frame the request's."""

    stamp: RosTime
    frame_id: str


class GeometryPose(BaseModel):
    """``geometry_msgs/Pose``."""

    position: RosPoint
    orientation: RosQuaternion


class PoseStamped(BaseModel):
    """``geometry_msgs/PoseStamped``."""

    header: RosHeader
    pose: GeometryPose


class NavMsgsPath(BaseModel):
    """``nav_msgs/Path``: poses along the curve every ``ros.path_resolution`` of arc length
    and at the goal, oriented along the path."""

    header: RosHeader
    poses: list[PoseStamped]


class Wheels(BaseModel):
    """Speeds along the path samples (map units per second, rad/s)."""

    speed: Floats
    angular_velocity: Floats
    left_wheel: Floats
    right_wheel: Floats
    reduced: list[bool]


class PlanResult(BaseModel):
    """A planned path. ``status`` is the planning outcome; ``feasible`` the exact verdict."""

    status: Literal["succeeded", "infeasible", "stopped", "time_budget_exhausted"]
    message: str
    feasible: bool
    control_points: list[list[float]]
    path: Path
    curvature: Floats
    curvature_derivative: list[float | None] = Field(
        description=f"d kappa / dt, aligned with path.t; {NOT_FINITE}"
    )
    curvature_derivative_ds: list[float | None] = Field(description=f"d kappa / ds; {NOT_FINITE}")
    cost: Cost
    violations: list[Violation]
    min_clearance: float | None = Field(description="distance to the nearest blocked cell")
    max_curvature: MaybeFloat
    within_curvature_limit: bool
    history: list[float | None] = Field(description=f"best search cost per iteration; {NOT_FINITE}")
    seed: int
    algorithm: str
    method: str
    iterations: int
    elapsed_s: float
    attempts: list[Attempt]  # type: ignore[valid-type]
    grid_path: list[int]
    segments: list[list[list[float]]] | None = None
    joint_curvature_jumps: Floats | None = None
    joint_curvature_derivative_jumps: Floats | None = Field(
        None, description="jumps of d kappa / ds at the joints (zero to rounding for composite)"
    )
    knots: list[float] | None = Field(None, description="the composite curve's knot vector")
    requested_method: str = Field(description="curve.method as requested (auto, ...)")
    grid_length: float = Field(description="length of the grid route (map units)")
    continued: bool = Field(
        False, description="the curve continues warm_start (no fresh plan was needed)"
    )
    reversals: list[float] = Field(
        default_factory=list,
        description="t where a curve with a start or goal heading turns back on itself (a "
        "cusp: the robot would stop and turn on the spot); such a result is infeasible",
    )
    nav_msgs_path: NavMsgsPath
    wheels: Wheels | None = None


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
    method = "bezier" if search.paper_method and curve.method == "auto" else curve.method
    weights = request.weights.model_dump()
    if weights["length_scale"] is None:
        weights["length_scale"] = base.weights.length_scale
    overrides: dict[str, Any] = {
        "method": method,
        "control_points": curve.control_points,
        "waypoints": curve.waypoints,
        "max_pieces": curve.max_pieces,
        "samples": curve.samples,
        "curvature_derivative": curve.curvature_derivative,
        "max_curvature": curve.max_curvature,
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
    if request.initial_control_points is not None:
        overrides["initial_control_points"] = tuple(
            (p.x, p.y) for p in request.initial_control_points
        )
    return replace(base, **overrides)


_FIELD_GROUPS = {
    "control_points": "curve",
    "waypoints": "curve",
    "samples": "curve",
    "search_samples": "curve",
    "method": "curve",
    "max_pieces": "curve",
    "length_scale": "weights",
    "swarm_size": "optimizer",
    "iterations": "optimizer",
    "algorithm": "optimizer",
    "algorithm_options": "optimizer",
    "replan_iterations": "optimizer",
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
            f"curve.control_points {settings.control_points} is over the limit of {cap}",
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


def _floats(values: Any) -> list[float | None]:
    array = np.asarray(values, dtype=np.float64)
    finite = np.isfinite(array)
    listed: list[float | None] = array.tolist()
    if not finite.all():
        for index in np.flatnonzero(~finite).tolist():
            listed[index] = None
    return listed


def nav_msgs_path(poses: Any, frame_id: str) -> dict[str, Any]:
    """A ``nav_msgs/Path`` of ``(x, y, yaw)`` poses in ``frame_id`` (stamps 0: the latest)."""
    array = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
    header = {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": frame_id}
    quaternions = yaw_quaternion(array[:, 2]).tolist()
    return {
        "header": header,
        "poses": [
            {
                "header": header,
                "pose": {
                    "position": {"x": x, "y": y, "z": 0.0},
                    "orientation": {"x": qx, "y": qy, "z": qz, "w": qw},
                },
            }
            for (x, y), (qx, qy, qz, qw) in zip(array[:, :2].tolist(), quaternions, strict=True)
        ],
    }


def json_safe(value: Any) -> Any:
    """``value`` (dicts, lists, numbers) with every non-finite float replaced by None."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {key: json_safe(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(item) for item in value]
    return value


def plan_result_json(
    result: PlannedPath, kinematics: KinematicsOptions | None = None
) -> dict[str, Any]:
    """The ``PlanResult`` JSON of a planned path (with wheel speeds given ``kinematics``).

    Numbers that are not finite are sent as null, never replaced by a finite stand-in.
    """
    body: dict[str, Any] = {
        "status": result.status,
        "message": result.message,
        "feasible": result.feasible,
        "control_points": result.control_points.tolist(),
        "path": {
            "t": _floats(result.t),
            "x": _floats(result.x),
            "y": _floats(result.y),
            "s": _floats(result.s),
            "heading": _floats(result.heading),
        },
        "curvature": _floats(result.curvature),
        "curvature_derivative": _floats(result.curvature_derivative),
        "curvature_derivative_ds": _floats(result.curvature_derivative_ds),
        "cost": json_safe(dict(result.cost)),
        "violations": [{"t_start": a, "t_end": b, "cell": c} for a, b, c in result.violations],
        "min_clearance": result.min_clearance if math.isfinite(result.min_clearance) else None,
        "max_curvature": json_safe(float(result.max_curvature)),
        "within_curvature_limit": result.within_curvature_limit,
        "history": _floats(result.history),
        "seed": result.seed,
        "algorithm": result.algorithm,
        "method": result.method,
        "iterations": result.iterations,
        "elapsed_s": result.elapsed_s,
        "attempts": [json_safe(asdict(a)) for a in result.attempts],
        "grid_path": result.grid_path,
        "segments": None if result.segments is None else result.segments.tolist(),
        "joint_curvature_jumps": None
        if result.joint_curvature_jumps is None
        else _floats(result.joint_curvature_jumps),
        "joint_curvature_derivative_jumps": None
        if result.joint_curvature_derivative_jumps is None
        else _floats(result.joint_curvature_derivative_jumps),
        "knots": None if result.knots is None else result.knots.tolist(),
        "requested_method": result.requested_method,
        "grid_length": result.grid_length,
        "continued": result.continued,
        "reversals": list(result.reversals),
        "nav_msgs_path": nav_msgs_path(result.poses, result.frame_id),
        "wheels": None,
    }
    if kinematics is not None:
        k = kinematics
        wheels = wheel_profile(result.curvature, k.wheel_base, k.speed, k.max_wheel_speed)
        body["wheels"] = {
            "speed": _floats(wheels.speed),
            "angular_velocity": _floats(wheels.angular_velocity),
            "left_wheel": _floats(wheels.left_wheel),
            "right_wheel": _floats(wheels.right_wheel),
            "reduced": wheels.reduced.tolist(),
        }
    return body
