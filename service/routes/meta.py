"""Maps, algorithms, health, readiness and metrics."""

from __future__ import annotations

from fastapi import APIRouter, Depends
from fastapi.responses import JSONResponse, PlainTextResponse

from planner_core.grid_map import BUILTIN_MAPS
from planner_core.optimize import ALGORITHMS, COMMON_DEFAULTS
from service.deps import ManagerDep, StoreDep, require_api_key
from service.metrics import render
from service.models import AlgorithmInfo, Health, MapInfo
from service.routes.jobs import problem_doc

catalogue = APIRouter(
    prefix="/v1",
    tags=["catalogue"],
    dependencies=[Depends(require_api_key)],
    responses={
        401: problem_doc(401, "missing or wrong API key"),
        422: problem_doc(422, "invalid request"),
    },
)
operations = APIRouter(tags=["operations"])


@catalogue.get("/maps", operation_id="listMaps", response_model=list[MapInfo])
def list_maps() -> list[MapInfo]:
    """The built-in maps with their reference start/goal cases."""
    return [
        MapInfo(
            name=m.name,
            description=m.description,
            width=m.grid.width,
            height=m.grid.height,
            cell_size=m.grid.cell_size,
            blocked=m.grid.blocked_cells.tolist(),
            cases={
                k: {"start": {"x": s[0], "y": s[1]}, "goal": {"x": g[0], "y": g[1]}}  # type: ignore[misc]
                for k, (s, g) in m.cases.items()
            },
        )
        for m in BUILTIN_MAPS.values()
    ]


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
def ready(store: StoreDep, manager: ManagerDep) -> JSONResponse:
    """Ready: the worker pool and the database are usable."""
    checks: dict[str, str] = {}
    try:
        store.ping()
        checks["database"] = "ok"
    except Exception as exc:  # any failure means not ready
        checks["database"] = f"error: {exc}"
    checks["pool"] = "ok" if manager.healthy() else "unavailable"
    ok = all(v == "ok" for v in checks.values())
    body = Health(status="ok" if ok else "unavailable", checks=checks)
    return JSONResponse(body.model_dump(), status_code=200 if ok else 503)


@operations.get(
    "/metrics",
    operation_id="metrics",
    response_class=PlainTextResponse,
    responses={200: {"content": {"text/plain": {}}, "description": "Prometheus text format"}},
)
def metrics(store: StoreDep, manager: ManagerDep) -> PlainTextResponse:
    """Prometheus metrics: requests, queue depth, jobs by status, plan durations."""
    return PlainTextResponse(render(store, manager), media_type="text/plain; version=0.0.4")
