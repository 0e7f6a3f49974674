"""The pymavlink back end: our own mission-protocol client over :class:`MavLink`."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass

from gcs_planner.link._connection import Connection
from gcs_planner.link._protocol import Timeouts, TransferOutcome, clear_items, download_items, upload_items
from gcs_planner.link._pymavlink import MavLink
from gcs_planner.mission import MissionItem

MAV_CMD_DO_SET_MISSION_CURRENT = 224


@dataclass
class PymavlinkVehicle:
    link: MavLink
    system_id: int
    component_id: int
    autopilot: int
    vehicle_type: int  # MAV_TYPE from the heartbeat
    base_mode: int = 0
    custom_mode: int = 0

    def upload(
        self, items: list[MissionItem], *, timeouts: Timeouts, progress: Callable[[int, int], None] | None = None
    ) -> TransferOutcome:
        return upload_items(self.link, self.system_id, self.component_id, items, timeouts=timeouts, progress=progress)

    def download(self, *, timeouts: Timeouts, progress: Callable[[int, int], None] | None = None) -> TransferOutcome:
        return download_items(self.link, self.system_id, self.component_id, timeouts=timeouts, progress=progress)

    def mission_current(self, *, timeout_s: float = 2.5) -> int | None:
        """The seq of the vehicle's next MISSION_CURRENT (streamed at about 1 Hz), or None."""
        deadline = time.monotonic() + timeout_s
        while (left := deadline - time.monotonic()) > 0:
            msg = self.link.recv({"MISSION_CURRENT"}, min(left, 0.2))
            if msg is not None and msg.src_system == self.system_id:
                return int(msg["seq"])
        return None

    def set_current(self, seq: int, *, timeout_s: float = 1.5, retries: int = 3) -> int | None:
        """MAV_CMD_DO_SET_MISSION_CURRENT(seq): the COMMAND_ACK result, or None when none came."""
        for confirmation in range(retries + 1):
            self.link.send(
                "COMMAND_LONG", target_system=self.system_id, target_component=self.component_id,
                command=MAV_CMD_DO_SET_MISSION_CURRENT, confirmation=confirmation, param1=float(seq), param2=0.0,
                param3=0.0, param4=0.0, param5=0.0, param6=0.0, param7=0.0,
            )
            deadline = time.monotonic() + timeout_s
            while (left := deadline - time.monotonic()) > 0:
                msg = self.link.recv({"COMMAND_ACK"}, min(left, 0.2))
                if msg is not None and msg.src_system == self.system_id and int(msg["command"]) == MAV_CMD_DO_SET_MISSION_CURRENT:
                    return int(msg["result"])
        return None

    def clear(self, *, timeouts: Timeouts) -> TransferOutcome:
        return clear_items(self.link, self.system_id, self.component_id, timeouts=timeouts)


@contextmanager
def open_vehicle(
    conn: Connection, system_id: int, *, signing_key: bytes | None, heartbeat_timeout_s: float
) -> Iterator[PymavlinkVehicle]:
    link = MavLink(conn, signing_key=signing_key)
    try:
        hb = link.wait_heartbeat(system_id=system_id, timeout_s=heartbeat_timeout_s)
        yield PymavlinkVehicle(link, hb.system_id, hb.component_id, hb.autopilot, hb.vehicle_type, hb.base_mode, hb.custom_mode)
    finally:
        link.close()
