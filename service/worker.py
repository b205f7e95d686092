"""What runs in a worker process: one plan or benchmark job, reporting progress to the store.

A worker checks the job's time limit at every iteration, and with every progress write (at
most every ``REPORT_EVERY_S`` seconds) whether the job was cancelled, so an overdue job stops
at its next iteration and a cancelled one within ``REPORT_EVERY_S`` of the request.
"""

from __future__ import annotations

import os
import time
from typing import Any

from planner_core.planner import NoPathError, PlanningError, PlanProgress, plan
from planner_core.schema import Limits, PlanRequest, plan_result_json, prepare_plan
from planner_core.suite import (
    CellProgress,
    CellResult,
    SuiteResult,
    run_cell,
    run_suite,
    suite_cells,
)
from service.channels import DASK, LOCAL, Channel, open_channel
from service.convert import benchmark_result_json

REPORT_EVERY_S = 0.1


class _Reporter:
    """Throttled progress writer that also answers "should I stop?"."""

    def __init__(self, store: Channel, deadline: float) -> None:
        self.store = store
        self.deadline = deadline
        self.last = 0.0
        self.cancelled = False
        self.timed_out = False

    def __call__(self, progress: dict[str, Any], final: bool = False) -> bool:
        now = time.monotonic()
        if now >= self.deadline:
            self.timed_out = True
            return True
        if final or now - self.last >= REPORT_EVERY_S:
            self.last = now
            self.cancelled = self.store.progress(progress)
        return self.cancelled


def run_job(
    job_id: str,
    kind: str,
    payload: dict[str, Any],
    db_path: str,
    timeout_s: float,
    channel: str = LOCAL,
) -> dict[str, Any]:
    """Run one job; returns ``{"status": ..., "result" | "error": ...}`` for the manager.

    ``payload`` is what the API validated: for a plan ``{"request", "max_cells",
    "max_control_points", "max_plan_work"}``, for a benchmark the normalised suite arguments.
    ``channel`` says how progress and cancellation travel (:mod:`service.channels`).
    """
    store = open_channel(channel, db_path, job_id)
    try:
        store.started(os.getpid())
        reporter = _Reporter(store, time.monotonic() + timeout_s)
        if kind == "plan":
            outcome = _run_plan(payload, reporter)
        elif channel == DASK:
            outcome = _run_benchmark_on_cluster(payload, reporter)
        else:
            outcome = _run_benchmark(payload, reporter)
        if reporter.timed_out:
            return {"status": "failed", "error": f"job time limit of {timeout_s:g} s exceeded"}
        if reporter.cancelled:
            return {"status": "cancelled", "error": "cancelled on request"}
        return outcome
    finally:
        store.close()


def _run_plan(payload: dict[str, Any], report: _Reporter) -> dict[str, Any]:
    request = PlanRequest.model_validate(payload["request"])
    limits = Limits(payload["max_cells"], payload["max_control_points"], payload["max_plan_work"])
    prepared = prepare_plan(request, limits)
    settings = prepared.settings

    def callback(progress: PlanProgress) -> bool:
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
        result = plan(prepared.grid, prepared.start, prepared.goal, settings, callback)
    except (NoPathError, PlanningError) as exc:
        return {"status": "failed", "error": str(exc)}
    report(
        {
            "iteration": result.iterations,
            "iterations": settings.iterations,
            "best_cost": result.cost["total"],
            "attempt": len(result.attempts),
            "attempts": settings.max_attempts,
        },
        final=True,
    )
    return {"status": "succeeded", "result": plan_result_json(result, request.kinematics)}


def _run_benchmark(payload: dict[str, Any], report: _Reporter) -> dict[str, Any]:
    arguments = {k: v for k, v in payload.items() if k not in ("cells", "work")}

    def progress(done: int, total: int, info: CellProgress) -> bool:
        return report(
            {
                "iteration": info.iteration,
                "iterations": info.iterations,
                "cells_done": done,
                "cells": total,
            }
        )

    result = run_suite(progress=progress, **arguments)
    return {"status": "succeeded", "result": benchmark_result_json(result)}


def _run_benchmark_on_cluster(payload: dict[str, Any], report: _Reporter) -> dict[str, Any]:
    """The suite's cells as separate Dask tasks, so more workers finish a benchmark sooner."""
    from distributed import as_completed, worker_client

    arguments = {k: v for k, v in payload.items() if k not in ("cells", "work")}
    specs = suite_cells(**arguments)
    started = time.monotonic()
    results: list[CellResult] = []
    status = "succeeded"
    with worker_client(separate_thread=True) as client:
        futures = client.map(run_cell, specs, pure=False)
        for future in as_completed(futures):
            results.append(future.result())
            progress = {
                "iteration": 0,
                "iterations": 0,
                "cells_done": len(results),
                "cells": len(specs),
            }
            if report(progress, final=len(results) == len(specs)):
                client.cancel(futures)
                status = "stopped"
                break
    order = {(s.algorithm, s.function): i for i, s in enumerate(specs)}
    results.sort(key=lambda cell: order[(cell.algorithm, cell.function)])
    suite = SuiteResult(
        results,
        arguments["swarm_size"],
        arguments["dimension"],
        arguments["iterations"],
        arguments["repetitions"],
        arguments["seed"],
        time.monotonic() - started,
        status,
    )
    return {"status": "succeeded", "result": benchmark_result_json(suite)}
