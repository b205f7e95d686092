"""Dependencies shared by the routers: settings, store, manager, maps, metrics, API key, JSON.

They are ``async`` because none of them blocks: FastAPI runs a plain ``def`` dependency in its
thread pool, a hop to a thread and back per dependency and request."""

from __future__ import annotations

import hmac
from typing import Annotated

from fastapi import Depends, Header, Request

from service.catalogue import MapCatalogue
from service.jobs import JobManager
from service.metrics import ServiceMetrics
from service.problems import ProblemError
from service.settings import Settings
from service.stores.base import JobStore


async def get_settings(request: Request) -> Settings:
    settings: Settings = request.app.state.settings
    return settings


async def get_store(request: Request) -> JobStore:
    store: JobStore = request.app.state.store
    return store


async def get_manager(request: Request) -> JobManager:
    manager: JobManager = request.app.state.manager
    return manager


async def get_catalogue(request: Request) -> MapCatalogue:
    catalogue: MapCatalogue = request.app.state.catalogue
    return catalogue


async def get_metrics(request: Request) -> ServiceMetrics:
    metrics: ServiceMetrics = request.app.state.metrics
    return metrics


async def require_api_key(
    settings: Annotated[Settings, Depends(get_settings)],
    authorization: Annotated[str | None, Header(include_in_schema=False)] = None,
) -> None:
    """With ``PLANNER_API_KEY`` set, every /v1 route needs ``Authorization: Bearer <key>``."""
    if settings.api_key is None:
        return
    scheme, _, token = (authorization or "").partition(" ")
    if scheme.lower() != "bearer" or not hmac.compare_digest(
        token.encode(), settings.api_key.encode()
    ):
        raise ProblemError(
            401,
            "unauthorized",
            "Unauthorized",
            "this route needs the header 'Authorization: Bearer <PLANNER_API_KEY>'",
            headers={"WWW-Authenticate": 'Bearer realm="pathplan"'},
        )


async def require_json(request: Request) -> None:
    """POST bodies must be JSON (415 otherwise)."""
    content_type = request.headers.get("content-type", "")
    media = content_type.split(";", 1)[0].strip().lower()
    if media != "application/json" and not media.endswith("+json"):
        raise ProblemError(
            415,
            "unsupported-media-type",
            "Unsupported media type",
            f"the body must be application/json, got {content_type or 'no content type'!r}",
        )


SettingsDep = Annotated[Settings, Depends(get_settings)]
StoreDep = Annotated[JobStore, Depends(get_store)]
ManagerDep = Annotated[JobManager, Depends(get_manager)]
CatalogueDep = Annotated[MapCatalogue, Depends(get_catalogue)]
MetricsDep = Annotated[ServiceMetrics, Depends(get_metrics)]
