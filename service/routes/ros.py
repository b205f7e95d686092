"""``GET /v1/plans/{id}/nav_msgs_path``: a plan's path as the ROS message clients publish."""

from __future__ import annotations

from fastapi import APIRouter, Depends, Response

from planner_core.contract import NavMsgsPath
from service.deps import ManagerDep, StoreDep, require_api_key
from service.problems import ProblemError, problem_doc
from service.routes.jobs import JobId, Wait, as_model

router = APIRouter(prefix="/v1/plans", tags=["plans"], dependencies=[Depends(require_api_key)])


@router.get(
    "/{job_id}/nav_msgs_path",
    response_model=NavMsgsPath,
    response_model_exclude_unset=True,
    operation_id="getPlanNavPath",
    summary="A succeeded plan's path as a ROS nav_msgs/Path",
    responses={
        401: problem_doc("missing or wrong API key"),
        404: problem_doc("no such job"),
        409: problem_doc("the job has not succeeded (yet)"),
        422: problem_doc("bad job id or wait"),
    },
)
async def get_plan_nav_path(
    job_id: JobId, store: StoreDep, manager: ManagerDep, response: Response, wait: Wait = 0.0
) -> NavMsgsPath | Response:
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
    return as_model(NavMsgsPath, record.result["nav_msgs_path"], 200, response)
