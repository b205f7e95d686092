"""``/v1/maps``: the built-in maps, and maps stored once for plans to use by id."""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING, Annotated, Any, Literal

from fastapi import APIRouter, Depends, Path, Query, Request, Response
from fastapi.concurrency import run_in_threadpool
from fastapi.exceptions import RequestValidationError
from pydantic import TypeAdapter, ValidationError
from starlette.datastructures import UploadFile

from planner_core.contract import RequestError, build_map
from planner_core.maps import BUILTIN_MAPS, BuiltinMap, GridMap, MapError, map_server_occupancy
from service.convert import problem
from service.deps import CatalogueDep, SettingsDep, StoreDep, require_api_key
from service.grid_codec import EncodedGrid, png_size, preview_png
from service.models import MapInfo, MapUpload
from service.problems import ProblemError, problem_doc
from service.settings import Settings
from service.stores.base import MapRecord, MapStoreFull

router = APIRouter(
    prefix="/v1/maps",
    tags=["maps"],
    dependencies=[Depends(require_api_key)],
    responses={
        401: problem_doc("missing or wrong API key"),
        422: problem_doc("invalid request; invalid_params names the fields"),
    },
)

MapId = Annotated[str, Path(pattern=r"^[0-9a-f]{32}$", description="map id (POST /v1/maps)")]
UPLOAD: TypeAdapter[Any] = TypeAdapter(MapUpload)
SOURCES = {
    "CellListMap": "cells",
    "OccupancyMap": "occupancy",
    "RosOccupancyGrid": "ros",
    "RosCostmap": "costmap",
}
MULTIPART_BODY = {
    "type": "object",
    "required": ["yaml", "image"],
    "properties": {
        "yaml": {
            "type": "string",
            "format": "binary",
            "description": "the map_server YAML (resolution, origin, occupied_thresh, "
            "free_thresh, negate, mode; its image line is not read)",
        },
        "image": {
            "type": "string",
            "format": "binary",
            "description": "the image (PGM, PNG, BMP, ... as map_server reads)",
        },
        "unknown_is_blocked": {"type": "boolean", "default": True},
    },
}
UPLOAD_BODY = {
    "requestBody": {
        "required": True,
        "content": {
            "application/json": {
                "schema": {
                    "oneOf": [
                        {"$ref": "#/components/schemas/CellListMap"},
                        {"$ref": "#/components/schemas/OccupancyMap"},
                        {"$ref": "#/components/schemas/RosOccupancyGrid"},
                        {"$ref": "#/components/schemas/RosCostmap"},
                    ]
                }
            },
            "multipart/form-data": {"schema": MULTIPART_BODY},
        },
    }
}


def builtin_info(builtin: BuiltinMap) -> MapInfo:
    grid = builtin.grid
    return MapInfo.model_validate(
        {
            "kind": "builtin",
            "map": {"builtin": builtin.name},
            "name": builtin.name,
            "description": builtin.description,
            "width": grid.width,
            "height": grid.height,
            "cell_size": grid.cell_size,
            "origin": {"x": grid.origin[0], "y": grid.origin[1]},
            "blocked_cells": int(grid.blocked.sum()),
            "image": f"/v1/maps/builtin/{builtin.name}?format=png",
            "cases": {
                name: {"start": {"x": s[0], "y": s[1]}, "goal": {"x": g[0], "y": g[1]}}
                for name, (s, g) in builtin.cases.items()
            },
            "robot_radius": builtin.robot_radius,
            "credit": builtin.source,
        }
    )


def stored_info(record: MapRecord) -> MapInfo:
    return MapInfo(
        kind="stored",
        map={"id": record.id},
        id=record.id,
        name=record.name,
        description=f"{record.width} x {record.height} cells of {record.cell_size:g} units, "
        f"{record.blocked_cells} blocked (from {record.source})",
        width=record.width,
        height=record.height,
        cell_size=record.cell_size,
        origin={"x": record.origin[0], "y": record.origin[1]},  # type: ignore[arg-type]
        blocked_cells=record.blocked_cells,
        image=f"/v1/maps/{record.id}?format=png",
        source=record.source,
        bytes=record.bytes,
        created_at=record.created_at,
    )


