"""``/v1/plans``: planning jobs (the ROS path of a plan is in :mod:`service.routes.ros`)."""

from __future__ import annotations

from fastapi import APIRouter, Depends, Response
from fastapi.concurrency import run_in_threadpool
from sse_starlette import EventSourceResponse

from planner_core.contract import PlanRequest
from service.catalogue import MapCatalogue
from service.convert import Submission, plan_submission
from service.deps import (
    CatalogueDep,
    ManagerDep,
    SettingsDep,
    StoreDep,
    require_api_key,
    require_json,
)
from service.jobs import JobManager
from service.models import JobList, PlanJob, ValidatedPlan
from service.routes.jobs import (
    CANCEL_RESPONSES,
    EVENTS_RESPONSES,
    LIST_RESPONSES,
    READ_RESPONSES,
    IdempotencyKey,
    JobId,
    JobRoutes,
    LastEventId,
    Limit,
    Offset,
    StatusFilter,
    ValidateOnly,
    Wait,
    create_responses,
)
from service.settings import Settings
from service.warm import resolve_warm_start

router = APIRouter(prefix="/v1/plans", tags=["plans"], dependencies=[Depends(require_api_key)])
PLANS = JobRoutes("plan", "/v1/plans", PlanJob)


def check_plan(
    body: PlanRequest, settings: Settings, manager: JobManager, catalogue: MapCatalogue
) -> Submission:
    """Check a plan request fully into its job spec (stored maps resolved by the catalogue, a
    previous plan named by ``warm_start.plan_id`` by the job store)."""
    body = resolve_warm_start(body, manager.store)
    submission = plan_submission(body, settings, catalogue)
    if submission.inline_map is None and submission.map_id is not None:
        catalogue.measure(submission.map_id)
    return submission


@router.post(
    "",
    status_code=202,
    response_model=PlanJob,
    response_model_exclude_unset=True,
    operation_id="createPlan",
    summary="Queue a plan job",
    dependencies=[Depends(require_json)],
    responses=create_responses(ValidatedPlan),
)
async def create_plan(
    body: PlanRequest,
    settings: SettingsDep,
    manager: ManagerDep,
    catalogue: CatalogueDep,
    response: Response,
    validate_only: ValidateOnly = False,
    idempotency_key: IdempotencyKey = None,
) -> PlanJob | Response:
    submission = await run_in_threadpool(check_plan, body, settings, manager, catalogue)
    return PLANS.submit(
        body, submission, settings, manager, validate_only, idempotency_key, response
    )


@router.get(
    "",
    response_model=JobList,
    operation_id="listPlans",
    summary="List plan jobs, newest first",
    responses=LIST_RESPONSES,
)
async def list_plans(
    store: StoreDep, limit: Limit = 20, offset: Offset = 0, status: StatusFilter = None
) -> JobList:
    return PLANS.page(store, limit, offset, status)


@router.get(
    "/{job_id}",
    response_model=PlanJob,
    response_model_exclude_unset=True,
    operation_id="getPlan",
    summary="Read a plan job (and its result once it has succeeded)",
    responses=READ_RESPONSES,
)
async def get_plan(
    job_id: JobId, store: StoreDep, manager: ManagerDep, response: Response, wait: Wait = 0.0
) -> PlanJob | Response:
    return await PLANS.read(store, manager, job_id, wait, response)


@router.delete(
    "/{job_id}",
    status_code=202,
    response_model=PlanJob,
    response_model_exclude_unset=True,
    operation_id="cancelPlan",
    summary="Cancel a queued or running plan job",
    responses=CANCEL_RESPONSES,
)
async def cancel_plan(
    job_id: JobId, store: StoreDep, manager: ManagerDep, response: Response
) -> PlanJob | Response:
    return PLANS.cancel(store, manager, job_id, response)


@router.get(
    "/{job_id}/events",
    operation_id="streamPlanEvents",
    summary="Server-sent events of a plan job's progress until it ends",
    response_class=EventSourceResponse,
    responses=EVENTS_RESPONSES,
)
async def stream_plan_events(
    job_id: JobId, store: StoreDep, settings: SettingsDep, last_event_id: LastEventId = None
) -> Response:
    return PLANS.events(store, settings, job_id, last_event_id)
