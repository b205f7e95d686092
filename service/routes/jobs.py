"""What the plan and benchmark routers share: a job's API view, its parameters, its documented
responses, and :class:`JobRoutes`, the behaviour behind every job endpoint (submit, read with
long-poll, list with paging, cancel, stream events) for one kind of job.

A job is answered as its response model (``PlanJob``, ``BenchmarkJob``), which FastAPI
serialises; the routes set ``response_model_exclude_unset`` so that the body has the fields
the job has, as before (a plan's progress has no benchmark fields). Pydantic validates and
writes a 100 001-sample plan about seven times faster than ``json.dumps`` writes the same
dict (``bench/bench_job_response.py``).
"""

from __future__ import annotations

import asyncio
import hashlib
import json
import logging
from collections.abc import AsyncIterator
from dataclasses import dataclass
from typing import Annotated, Any, Generic, TypeVar

from fastapi import Header, Path, Query, Response
from fastapi.responses import JSONResponse
from pydantic import BaseModel, ValidationError
from sse_starlette import EventSourceResponse, ServerSentEvent

from planner_core.contract import json_safe
from service.convert import Submission
from service.jobs import JobManager, NotAccepting, QueueFull
from service.models import JobBase, JobList
from service.problems import ProblemError, problem_doc
from service.settings import Settings
from service.stores.base import TERMINAL, IdempotencyConflict, JobRecord, JobStore, MapGone

log = logging.getLogger("service.routes")

MAX_WAIT_S = 30.0
EVENT_POLL_S = 0.2
EVENT_PING_S = 15.0

JobId = Annotated[str, Path(pattern=r"^[0-9a-f]{32}$", description="job id")]
Wait = Annotated[float, Query(ge=0, le=MAX_WAIT_S, description="long-poll up to this many seconds")]
ValidateOnly = Annotated[bool, Query(description="check the request fully and queue nothing")]
IdempotencyKey = Annotated[
    str | None,
    Header(
        alias="Idempotency-Key",
        max_length=200,
        description="a retried POST with the same key returns the same job",
    ),
]
Limit = Annotated[int, Query(ge=1, le=100)]
Offset = Annotated[int, Query(ge=0, le=1_000_000_000)]
StatusFilter = Annotated[str | None, Query(pattern="^(queued|running|succeeded|failed|cancelled)$")]
LastEventId = Annotated[
    str | None,
    Header(
        alias="Last-Event-ID",
        max_length=40,
        description="resume after this event (its id); 204 when the job has ended",
    ),
]

Responses = dict[int | str, dict[str, Any]]

UNAUTHORIZED = problem_doc("missing or wrong API key")
NOT_FOUND = problem_doc("no such job")
LIST_RESPONSES: Responses = {
    401: UNAUTHORIZED,
    422: problem_doc("bad query"),
}
READ_RESPONSES: Responses = {
    401: UNAUTHORIZED,
    404: NOT_FOUND,
    422: problem_doc("bad job id or wait"),
}
CANCEL_RESPONSES: Responses = {
    202: {"description": "cancelled, or asked to stop at its next iteration"},
    401: UNAUTHORIZED,
    404: NOT_FOUND,
    409: problem_doc("the job has already ended"),
    422: problem_doc("bad job id"),
}
EVENTS_RESPONSES: Responses = {
    200: {
        "content": {"text/event-stream": {}},
        "description": "progress events (each with an id), then an end event; "
        f"a comment line every {EVENT_PING_S:g} s keeps the connection alive",
    },
    204: {"description": "Last-Event-ID names the job's end event: nothing follows"},
    401: UNAUTHORIZED,
    404: NOT_FOUND,
    422: problem_doc("bad job id"),
}


def create_responses(validated_model: type[BaseModel]) -> Responses:
    """The documented answers of a job kind's POST (``validated_model``: validate_only's)."""
    return {
        200: {"model": validated_model, "description": "validate_only: the checked request"},
        202: {"description": "queued; the Location header names the job"},
        400: problem_doc("invalid JSON"),
        401: UNAUTHORIZED,
        413: problem_doc("over a size limit"),
        415: problem_doc("the body is not JSON"),
        422: problem_doc("invalid request; invalid_params names the fields"),
        503: problem_doc("queue full or shutting down; see Retry-After"),
    }


def job_json(record: JobRecord) -> dict[str, Any]:
    """The API's view of a stored job."""
    return {**job_meta(record), "result": record.result}


def job_meta(record: JobRecord) -> dict[str, Any]:
    """The API's view of a stored job without its result."""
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
    }