@router.get(
    "",
    operation_id="listMaps",
    response_model=list[MapInfo],
    summary="List the built-in and the stored maps",
)
def list_maps(store: StoreDep) -> list[MapInfo]:
    """The built-in maps with their reference cases, then the stored maps, newest first (each
    with the link of its PNG image; the first listing reads the built-in maps' files)."""
    builtins = [builtin_info(m) for m in BUILTIN_MAPS.values()]
    return builtins + [stored_info(r) for r in store.list_maps()]


def _from_json(body: bytes, settings: Settings) -> tuple[GridMap, str]:
    try:
        upload = UPLOAD.validate_json(body)
    except ValidationError as exc:
        errors = [{**e, "loc": ("body", *e["loc"])} for e in exc.errors()]
        raise RequestValidationError(errors) from None
    try:
        return build_map(upload, settings.max_cells), SOURCES[type(upload).__name__]
    except RequestError as exc:
        raise problem(exc, exc.field.replace("body.map", "body", 1)) from exc


def _from_map_server(
    yaml: bytes, image: bytes, unknown_is_blocked: bool, settings: Settings, source: str
) -> tuple[GridMap, str]:
    size = png_size(image)
    if size is not None and size[0] * size[1] > settings.max_cells:
        raise problem(
            RequestError(
                f"the image has {size[0] * size[1]} pixels, over the limit of "
                f"{settings.max_cells} cells",
                "body.image",
                too_large=True,
                limit=f"max_cells={settings.max_cells}",
            )
        )
    try:
        occupancy = map_server_occupancy(
            yaml.decode(), image, source=source, max_cells=settings.max_cells
        )
        grid = occupancy.grid(unknown_is_blocked=unknown_is_blocked)
    except MapError as exc:
        if exc.field == "map.cells":
            too_large = RequestError(
                str(exc), "body.image", too_large=True, limit=f"max_cells={settings.max_cells}"
            )
            raise problem(too_large) from exc
        field = "body.image" if exc.field == "image" else "body.yaml"
        raise problem(RequestError(str(exc), field), field) from exc
    except UnicodeDecodeError as exc:
        raise problem(RequestError(f"the YAML is not UTF-8 text: {exc}", "body.yaml")) from exc
    return grid, "map_server"


async def _form_upload(request: Request, settings: Settings) -> tuple[GridMap, str]:
    form = await request.form(max_files=2, max_fields=3)
    parts: dict[str, bytes] = {}
    source = "the uploaded map YAML"
    for name in ("yaml", "image"):
        value = form.get(name)
        if value is None:
            raise ProblemError(
                422,
                "validation",
                "Invalid request",
                f"body.{name}: Field required",
                invalid=[(f"body.{name}", "Field required")],
            )
        parts[name] = await value.read() if isinstance(value, UploadFile) else value.encode()
        if name == "yaml" and isinstance(value, UploadFile) and value.filename:
            source = f"the uploaded {value.filename}"
    flag = form.get("unknown_is_blocked", "true")
    if not isinstance(flag, str) or flag.lower() not in ("true", "false", "1", "0"):
        raise ProblemError(
            422,
            "validation",
            "Invalid request",
            "body.unknown_is_blocked: must be true or false",
            invalid=[("body.unknown_is_blocked", "must be true or false")],
        )
    unknown = flag.lower() in ("true", "1")
    return await run_in_threadpool(
        _from_map_server, parts["yaml"], parts["image"], unknown, settings, source
    )


