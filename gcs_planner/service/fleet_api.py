"""REST resources: vehicles (MAVLink endpoints), uploads of a plan's missions, delivery reports."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query
from sqlmodel import col, select

from gcs_planner.errors import NotFoundError
from gcs_planner.service import logs
from gcs_planner.service.api import _ERRORS
from gcs_planner.service.db import VehicleRow
from gcs_planner.service.deps import FleetDep, KeyDep, SessionDep
from gcs_planner.service.schemas import VehicleIn, VehicleOut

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


def get_vehicle_row(session: SessionDep, vehicle_id: str) -> VehicleRow:
    row = session.get(VehicleRow, vehicle_id)
    if row is None:
        raise NotFoundError(f"no vehicle {vehicle_id!r}")
    return row


@router.post("/vehicles", status_code=201, tags=["vehicles"], dependencies=[KeyDep], responses=_ERRORS)
def register_vehicle(body: VehicleIn, session: SessionDep, fleet: FleetDep) -> VehicleOut:
    """Register a MAVLink endpoint; the service starts watching its heartbeat and telemetry."""
    row = VehicleRow(**body.model_dump())
    session.add(row)
    session.commit()
    session.refresh(row)
    with logs.log_ids(vehicle_id=row.id):
        logs.info("vehicle registered", system_id=row.system_id, backend=row.backend, signed=row.signing_key_ref is not None)
    return _vehicle_out(row, fleet)


@router.get("/vehicles", tags=["vehicles"])
def list_vehicles(session: SessionDep, fleet: FleetDep, limit: Annotated[int, Query(ge=1, le=500)] = 100) -> list[VehicleOut]:
    rows = session.exec(select(VehicleRow).order_by(col(VehicleRow.created_at)).limit(limit)).all()
    return [_vehicle_out(r, fleet) for r in rows]


@router.get("/vehicles/{vehicle_id}", tags=["vehicles"], responses=_ERRORS)
def get_vehicle(vehicle_id: str, session: SessionDep, fleet: FleetDep) -> VehicleOut:
    return _vehicle_out(get_vehicle_row(session, vehicle_id), fleet)
