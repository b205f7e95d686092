"""Benchmark requests to suite calls and back; plans go through :mod:`planner_core.schema`."""

from __future__ import annotations

from dataclasses import asdict
from typing import Any

from planner_core.optimize import ALGORITHMS
from planner_core.schema import (
    Limits,
    PlanRequest,
    PreparedPlan,
    RequestError,
    json_safe,
    prepare_plan,
)
from planner_core.suite import PAPER_PROTOCOL, QUICK_PRESET, SuiteResult, suite_cells
from service.models import BenchmarkRequest
from service.problems import ProblemError
from service.settings import Settings


def limits(config: Settings) -> Limits:
    """The service's size limits for a plan request."""
    return Limits(config.max_cells, config.max_control_points, config.max_plan_work)


def problem(exc: RequestError) -> ProblemError:
    """The problem+json answer to a request the core refused (413 over a limit, else 422)."""
    if exc.too_large:
        return ProblemError(413, "too-large", "Request too large", str(exc), limit=exc.limit)
    slug, title = (
        ("limit", "Request over a limit") if exc.limit else ("invalid-plan", "Invalid request")
    )
    if exc.field.startswith("body.map"):
        slug, title = "invalid-map", "Invalid map"
    return ProblemError(
        422, slug, title, str(exc), invalid=[(exc.field, str(exc))], limit=exc.limit
    )


def validate_plan(request: PlanRequest, config: Settings) -> PreparedPlan:
    """The checked plan request, or the problem+json error naming the field."""
    try:
        return prepare_plan(request, limits(config))
    except RequestError as exc:
        raise problem(exc) from exc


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
    """The suite's JSON, with null where a number is not finite."""
    body: dict[str, Any] = json_safe(asdict(result))
    return body
