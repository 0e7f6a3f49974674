"""``GET /api/health``: the service answers and its database does."""

from __future__ import annotations

from fastapi import APIRouter
from sqlmodel import select

from gcs_planner.service.db import ScenarioRow
from gcs_planner.service.deps import SessionDep, SettingsDep

router = APIRouter(tags=["service"])


@router.get("/health")
def health(db: SessionDep, settings: SettingsDep) -> dict[str, str]:
    """Needs no key; ``reads`` says whether reading does (``key``) or not (``open``), for the page."""
    db.exec(select(ScenarioRow.id).limit(1)).first()
    return {"status": "ok", "reads": "open" if settings.open_reads else "key"}
