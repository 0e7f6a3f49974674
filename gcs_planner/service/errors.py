"""One handler from the project's error tree to JSON ``{error, detail, path}`` (and never a traceback)."""

from __future__ import annotations

from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from sqlalchemy.exc import OperationalError
from sqlalchemy.exc import TimeoutError as SATimeoutError
from starlette.exceptions import HTTPException as StarletteHTTPException

from gcs_planner.errors import (
    ConflictError,
    GcsPlannerError,
    InputError,
    LinkError,
    LinkTimeout,
    NotFoundError,
    ScenarioError,
    SolverError,
    UploadError,
)
from gcs_planner.service import logs

_KINDS: tuple[tuple[type[BaseException], int, str], ...] = (
    (ScenarioError, 422, "invalid_scenario"),
    (InputError, 422, "invalid_input"),
    (NotFoundError, 404, "not_found"),
    (ConflictError, 409, "conflict"),
    (LinkTimeout, 502, "link_timeout"),
    (UploadError, 502, "upload_failed"),
    (LinkError, 502, "link_failed"),
    (SolverError, 500, "solver_failed"),
)


class Unauthorized(GcsPlannerError):
    """The API-key header is missing or holds no accepted key."""


class PayloadTooLarge(InputError):
    """A request body is larger than the service accepts (``GCS_MAX_BODY_BYTES``)."""


def _body(error: str, detail: str, path: str, problems: list[dict[str, str]] | None = None, **more: Any) -> dict[str, Any]:
    out: dict[str, Any] = {"error": error, "detail": detail, "path": path}
    if problems is not None:
        out["problems"] = problems
    out.update(more)
    return out


def _loc(loc: tuple[Any, ...] | list[Any]) -> str:
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else ("." if out else "") + str(part)
    return out


def error_response(exc: BaseException, request_path: str) -> JSONResponse:
    if isinstance(exc, ScenarioError):
        problems = [{"path": p.path, "message": p.message} for p in exc.problems]
        first = next((p.path for p in exc.problems if p.path), "")
        return JSONResponse(
            _body("invalid_scenario", "; ".join(str(p) for p in exc.problems), first or request_path, problems),
            status_code=422,
        )
    if isinstance(exc, Unauthorized):
        return JSONResponse(_body("unauthorized", str(exc), request_path), status_code=401)
    if isinstance(exc, PayloadTooLarge):
        return JSONResponse(_body("too_large", str(exc), request_path), status_code=413)
    for kind, status, name in _KINDS:
        if isinstance(exc, kind):
            extra = getattr(exc, "response_extra", None) or {}
            return JSONResponse(_body(name, str(exc), request_path, **extra), status_code=status)
    if isinstance(exc, SATimeoutError):
        # every pooled connection stayed busy for the pool timeout: a busy service, not a bug
        return JSONResponse(
            _body("busy", "the service is busy (no database connection came free in time); retry shortly", request_path),
            status_code=503, headers={"Retry-After": "2"},
        )
    if isinstance(exc, OperationalError):
        logs.log.error("database error on %s", request_path, exc_info=exc)
        return JSONResponse(
            _body("database_unavailable", f"the database failed: {str(exc.orig)[:200]}; retry shortly", request_path),
            status_code=503, headers={"Retry-After": "5"},
        )
    logs.log.error("unexpected error on %s", request_path, exc_info=exc)
    ids = logs.current_ids()
    return JSONResponse(
        _body("internal", f"unexpected server error (request {ids.get('request_id', '?')}); the service log has it", request_path),
        status_code=500,
    )


def install_error_handlers(app: FastAPI) -> None:
    async def on_project_error(request: Request, exc: Exception) -> JSONResponse:
        return error_response(exc, request.url.path)

    async def on_validation(request: Request, exc: Exception) -> JSONResponse:
        assert isinstance(exc, RequestValidationError)
        problems = []
        for err in exc.errors():
            msg = str(err.get("msg", "invalid"))
            if msg.startswith("Value error, "):
                msg = msg[len("Value error, ") :]
            problems.append({"path": _loc(err.get("loc", ())), "message": msg})
        detail = "; ".join(f"{p['path']}: {p['message']}" if p["path"] else p["message"] for p in problems)
        first = problems[0]["path"] if problems else request.url.path
        return JSONResponse(_body("invalid_request", detail or "invalid request", first, problems), status_code=422)

    async def on_http(request: Request, exc: Exception) -> JSONResponse:
        assert isinstance(exc, StarletteHTTPException)
        names = {404: "not_found", 405: "method_not_allowed", 401: "unauthorized", 413: "too_large", 415: "unsupported_media_type"}
        return JSONResponse(
            _body(names.get(exc.status_code, "http_error"), str(exc.detail), request.url.path),
            status_code=exc.status_code,
            headers=getattr(exc, "headers", None),
        )

    app.add_exception_handler(GcsPlannerError, on_project_error)
    app.add_exception_handler(RequestValidationError, on_validation)
    app.add_exception_handler(StarletteHTTPException, on_http)
    app.add_exception_handler(Exception, on_project_error)
