"""Upload, download and verify a mission over one of two back ends (pymavlink or MAVSDK)."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from enum import StrEnum
from typing import Any, Literal

from gcs_planner.errors import InputError, UploadError
from gcs_planner.link._connection import Connection, parse_connection
from gcs_planner.link._protocol import Timeouts
from gcs_planner.mission import Mission, MissionItem, first_mismatch
from gcs_planner.mission._items import AUTOPILOT_CODES, MAV_AUTOPILOT_ARDUPILOTMEGA

Backend = Literal["pymavlink", "mavsdk"]
BACKENDS: tuple[str, ...] = ("pymavlink", "mavsdk")
UploadProgress = Callable[[str, int, int], None]  # (phase "upload" | "verify", done, total)


class UploadStatus(StrEnum):
    VERIFIED = "VERIFIED"  # sent, read back, and equal item by item
    MISMATCH = "MISMATCH"  # the vehicle holds something else than was sent
    REJECTED = "REJECTED"  # the vehicle refused the mission (error ACK)
    TIMEOUT = "TIMEOUT"  # the vehicle stopped answering within the protocol's retries
    FAILED = "FAILED"  # the back end reported some other failure


@dataclass(frozen=True)
class UploadResult:
    status: UploadStatus
    reason: str
    mismatch: str | None
    backend: str
    connection: str
    system_id: int
    items: int
    items_sent: int  # item messages sent, re-sends included (pymavlink; MAVSDK does not say)
    retries: int
    nacks: int
    elapsed_s: float
    upload_s: float
    verify_s: float

    @property
    def verified(self) -> bool:
        return self.status == UploadStatus.VERIFIED

    def to_dict(self) -> dict[str, Any]:
        return {**asdict(self), "status": self.status.value, "verified": self.verified}

    def raise_for_status(self) -> UploadResult:
        if not self.verified:
            raise UploadError(f"upload to system {self.system_id} at {self.connection} {self.status.value}: {self.reason}")
        return self


def expected_autopilot_matches(mission: Mission, heartbeat_autopilot: int) -> str | None:
    """None when the vehicle's autopilot fits the mission's flavour, else why not."""
    vehicle_is_ardupilot = heartbeat_autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA
    if mission.has_home_item and not vehicle_is_ardupilot:
        return (
            f"the mission is built for ArduPilot (seq 0 = home) but system {mission.system_id} reports "
            f"autopilot {heartbeat_autopilot}; rebuild it with autopilot='{_flavour(heartbeat_autopilot)}'"
        )
    if not mission.has_home_item and vehicle_is_ardupilot:
        return (
            f"system {mission.system_id} is an ArduPilot vehicle, which treats seq 0 as home, but the mission "
            f"is built for '{mission.autopilot}'; rebuild it with autopilot='ardupilot'"
        )
    return None


def _flavour(code: int) -> str:
    return next((k for k, v in AUTOPILOT_CODES.items() if v == code), "generic")


def _check_backend(backend: str, signing_key: bytes | None) -> None:
    if backend not in BACKENDS:
        raise InputError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    if backend == "mavsdk" and signing_key is not None:
        raise InputError("MAVSDK cannot sign MAVLink 2 messages; use backend 'pymavlink' with a signing key")


def upload_mission(
    connection: str | Connection,
    mission: Mission,
    *,
    backend: Backend = "pymavlink",
    signing_key: bytes | None = None,
    timeout_s: float = 60.0,
    heartbeat_timeout_s: float = 10.0,
    timeouts: Timeouts | None = None,
    progress: UploadProgress | None = None,
) -> UploadResult:
    """Upload ``mission`` to the vehicle with its system id, read it back, and compare.

    Returns a result with a status (VERIFIED only when the read-back equals what was sent). Raises
    InputError for bad arguments, LinkTimeout when no heartbeat comes, LinkError on a system id
    mismatch, UploadError when the vehicle's autopilot does not fit the mission's flavour.
    """
    conn = connection if isinstance(connection, Connection) else parse_connection(connection)
    _check_backend(backend, signing_key)
    if not mission.items:
        raise InputError("the mission has no items")
    t = timeouts or Timeouts(overall_s=timeout_s)
    if backend == "pymavlink":
        from gcs_planner.link import _pymavlink_ops as ops
    else:
        from gcs_planner.link import _mavsdk as ops  # type: ignore[no-redef]
    t0 = time.monotonic()
    with ops.open_vehicle(conn, mission.system_id, signing_key=signing_key, heartbeat_timeout_s=heartbeat_timeout_s) as vehicle:
        problem = expected_autopilot_matches(mission, vehicle.autopilot)
        if problem:
            raise UploadError(problem)
        sent = list(mission.items)
        up = vehicle.upload(sent, timeouts=t, progress=(lambda d, n: progress("upload", d, n)) if progress else None)
        t1 = time.monotonic()
        mismatch: str | None = None
        if up.status == "DONE" or up.ack_lost:
            # Verify even when the final ACK was lost: the vehicle may hold the mission all the same.
            down = vehicle.download(timeouts=t, progress=(lambda d, n: progress("verify", d, n)) if progress else None)
            if down.status != "DONE" or down.items is None:
                status, reason = UploadStatus.TIMEOUT if down.status == "TIMEOUT" else UploadStatus.FAILED, f"read-back failed: {down.reason}"
            else:
                mismatch = first_mismatch(sent, down.items, ardupilot_home=mission.has_home_item)
                if mismatch is None:
                    status = UploadStatus.VERIFIED
                    reason = "read back and equal item by item" + (" (the vehicle's final ACK was lost)" if up.ack_lost else "")
                else:
                    status, reason = UploadStatus.MISMATCH, f"read-back differs: {mismatch}"
        else:
            status = {"REJECTED": UploadStatus.REJECTED, "TIMEOUT": UploadStatus.TIMEOUT}.get(up.status, UploadStatus.FAILED)
            reason = up.reason
        t2 = time.monotonic()
    return UploadResult(
        status=status, reason=reason, mismatch=mismatch, backend=backend, connection=str(conn),
        system_id=mission.system_id, items=len(sent), items_sent=up.items_sent, retries=up.retries,
        nacks=up.nacks, elapsed_s=t2 - t0, upload_s=t1 - t0, verify_s=t2 - t1,
    )


def download_mission(
    connection: str | Connection,
    system_id: int,
    *,
    backend: Backend = "pymavlink",
    signing_key: bytes | None = None,
    timeout_s: float = 60.0,
    heartbeat_timeout_s: float = 10.0,
    timeouts: Timeouts | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> list[MissionItem]:
    """The mission a vehicle holds, as wire items (ArduPilot's home included as seq 0).

    Raises UploadError when the transfer fails (the error tree has no separate download error).
    """
    conn = connection if isinstance(connection, Connection) else parse_connection(connection)
    _check_backend(backend, signing_key)
    t = timeouts or Timeouts(overall_s=timeout_s)
    if backend == "pymavlink":
        from gcs_planner.link import _pymavlink_ops as ops
    else:
        from gcs_planner.link import _mavsdk as ops  # type: ignore[no-redef]
    with ops.open_vehicle(conn, system_id, signing_key=signing_key, heartbeat_timeout_s=heartbeat_timeout_s) as vehicle:
        down = vehicle.download(timeouts=t, progress=progress)
    if down.status != "DONE" or down.items is None:
        raise UploadError(f"download from system {system_id} at {conn} failed: {down.reason}")
    return down.items


def vehicle_autopilot(connection: str | Connection, system_id: int, *, heartbeat_timeout_s: float = 10.0) -> str:
    """The autopilot flavour a vehicle reports in its heartbeat (generic, px4 or ardupilot)."""
    conn = connection if isinstance(connection, Connection) else parse_connection(connection)
    from gcs_planner.link import _pymavlink_ops as ops

    with ops.open_vehicle(conn, system_id, signing_key=None, heartbeat_timeout_s=heartbeat_timeout_s) as vehicle:
        return _flavour(vehicle.autopilot)
