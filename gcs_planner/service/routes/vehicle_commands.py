"""Vehicle commands: arm, start the mission, set the current item, RTL, abort (a change key is needed)."""

from __future__ import annotations

from typing import Literal

import anyio.to_thread
from fastapi import APIRouter
from pydantic import BaseModel, ConfigDict, Field, model_validator

from gcs_planner.errors import ConflictError
from gcs_planner.link import run_vehicle_command
from gcs_planner.service import logs
from gcs_planner.service.crud import get_vehicle_row
from gcs_planner.service.deps import FleetDep, SessionDep
from gcs_planner.service.http import ERRORS

router = APIRouter(tags=["vehicles"])


class CommandIn(BaseModel):
    model_config = ConfigDict(extra="forbid")

    command: Literal["arm", "disarm", "start", "set-current", "rtl", "abort"] = Field(
        description="start = AUTO + MISSION_START from the first item; abort = hold where it is (LOITER); rtl = return to launch"
    )
    seq: int | None = Field(default=None, ge=0, le=65535, description="mission item, for set-current")

    @model_validator(mode="after")
    def _seq_for_set_current(self) -> CommandIn:
        if self.command == "set-current" and self.seq is None:
            raise ValueError("set-current needs seq")
        return self


class CommandOut(BaseModel):
    vehicle_id: str
    command: str
    result: str  # MAV_RESULT of the vehicle's COMMAND_ACK
    profile: str  # the autopilot the command was spelled for
    mode: str  # the mode in the vehicle's last heartbeat


@router.post("/vehicles/{vehicle_id}/commands", responses=ERRORS)
async def command_vehicle(vehicle_id: str, body: CommandIn, db: SessionDep, fleet: FleetDep) -> CommandOut:
    """Send one command over the vehicle's watched link, in its own autopilot's terms.

    409 when the service has no live link to the vehicle; 502 when the vehicle refuses it or does
    not acknowledge it (the reason names its COMMAND_ACK result).
    """
    row = get_vehicle_row(db, vehicle_id)
    watcher = fleet.watcher(row.id)
    monitor = watcher.monitor if watcher is not None else None
    if monitor is None or not monitor.state().connected:
        raise ConflictError(f"vehicle {row.name} has no live link ({fleet.link_state(row.id).get('detail', 'no heartbeat')})")
    result = await anyio.to_thread.run_sync(run_vehicle_command, monitor, body.command, body.seq)
    with logs.log_ids(vehicle_id=row.id):
        logs.info("vehicle command", command=body.command, seq=body.seq, result=result.name)
    return CommandOut(vehicle_id=row.id, command=body.command, result=result.name, profile=monitor.profile.name, mode=monitor.mode_name())
