"""``/v1/plans``: planning jobs."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel

from planner_core.schema import PlanRequest
from service.convert import validate_plan
from service.jobs import JobManager
from service.models import PlanJob, ValidatedPlan
from service.routes.jobs import build_router
from service.routes.ros import add_nav_path_route
from service.settings import Settings
from service.warm import resolve_warm_start


def validate(
    body: PlanRequest, settings: Settings, manager: JobManager
) -> tuple[dict[str, Any], BaseModel]:
    """Check a plan request fully; the worker payload and the validate_only answer."""
    body = resolve_warm_start(body, manager.store)
    prepared = validate_plan(body, settings)
    plan_settings, grid = prepared.settings, prepared.grid
    request = body.model_dump(mode="json")
    payload = {
        "request": request,
        "max_cells": settings.max_cells,
        "max_control_points": settings.max_control_points,
        "max_plan_work": settings.max_plan_work,
    }
    free = (
        plan_settings.waypoints
        if plan_settings.method == "cubic_segments"
        else plan_settings.control_points - 2
    )
    validated = ValidatedPlan(
        request=request,
        cells=grid.width * grid.height,
        dimensions=2 * free,
        evaluations=plan_settings.swarm_size * (plan_settings.iterations + 1),
        work=prepared.work,
    )
    return payload, validated


router = build_router(
    kind="plan",
    path="/v1/plans",
    noun="plan",
    request_model=PlanRequest,
    job_model=PlanJob,
    validated_model=ValidatedPlan,
    validate=validate,
)
add_nav_path_route(router)
