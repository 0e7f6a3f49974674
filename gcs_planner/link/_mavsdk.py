"""The MAVSDK back end (MAVSDK 4.x ctypes wrapper, ``mission_raw``): the only module importing mavsdk.

MAVSDK runs its own mission protocol client (0.5 s × 5 retries, not settable from Python) and cannot
sign messages; the caller refuses signing keys before it gets here.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

from mavsdk import Autopilot, ComponentType, Configuration, Mavsdk
from mavsdk.logging import LogLevel, log_subscribe
from mavsdk.plugins.mission_raw import MissionItem as RawItem
from mavsdk.plugins.mission_raw import MissionRaw, MissionRawError, MissionRawResult
from mavsdk.vehicle import Vehicle

from gcs_planner.autopilots import (
    MAV_AUTOPILOT_ARDUPILOTMEGA,
    MAV_AUTOPILOT_GENERIC,
    MAV_AUTOPILOT_PX4,
    MAV_TYPE_FIXED_WING,
    MAV_TYPE_QUADROTOR,
)
from gcs_planner.errors import LinkError, LinkTimeout
from gcs_planner.link._connection import Connection
from gcs_planner.link._protocol import Timeouts, TransferOutcome, TransferStatus
from gcs_planner.mission import MissionItem

_log = logging.getLogger("gcs_planner.link.mavsdk")
_LOG_LEVELS = {LogLevel.DEBUG: logging.DEBUG, LogLevel.INFO: logging.INFO, LogLevel.WARN: logging.WARNING, LogLevel.ERROR: logging.ERROR}


def _to_logging(level: LogLevel, message: str, file: str | None, line: int) -> bool:
    # MAVSDK prints to stdout by default, which would corrupt --json output; Python logging decides instead
    _log.log(_LOG_LEVELS.get(level, logging.INFO), "%s", message)
    return True


log_subscribe(_to_logging)

_AUTOPILOT_CODE = {
    Autopilot.ARDUPILOT: MAV_AUTOPILOT_ARDUPILOTMEGA,
    Autopilot.PX4: MAV_AUTOPILOT_PX4,
    Autopilot.GENERIC: MAV_AUTOPILOT_GENERIC,
    Autopilot.UNKNOWN: MAV_AUTOPILOT_GENERIC,
}
_TIMEOUT_RESULTS = {MissionRawResult.TIMEOUT, MissionRawResult.NO_SYSTEM}
_REJECT_RESULTS = {
    MissionRawResult.DENIED, MissionRawResult.TOO_MANY_MISSION_ITEMS, MissionRawResult.UNSUPPORTED,
    MissionRawResult.INVALID_ARGUMENT, MissionRawResult.INVALID_SEQUENCE, MissionRawResult.MISSION_TYPE_NOT_CONSISTENT,
}


def _to_raw(item: MissionItem) -> RawItem:
    return RawItem(
        seq=item.seq, frame=item.frame, command=item.command, current=item.current,
        autocontinue=item.autocontinue, param1=item.param1, param2=item.param2, param3=item.param3,
        param4=item.param4, x=item.x, y=item.y, z=item.z, mission_type=item.mission_type,
    )


def _from_raw(raw: Any) -> MissionItem:
    return MissionItem(
        seq=raw.seq, frame=raw.frame, command=raw.command, param1=raw.param1, param2=raw.param2,
        param3=raw.param3, param4=raw.param4, x=raw.x, y=raw.y, z=raw.z, current=raw.current,
        autocontinue=raw.autocontinue, mission_type=raw.mission_type,
    )


def _outcome(exc: MissionRawError, what: str) -> TransferOutcome:
    if exc.result in _TIMEOUT_RESULTS:
        status = TransferStatus.TIMEOUT
    elif exc.result in _REJECT_RESULTS:
        status = TransferStatus.REJECTED
    else:
        status = TransferStatus.TIMEOUT if exc.result == MissionRawResult.PROTOCOL_ERROR else TransferStatus.REJECTED
    return TransferOutcome(status, reason=f"MAVSDK {what}: {exc.result.name}")


@dataclass
class MavsdkVehicle:
    mission_raw: Any
    system_id: int
    autopilot: int
    vehicle_type: int  # MAV_TYPE as far as MAVSDK tells it (fixed wing or a multicopter)

    def upload(
        self, items: list[MissionItem], *, timeouts: Timeouts, progress: Callable[[int, int], None] | None = None
    ) -> TransferOutcome:
        try:
            self.mission_raw.upload_mission([_to_raw(it) for it in items])
        except MissionRawError as exc:
            return _outcome(exc, "upload_mission()")
        if progress is not None:
            progress(len(items), len(items))
        return TransferOutcome(TransferStatus.DONE, items_sent=len(items))

    def download(self, *, timeouts: Timeouts, progress: Callable[[int, int], None] | None = None) -> TransferOutcome:
        try:
            raw = self.mission_raw.download_mission()
        except MissionRawError as exc:
            if exc.result == MissionRawResult.NO_MISSION_AVAILABLE:
                return TransferOutcome(TransferStatus.DONE, items=[])
            return _outcome(exc, "download_mission()")
        items = [_from_raw(r) for r in raw]
        if progress is not None:
            progress(len(items), len(items))
        return TransferOutcome(TransferStatus.DONE, items=items)

    def clear(self, *, timeouts: Timeouts) -> TransferOutcome:
        try:
            self.mission_raw.clear_mission()
        except MissionRawError as exc:
            return _outcome(exc, "clear_mission()")
        return TransferOutcome(TransferStatus.DONE)


@contextmanager
def open_vehicle(
    conn: Connection, system_id: int, *, signing_key: bytes | None, heartbeat_timeout_s: float
) -> Iterator[MavsdkVehicle]:
    if signing_key is not None:
        raise LinkError("MAVSDK cannot sign MAVLink 2 messages")
    cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    sdk = Mavsdk(cfg)
    try:
        result = sdk.add_any_connection(conn.mavsdk_url)
        if result.name != "SUCCESS":
            raise LinkError(f"MAVSDK cannot open {conn} ({conn.mavsdk_url}): {result.name}")
        deadline = time.monotonic() + heartbeat_timeout_s
        system = None
        others: set[int] = set()
        # MAVSDK only counts a heartbeat from component 1 with a real autopilot type as an autopilot.
        while system is None and time.monotonic() < deadline:
            for s in sdk.get_systems():
                sid = s.get_system_id()
                if sid == system_id and s.has_autopilot():
                    system = s
                    break
                others.add(sid)
            else:
                time.sleep(0.05)
        if system is None:
            others.discard(system_id)
            if others:
                raise LinkError(
                    f"system id mismatch at {conn}: expected system {system_id}, heard system "
                    f"{', '.join(str(s) for s in sorted(others))}"
                )
            raise LinkTimeout(f"no autopilot heartbeat from system {system_id} at {conn} within {heartbeat_timeout_s:g} s (MAVSDK)")
        # MAVSDK reports GENERIC for a moment after discovery and the real type only after it has
        # looked at the autopilot more closely; a generic vehicle costs this wait once per connection.
        kind = system.autopilot_type()
        settle = time.monotonic() + 1.5
        while kind in (Autopilot.UNKNOWN, Autopilot.GENERIC) and time.monotonic() < settle:
            time.sleep(0.05)
            kind = system.autopilot_type()
        code = _AUTOPILOT_CODE.get(kind, MAV_AUTOPILOT_GENERIC)
        mav_type = MAV_TYPE_QUADROTOR if system.vehicle_type() == Vehicle.MULTICOPTER else MAV_TYPE_FIXED_WING
        yield MavsdkVehicle(MissionRaw(system), system_id, code, mav_type)
    finally:
        sdk.destroy()
        cfg.destroy()
