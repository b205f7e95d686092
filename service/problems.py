"""Errors as RFC 9457 ``application/problem+json`` bodies."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import BaseModel, Field
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.routing import Match

PROBLEM_JSON = "application/problem+json"
TYPE_BASE = "https://pathplan.dev/problems/"


class InvalidParam(BaseModel):
    """One offending field: where it is and what is wrong."""

    name: str = Field(description="dotted location of the field, e.g. body.start.x")
    reason: str


class Problem(BaseModel):
    """An RFC 9457 problem detail."""

    type: str
    title: str
    status: int
    detail: str
    instance: str | None = None
    invalid_params: list[InvalidParam] | None = Field(
        None, description="for validation errors: each offending field"
    )
    limit: str | None = Field(None, description="for size limits: the limit that was exceeded")


class ProblemError(Exception):
    """Raise to answer with a problem body."""

    def __init__(
        self,
        status: int,
        slug: str,
        title: str,
        detail: str,
        *,
        invalid: Sequence[tuple[str, str]] = (),
        limit: str | None = None,
        headers: dict[str, str] | None = None,
    ) -> None:
        super().__init__(detail)
        self.status, self.slug, self.title, self.detail = status, slug, title, detail
        self.invalid = list(invalid)
        self.limit = limit
        self.headers = headers or {}

    def response(self, request: Request) -> JSONResponse:
        """The problem+json answer to ``request``."""
        body: dict[str, Any] = {
            "type": TYPE_BASE + self.slug,
            "title": self.title,
            "status": self.status,
            "detail": self.detail,
            "instance": request.url.path,
        }
        if self.invalid:
            body["invalid_params"] = [{"name": n, "reason": r} for n, r in self.invalid]
        if self.limit:
            body["limit"] = self.limit
        return JSONResponse(
            body, status_code=self.status, media_type=PROBLEM_JSON, headers=self.headers
        )


def problem_doc(description: str) -> dict[str, Any]:
    """OpenAPI documentation of a problem+json response (a route's ``responses`` entry)."""
    return {"model": Problem, "description": description, "content": {PROBLEM_JSON: {}}}


def _location(loc: Sequence[Any]) -> str:
    return ".".join(str(part) for part in loc)


_TITLES = {
    400: "Bad request",
    401: "Unauthorized",
    404: "Not found",
    405: "Method not allowed",
    406: "Not acceptable",
    409: "Conflict",
    413: "Request too large",
    415: "Unsupported media type",
    422: "Invalid request",
    503: "Service unavailable",
}


def install(app: FastAPI) -> None:
    """Register handlers so every error the app raises is a problem body."""

    @app.exception_handler(ProblemError)
    async def _problem(request: Request, exc: ProblemError) -> JSONResponse:
        return exc.response(request)

    @app.exception_handler(RequestValidationError)
    async def _validation(request: Request, exc: RequestValidationError) -> JSONResponse:
        errors = exc.errors()
        invalid = [(_location(e.get("loc", ())), str(e.get("msg", ""))) for e in errors]
        if any(e.get("type") == "json_invalid" for e in errors):
            error = ProblemError(
                400, "invalid-json", "Invalid JSON", "the body is not valid JSON", invalid=invalid
            )
            return error.response(request)
        first = invalid[0] if invalid else ("body", "invalid")
        detail = f"{first[0]}: {first[1]}" + (
            f" (and {len(invalid) - 1} more)" if len(invalid) > 1 else ""
        )
        return ProblemError(422, "validation", "Invalid request", detail, invalid=invalid).response(
            request
        )

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException) -> JSONResponse:
        title = _TITLES.get(exc.status_code, "Error")
        slug = title.lower().replace(" ", "-")
        detail = str(exc.detail) if exc.detail else title
        headers = dict(exc.headers) if exc.headers else {}
        if exc.status_code == 405:
            headers["Allow"] = ", ".join(_allowed_methods(request))
        return ProblemError(exc.status_code, slug, title, detail, headers=headers).response(request)


def _allowed_methods(request: Request) -> list[str]:
    """Every method some route serves at this path (Starlette lists only the first route's)."""
    methods: set[str] = set()
    for route in request.app.routes:
        match, _ = route.matches(request.scope)
        if match != Match.NONE:
            methods |= getattr(route, "methods", None) or set()
    return sorted(methods)
