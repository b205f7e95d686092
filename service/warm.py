"""Replanning: a plan request's ``warm_start.plan_id`` resolved to that plan's curve.

The lookup happens once, in the API process, when the job is submitted: the queued job then
carries the previous curve itself (``{"method", "control_points", "knots"}``), so it runs the
same after a restart, on any worker, whether or not the previous job is kept.
"""

from __future__ import annotations

from planner_core.contract import PlanRequest, WarmStartCurve, WarmStartPlan
from service.problems import ProblemError
from service.stores.base import JobStore


def resolve_warm_start(body: PlanRequest, store: JobStore) -> PlanRequest:
    """``body`` with a ``warm_start`` plan id replaced by that plan's curve.

    Raises:
        ProblemError: 422 naming ``body.warm_start.plan_id`` when no succeeded plan job has
            that id.
    """
    warm = body.warm_start
    if not isinstance(warm, WarmStartPlan):
        return body
    record = store.get(warm.plan_id, "plan")
    if record is None or record.status != "succeeded" or record.result is None:
        state = "no such plan job" if record is None else f"the plan job is {record.status}"
        detail = f"warm_start.plan_id {warm.plan_id!r} names no succeeded plan ({state})"
        raise ProblemError(
            422,
            "invalid-warm-start",
            "Invalid request",
            detail,
            invalid=[("body.warm_start.plan_id", detail)],
        )
    result = record.result
    curve = WarmStartCurve.model_validate(
        {
            "method": result["method"],
            "control_points": result["control_points"],
            "knots": result.get("knots"),
        }
    )
    return body.model_copy(update={"warm_start": curve})
