"""``GET /api/health``: the service answers and its database does."""

from __future__ import annotations

from fastapi import APIRouter
from sqlmodel import select

from gcs_planner.service.db import ScenarioRow
from gcs_planner.service.deps import SessionDep

router = APIRouter(tags=["service"])


@router.get("/health")
def health(db: SessionDep) -> dict[str, str]:
    db.exec(select(ScenarioRow.id).limit(1)).first()
    return {"status": "ok"}