def job_text(record: JobRecord) -> str:
    """The API's view of a stored job as JSON text, the stored result's text spliced in as it
    is (it is neither decoded nor encoded again)."""
    meta = json.dumps(job_meta(record))
    return f'{meta[:-1]},"result":{record.result_json or "null"}}}'


Model = TypeVar("Model", bound=BaseModel)
Job = TypeVar("Job", bound=JobBase)


def as_model(
    model: type[Model], stored: dict[str, Any], status_code: int, response: Response
) -> Model | JSONResponse:
    """``stored`` (a job's view, a stored result's part) as ``model``, for FastAPI to send
    with the route's status and ``response``'s headers. What an earlier version stored and
    ``model`` no longer reads (a field renamed since) is sent as stored, with the same status
    and headers, as it was before the routes returned models."""
    try:
        return model.model_validate(stored)
    except ValidationError as exc:
        log.warning(
            "a stored %s is sent as stored: %d fields unread", model.__name__, exc.error_count()
        )
        return JSONResponse(stored, status_code=status_code, headers=dict(response.headers))


def as_model_json(
    model: type[Model], stored: str, status_code: int, response: Response
) -> Model | JSONResponse:
    """:func:`as_model` of JSON text, validated by pydantic straight from the text."""
    try:
        return model.model_validate_json(stored)
    except ValidationError:
        return as_model(model, json.loads(stored), status_code, response)


@dataclass(frozen=True)
class JobRoutes(Generic[Job]):
    """The job endpoints' behaviour for one kind of job (``plan``, ``benchmark``) at ``path``,
    answered as ``model``."""

    kind: str
    path: str
    model: type[Job]

    def location(self, job_id: str) -> str:
        return f"{self.path}/{job_id}"

    def load(self, store: JobStore, job_id: str) -> JobRecord:
        """The job of this kind, or 404."""
        record = store.get(job_id, self.kind)
        if record is None:
            raise ProblemError(404, "not-found", "Not found", f"no {self.kind} job {job_id!r}")
        return record

    def submit(
        self,
        body: BaseModel,
        submission: Submission,
        settings: Settings,
        manager: JobManager,
        validate_only: bool,
        idempotency_key: str | None,
        response: Response,
    ) -> Job | Response:
        """Queue the checked request (202 with its Location), or with ``validate_only`` answer
        the checked request and its sizes; 503 when the queue is full or the service stops,
        422 for a reused Idempotency-Key or a deleted stored map."""
        if validate_only:
            # The response model's JSON, written by pydantic's serialiser straight from the
            # validated request: a 4-million-cell map is neither re-validated nor turned into
            # Python objects again (the sizes are plain ints or None).
            request_json = body.model_dump_json()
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
                self.kind,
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
        response.headers["Location"] = self.location(record.id)
        return as_model(self.model, job_json(record), 202, response)

    def page(self, store: JobStore, limit: int, offset: int, status: str | None) -> JobList:
        """One page of this kind's jobs, newest first, without results; ``next`` links on."""
        records, total = store.list(self.kind, limit, offset, status)
        items = [{**job_json(r), "result": None} for r in records]
        following = offset + limit
        next_link = None
        if following < total:
            next_link = f"{self.path}?limit={limit}&offset={following}" + (
                f"&status={status}" if status else ""
            )
        return JobList.model_validate(
            {"items": items, "limit": limit, "offset": offset, "total": total, "next": next_link}
        )

    async def read(
        self, store: JobStore, manager: JobManager, job_id: str, wait: float, response: Response
    ) -> Job | JSONResponse:
        """The job, once it has ended or ``wait`` seconds have passed."""
        self.load(store, job_id)
        if wait > 0:
            await manager.wait(job_id, wait)
        return as_model_json(self.model, job_text(self.load(store, job_id)), 200, response)

    def cancel(
        self, store: JobStore, manager: JobManager, job_id: str, response: Response
    ) -> Job | JSONResponse:
        """Cancel a queued job, or ask a running one to stop; 409 once it has ended."""
        record = self.load(store, job_id)
        if record.status in TERMINAL:
            raise ProblemError(
                409, "conflict", "Conflict", f"job {job_id} has already ended ({record.status})"
            )
        manager.cancel(job_id)
        return as_model(self.model, job_json(self.load(store, job_id)), 202, response)

    def events(
        self, store: JobStore, settings: Settings, job_id: str, last_event_id: str | None
    ) -> Response:
        """Server-sent events of the job's progress (each with the job's version as its id)
        until it ends; 204 when ``last_event_id`` is the end event already seen."""
        record = self.load(store, job_id)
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
