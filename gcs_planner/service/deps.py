"""Typed dependencies shared by the routers: the database db, the API key, the managers."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Annotated

from fastapi import Depends, Request, Security
from fastapi.security import APIKeyHeader

from gcs_planner.service.db import Session
from gcs_planner.service.errors import Unauthorized
from gcs_planner.service.fleet import Fleet
from gcs_planner.service.jobs import JobManager
from gcs_planner.service.security import API_KEY_HEADER, access_denial
from gcs_planner.service.settings import Settings

_api_key = APIKeyHeader(
    name=API_KEY_HEADER, auto_error=False,
    description="one of GCS_API_KEYS (read and change) or GCS_READ_KEYS (read only); reads need none with GCS_OPEN_READS=true",
)


def _db(request: Request) -> Iterator[Session]:
    with Session(request.app.state.engine) as db:
        yield db


def _settings(request: Request) -> Settings:
    return request.app.state.settings  # type: ignore[no-any-return]


def _jobs(request: Request) -> JobManager:
    return request.app.state.jobs  # type: ignore[no-any-return]


def _fleet(request: Request) -> Fleet:
    return request.app.state.fleet  # type: ignore[no-any-return]


def require_access(request: Request, key: Annotated[str | None, Security(_api_key)] = None) -> None:
    """The key rule of :func:`access_denial` for this request's method (the ASGI guard applies it
    first, before the body is read; this declares the key in the OpenAPI document)."""
    denial = access_denial(request.app.state.settings, request.method, request.url.path, key)
    if denial is not None:
        raise Unauthorized(denial)


def require_key(request: Request, key: Annotated[str | None, Security(_api_key)] = None) -> None:
    """A change key, whatever the method."""
    denial = access_denial(request.app.state.settings, "POST", request.url.path, key)
    if denial is not None:
        raise Unauthorized(denial)


SessionDep = Annotated[Session, Depends(_db)]
SettingsDep = Annotated[Settings, Depends(_settings)]
JobsDep = Annotated[JobManager, Depends(_jobs)]
FleetDep = Annotated[Fleet, Depends(_fleet)]
KeyDep = Depends(require_key)
AccessDep = Depends(require_access)
