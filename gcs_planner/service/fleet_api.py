"""REST resources: vehicles (MAVLink endpoints), uploads of a plan's missions, delivery reports."""

from __future__ import annotations

import asyncio
from typing import Annotated, Any

from fastapi import APIRouter, Query, Request, Response
from fastapi.responses import StreamingResponse
from sqlmodel import col, select

from gcs_planner.errors import ConflictError, InputError, NotFoundError
from gcs_planner.service import logs
from gcs_planner.service.api import _ERRORS, _sse, load_plan
from gcs_planner.service.db import DeliveryRow, UploadRow, VehicleRow
from gcs_planner.service.deps import FleetDep, KeyDep, SessionDep
from gcs_planner.service.fleet import resolve_signing_key
from gcs_planner.service.schemas import DeliveryOut, ErrorOut, UploadIn, UploadOut, VehicleIn, VehicleOut

router = APIRouter(prefix="/api")


def _vehicle_out(row: VehicleRow, fleet: FleetDep) -> VehicleOut:
    return VehicleOut(
        id=row.id,
        name=row.name,
        connection=row.connection,
        system_id=row.system_id,
        backend=row.backend,
        signed=row.signing_key_ref is not None,
        created_at=row.created_at,
        link=fleet.link_state(row.id),
    )


def get_vehicle_row(db: SessionDep, vehicle_id: str) -> VehicleRow:
    row = db.get(VehicleRow, vehicle_id)
    if row is None:
        raise NotFoundError(f"no vehicle {vehicle_id!r}")
    return row


@router.post("/vehicles", status_code=201, tags=["vehicles"], dependencies=[KeyDep], responses=_ERRORS)
def register_vehicle(body: VehicleIn, db: SessionDep, fleet: FleetDep) -> VehicleOut:
    """Register a MAVLink endpoint; the service starts watching its heartbeat and telemetry."""
    from gcs_planner.link import parse_connection

    parse_connection(body.connection)
    if body.backend == "mavsdk" and body.signing_key_ref is not None:
        raise InputError("signing_key_ref: MAVSDK cannot sign MAVLink 2 messages; use backend pymavlink")
    resolve_signing_key(body.signing_key_ref)  # a reference that leads nowhere is refused now, not at upload
    row = VehicleRow(**body.model_dump())
    db.add(row)
    db.commit()
    db.refresh(row)
    fleet.watch(row)
    with logs.log_ids(vehicle_id=row.id):
        logs.info("vehicle registered", system_id=row.system_id, backend=row.backend, signed=row.signing_key_ref is not None)
    return _vehicle_out(row, fleet)


@router.get("/vehicles", tags=["vehicles"])
def list_vehicles(db: SessionDep, fleet: FleetDep, limit: Annotated[int, Query(ge=1, le=500)] = 100) -> list[VehicleOut]:
    rows = db.exec(select(VehicleRow).order_by(col(VehicleRow.created_at)).limit(limit)).all()
    return [_vehicle_out(r, fleet) for r in rows]


@router.get("/vehicles/{vehicle_id}", tags=["vehicles"], responses=_ERRORS)
def get_vehicle(vehicle_id: str, db: SessionDep, fleet: FleetDep) -> VehicleOut:
    return _vehicle_out(get_vehicle_row(db, vehicle_id), fleet)


@router.delete("/vehicles/{vehicle_id}", status_code=204, tags=["vehicles"], dependencies=[KeyDep], responses=_ERRORS)
def delete_vehicle(vehicle_id: str, db: SessionDep, fleet: FleetDep) -> Response:
    row = get_vehicle_row(db, vehicle_id)
    fleet.forget(row.id)
    db.delete(row)
    db.commit()
    with logs.log_ids(vehicle_id=vehicle_id):
        logs.info("vehicle removed")
    return Response(status_code=204)


@router.get(
    "/vehicles/{vehicle_id}/telemetry", tags=["vehicles"],
    responses={**_ERRORS, 200: {"content": {"text/event-stream": {}}}},
)
async def vehicle_telemetry(
    vehicle_id: str, request: Request, db: SessionDep, fleet: FleetDep,
    rate_hz: Annotated[float, Query(gt=0, le=20)] = 4.0,
) -> StreamingResponse:
    """Server-sent events: ``state`` (heartbeat, mode, position, local x/y once a plan is on it)
    at ``rate_hz``, and ``delivery`` whenever a delivery is measured."""
    row = get_vehicle_row(db, vehicle_id)
    sent: dict[str, str] = {}
    stored = db.exec(select(DeliveryRow).where(DeliveryRow.vehicle_id == row.id)).all()
    backlog = [d.model_dump(mode="json") for d in stored]

    async def stream() -> Any:
        period = 1.0 / rate_hz
        for d in backlog:
            sent[d["id"]] = d["source"]
            yield _sse("delivery", d)
        while not await request.is_disconnected():
            yield _sse("state", fleet.link_state(row.id))
            w = fleet.watcher(row.id)
            for d in list(w.deliveries) if w else []:
                if sent.get(d["id"]) != d["source"]:
                    sent[d["id"]] = d["source"]
                    yield _sse("delivery", d)
            await asyncio.sleep(period)

    return StreamingResponse(stream(), media_type="text/event-stream", headers={"Cache-Control": "no-cache"})


# -- uploads and deliveries -----------------------------------------------------------------------


@router.post(
    "/uploads", status_code=201, tags=["uploads"], dependencies=[KeyDep],
    responses={**_ERRORS, 502: {"model": ErrorOut, "description": "a vehicle link failed; the body lists each UAV"}},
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


@router.get("/uploads", tags=["uploads"])
def list_uploads(db: SessionDep, limit: Annotated[int, Query(ge=1, le=500)] = 100) -> list[UploadOut]:
    rows = db.exec(select(UploadRow).order_by(col(UploadRow.created_at).desc()).limit(limit)).all()
    return [UploadOut.model_validate(r, from_attributes=True) for r in rows]


@router.get("/uploads/{upload_id}", tags=["uploads"], responses=_ERRORS)
def get_upload(upload_id: str, db: SessionDep) -> UploadOut:
    row = db.get(UploadRow, upload_id)
    if row is None:
        raise NotFoundError(f"no upload {upload_id!r}")
    return UploadOut.model_validate(row, from_attributes=True)


@router.get("/deliveries", tags=["uploads"])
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
