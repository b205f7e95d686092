"""JSON models to planner_core calls and back; all request checks that need the core."""

from __future__ import annotations

import math
from dataclasses import asdict, replace
from typing import Any

import numpy as np

from planner_core.cost import CostWeights
from planner_core.grid_map import BUILTIN_MAPS, GridMap, MapError
from planner_core.kinematics import wheel_profile
from planner_core.optimize import ALGORITHMS
from planner_core.planner import (
    PlanningError,
    PlanResult,
    PlanSettings,
    check_settings,
    validate_endpoints,
)
from planner_core.suite import PAPER_PROTOCOL, QUICK_PRESET, SuiteResult, suite_cells
from service.models import BenchmarkRequest, PlanRequest
from service.problems import ProblemError
from service.settings import Settings


def build_map(request: PlanRequest, max_cells: int) -> GridMap:
    """The request's map as a GridMap; ProblemError 413/422 naming the field otherwise."""
    spec = request.map.model_dump()
    try:
        if "builtin" in spec:
            return BUILTIN_MAPS[spec["builtin"]].grid
        if "occupancy" in spec:
            rows = spec["occupancy"]
            if len(rows) * max((len(r) for r in rows), default=0) > max_cells:
                raise MapError(f"map has more than {max_cells} cells", "map.cells")
            return GridMap.from_occupancy(rows, spec["cell_size"], max_cells=max_cells)
        if "info" in spec:
            return GridMap.from_occupancy_grid(
                spec,
                occupied_threshold=spec["occupied_threshold"],
                unknown_is_blocked=spec["unknown_is_blocked"],
                max_cells=max_cells,
            )
        return GridMap.from_blocked_cells(
            spec["width"], spec["height"], spec["cell_size"], spec["blocked"], max_cells=max_cells
        )
    except MapError as exc:
        if exc.field == "map.cells":
            raise ProblemError(
                413, "too-large", "Request too large", str(exc), limit=f"max_cells={max_cells}"
            ) from exc
        field = "body.map" if exc.field in ("map", "cells") else f"body.map.{exc.field}"
        raise ProblemError(
            422, "invalid-map", "Invalid map", str(exc), invalid=[(field, str(exc))]
        ) from exc


def plan_settings(request: PlanRequest) -> PlanSettings:
    """PlanSettings for a request (the paper method when ``search.paper_method``)."""
    curve, opt, search = request.curve, request.optimizer, request.search
    base = PlanSettings.paper() if search.paper_method else PlanSettings()
    overrides: dict[str, Any] = {
        "method": curve.method,
        "control_points": curve.control_points,
        "waypoints": curve.waypoints,
        "samples": curve.samples,
        "curvature_derivative": curve.curvature_derivative,
        "max_curvature": curve.max_curvature,
        "swarm_size": opt.swarm_size,
        "iterations": opt.iterations,
        "algorithm": opt.algorithm,
        "algorithm_options": dict(opt.options),
        "seed": opt.seed,
        "weights": CostWeights(**request.weights.model_dump()),
        "inflation_radius": search.inflation_radius,
        "time_budget_s": request.time_budget_s,
    }
    if curve.search_samples is not None:
        overrides["search_samples"] = curve.search_samples
    optional = ("initialization", "grid_fraction", "max_attempts", "degree_step", "clearance")
    for name in (*optional, "penalty_growth"):
        value = getattr(search, name)
        if value is not None:
            overrides[name] = value
    if search.bounds_margin is not None:
        overrides["bounds_margin"] = search.bounds_margin
    if request.initial_control_points is not None:
        overrides["initial_control_points"] = tuple(
            (p.x, p.y) for p in request.initial_control_points
        )
    return replace(base, **overrides)


def plan_work(settings: PlanSettings) -> int:
    """``swarm_size x iterations x search_samples x max_attempts``: the size of a plan job."""
    pieces = settings.waypoints + 2 if settings.method == "cubic_segments" else 1
    return (
        settings.swarm_size
        * settings.iterations
        * settings.search_samples
        * pieces
        * settings.max_attempts
    )


def validate_plan(request: PlanRequest, config: Settings) -> tuple[GridMap, PlanSettings, int]:
    """Everything a plan job needs checked before it is queued; ProblemError when not."""
    settings = plan_settings(request)
    limit = config.max_control_points
    if settings.method == "bezier" and settings.control_points > limit:
        raise ProblemError(
            422,
            "limit",
            "Request over a limit",
            f"curve.control_points {settings.control_points} is over the limit of {limit}",
            invalid=[("body.curve.control_points", f"must be <= {limit}")],
            limit=f"max_control_points={limit}",
        )
    settings = replace(settings, max_control_points=limit)
    work = plan_work(settings)
    if work > config.max_plan_work:
        raise ProblemError(
            413,
            "too-large",
            "Request too large",
            f"swarm_size x iterations x search_samples x attempts = {work} is over the limit "
            f"of {config.max_plan_work}",
            limit=f"max_plan_work={config.max_plan_work}",
        )
    grid = build_map(request, config.max_cells)
    try:
        check_settings(settings, grid)
        validate_endpoints(
            grid.inflate(settings.inflation_radius),
            (request.start.x, request.start.y),
            (request.goal.x, request.goal.y),
        )
    except PlanningError as exc:
        field = exc.field if exc.field in ("start", "goal") else _settings_field(exc.field)
        raise ProblemError(
            422, "invalid-plan", "Invalid request", str(exc), invalid=[(f"body.{field}", str(exc))]
        ) from exc
    except MapError as exc:
        raise ProblemError(
            422,
            "invalid-map",
            "Invalid map",
            str(exc),
            invalid=[("body.search.inflation_radius", str(exc))],
        ) from exc
    return grid, settings, work


