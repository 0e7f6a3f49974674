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
from gcs_planner.service.settings import Settings

API_KEY_HEADER = "X-API-Key"
_api_key = APIKeyHeader(
    name=API_KEY_HEADER, auto_error=False, description="one of the keys in GCS_API_KEYS; required on every change"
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


def require_key(request: Request, key: Annotated[str | None, Security(_api_key)] = None) -> None:
    settings: Settings = request.app.state.settings
    if not settings.api_keys:
        raise Unauthorized("this service has no API key configured (set GCS_API_KEYS); changes are refused")
    if not settings.key_accepted(key):
        raise Unauthorized(f"missing or unknown {API_KEY_HEADER} header")


SessionDep = Annotated[Session, Depends(_db)]
SettingsDep = Annotated[Settings, Depends(_settings)]
JobsDep = Annotated[JobManager, Depends(_jobs)]
FleetDep = Annotated[Fleet, Depends(_fleet)]
KeyDep = Depends(require_key)
