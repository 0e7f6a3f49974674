"""The MAVSDK back end (MAVSDK 4.x ctypes wrapper, ``mission_raw``): the only module importing mavsdk.

MAVSDK runs its own mission protocol client (0.5 s × 5 retries, not settable from Python) and cannot
sign messages; the caller refuses signing keys before it gets here.
"""

from __future__ import annotations

import contextlib
import logging
import threading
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


def _call_within(start: Callable[[Callable[..., None]], None], cancel: Callable[[], Any], limit_s: float) -> tuple[Any, ...] | None:
    """Run one of MAVSDK's asynchronous calls and wait at most ``limit_s`` for its callback.

    MAVSDK's blocking calls keep re-trying at their own pace (0.5 s × 5 per message, not settable
    from Python), so a --timeout could not bound them: still uploading at 165 s with ``--timeout 45``.
    On time-out the transfer is cancelled and None returned.
    """
    done = threading.Event()
    box: list[tuple[Any, ...]] = []

    def callback(*args: Any) -> None:
        box.append(args)
        done.set()

    start(callback)
    if done.wait(max(0.0, limit_s)):
        return box[0]
    with contextlib.suppress(MissionRawError):  # nothing left to cancel
        cancel()
    done.wait(2.0)  # let the cancelled call report before its callback object goes away
    return None


@dataclass
class MavsdkVehicle:
    mission_raw: Any
    system_id: int
    autopilot: int
    vehicle_type: int  # MAV_TYPE as far as MAVSDK tells it (fixed wing or a multicopter)

    def upload(
        self, items: list[MissionItem], *, timeouts: Timeouts, progress: Callable[[int, int], None] | None = None
    ) -> TransferOutcome:
        raw = [_to_raw(it) for it in items]
        got = _call_within(
            lambda cb: self.mission_raw.upload_mission_async(raw, lambda result, _ud: cb(result)),
            self.mission_raw.cancel_mission_upload, timeouts.overall_s,
        )
        if got is None:
            # MAVSDK does not say how far it got; a read-back decides what the vehicle holds
            return TransferOutcome(TransferStatus.TIMEOUT, reason=f"MAVSDK upload_mission() did not finish within "
                                   f"{timeouts.overall_s:g} s (cancelled)", items_sent=len(items), ack_lost=True)
        result = got[0]
        if result != MissionRawResult.SUCCESS:
            out = _outcome(MissionRawError(result, "upload_mission()"), "upload_mission()")
            # MAVSDK reports TIMEOUT when the final ACK was lost, though the vehicle may hold the list
            out.ack_lost = out.status == TransferStatus.TIMEOUT
            return out
        if progress is not None:
            progress(len(items), len(items))
        return TransferOutcome(TransferStatus.DONE, items_sent=len(items))

    def download(self, *, timeouts: Timeouts, progress: Callable[[int, int], None] | None = None) -> TransferOutcome:
        got = _call_within(
            lambda cb: self.mission_raw.download_mission_async(lambda result, data, _ud: cb(result, data)),
            self.mission_raw.cancel_mission_download, timeouts.overall_s,
        )
        if got is None:
            return TransferOutcome(TransferStatus.TIMEOUT, reason=f"MAVSDK download_mission() did not finish within {timeouts.overall_s:g} s (cancelled)")
        result, raw = got
        if result == MissionRawResult.NO_MISSION_AVAILABLE:
            return TransferOutcome(TransferStatus.DONE, items=[])
        if result != MissionRawResult.SUCCESS:
            return _outcome(MissionRawError(result, "download_mission()"), "download_mission()")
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
