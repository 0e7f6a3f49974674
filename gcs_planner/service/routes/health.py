"""``GET /api/health``: the service answers and its database does (no key needed)."""

from __future__ import annotations

from fastapi import APIRouter, Request
from fastapi.responses import JSONResponse

from gcs_planner.service.db import DatabaseProbe

router = APIRouter(tags=["service"])


@router.get("/health", responses={503: {"description": "the database has not answered recently"}})
async def health(request: Request) -> JSONResponse:
    """200 while the database answered its last background probe, else 503 with why.

    Answered on the event loop from that probe's result, so it never waits behind busy request
    threads; ``reads`` says whether reading needs a key (``key``) or not (``open``), for the page.
    """
    probe: DatabaseProbe = request.app.state.db_probe
    settings = request.app.state.settings
    ok, why = probe.state()
    body = {"status": "ok" if ok else "unavailable", "reads": "open" if settings.open_reads else "key", "database": why}
    return JSONResponse(body, status_code=200 if ok else 503)
