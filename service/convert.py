"""Requests to job specs (validated once, here), and the core's refusals to problem+json."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from planner_core import FUNCTIONS
from planner_core.contract import (
    BuiltinMap,
    Limits,
    MapResolver,
    PlanRequest,
    RequestError,
    StoredMap,
    prepare_plan,
)
from planner_core.optimize import ALGORITHMS
from planner_core.optimize.suite import PAPER_PROTOCOL, QUICK_PRESET
from planner_core.planning import first_encoding
from service.grid_codec import EncodedGrid
from service.jobs import benchmark_time_limit
from service.models import BenchmarkRequest
from service.problems import ProblemError
from service.settings import Settings
from service.specs import BenchmarkSpec, PlanSpec


@dataclass(frozen=True)
class Submission:
    """A checked request: the job spec, its sizes (``validate_only``), and its map.

    ``map_id`` is the stored map the job plans on; ``inline_map`` an inline map to store once
    under that id.
    """

    spec: dict[str, Any]
    sizes: dict[str, Any]
    map_id: str | None = None
    inline_map: EncodedGrid | None = field(default=None, repr=False)


def limits(config: Settings) -> Limits:
    """The service's size limits for a plan request."""
    return Limits(config.max_cells, config.max_control_points, config.max_plan_work)


def problem(exc: RequestError, field: str | None = None) -> ProblemError:
    """The problem+json answer to a request the core refused (413 over a limit, else 422).

    ``field`` renames the field at fault (a map uploaded on its own is ``body``, not
    ``body.map``).
    """
    if exc.too_large:
        return ProblemError(413, "too-large", "Request too large", str(exc), limit=exc.limit)
    slug, title = (
        ("limit", "Request over a limit") if exc.limit else ("invalid-plan", "Invalid request")
    )
    if exc.field.startswith("body.map"):
        slug, title = "invalid-map", "Invalid map"
    invalid = [(field or exc.field, str(exc))]
    return ProblemError(422, slug, title, str(exc), invalid=invalid, limit=exc.limit)


def plan_submission(request: PlanRequest, config: Settings, maps: MapResolver) -> Submission:
    """The plan's job spec; the problem+json error naming the field if it cannot be planned."""
    try:
        prepared = prepare_plan(request, limits(config), maps)
    except RequestError as exc:
        raise problem(exc) from exc
    inline = None
    reference: dict[str, str]
    if isinstance(request.map, BuiltinMap):
        reference = {"builtin": request.map.builtin}
    elif isinstance(request.map, StoredMap):
        reference = {"id": request.map.id}
    else:
        inline = EncodedGrid.of(prepared.grid)
        reference = {"id": inline.id}
    settings, grid = prepared.settings, prepared.grid
    spec = PlanSpec(reference, prepared.start, prepared.goal, settings, request.kinematics)
    encoding = first_encoding(grid, prepared.start, prepared.goal, settings)
    sizes = {
        "cells": grid.width * grid.height,
        "dimensions": None if encoding is None else encoding.dimension,
        "evaluations": settings.swarm_size * (settings.iterations + 1),
        "work": prepared.work,
    }
    return Submission(spec.to_json(), sizes, reference.get("id"), inline)


def benchmark_submission(request: BenchmarkRequest, config: Settings, workers: int) -> Submission:
    """The benchmark's job spec; ProblemError for unknown options, or a run over a limit.

    Two limits: the work (``max_benchmark_work``), and the estimated wall time on ``workers``
    (``benchmark_timeout_s``): a run that would not finish in time is refused now.
    """
    preset = dict(PAPER_PROTOCOL if request.preset == "paper" else QUICK_PRESET)
    for key in ("swarm_size", "dimension", "iterations", "repetitions"):
        value = getattr(request, key)
        if value is not None:
            preset[key] = value
    spec = BenchmarkSpec(
        algorithms=list(request.algorithms or ALGORITHMS),
        functions=list(request.functions or FUNCTIONS),
        seed=request.seed,
        options={k: dict(v) for k, v in request.options.items()},
        **preset,
    )
    try:
        cells = len(spec.cells())
    except ValueError as exc:
        raise ProblemError(
            422,
            "invalid-benchmark",
            "Invalid request",
            str(exc),
            invalid=[("body.options", str(exc))],
        ) from exc
    work = cells * spec.cell_work
    if work > config.max_benchmark_work:
        raise ProblemError(
            413,
            "too-large",
            "Request too large",
            f"S x D x iterations x repetitions x cells = {work} is over the limit of "
            f"{config.max_benchmark_work}",
            limit=f"max_benchmark_work={config.max_benchmark_work}",
        )
    estimate = spec.estimated_s(workers, config.benchmark_rate)
    if estimate > config.benchmark_timeout_s:
        per_worker = -(-cells // max(workers, 1))
        raise ProblemError(
            413,
            "too-long",
            "Request too large",
            f"the run is estimated at {estimate:.0f} s ({per_worker} cells per worker on "
            f"{workers} workers, S x D x iterations x repetitions = {spec.cell_work} per cell, "
            f"at {config.benchmark_rate:g} per worker-second), over the benchmark time limit "
            f"of {config.benchmark_timeout_s:g} s",
            limit=f"benchmark_timeout_s={config.benchmark_timeout_s:g}",
        )
    sizes = {
        "cells": cells,
        "work": work,
        "estimated_s": round(estimate, 1),
        "time_limit_s": benchmark_time_limit(spec, config, workers),
    }
    return Submission(spec.to_json(), sizes)
