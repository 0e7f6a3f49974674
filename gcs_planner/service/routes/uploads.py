"""Uploads of a plan's missions to its vehicles, and the delivery reports measured from telemetry."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query
from sqlmodel import col, select

from gcs_planner.errors import ConflictError, NotFoundError
from gcs_planner.service.crud import load_plan
from gcs_planner.service.db import DeliveryRow, UploadRow
from gcs_planner.service.deps import FleetDep, KeyDep, SessionDep
from gcs_planner.service.http import ERRORS
from gcs_planner.service.schemas import DeliveryOut, ErrorOut, UploadIn, UploadOut

router = APIRouter(tags=["uploads"])


@router.post(
    "/uploads", status_code=201, dependencies=[KeyDep],
    responses={**ERRORS, 502: {"model": ErrorOut, "description": "a vehicle link failed; the body lists each UAV"}},
)
def create_upload(body: UploadIn, db: SessionDep, fleet: FleetDep) -> UploadOut:
    """Upload a plan's missions to its vehicles, read each back and compare; optionally start them.

    201 only when every UAV's mission is verified (and started, if asked); otherwise 502 with the
    upload's id and a result per UAV. Either way the upload is stored.
    """
    prow, plan = load_plan(db, body.plan_id)
    if not plan.ok:
        raise ConflictError(f"plan {prow.id} is {plan.status.value}: {plan.reason}; there is nothing safe to upload")
    assigned = fleet.assign(db, plan, body.vehicles)
    up = fleet.upload(prow, plan, assigned, start=body.start)
    return UploadOut.model_validate(up, from_attributes=True)


@router.get("/uploads")
def list_uploads(db: SessionDep, limit: Annotated[int, Query(ge=1, le=500)] = 100) -> list[UploadOut]:
    rows = db.exec(select(UploadRow).order_by(col(UploadRow.created_at).desc()).limit(limit)).all()
    return [UploadOut.model_validate(r, from_attributes=True) for r in rows]


@router.get("/uploads/{upload_id}", responses=ERRORS)
def get_upload(upload_id: str, db: SessionDep) -> UploadOut:
    row = db.get(UploadRow, upload_id)
    if row is None:
        raise NotFoundError(f"no upload {upload_id!r}")
    return UploadOut.model_validate(row, from_attributes=True)


@router.get("/deliveries")
def list_deliveries(
    db: SessionDep,
    upload_id: Annotated[str | None, Query(max_length=32)] = None,
    plan_id: Annotated[str | None, Query(max_length=32)] = None,
    vehicle_id: Annotated[str | None, Query(max_length=32)] = None,
    site_id: Annotated[str | None, Query(max_length=64)] = None,
) -> list[DeliveryOut]:
    """Deliveries measured from telemetry, per vehicle and site (filter by upload, plan, vehicle, site)."""
    q = select(DeliveryRow)
    for column, value in (
        (DeliveryRow.upload_id, upload_id), (DeliveryRow.plan_id, plan_id),
        (DeliveryRow.vehicle_id, vehicle_id), (DeliveryRow.site_id, site_id),
    ):
        if value is not None:
            q = q.where(column == value)
    rows = db.exec(q.order_by(col(DeliveryRow.created_at))).all()
    return [DeliveryOut.model_validate(r, from_attributes=True) for r in rows]
