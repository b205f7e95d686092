"""Job, benchmark and catalogue models of the API; plan requests and results are the core's.

The plan's JSON contract (``PlanRequest``, ``PlanResult``) lives in
:mod:`planner_core.contract`, so the CLI and the API share it; this module adds what only the
service has.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Discriminator, Field, Tag, field_validator

from planner_core import FUNCTIONS
from planner_core.contract import (
    AlgorithmName,
    CellListMap,
    OccupancyMap,
    PlanResult,
    Point,
    RosCostmap,
    RosOccupancyGrid,
    Strict,
    finite_or_null,
)
from planner_core.optimize.suite import SuiteResult

FunctionName = Literal["sphere", "rosenbrock", "penalized_1", "schwefel_2_21"]
JobStatus = Literal["queued", "running", "succeeded", "failed", "cancelled"]

assert set(FunctionName.__args__) == set(FUNCTIONS)  # type: ignore[attr-defined]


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


class RunningCell(BaseModel):
    """A benchmark cell on a worker."""

    algorithm: str
    function: str
    iteration: int
    iterations: int
    worker: str | None = Field(None, description="the worker running it (pid, Dask address)")


class Progress(BaseModel):
    """Where a running job is; a benchmark's ``iteration`` is its oldest running cell's."""

    iteration: int = 0
    iterations: int = 0
    best_cost: float | None = None
    attempt: int | None = None
    attempts: int | None = None
    cells_done: int | None = None
    cells: int | None = None
    running_cells: list[RunningCell] | None = Field(
        None, description="benchmarks: the cells running now, oldest first"
    )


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


Suite = finite_or_null(SuiteResult)


class BenchmarkJob(JobBase):
    """A benchmark job; ``result`` once it has succeeded (null where a value is not finite)."""

    result: Suite | None = None  # type: ignore[valid-type]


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
    dimensions: int | None = Field(
        description="free parameters of the first attempt's particle (end conditions "
        "included); null where the curve's size follows the grid route (composite, auto)"
    )
    evaluations: int
    work: int = Field(description="swarm_size x iterations x search_samples x max_attempts")


class ValidatedBenchmark(BaseModel):
    """The normalised request, its size, and its estimated and allowed wall time."""

    request: dict[str, Any]
    cells: int
    work: int
    estimated_s: float = Field(description="on the workers there are now")
    time_limit_s: float = Field(description="the job fails when it runs longer")


def _upload_kind(value: Any) -> str:
    if isinstance(value, dict):
        for key, tag in (("occupancy", "occupancy"), ("info", "ros"), ("metadata", "costmap")):
            if key in value:
                return tag
    return "cells"


MapUpload = Annotated[
    Annotated[CellListMap, Tag("cells")]
    | Annotated[OccupancyMap, Tag("occupancy")]
    | Annotated[RosOccupancyGrid, Tag("ros")]
    | Annotated[RosCostmap, Tag("costmap")],
    Discriminator(_upload_kind),
]


class MapCase(BaseModel):
    start: Point
    goal: Point


class MapInfo(BaseModel):
    """A built-in or a stored map; ``map`` is what a plan request puts in its ``map`` field."""

    kind: Literal["builtin", "stored"]
    map: dict[str, str] = Field(description='{"builtin": name} or {"id": id}')
    id: str | None = Field(None, description="stored maps: the content hash of the grid")
    name: str | None
    description: str
    width: int
    height: int
    cell_size: float
    origin: Point
    blocked_cells: int
    image: str = Field(
        description="where to GET the map as a PNG, a pixel per cell, north up: occupied "
        "black (0), free white (254; 255 for stored maps), unknown grey (205, built-in maps)"
    )
    cases: dict[str, MapCase] = Field(
        default_factory=dict, description="built-in maps: reference start and goal"
    )
    robot_radius: float | None = Field(
        None, description="built-in maps: the robot radius the cases are planned with, map units"
    )
    credit: str | None = Field(None, description="built-in maps: where the map is from, licence")
    source: str | None = Field(
        None, description="stored maps: the form it came in (cells, occupancy, ros, map_server)"
    )
    bytes: int | None = Field(None, description="stored maps: size of the stored grid")
    created_at: float | None = None


class AlgorithmInfo(BaseModel):
    name: str
    title: str
    reference: str
    reconstructed: bool
    defaults: dict[str, Any]


class Health(BaseModel):
    status: str
    checks: dict[str, str] = Field(default_factory=dict)
