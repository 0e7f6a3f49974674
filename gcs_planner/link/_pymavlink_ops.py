"""The pymavlink back end: our own mission-protocol client over :class:`MavLink`."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass

from gcs_planner.link._connection import Connection
from gcs_planner.link._protocol import Timeouts, TransferOutcome, clear_items, download_items, upload_items
from gcs_planner.link._pymavlink import MavLink
from gcs_planner.mission import MissionItem


@dataclass
class PymavlinkVehicle:
    link: MavLink
    system_id: int
    component_id: int
    autopilot: int
    vehicle_type: int  # MAV_TYPE from the heartbeat

    def upload(
        self, items: list[MissionItem], *, timeouts: Timeouts, progress: Callable[[int, int], None] | None = None
    ) -> TransferOutcome:
        return upload_items(self.link, self.system_id, self.component_id, items, timeouts=timeouts, progress=progress)

    def download(self, *, timeouts: Timeouts, progress: Callable[[int, int], None] | None = None) -> TransferOutcome:
        return download_items(self.link, self.system_id, self.component_id, timeouts=timeouts, progress=progress)

    def clear(self, *, timeouts: Timeouts) -> TransferOutcome:
        return clear_items(self.link, self.system_id, self.component_id, timeouts=timeouts)


@contextmanager
def open_vehicle(
    conn: Connection, system_id: int, *, signing_key: bytes | None, heartbeat_timeout_s: float
) -> Iterator[PymavlinkVehicle]:
    link = MavLink(conn, signing_key=signing_key)
    try:
        hb = link.wait_heartbeat(system_id=system_id, timeout_s=heartbeat_timeout_s)
        yield PymavlinkVehicle(link, hb.system_id, hb.component_id, hb.autopilot, hb.vehicle_type)
    finally:
        link.close()
