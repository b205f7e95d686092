"""The plan request models: what a client sends (``POST /v1/plans``, ``pathplan plan
--request``).

Start and goal are poses: ``{"x", "y"}`` with an optional ``heading`` (and ``curvature``), or
a ROS ``geometry_msgs/Pose`` ``{"position", "orientation"}``, read as the planar pose whose
heading is its yaw (the normalised request holds that form). A request's ``warm_start`` is a
previous curve (``{"method", "control_points", "knots"}``) or, in the service only,
``{"plan_id"}``, which the service replaces by that plan's curve (``docs/design.md``, "Poses
and replanning"). Unknown fields, NaN, infinity and wrong JSON types are refused.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal, Protocol

from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Discriminator,
    Field,
    Tag,
    model_validator,
)

from planner_core.geometry.poses import quaternion_yaw
from planner_core.maps import BUILTIN_MAPS, GridMap
from planner_core.optimize import ALGORITHMS
from planner_core.planning import METHODS
from planner_core.planning.settings import MethodName

AlgorithmName = Literal["improved_pso", "fopso", "pso_ldiw", "pso_tvac", "sdpso", "mdpso"]
BuiltinName = Literal["paper_fig3", "tb3_sandbox", "100by100_10", "100by100_15"]

assert set(AlgorithmName.__args__) == set(ALGORITHMS)  # type: ignore[attr-defined]
assert set(BuiltinName.__args__) == set(BUILTIN_MAPS)  # type: ignore[attr-defined]
assert set(MethodName.__args__) == set(METHODS)  # type: ignore[attr-defined]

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

    method: MethodName = Field(
        "auto",
        description="auto: the single Bezier curve where it is feasible, else the composite "
        "curve; bezier: one high-degree Bezier curve (the paper's method); composite: a chain "
        "of quintic Bezier pieces with continuous curvature and d kappa/ds; cubic_segments: "
        "the paper's comparison method [26]",
    )
    control_points: int = Field(7, ge=3, description="n + 1 control points (paper: 7)")
    waypoints: int = Field(5, ge=1, le=50, description="way points of the cubic-segments method")
    max_pieces: int | None = Field(
        None,
        ge=1,
        le=512,
        description="most pieces of a composite curve; unset: 64, doubled (to at most 512) "
        "each time a seed or curve that cap widened collides, so long winding routes get "
        "the pieces their corners need",
    )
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
    swarm_size: int = Field(
        50,
        ge=2,
        le=10_000,
        description="particles of each attempt's swarm; the single Bezier curve's swarm has "
        "twice as many, for 40 % of iterations, where Eq. 10's peaks are lowered after it "
        "(the same evaluations less a fifth, which the polish takes)",
    )
    iterations: int = Field(
        100,
        ge=1,
        le=1_000_000,
        description="kmax of each attempt's swarm; the single Bezier curve's swarm runs 40 % of "
        "it, with twice swarm_size, where Eq. 10's peaks are lowered after it "
        "(refine_iterations above 0; 80 % with swarm_size where 40 % is under 30); the "
        "composite curve's 70 % of it where the refinement follows (refine_iterations above 0)",
    )
    replan_iterations: int = Field(
        20,
        ge=1,
        le=1_000_000,
        description="iterations repairing a warm_start's remaining part where it collides",
    )
    refine_iterations: int | None = Field(
        None,
        ge=0,
        le=100_000,
        description="most steps of the deterministic refinement of each attempt's best curve "
        "after the swarm (smoothness, with a clearance barrier; a refined curve is returned "
        "only when exactly feasible); default 30, 0 (off) with search.paper_method, which also "
        "turns off the single Bezier curve's lowering of Eq. 10's peaks after its swarm",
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
    bending: Annotated[float, Field(ge=0, allow_inf_nan=False)] | None = Field(
        None,
        description="weight wb of the bending-energy term wb l^2 integral kappa^2 ds added to "
        "Eq. 10 (scale-free like the rest of J); default per curve method: 40 for "
        "composite, 0 (Eq. 10 exactly) for bezier and cubic_segments and with paper_method",
    )
    curvature_variation: Annotated[float, Field(ge=0, allow_inf_nan=False)] | None = Field(
        None,
        description="weight wv of the curvature-variation term wv l^4 integral (d kappa / ds)^2 "
        "ds added to Eq. 10; default per curve method: 1.6e6 for composite, 0 for bezier "
        "and cubic_segments and with paper_method",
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
