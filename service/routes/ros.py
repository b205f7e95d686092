"""``GET /v1/plans/{id}/nav_msgs_path``: a plan's path as the ROS message clients publish."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query
from fastapi.responses import JSONResponse

from planner_core.contract import NavMsgsPath
from service.deps import ManagerDep, StoreDep
from service.problems import ProblemError
from service.routes.jobs import MAX_WAIT_S, JobId, problem_doc


def add_nav_path_route(router: APIRouter) -> None:
    """Add the route to the plans router (its prefix, tag and API key check)."""

    async def nav_path(
        job_id: JobId,
        store: StoreDep,
        manager: ManagerDep,
        wait: Annotated[
            float, Query(ge=0, le=MAX_WAIT_S, description="long-poll up to this many seconds")
        ] = 0.0,
    ) -> JSONResponse:
        if store.get(job_id, "plan", with_result=False) is None:
            raise ProblemError(404, "not-found", "Not found", f"no plan job {job_id!r}")
        if wait > 0:
            await manager.wait(job_id, wait)
        record = store.get(job_id, "plan")
        if record is None or record.status != "succeeded" or record.result is None:
            status = "deleted" if record is None else record.status
            raise ProblemError(
                409, "no-result", "Conflict", f"plan job {job_id} has no path ({status})"
            )
        return JSONResponse(record.result["nav_msgs_path"])

    router.add_api_route(
        "/{job_id}/nav_msgs_path",
        nav_path,
        methods=["GET"],
        response_model=NavMsgsPath,
        operation_id="getPlanNavPath",
        summary="A succeeded plan's path as a ROS nav_msgs/Path",
        responses={
            401: problem_doc(401, "missing or wrong API key"),
            404: problem_doc(404, "no such job"),
            409: problem_doc(409, "the job has not succeeded (yet)"),
            422: problem_doc(422, "bad job id or wait"),
        },
    )
