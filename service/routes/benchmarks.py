"""``/v1/benchmarks``: benchmark-suite jobs (the paper's Table II)."""

from __future__ import annotations

from fastapi import APIRouter, Depends, Response
from fastapi.concurrency import run_in_threadpool
from sse_starlette import EventSourceResponse

from service.convert import Submission, benchmark_submission
from service.deps import (
    ManagerDep,
    SettingsDep,
    StoreDep,
    require_api_key,
    require_json,
)
from service.jobs import JobManager
from service.models import BenchmarkJob, BenchmarkRequest, JobList, ValidatedBenchmark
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

router = APIRouter(
    prefix="/v1/benchmarks", tags=["benchmarks"], dependencies=[Depends(require_api_key)]
)
BENCHMARKS = JobRoutes("benchmark", "/v1/benchmarks", BenchmarkJob)


def check_benchmark(body: BenchmarkRequest, settings: Settings, manager: JobManager) -> Submission:
    """Normalise a benchmark request into its job spec, sized for the workers there are."""
    return benchmark_submission(body, settings, manager.capacity)


@router.post(
    "",
    status_code=202,
    response_model=BenchmarkJob,
    response_model_exclude_unset=True,
    operation_id="createBenchmark",
    summary="Queue a benchmark job",
    dependencies=[Depends(require_json)],
    responses=create_responses(ValidatedBenchmark),
)
async def create_benchmark(
    body: BenchmarkRequest,
    settings: SettingsDep,
    manager: ManagerDep,
    response: Response,
    validate_only: ValidateOnly = False,
    idempotency_key: IdempotencyKey = None,
) -> BenchmarkJob | Response:
    submission = await run_in_threadpool(check_benchmark, body, settings, manager)
    return BENCHMARKS.submit(
        body, submission, settings, manager, validate_only, idempotency_key, response
    )


@router.get(
    "",
    response_model=JobList,
    operation_id="listBenchmarks",
    summary="List benchmark jobs, newest first",
    responses=LIST_RESPONSES,
)
async def list_benchmarks(
    store: StoreDep, limit: Limit = 20, offset: Offset = 0, status: StatusFilter = None
) -> JobList:
    return BENCHMARKS.page(store, limit, offset, status)


@router.get(
    "/{job_id}",
    response_model=BenchmarkJob,
    response_model_exclude_unset=True,
    operation_id="getBenchmark",
    summary="Read a benchmark job (and its result once it has succeeded)",
    responses=READ_RESPONSES,
)
async def get_benchmark(
    job_id: JobId, store: StoreDep, manager: ManagerDep, response: Response, wait: Wait = 0.0
) -> BenchmarkJob | Response:
    return await BENCHMARKS.read(store, manager, job_id, wait, response)


@router.delete(
    "/{job_id}",
    status_code=202,
    response_model=BenchmarkJob,
    response_model_exclude_unset=True,
    operation_id="cancelBenchmark",
    summary="Cancel a queued or running benchmark job",
    responses=CANCEL_RESPONSES,
)
async def cancel_benchmark(
    job_id: JobId, store: StoreDep, manager: ManagerDep, response: Response
) -> BenchmarkJob | Response:
    return BENCHMARKS.cancel(store, manager, job_id, response)


@router.get(
    "/{job_id}/events",
    operation_id="streamBenchmarkEvents",
    summary="Server-sent events of a benchmark job's progress until it ends",
    response_class=EventSourceResponse,
    responses=EVENTS_RESPONSES,
)
async def stream_benchmark_events(
    job_id: JobId, store: StoreDep, settings: SettingsDep, last_event_id: LastEventId = None
) -> Response:
    return BENCHMARKS.events(store, settings, job_id, last_event_id)