@router.post(
    "",
    operation_id="createMap",
    status_code=201,
    response_model=MapInfo,
    summary="Store a map for plans to use by id",
    openapi_extra=UPLOAD_BODY,
    responses={
        200: {"model": MapInfo, "description": "this map was stored already (same id)"},
        201: {"description": "stored; the Location header names the map"},
        400: problem_doc("invalid JSON"),
        413: problem_doc("over a size limit (max_cells, max_body_bytes)"),
        415: problem_doc("neither JSON nor multipart/form-data"),
        422: problem_doc("invalid map; invalid_params names the fields"),
    },
)
async def create_map(
    request: Request,
    response: Response,
    settings: SettingsDep,
    store: StoreDep,
    name: Annotated[
        str | None, Query(max_length=200, description="a name for humans (not part of the id)")
    ] = None,
) -> MapInfo:
    """A ROS OccupancyGrid, occupancy rows or a cell list as JSON (the forms a plan's ``map``
    takes), or a map_server YAML with its PGM/PNG image as multipart/form-data. The id is the
    hash of the normalised grid, so the same map stored twice is one map."""
    media = request.headers.get("content-type", "").split(";", 1)[0].strip().lower()
    if media == "application/json" or media.endswith("+json"):
        grid, source = await run_in_threadpool(_from_json, await request.body(), settings)
    elif media == "multipart/form-data":
        grid, source = await _form_upload(request, settings)
    else:
        raise ProblemError(
            415,
            "unsupported-media-type",
            "Unsupported media type",
            "the body must be application/json or multipart/form-data, "
            f"got {media or 'no content type'!r}",
        )
    encoded = await run_in_threadpool(EncodedGrid.of, grid)
    try:
        record, created = store.store_map(encoded, name, source, settings.max_stored_maps)
    except MapStoreFull:
        raise ProblemError(
            422,
            "limit",
            "Request over a limit",
            f"{settings.max_stored_maps} maps are stored, the limit; delete one first",
            limit=f"max_stored_maps={settings.max_stored_maps}",
        ) from None
    response.status_code = 201 if created else 200
    response.headers["Location"] = f"/v1/maps/{record.id}"
    return stored_info(record)


if TYPE_CHECKING:
    BuiltinMapName = str  # the checker sees a string; FastAPI sees the names it may be
else:
    BuiltinMapName = Literal[tuple(BUILTIN_MAPS)]
BuiltinName = Annotated[
    BuiltinMapName, Path(description="a built-in map's name (GET /v1/maps lists them)")
]


@functools.cache
def builtin_png(name: str) -> bytes:
    """A built-in map's trinary PNG, made once per process."""
    return BUILTIN_MAPS[name].occupancy.trinary_png()


@router.get(
    "/builtin/{name}",
    operation_id="getBuiltinMap",
    response_model=MapInfo,
    summary="A built-in map's metadata, or the map as a PNG",
    responses={
        200: {
            "content": {"image/png": {}},
            "description": "the metadata; with format=png the map as map_server's trinary "
            "image (occupied 0, free 254, unknown 205), a pixel per cell, north up",
        },
        422: problem_doc("no such built-in map, or a bad format"),
    },
)
async def get_builtin_map(
    name: BuiltinName,
    format: Annotated[
        Literal["json", "png"], Query(description="json: metadata; png: the map image")
    ] = "json",
) -> MapInfo | Response:
    if format == "png":
        return Response(await run_in_threadpool(builtin_png, name), media_type="image/png")
    return await run_in_threadpool(builtin_info, BUILTIN_MAPS[name])


@router.get(
    "/{map_id}",
    operation_id="getMap",
    response_model=MapInfo,
    summary="A stored map's metadata, or a PNG preview of it",
    responses={
        200: {
            "content": {"image/png": {}},
            "description": "the metadata; with format=png a 1-bit image, a pixel per cell",
        },
        404: problem_doc("no such stored map"),
        422: problem_doc("bad map id or format"),
    },
)
async def get_map(
    map_id: MapId,
    store: StoreDep,
    format: Annotated[
        Literal["json", "png"], Query(description="json: metadata; png: a preview image")
    ] = "json",
) -> MapInfo | Response:
    record = store.map_record(map_id)
    encoded = store.grid(map_id) if record is not None and format == "png" else None
    if record is None or (format == "png" and encoded is None):
        raise ProblemError(404, "not-found", "Not found", f"no stored map {map_id!r}")
    if encoded is not None:
        return Response(await run_in_threadpool(preview_png, encoded), media_type="image/png")
    return stored_info(record)


@router.delete(
    "/{map_id}",
    operation_id="deleteMap",
    status_code=204,
    summary="Delete a stored map (jobs already queued on it still run)",
    responses={404: problem_doc("no such stored map"), 422: problem_doc("bad map id")},
)
def delete_map(map_id: MapId, store: StoreDep, catalogue: CatalogueDep) -> Response:
    if not store.delete_map(map_id):
        raise ProblemError(404, "not-found", "Not found", f"no stored map {map_id!r}")
    catalogue.forget(map_id)
    return Response(status_code=204)
