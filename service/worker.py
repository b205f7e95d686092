"""What runs in a worker: one task, a plan or a benchmark cell, from its job spec.

The task's spec is all the worker reads (:mod:`service.specs`); the map comes from the
worker's :class:`~service.catalogue.GridCache` by id, or on a miss from the job store (local
workers) or with the task (Dask workers). A worker checks the time limit at every iteration,
and with every progress report (at most every ``REPORT_EVERY_S`` seconds) whether it was asked
to stop, so an overdue task stops at its next iteration and a cancelled one within
``REPORT_EVERY_S`` of the request.
"""

from __future__ import annotations

import logging
import time
from dataclasses import asdict
from typing import Any, Literal, Protocol

from planner_core.contract import PlanResult
from planner_core.maps import BUILTIN_MAPS, GridMap
from planner_core.optimize.suite import CellProgress, CellSpec, run_cell
from planner_core.planning import NoPathError, PlanningError, PlanProgress, plan
from service.backend import Outcome, Task
from service.catalogue import GridCache
from service.grid_codec import GridSource
from service.json_text import JsonText
from service.specs import PlanSpec, SpecError

REPORT_EVERY_S = 0.1

log = logging.getLogger("service.worker")


class Channel(Protocol):
    def progress(self, progress: dict[str, Any]) -> bool:
        """Publish progress; True when the task was asked to stop."""
        ...


class _Reporter:
    """Throttled progress that also answers "should I stop?" (cancelled or overdue)."""

    def __init__(self, channel: Channel, time_limit_s: float) -> None:
        self.channel = channel
        self.deadline = time.monotonic() + time_limit_s
        self.last_report = 0.0
        self.latest: dict[str, Any] = {}
        self.cancelled = False
        self.timed_out = False

    def __call__(self, progress: dict[str, Any], final: bool = False) -> bool:
        self.latest = progress
        now = time.monotonic()
        if now >= self.deadline:
            self.timed_out = True
            return True
        if final or now - self.last_report >= REPORT_EVERY_S:
            self.last_report = now
            self.cancelled = self.channel.progress(progress)
        return self.cancelled

    def outcome(self, result: dict[str, Any] | JsonText | None, map_cache: Any = None) -> Outcome:
        if self.timed_out:
            return Outcome("timed_out", progress=self.latest, map_cache=map_cache)
        if self.cancelled:
            return Outcome("cancelled", progress=self.latest, map_cache=map_cache)
        return Outcome("succeeded", result, progress=self.latest, map_cache=map_cache)


class WorkerGrids:
    """A worker's maps: built-ins, then its cache by id, then ``load`` on a miss."""

    def __init__(self, cache: GridCache) -> None:
        self.cache = cache

    def get(
        self, ref: dict[str, str], load: GridSource
    ) -> tuple[GridMap | None, Literal["hit", "miss"] | None]:
        if "builtin" in ref:
            return BUILTIN_MAPS[ref["builtin"]].grid, None
        map_id = ref["id"]
        grid = self.cache.get(map_id)
        if grid is not None:
            return grid, "hit"
        encoded = load(map_id)
        if encoded is None:
            return None, "miss"
        grid = encoded.grid()
        self.cache.put(map_id, grid)
        return grid, "miss"


def run_task(task: Task, channel: Channel, grids: WorkerGrids, load: GridSource) -> Outcome:
    """Run one task to its outcome; errors inside it become a failed outcome, not a crash."""
    reporter = _Reporter(channel, task.time_limit_s)
    try:
        if task.cell is None:
            return _run_plan(task, reporter, grids, load)
        return _run_cell(CellSpec(**task.spec), reporter)
    except SpecError as exc:
        return Outcome("failed", error=str(exc))
    except Exception as exc:  # a bug or a resource error inside the task: fail it, keep serving
        log.exception("task %s raised", task.key)
        return Outcome("failed", error=f"{type(exc).__name__}: {exc}")


def _run_plan(task: Task, report: _Reporter, grids: WorkerGrids, load: GridSource) -> Outcome:
    spec = PlanSpec.from_json(task.spec)
    grid, cached = grids.get(spec.map, load)
    if grid is None:
        return Outcome("failed", error=f"map {spec.map_id} is no longer stored")
    settings = spec.settings
    budget = [settings.iterations]  # the last swarm's iterations (the single curve's: 80 %)

    def callback(progress: PlanProgress) -> bool:
        budget[0] = progress.iterations
        return report(
            {
                "iteration": progress.iteration,
                "iterations": progress.iterations,
                "best_cost": progress.best_cost,
                "attempt": progress.attempt,
                "attempts": progress.attempts,
            }
        )

    try:
        result = plan(grid, spec.start, spec.goal, settings, callback)
    except (NoPathError, PlanningError) as exc:
        return Outcome("failed", error=str(exc), map_cache=cached)
    finally:
        if spec.map_id is not None:
            grids.cache.measure(spec.map_id)
    report(
        {
            "iteration": result.iterations,
            "iterations": budget[0],
            "best_cost": result.cost["total"],
            "attempt": len(result.attempts),
            "attempts": settings.max_attempts,
        },
        final=True,
    )
    if report.timed_out or report.cancelled:  # stopped: no result to build (and wait for)
        return report.outcome(None, cached)
    response = PlanResult.from_plan(result, spec.kinematics)
    return report.outcome(JsonText(response.model_dump_json()), cached)


def _run_cell(spec: CellSpec, report: _Reporter) -> Outcome:
    def progress(info: CellProgress) -> bool:
        return report(
            {
                "iteration": info.iteration,
                "iterations": info.iterations,
                "chunk": info.chunk,
                "chunks": info.chunks,
            }
        )

    cell = run_cell(spec, progress)
    return report.outcome(asdict(cell))
