"""The job routes, built once per job kind (plans and benchmarks share every behaviour)."""

import asyncio
import hashlib
import json
from collections.abc import AsyncIterator, Callable
from typing import Annotated, Any

from fastapi import APIRouter, Depends, Header, Path, Query, Request, Response
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import JSONResponse
from pydantic import BaseModel
from sse_starlette import EventSourceResponse, ServerSentEvent

from planner_core.contract import json_safe
from service.convert import Submission
from service.deps import (
    CatalogueDep,
    ManagerDep,
    SettingsDep,
    StoreDep,
    require_api_key,
    require_json,
)
from service.jobs import JobManager, NotAccepting, QueueFull
from service.maps import MapCatalogue
from service.models import JobList
from service.problems import PROBLEM_JSON, Problem, ProblemError
from service.settings import Settings
from service.store import TERMINAL, IdempotencyConflict, JobRecord, MapGone

MAX_WAIT_S = 30.0
EVENT_POLL_S = 0.2
EVENT_PING_S = 15.0

Validator = Callable[[Any, Settings, JobManager, MapCatalogue], Submission]

JobId = Annotated[str, Path(pattern=r"^[0-9a-f]{32}$", description="job id")]


def problem_doc(status: int, description: str) -> dict[str, Any]:
    """OpenAPI documentation of a problem+json response."""
    return {"model": Problem, "description": description, "content": {PROBLEM_JSON: {}}}


def job_json(record: JobRecord) -> dict[str, Any]:
    """The API's view of a stored job."""
    progress = json_safe(record.progress)
    return {
        "id": record.id,
        "kind": record.kind,
        "status": record.status,
        "progress": {"iteration": 0, "iterations": 0, **progress},
        "created_at": record.created_at,
        "started_at": record.started_at,
        "finished_at": record.finished_at,
        "attempts": record.attempts,
        "error": None if record.error is None else {"reason": record.error},
        "result": record.result,
    }


