"""Typed dependencies shared by the routers: the database session, the API key, the managers.

All but the session are ``async``: FastAPI runs a sync dependency in the request thread pool, and a
key check or a look-up in ``app.state`` need not wait for a thread when the service is busy.
"""

from __future__ import annotations

from collections.abc import AsyncIterator
from typing import Annotated

import anyio
import anyio.to_thread
from fastapi import Depends, Request, Security
from fastapi.security import APIKeyHeader
from sqlalchemy.exc import TimeoutError as SATimeoutError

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


async def _db(request: Request) -> AsyncIterator[Session]:
    # A request holds one of ``app.state.db_sessions`` (as many as the pool has connections for
    # requests) for its session's life, waiting for it asynchronously, holding nothing. Without that
    # bound, sessions of finished routes wait for a request thread to serialise their answer while
    # every thread waits for a connection those sessions hold: a deadlock until the pool times out.
    # The close runs on a limiter of its own for the same reason. Making a Session does no I/O.
    state = request.app.state
    try:
        with anyio.fail_after(state.settings.db_pool_timeout_s):
            await state.db_sessions.acquire()
    except TimeoutError:
        raise SATimeoutError("no database session came free in time") from None
    db = Session(state.engine)
    try:
        yield db
    finally:
        try:
            await anyio.to_thread.run_sync(db.close, limiter=state.db_closers)
        finally:
            state.db_sessions.release()


async def _settings(request: Request) -> Settings:
    return request.app.state.settings  # type: ignore[no-any-return]


async def _jobs(request: Request) -> JobManager:
    return request.app.state.jobs  # type: ignore[no-any-return]


async def _fleet(request: Request) -> Fleet:
    return request.app.state.fleet  # type: ignore[no-any-return]


async def require_access(request: Request, key: Annotated[str | None, Security(_api_key)] = None) -> None:
    """The key rule of :func:`access_denial` for this request's method (the ASGI guard applies it
    first, before the body is read; this declares the key in the OpenAPI document)."""
    denial = access_denial(request.app.state.settings, request.method, request.url.path, key)
    if denial is not None:
        raise Unauthorized(denial)


async def require_key(request: Request, key: Annotated[str | None, Security(_api_key)] = None) -> None:
    """A change key, whatever the method."""
    denial = access_denial(request.app.state.settings, "POST", request.url.path, key)
    if denial is not None:
        raise Unauthorized(denial)


# scope="function": the session (and its pooled connection) is closed when the route function
# returns, not after the answer has been sent: under load the sending can take longer than the work.
SessionDep = Annotated[Session, Depends(_db, scope="function")]
SettingsDep = Annotated[Settings, Depends(_settings)]
JobsDep = Annotated[JobManager, Depends(_jobs)]
FleetDep = Annotated[Fleet, Depends(_fleet)]
KeyDep = Depends(require_key)
AccessDep = Depends(require_access)
