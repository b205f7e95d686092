"""Request and response models of the API (every group optional except map, start, goal)."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Discriminator, Field, Tag, field_validator

from planner_core.benchmarks import FUNCTIONS
from planner_core.grid_map import BUILTIN_MAPS
from planner_core.optimize import ALGORITHMS
from planner_core.planner import AttemptReport
from planner_core.suite import SuiteResult

AlgorithmName = Literal["improved_pso", "fopso", "pso_ldiw", "pso_tvac", "sdpso", "mdpso"]
FunctionName = Literal["sphere", "rosenbrock", "penalized_1", "schwefel_2_21"]
BuiltinName = Literal["paper_fig3"]
JobStatus = Literal["queued", "running", "succeeded", "failed", "cancelled"]

assert set(AlgorithmName.__args__) == set(ALGORITHMS)  # type: ignore[attr-defined]
assert set(FunctionName.__args__) == set(FUNCTIONS)  # type: ignore[attr-defined]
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


class BuiltinMap(Strict):
    """A built-in map by name (see ``GET /v1/maps``)."""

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


def _map_kind(value: Any) -> str | None:
    if isinstance(value, BaseModel):
        tags = {BuiltinMap: "builtin", CellListMap: "cells", OccupancyMap: "occupancy"}
        return tags.get(type(value), "ros")
    if isinstance(value, dict):
        for key, tag in (("builtin", "builtin"), ("occupancy", "occupancy"), ("info", "ros")):
            if key in value:
                return tag
        return "cells"
    return None


MapSpec = Annotated[
    Annotated[BuiltinMap, Tag("builtin")]
    | Annotated[CellListMap, Tag("cells")]
    | Annotated[OccupancyMap, Tag("occupancy")]
    | Annotated[RosOccupancyGrid, Tag("ros")],
    Discriminator(_map_kind),
]


class CurveOptions(Strict):
    """The curve: its size and how densely it is sampled."""

    method: Literal["bezier", "cubic_segments"] = Field(
        "bezier", description="one high-degree Bezier curve, or the paper's cubic segments [26]"
    )
    control_points: int = Field(7, ge=3, description="n + 1 control points (paper: 7)")
    waypoints: int = Field(5, ge=1, le=50, description="way points of the cubic-segments method")
    samples: int = Field(1001, ge=2, le=100_001, description="samples of the returned path")
    search_samples: int | None = Field(
        None, ge=16, le=10_001, description="samples during the search (256; paper method 1001)"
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
    seed: int | None = Field(None, ge=0, le=2**63 - 1, description="echoed in the result")
    options: dict[str, Any] = Field(default_factory=dict, description="algorithm options")


class Weights(Strict):
    """Eq. 10 weights and the obstacle penalty ratio (paper: 1, 10000, 1000, 30)."""

    length: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 1.0
    curvature: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 10000.0
    curvature_derivative: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 1000.0
    penalty_ratio: Annotated[float, Field(ge=1, allow_inf_nan=False)] = 30.0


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
    inflation_radius: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 0.0


class KinematicsOptions(Strict):
    """Differential drive: wheel speeds along the path (Eqs. 6-8, usual form of Eq. 6)."""

    wheel_base: Positive
    speed: Positive
    max_wheel_speed: Positive | None = None


PAPER_CASE_I = {
    "map": {"builtin": "paper_fig3"},
    "start": {"x": 5, "y": 5},
    "goal": {"x": 155, "y": 155},
    "optimizer": {"seed": 1},
}
PAPER_CASE_II = {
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
    start: Point
    goal: Point
    curve: CurveOptions = Field(default_factory=CurveOptions)
    optimizer: OptimizerOptions = Field(default_factory=OptimizerOptions)
    weights: Weights = Field(default_factory=Weights)
    search: SearchOptions = Field(default_factory=SearchOptions)
    initial_control_points: list[Point] | None = Field(
        None, min_length=2, description="warm start, e.g. the previous plan's control points"
    )
    kinematics: KinematicsOptions | None = None
    time_budget_s: Positive | None = Field(None, description="stop with the best curve so far")


class BenchmarkRequest(Strict):
    """A benchmark-suite run (defaults: a quick preset; the paper's protocol is allowed)."""

    model_config = ConfigDict(
        extra="forbid",
        allow_inf_nan=False,
        strict=True,
        json_schema_extra={
            "examples": [
                {"algorithms": ["improved_pso", "pso_ldiw"], "functions": ["sphere"], "seed": 1},
                {"preset": "paper"},
            ]
        },
    )

    preset: Literal["quick", "paper"] | None = Field(
        None, description="quick: S=20, D=10, 500 iterations, 5 repetitions; paper: Table II"
    )
    algorithms: list[AlgorithmName] | None = Field(None, min_length=1)
    functions: list[FunctionName] | None = Field(None, min_length=1)
    swarm_size: int | None = Field(None, ge=2, le=1000)
    dimension: int | None = Field(None, ge=2, le=1000)
    iterations: int | None = Field(None, ge=1, le=1_000_000)
    repetitions: int | None = Field(None, ge=1, le=1000)
    seed: int = Field(0, ge=0, le=2**63 - 1)
    options: dict[AlgorithmName, dict[str, Any]] = Field(default_factory=dict)

    @field_validator("algorithms", "functions")
    @classmethod
    def _unique(cls, value: list[str] | None) -> list[str] | None:
        if value is not None and len(set(value)) != len(value):
            raise ValueError("names must not repeat")
        return value


class Progress(BaseModel):
    """Where a running job is."""

    iteration: int = 0
    iterations: int = 0
    best_cost: float | None = None
    attempt: int | None = None
    attempts: int | None = None
    cells_done: int | None = None
    cells: int | None = None


class Cost(BaseModel):
    """J of Eq. 10 for the returned curve and each of its terms."""

    total: float
    length: float
    max_curvature: float
    max_curvature_derivative: float
    weighted_length: float
    weighted_curvature: float
    weighted_curvature_derivative: float
    penalty: float
    infeasible_length: float
    infeasible_samples: int


class Path(BaseModel):
    """The sampled path: curve parameter, position, arc length and heading (radians)."""

    t: list[float]
    x: list[float]
    y: list[float]
    s: list[float]
    heading: list[float]


class Violation(BaseModel):
    t_start: float
    t_end: float
    cell: int = Field(description="blocked cell number, -1 for the map edge")


class Wheels(BaseModel):
    """Speeds along the path samples (map units per second, rad/s)."""

    speed: list[float]
    angular_velocity: list[float]
    left_wheel: list[float]
    right_wheel: list[float]
    reduced: list[bool]


class PlanResult(BaseModel):
    """A planned path. ``status`` is the planning outcome; ``feasible`` the exact verdict."""

    status: Literal["succeeded", "infeasible", "stopped", "time_budget_exhausted"]
    message: str
    feasible: bool
    control_points: list[list[float]]
    path: Path
    curvature: list[float]
    curvature_derivative: list[float] = Field(description="d kappa / dt, aligned with path.t")
    curvature_derivative_ds: list[float] = Field(description="d kappa / ds")
    cost: Cost
    violations: list[Violation]
    min_clearance: float | None = Field(description="distance to the nearest blocked cell")
    max_curvature: float
    within_curvature_limit: bool
    history: list[float] = Field(description="best search cost per iteration")
    seed: int
    algorithm: str
    method: str
    iterations: int
    elapsed_s: float
    attempts: list[AttemptReport]
    grid_path: list[int]
    segments: list[list[list[float]]] | None = None
    joint_curvature_jumps: list[float] | None = None
    wheels: Wheels | None = None


class JobError(BaseModel):
    reason: str


class JobBase(BaseModel):
    id: str
    kind: Literal["plan", "benchmark"]
    status: JobStatus
    progress: Progress
    created_at: float
    started_at: float | None = None
    finished_at: float | None = None
    attempts: int = Field(0, description="times a worker started this job")
    error: JobError | None = None


class PlanJob(JobBase):
    """A plan job; ``result`` once it has succeeded."""

    result: PlanResult | None = None


class BenchmarkJob(JobBase):
    """A benchmark job; ``result`` once it has succeeded."""

    result: SuiteResult | None = None


class JobSummary(JobBase):
    """A job without its result (for listings)."""


class JobList(BaseModel):
    items: list[JobSummary]
    limit: int
    offset: int
    total: int
    next: str | None = None


class ValidatedPlan(BaseModel):
    """The normalised request and its derived sizes (``validate_only=true``)."""

    request: dict[str, Any]
    cells: int
    dimensions: int
    evaluations: int
    work: int = Field(description="swarm_size x iterations x search_samples x max_attempts")


class ValidatedBenchmark(BaseModel):
    request: dict[str, Any]
    cells: int
    work: int


class MapCase(BaseModel):
    start: Point
    goal: Point


class MapInfo(BaseModel):
    name: str
    description: str
    width: int
    height: int
    cell_size: float
    blocked: list[int]
    cases: dict[str, MapCase]


class AlgorithmInfo(BaseModel):
    name: str
    title: str
    reference: str
    reconstructed: bool
    defaults: dict[str, Any]


class Health(BaseModel):
    status: str
    checks: dict[str, str] = Field(default_factory=dict)
