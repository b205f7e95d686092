"""The FastAPI application: lifespan (store, job manager), middleware, routers, errors."""

from __future__ import annotations

import logging
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from importlib.resources import files
from typing import Any

from fastapi import FastAPI, Request
from fastapi.responses import HTMLResponse
from fastapi.staticfiles import StaticFiles
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from service import problems
from service.backend import Backend
from service.catalogue import MapCatalogue
from service.jobs import JobManager
from service.metrics import ServiceMetrics
from service.routes import benchmarks, maps, meta, plans, ros
from service.settings import Settings
from service.stores.base import JobStore

DESCRIPTION = """\
Smooth, collision-free paths for differential-drive robots: one high-degree Bezier curve
whose control points an improved particle swarm optimiser (adaptive fractional-order
velocity) places to minimise length + max |curvature| + max |curvature derivative| on a grid
map (Song, Wang & Zou). Plans and benchmark runs are jobs: POST queues one (202 + Location),
GET reads it (``?wait=`` long-polls), DELETE cancels it, ``/events`` streams its progress.
Maps can be stored once (``POST /v1/maps``) and planned on by id. Numbers that are not finite
are sent as ``null``. Errors are RFC 9457 ``application/problem+json``.
"""


ROUTERS = (
    plans.router,
    ros.router,
    benchmarks.router,
    maps.router,
    meta.catalogue,
    meta.operations,
)


class BodyLimit:
    """Answer 413 to bodies over ``limit`` bytes, declared or streamed."""

    def __init__(self, app: ASGIApp, limit: int) -> None:
        self.app, self.limit = app, limit

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        declared = dict(scope.get("headers") or []).get(b"content-length")
        if declared is not None and declared.isdigit() and int(declared) > self.limit:
            await self._reject(scope, receive, send)
            return
        seen = 0

        async def counting() -> Message:
            nonlocal seen
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > self.limit:
                    raise _TooLarge
            return message

        try:
            await self.app(scope, counting, send)
        except _TooLarge:
            await self._reject(scope, receive, send)

    async def _reject(self, scope: Scope, receive: Receive, send: Send) -> None:
        error = problems.ProblemError(
            413,
            "too-large",
            "Request too large",
            f"the body is over the limit of {self.limit} bytes",
            limit=f"max_body_bytes={self.limit}",
        )
        await error.response(Request(scope, receive))(scope, receive, send)


class _TooLarge(Exception):
    pass


class CountRequests:
    """Count each HTTP request by method, route and status when its response starts (a plain
    ASGI middleware: Starlette's ``BaseHTTPMiddleware`` costs a task and a stream a request)."""

    def __init__(self, app: ASGIApp, metrics: ServiceMetrics) -> None:
        self.app, self.metrics = app, metrics

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return

        async def counting(message: Message) -> None:
            if message["type"] == "http.response.start":
                route = getattr(scope.get("route"), "path", "unmatched")
                status = str(message["status"])
                self.metrics.requests.labels(scope["method"], route, status).inc()
            await send(message)

        await self.app(scope, receive, counting)


def make_backend(settings: Settings, store: JobStore) -> Backend:
    """The executor backend the settings name: a Dask cluster, or local worker processes."""
    if settings.dask_scheduler:
        from service.dask_pool import DaskBackend

        return DaskBackend(settings.dask_scheduler, settings.map_cache_bytes, store.grid)
    from service.process_pool import ProcessBackend

    return ProcessBackend(settings.workers, store.grid_reader(), settings.map_cache_bytes)


def make_store(settings: Settings) -> JobStore:
    """The job store the settings name: PostgreSQL when ``database_url`` is set, else SQLite."""
    if settings.database_url:
        from service.stores.postgres import PostgresStore

        return PostgresStore(settings.database_url)
    from service.stores.sqlite import SqliteStore

    return SqliteStore(settings.db)


def create_app(settings: Settings | None = None) -> FastAPI:
    """Build the app (its store, job manager and workers start with the lifespan)."""
    settings = settings or Settings()
    logging.basicConfig(level=settings.log_level.upper())
    metrics = ServiceMetrics()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        store = make_store(settings)
        manager = JobManager(settings, store, make_backend(settings, store), metrics)
        app.state.store, app.state.manager = store, manager
        app.state.catalogue = MapCatalogue(store, settings.map_cache_bytes, metrics)
        metrics.watch(store, manager)
        await manager.start()
        try:
            yield
        finally:
            await manager.stop()
            store.close()

    app = FastAPI(
        title="pathplan",
        version="0.1.0",
        description=DESCRIPTION,
        lifespan=lifespan,
        openapi_tags=[
            {"name": "plans", "description": "Smooth path planning jobs"},
            {"name": "benchmarks", "description": "The paper's Table II benchmark suite as jobs"},
            {"name": "maps", "description": "Built-in maps, and maps stored to plan on by id"},
            {"name": "catalogue", "description": "The optimiser registry"},
            {"name": "operations", "description": "Health, readiness and metrics"},
        ],
    )
    app.state.settings, app.state.metrics = settings, metrics
    problems.install(app)

    app.add_middleware(CountRequests, metrics=metrics)
    app.add_middleware(BodyLimit, limit=settings.max_body_bytes)
    for router in ROUTERS:
        app.include_router(router)
    mount_page(app)
    app.openapi = lambda: _openapi(app)  # type: ignore[method-assign]
    return app


def mount_page(app: FastAPI) -> None:
    """The web page at ``/`` and its files (``service/static``) under ``/static``."""
    static = files("service") / "static"
    index = (static / "index.html").read_text()
    app.mount("/static", StaticFiles(packages=[("service", "static")]), name="static")

    @app.get("/", include_in_schema=False)
    def page() -> HTMLResponse:
        return HTMLResponse(index)


def _openapi(app: FastAPI) -> dict[str, Any]:
    """The generated document, with problem responses declared as application/problem+json."""
    if app.openapi_schema is None:
        from fastapi.openapi.utils import get_openapi

        document = get_openapi(
            title=app.title,
            version=app.version,
            description=app.description,
            routes=app.routes,
            tags=app.openapi_tags,
        )
        problem = {"$ref": "#/components/schemas/Problem"}
        for item in document["paths"].values():
            for operation in item.values():
                for response in operation.get("responses", {}).values():
                    content = response.get("content", {})
                    if content.get("application/json", {}).get("schema") == problem:
                        del content["application/json"]
                        content[problems.PROBLEM_JSON] = {"schema": problem}
        document["components"]["schemas"].pop("HTTPValidationError", None)
        document["components"]["schemas"].pop("ValidationError", None)
        app.openapi_schema = document
    return app.openapi_schema
