"""Algorithms, health, readiness and metrics."""

from __future__ import annotations

from fastapi import APIRouter, Depends, Response
from prometheus_client import CONTENT_TYPE_LATEST

from planner_core.optimize import ALGORITHMS, COMMON_DEFAULTS
from service.deps import ManagerDep, MetricsDep, StoreDep, require_api_key
from service.models import AlgorithmInfo, Health
from service.problems import problem_doc

catalogue = APIRouter(
    prefix="/v1",
    tags=["catalogue"],
    dependencies=[Depends(require_api_key)],
    responses={
        401: problem_doc("missing or wrong API key"),
        422: problem_doc("invalid request"),
    },
)
operations = APIRouter(tags=["operations"])


@catalogue.get("/algorithms", operation_id="listAlgorithms", response_model=list[AlgorithmInfo])
def list_algorithms() -> list[AlgorithmInfo]:
    """The optimiser registry with every algorithm's default options."""
    return [
        AlgorithmInfo(
            name=a.name,
            title=a.title,
            reference=a.reference,
            reconstructed=a.reconstructed,
            defaults={**COMMON_DEFAULTS, **a.defaults},
        )
        for a in ALGORITHMS.values()
    ]


@operations.get("/healthz", operation_id="health", response_model=Health)
def health() -> Health:
    """Alive: the process answers."""
    return Health(status="ok")


@operations.get(
    "/readyz",
    operation_id="ready",
    response_model=Health,
    responses={503: {"model": Health, "description": "pool or database not usable"}},
)
def ready(store: StoreDep, manager: ManagerDep, response: Response) -> Health:
    """Ready: the worker pool and the database are usable."""
    checks: dict[str, str] = {}
    try:
        store.ping()
        checks["database"] = "ok"
    except Exception as exc:  # any failure means not ready
        checks["database"] = f"error: {exc}"
    checks["pool"] = "ok" if manager.healthy() else "unavailable"
    ok = all(v == "ok" for v in checks.values())
    response.status_code = 200 if ok else 503
    return Health(status="ok" if ok else "unavailable", checks=checks)


@operations.get(
    "/metrics",
    operation_id="metrics",
    response_class=Response,
    responses={200: {"content": {"text/plain": {}}, "description": "Prometheus text format"}},
)
def metrics(metrics: MetricsDep) -> Response:
    """Prometheus metrics: requests, queue, workers, jobs by status, durations, map cache."""
    return Response(metrics.render(), media_type=CONTENT_TYPE_LATEST)