_FIELD_GROUPS = {
    "control_points": "curve",
    "waypoints": "curve",
    "samples": "curve",
    "search_samples": "curve",
    "method": "curve",
    "swarm_size": "optimizer",
    "iterations": "optimizer",
    "algorithm": "optimizer",
    "algorithm_options": "optimizer",
}


def _settings_field(name: str) -> str:
    if name == "algorithm_options":
        return "optimizer.options"
    return f"{_FIELD_GROUPS.get(name, 'search')}.{name}"


def plan_result_json(result: PlanResult, request: PlanRequest) -> dict[str, Any]:
    """The API's result object for a PlanResult."""

    def floats(values: np.ndarray) -> list[float]:
        return [float(v) if math.isfinite(v) else 0.0 for v in np.asarray(values, dtype=float)]

    body: dict[str, Any] = {
        "status": result.status,
        "message": result.message,
        "feasible": result.feasible,
        "control_points": result.control_points.tolist(),
        "path": {
            "t": floats(result.t),
            "x": floats(result.x),
            "y": floats(result.y),
            "s": floats(result.s),
            "heading": floats(result.heading),
        },
        "curvature": floats(result.curvature),
        "curvature_derivative": floats(result.curvature_derivative),
        "curvature_derivative_ds": floats(result.curvature_derivative_ds),
        "cost": {k: (v if math.isfinite(v) else 1e308) for k, v in result.cost.items()},
        "violations": [{"t_start": a, "t_end": b, "cell": c} for a, b, c in result.violations],
        "min_clearance": result.min_clearance if math.isfinite(result.min_clearance) else None,
        "max_curvature": result.max_curvature,
        "within_curvature_limit": result.within_curvature_limit,
        "history": floats(result.history),
        "seed": result.seed,
        "algorithm": result.algorithm,
        "method": result.method,
        "iterations": result.iterations,
        "elapsed_s": result.elapsed_s,
        "attempts": [asdict(a) for a in result.attempts],
        "grid_path": result.grid_path,
        "segments": None if result.segments is None else result.segments.tolist(),
        "joint_curvature_jumps": None
        if result.joint_curvature_jumps is None
        else floats(result.joint_curvature_jumps),
        "wheels": None,
    }
    if request.kinematics is not None:
        k = request.kinematics
        wheels = wheel_profile(result.curvature, k.wheel_base, k.speed, k.max_wheel_speed)
        body["wheels"] = {
            "speed": floats(wheels.speed),
            "angular_velocity": floats(wheels.angular_velocity),
            "left_wheel": floats(wheels.left_wheel),
            "right_wheel": floats(wheels.right_wheel),
            "reduced": wheels.reduced.tolist(),
        }
    return body


def benchmark_spec(request: BenchmarkRequest, config: Settings) -> dict[str, Any]:
    """Normalised suite arguments; ProblemError for unknown options or an oversized run."""
    preset = dict(PAPER_PROTOCOL if request.preset == "paper" else QUICK_PRESET)
    for key in ("swarm_size", "dimension", "iterations", "repetitions"):
        value = getattr(request, key)
        if value is not None:
            preset[key] = value
    algorithms = list(request.algorithms or ALGORITHMS)
    arguments = {
        "algorithms": algorithms,
        "functions": list(request.functions) if request.functions else None,
        "seed": request.seed,
        "options": {k: dict(v) for k, v in request.options.items()},
        **preset,
    }
    try:
        cells = suite_cells(**arguments)
    except ValueError as exc:
        raise ProblemError(
            422,
            "invalid-benchmark",
            "Invalid request",
            str(exc),
            invalid=[("body.options", str(exc))],
        ) from exc
    work = (
        len(cells)
        * preset["swarm_size"]
        * preset["dimension"]
        * preset["iterations"]
        * preset["repetitions"]
    )
    if work > config.max_benchmark_work:
        raise ProblemError(
            413,
            "too-large",
            "Request too large",
            f"S x D x iterations x repetitions x cells = {work} is over the limit of "
            f"{config.max_benchmark_work}",
            limit=f"max_benchmark_work={config.max_benchmark_work}",
        )
    arguments["cells"] = len(cells)
    arguments["work"] = work
    return arguments


def benchmark_result_json(result: SuiteResult) -> dict[str, Any]:
    body = asdict(result)
    for cell in body["cells"]:
        cell["finals"] = [v if math.isfinite(v) else 1e308 for v in cell["finals"]]
        cell["curve"] = [v if math.isfinite(v) else 1e308 for v in cell["curve"]]
        for key in ("best", "mean", "std"):
            if not math.isfinite(cell[key]):
                cell[key] = 1e308
    return body
