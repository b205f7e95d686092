"""``/v1/plans``: planning jobs."""

from __future__ import annotations

from planner_core.contract import PlanRequest
from service.convert import Submission, plan_submission
from service.jobs import JobManager
from service.maps import MapCatalogue
from service.models import PlanJob, ValidatedPlan
from service.routes.jobs import build_router
from service.routes.ros import add_nav_path_route
from service.settings import Settings
from service.warm import resolve_warm_start


def validate(
    body: PlanRequest, settings: Settings, manager: JobManager, catalogue: MapCatalogue
) -> Submission:
    """Check a plan request fully into its job spec (stored maps resolved by the catalogue, a
    previous plan named by ``warm_start.plan_id`` by the job store)."""
    body = resolve_warm_start(body, manager.store)
    submission = plan_submission(body, settings, catalogue)
    if submission.inline_map is None and submission.map_id is not None:
        catalogue.measure(submission.map_id)
    return submission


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
