"""Vehicles: MAVLink endpoints the service watches, and their telemetry stream."""

from __future__ import annotations

import asyncio
from typing import Annotated, Any

import anyio.to_thread
from fastapi import APIRouter, Query, Request, Response
from fastapi.responses import StreamingResponse
from sqlmodel import col, select

from gcs_planner.errors import InputError
from gcs_planner.link import parse_connection
from gcs_planner.service import logs
from gcs_planner.service.crud import get_vehicle_row
from gcs_planner.service.db import DeliveryRow, Session, VehicleRow
from gcs_planner.service.deps import FleetDep, KeyDep, SessionDep, SettingsDep
from gcs_planner.service.fleet import Fleet
from gcs_planner.service.http import ERRORS, EVENT_STREAM, sse
from gcs_planner.service.keys import resolve_signing_key
from gcs_planner.service.schemas import VehicleIn, VehicleOut

router = APIRouter(tags=["vehicles"])


def vehicle_out(row: VehicleRow, fleet: Fleet) -> VehicleOut:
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


@router.post("/vehicles", status_code=201, dependencies=[KeyDep], responses=ERRORS)
def register_vehicle(body: VehicleIn, db: SessionDep, fleet: FleetDep, settings: SettingsDep) -> VehicleOut:
    """Register a MAVLink endpoint; the service starts watching its heartbeat and telemetry."""
    parse_connection(body.connection)
    if body.backend == "mavsdk" and body.signing_key_ref is not None:
        raise InputError("signing_key_ref: MAVSDK cannot sign MAVLink 2 messages; use backend pymavlink")
    resolve_signing_key(body.signing_key_ref, settings)  # a reference that leads nowhere is refused now, not at upload
    row = VehicleRow(**body.model_dump())
    db.add(row)
    db.commit()
    db.refresh(row)
    fleet.watch(row)
    with logs.log_ids(vehicle_id=row.id):
        logs.info("vehicle registered", system_id=row.system_id, backend=row.backend, signed=row.signing_key_ref is not None)
    return vehicle_out(row, fleet)


@router.get("/vehicles")
def list_vehicles(db: SessionDep, fleet: FleetDep, limit: Annotated[int, Query(ge=1, le=500)] = 100) -> list[VehicleOut]:
    rows = db.exec(select(VehicleRow).order_by(col(VehicleRow.created_at)).limit(limit)).all()
    return [vehicle_out(r, fleet) for r in rows]


@router.get("/vehicles/{vehicle_id}", responses=ERRORS)
def get_vehicle(vehicle_id: str, db: SessionDep, fleet: FleetDep) -> VehicleOut:
    return vehicle_out(get_vehicle_row(db, vehicle_id), fleet)


@router.delete("/vehicles/{vehicle_id}", status_code=204, dependencies=[KeyDep], responses=ERRORS)
def delete_vehicle(vehicle_id: str, db: SessionDep, fleet: FleetDep) -> Response:
    row = get_vehicle_row(db, vehicle_id)
    fleet.forget(row.id)
    db.delete(row)
    db.commit()
    with logs.log_ids(vehicle_id=vehicle_id):
        logs.info("vehicle removed")
    return Response(status_code=204)


@router.get("/vehicles/{vehicle_id}/telemetry", responses=EVENT_STREAM)
async def vehicle_telemetry(
    vehicle_id: str, request: Request, fleet: FleetDep,
    rate_hz: Annotated[float, Query(gt=0, le=20)] = 4.0,
) -> StreamingResponse:
    """Server-sent events: ``state`` (heartbeat, mode, position, local x/y once a plan is on it)
    at ``rate_hz``, and ``delivery`` whenever a delivery is measured.

    The stream holds no database connection: the vehicle and its stored deliveries are read once,
    in a short session, before it starts; later deliveries come from the vehicle's watcher.
    """

    def read() -> tuple[str, list[dict[str, Any]]]:
        with Session(request.app.state.engine) as db:
            row = get_vehicle_row(db, vehicle_id)
            stored = db.exec(select(DeliveryRow).where(DeliveryRow.vehicle_id == row.id)).all()
            return row.id, [d.model_dump(mode="json") for d in stored]

    vid, backlog = await anyio.to_thread.run_sync(read)
    sent: dict[str, str] = {}

    async def stream() -> Any:
        period = 1.0 / rate_hz
        for d in backlog:
            sent[d["id"]] = d["source"]
            yield sse("delivery", d)
        while not await request.is_disconnected():
            yield sse("state", fleet.link_state(vid))
            w = fleet.watcher(vid)
            for d in list(w.deliveries) if w else []:
                if sent.get(d["id"]) != d["source"]:
                    sent[d["id"]] = d["source"]
                    yield sse("delivery", d)
            await asyncio.sleep(period)

    return StreamingResponse(stream(), media_type="text/event-stream", headers={"Cache-Control": "no-store"})