def build_router(
    *,
    kind: str,
    path: str,
    noun: str,
    request_model: type[BaseModel],
    job_model: type[BaseModel],
    validated_model: type[BaseModel],
    validate: Validator,
) -> APIRouter:
    """Create, list, get (with long-poll), cancel and stream one kind of job."""
    router = APIRouter(prefix=path, tags=[f"{noun}s"], dependencies=[Depends(require_api_key)])
    title = noun.capitalize()
    errors: dict[int | str, dict[str, Any]] = {
        401: problem_doc(401, "missing or wrong API key"),
        404: problem_doc(404, "no such job"),
    }

    def location(job_id: str) -> str:
        return f"{path}/{job_id}"

    def load(store: StoreDep, job_id: str) -> JobRecord:
        record = store.get(job_id, kind)
        if record is None:
            raise ProblemError(404, "not-found", "Not found", f"no {noun} job {job_id!r}")
        return record

    async def create(
        body: request_model,  # type: ignore[valid-type]
        request: Request,
        settings: SettingsDep,
        manager: ManagerDep,
        catalogue: CatalogueDep,
        validate_only: Annotated[
            bool, Query(description="check the request fully and queue nothing")
        ] = False,
        idempotency_key: Annotated[
            str | None,
            Header(
                alias="Idempotency-Key",
                max_length=200,
                description="a retried POST with the same key returns the same job",
            ),
        ] = None,
    ) -> Response:
        submission = await run_in_threadpool(validate, body, settings, manager, catalogue)
        if validate_only:
            # The response model's JSON, written by pydantic's serialiser straight from the
            # validated request: a 4-million-cell map is neither re-validated nor turned into
            # Python objects again (the sizes are plain ints or None).
            request_json = body.model_dump_json()  # type: ignore[attr-defined]
            sizes = "".join(
                f",{json.dumps(k)}:{json.dumps(v)}" for k, v in submission.sizes.items()
            )
            return Response(f'{{"request":{request_json}{sizes}}}', media_type="application/json")
        idempotency = None
        if idempotency_key is not None:
            canonical = json.dumps(submission.spec, sort_keys=True)
            idempotency = (idempotency_key, hashlib.sha256(canonical.encode()).hexdigest())
        try:
            record, _ = manager.submit(
                kind,
                submission.spec,
                idempotency,
                map_id=submission.map_id,
                inline_map=submission.inline_map,
            )
        except QueueFull:
            retry = max(1, -(-manager.queue_depth // max(manager.capacity, 1)))
            raise ProblemError(
                503,
                "queue-full",
                "Service unavailable",
                f"the job queue is full ({settings.max_queued} jobs); retry later",
                headers={"Retry-After": str(retry)},
            ) from None
        except NotAccepting:
            raise ProblemError(
                503,
                "shutting-down",
                "Service unavailable",
                "the service is shutting down",
                headers={"Retry-After": "5"},
            ) from None
        except IdempotencyConflict:
            raise ProblemError(
                422,
                "idempotency-key-reused",
                "Invalid request",
                "this Idempotency-Key was used with a different request body",
                invalid=[("header.Idempotency-Key", "reused with a different body")],
            ) from None
        except MapGone as exc:
            detail = f"there is no stored map {exc.args[0]!r} (it was deleted)"
            raise ProblemError(
                422, "invalid-map", "Invalid map", detail, invalid=[("body.map.id", detail)]
            ) from None
        return JSONResponse(
            job_json(record),
            status_code=202,
            headers={"Location": location(record.id)},
        )

    router.add_api_route(
        "",
        create,
        methods=["POST"],
        status_code=202,
        response_model=job_model,
        operation_id=f"create{title}",
        summary=f"Queue a {noun} job",
        dependencies=[Depends(require_json)],
        responses={
            200: {"model": validated_model, "description": "validate_only: the checked request"},
            202: {"description": "queued; the Location header names the job"},
            400: problem_doc(400, "invalid JSON"),
            401: errors[401],
            413: problem_doc(413, "over a size limit"),
            415: problem_doc(415, "the body is not JSON"),
            422: problem_doc(422, "invalid request; invalid_params names the fields"),
            503: problem_doc(503, "queue full or shutting down; see Retry-After"),
        },
    )

    async def listing(
        store: StoreDep,
        limit: Annotated[int, Query(ge=1, le=100)] = 20,
        offset: Annotated[int, Query(ge=0, le=1_000_000_000)] = 0,
        status: Annotated[
            str | None, Query(pattern="^(queued|running|succeeded|failed|cancelled)$")
        ] = None,
    ) -> JobList:
        records, total = store.list(kind, limit, offset, status)
        items = [{**job_json(r), "result": None} for r in records]
        following = offset + limit
        next_link = None
        if following < total:
            next_link = f"{path}?limit={limit}&offset={following}" + (
                f"&status={status}" if status else ""
            )
        return JobList.model_validate(
            {"items": items, "limit": limit, "offset": offset, "total": total, "next": next_link}
        )

    router.add_api_route(
        "",
        listing,
        methods=["GET"],
        response_model=JobList,
        operation_id=f"list{title}s",
        summary=f"List {noun} jobs, newest first",
        responses={401: errors[401], 422: problem_doc(422, "bad query")},
    )

    async def get(
        job_id: JobId,
        store: StoreDep,
        manager: ManagerDep,
        wait: Annotated[
            float, Query(ge=0, le=MAX_WAIT_S, description="long-poll up to this many seconds")
        ] = 0.0,
    ) -> Response:
        load(store, job_id)
        if wait > 0:
            await manager.wait(job_id, wait)
        return JSONResponse(job_json(load(store, job_id)))

    router.add_api_route(
        "/{job_id}",
        get,
        methods=["GET"],
        response_model=job_model,
        operation_id=f"get{title}",
        summary=f"Read a {noun} job (and its result once it has succeeded)",
        responses={**errors, 422: problem_doc(422, "bad job id or wait")},
    )

    async def cancel(job_id: JobId, store: StoreDep, manager: ManagerDep) -> Response:
        record = load(store, job_id)
        if record.status in TERMINAL:
            raise ProblemError(
                409, "conflict", "Conflict", f"job {job_id} has already ended ({record.status})"
            )
        manager.cancel(job_id)
        return JSONResponse(job_json(load(store, job_id)), status_code=202)

    router.add_api_route(
        "/{job_id}",
        cancel,
        methods=["DELETE"],
        status_code=202,
        response_model=job_model,
        operation_id=f"cancel{title}",
        summary=f"Cancel a queued or running {noun} job",
        responses={
            202: {"description": "cancelled, or asked to stop at its next iteration"},
            **errors,
            409: problem_doc(409, "the job has already ended"),
            422: problem_doc(422, "bad job id"),
        },
    )

    async def events(
        job_id: JobId,
        store: StoreDep,
        settings: SettingsDep,
        last_event_id: Annotated[
            str | None,
            Header(
                alias="Last-Event-ID",
                max_length=40,
                description="resume after this event (its id); 204 when the job has ended",
            ),
        ] = None,
    ) -> Response:
        record = load(store, job_id)
        if (
            last_event_id is not None
            and record.status in TERMINAL
            and last_event_id == str(record.version)
        ):
            return Response(status_code=204)

        async def stream() -> AsyncIterator[ServerSentEvent]:
            seen = last_event_id
            deadline = asyncio.get_running_loop().time() + settings.job_timeout_s * 4 + 60
            while asyncio.get_running_loop().time() < deadline:
                current = store.get(job_id, with_result=False)
                if current is None:
                    yield ServerSentEvent(json.dumps({"reason": "job deleted"}), event="error")
                    return
                if str(current.version) != seen:
                    seen = str(current.version)
                    view = job_json(current)
                    view.pop("result")
                    name = "end" if current.status in TERMINAL else "progress"
                    yield ServerSentEvent(json.dumps(view), event=name, id=seen)
                if current.status in TERMINAL:
                    return
                await asyncio.sleep(EVENT_POLL_S)

        return EventSourceResponse(
            stream(), ping=EVENT_PING_S, headers={"Cache-Control": "no-cache"}
        )

    router.add_api_route(
        "/{job_id}/events",
        events,
        methods=["GET"],
        operation_id=f"stream{title}Events",
        summary=f"Server-sent events of a {noun} job's progress until it ends",
        response_class=EventSourceResponse,
        responses={
            200: {
                "content": {"text/event-stream": {}},
                "description": "progress events (each with an id), then an end event; "
                f"a comment line every {EVENT_PING_S:g} s keeps the connection alive",
            },
            204: {"description": "Last-Event-ID names the job's end event: nothing follows"},
            **errors,
            422: problem_doc(422, "bad job id"),
        },
    )
    return router
