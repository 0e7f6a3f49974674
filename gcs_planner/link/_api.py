"""Upload, download and verify a mission over one of two back ends (pymavlink or MAVSDK).

:func:`upload_plan` is the one call that puts a plan on a fleet: per UAV it waits for the vehicle's
HEARTBEAT, builds the mission for the autopilot profile that HEARTBEAT reports, uploads and verifies
it, and returns an :class:`UploadResult` whatever happened (an unreachable vehicle is a LINK_ERROR
result, not an exception), so the demo, the CLI and the service report the same statuses.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass, field, replace
from enum import StrEnum
from typing import TYPE_CHECKING, Any, Literal

from gcs_planner.autopilots import AutopilotProfile, profile_from_heartbeat
from gcs_planner.errors import InputError, LinkError, UploadError
from gcs_planner.link._connection import Connection, parse_connection
from gcs_planner.link._protocol import Timeouts, TransferStatus
from gcs_planner.mission import Mission, MissionItem, build_mission, first_mismatch
from gcs_planner.mission._files import mission_from_items

MAV_MODE_FLAG_SAFETY_ARMED = 128

if TYPE_CHECKING:
    from gcs_planner.mission import MissionOptions
    from gcs_planner.plan import Plan

Backend = Literal["pymavlink", "mavsdk"]
# the back ends an upload can go over (``backend=``)
BACKENDS: tuple[str, ...] = ("pymavlink", "mavsdk")
UploadProgress = Callable[[str, int, int], None]  # (phase "upload" | "verify", done, total)


class UploadStatus(StrEnum):
    """How an upload ended; only VERIFIED is success (each member's comment says when it is given)."""

    VERIFIED = "VERIFIED"  # sent, read back, and equal item by item
    MISMATCH = "MISMATCH"  # the vehicle holds something else than was sent
    REJECTED = "REJECTED"  # the vehicle refused the mission (error ACK)
    TIMEOUT = "TIMEOUT"  # the vehicle stopped answering within the protocol's retries
    FAILED = "FAILED"  # the back end reported some other failure
    LINK_ERROR = "LINK_ERROR"  # no heartbeat, a wrong system id or a link that would not open: nothing sent
    IN_FLIGHT = "IN_FLIGHT"  # armed and flying its mission in AUTO: not replaced unless asked (in_flight=True)


# An upload that failed before any read-back; any other transfer failure is FAILED.
_UPLOAD_STATUS = {TransferStatus.REJECTED: UploadStatus.REJECTED, TransferStatus.TIMEOUT: UploadStatus.TIMEOUT}


@dataclass(frozen=True)
class UploadResult:
    """What one upload did. Only VERIFIED is success; ``reason`` says why in words.

    ``mission`` is the mission that was (or would have been) sent, built for ``profile``; it is not
    part of :meth:`to_dict`.

    Attributes
    ----------
    status : UploadStatus
        How the upload ended.
    reason : str
        Why, in words.
    mismatch : str or None
        The first difference between the mission sent and the one read back.
    backend, connection : str
        What the upload went over, and where to.
    system_id : int
        The vehicle's MAVLink system id.
    items : int
        Mission items to send.
    items_sent : int
        Item messages sent, re-sends included (pymavlink; MAVSDK does not say).
    retries, nacks : int
        Re-sends after a timeout; error ACKs the vehicle sent and then carried on.
    elapsed_s, upload_s, verify_s : float
        Wall time in all, of the upload, and of the read-back (s).
    uav_id : str
        The UAV's id in the plan.
    profile : str
        The autopilot profile the mission was built for.
    warnings : tuple of str
        What may not fly as meant on this vehicle.
    """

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
    uav_id: str = ""
    profile: str = ""  # the autopilot profile the mission was built for
    warnings: tuple[str, ...] = ()
    mission: Mission | None = field(default=None, compare=False, repr=False)

    @property
    def verified(self) -> bool:
        return self.status == UploadStatus.VERIFIED

    def to_dict(self) -> dict[str, Any]:
        d = {k: v for k, v in asdict(self).items() if k != "mission"}
        return {**d, "status": self.status.value, "verified": self.verified, "warnings": list(self.warnings)}

    @classmethod
    def not_sent(
        cls, status: UploadStatus, reason: str, *, backend: str, connection: str, system_id: int, uav_id: str = "",
        elapsed_s: float = 0.0,
    ) -> UploadResult:
        """A result for an upload that never started (no link, no heartbeat)."""
        return cls(
            status=status, reason=reason, mismatch=None, backend=backend, connection=connection, system_id=system_id,
            items=0, items_sent=0, retries=0, nacks=0, elapsed_s=elapsed_s, upload_s=0.0, verify_s=0.0, uav_id=uav_id,
        )

    def raise_for_status(self) -> UploadResult:
        if not self.verified:
            raise UploadError(f"upload to system {self.system_id} at {self.connection} {self.status.value}: {self.reason}")
        return self


def expected_autopilot_matches(mission: Mission, vehicle: AutopilotProfile) -> str | None:
    """None when a mission's item layout fits the vehicle's autopilot, else why not.

    Only the seq-0 convention makes a mission unusable on another autopilot (ArduPilot would take the
    first item as home, the others would fly ArduPilot's home as a waypoint); other differences are
    warnings (:func:`profile_warnings`).
    """
    if mission.profile.home_at_seq0 == vehicle.home_at_seq0:
        return None
    if mission.profile.home_at_seq0:
        return (
            f"the mission is built for {mission.profile.title} (seq 0 = home) but system {mission.system_id} is a "
            f"{vehicle.title}; rebuild it for that autopilot (upload_plan does so from the vehicle's heartbeat)"
        )
    return (
        f"system {mission.system_id} is a {vehicle.title} vehicle, which treats seq 0 as home, but the mission is built "
        f"for {mission.profile.title}; rebuild it for that autopilot (upload_plan does so from the vehicle's heartbeat)"
    )


def profile_warnings(mission: Mission, vehicle: AutopilotProfile) -> list[str]:
    """Warnings for a mission built for another profile than the vehicle's (param2, speed semantics)."""
    if mission.profile == vehicle:
        return []
    out = [f"{mission.vehicle_id or 'system ' + str(mission.system_id)}: the mission is built for "
           f"{mission.profile.title} but the vehicle reports {vehicle.title}"]
    warning = vehicle.param2_warning(mission.vehicle_id or f"system {mission.system_id}")
    if warning:
        out.append(warning)
    if vehicle.speed_type != mission.profile.speed_type:
        out.append(f"{vehicle.title} flies DO_CHANGE_SPEED as {'ground' if vehicle.speed_type else 'air'} speed; "
                   "the mission's speeds are meant otherwise")
    return out


def _check_backend(backend: str, signing_key: bytes | None) -> None:
    if backend not in BACKENDS:
        raise InputError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    if backend == "mavsdk" and signing_key is not None:
        raise InputError("MAVSDK cannot sign MAVLink 2 messages; use backend 'pymavlink' with a signing key")


def _ops(backend: str) -> Any:
    # Deferred: each back end imports its MAVLink library (pymavlink or mavsdk), which only an upload needs.
    if backend == "pymavlink":
        from gcs_planner.link import _pymavlink_ops as ops
    else:
        from gcs_planner.link import _mavsdk as ops  # type: ignore[no-redef]
    return ops


def _vehicle_profile(vehicle: Any) -> AutopilotProfile:
    return profile_from_heartbeat(vehicle.autopilot, vehicle.vehicle_type)


def _flying_auto(vehicle: Any, profile: AutopilotProfile) -> bool:
    """Whether the heartbeat says armed and in AUTO (a back end that does not tell: False)."""
    base, custom = getattr(vehicle, "base_mode", 0), getattr(vehicle, "custom_mode", 0)
    return bool(base & MAV_MODE_FLAG_SAFETY_ARMED) and profile.modes.name(base, custom) == "AUTO"


def _replace_in_flight(vehicle: Any, mission: Mission, result: UploadResult, keep_seq: int | None) -> UploadResult:
    """After a verified in-flight upload: make the kept index current on every autopilot (docs/operations.md).

    ArduPilot keeps flying its cached old target until told, PX4 keeps the index (or the item marked
    current), a generic autopilot restarts: DO_SET_MISSION_CURRENT makes them all go on at ``keep_seq``.
    """
    first = 1 if mission.has_home_item else 0
    seq = min(max(keep_seq if keep_seq is not None else first, first), len(mission.items) - 1)
    ack = vehicle.set_current(seq)
    if ack == 0:
        return replace(result, reason=f"{result.reason}; in flight: going on at item {seq}")
    return replace(result, status=UploadStatus.FAILED,
                   reason=f"{result.reason}, but the vehicle did not take item {seq} as current (ack {ack})")


def _send_and_verify(
    vehicle: Any, mission: Mission, t: Timeouts, progress: UploadProgress | None
) -> tuple[UploadStatus, str, str | None, Any, float]:
    """Upload on an open vehicle, read back, compare: (status, reason, mismatch, upload outcome, upload end)."""
    sent = list(mission.items)
    up = vehicle.upload(sent, timeouts=t, progress=(lambda d, n: progress("upload", d, n)) if progress else None)
    t1 = time.monotonic()
    mismatch: str | None = None
    if up.status == TransferStatus.DONE or up.ack_lost:
        # Verify even when the final ACK was lost: the vehicle may hold the mission all the same.
        down = vehicle.download(timeouts=t, progress=(lambda d, n: progress("verify", d, n)) if progress else None)
        if down.status != TransferStatus.DONE or down.items is None:
            status = UploadStatus.TIMEOUT if down.status == TransferStatus.TIMEOUT else UploadStatus.FAILED
            return status, f"read-back failed: {down.reason}", None, up, t1
        mismatch = first_mismatch(sent, down.items, home_at_seq0=mission.has_home_item)
        if mismatch is None:
            return UploadStatus.VERIFIED, "read back and equal item by item" + (
                f" (the upload ended without the vehicle's ACK: {up.reason})" if up.status != TransferStatus.DONE else ""), None, up, t1
        if up.status != TransferStatus.DONE:
            # the transfer never completed: the vehicle kept another list (its old one, as the protocol wants)
            status = UploadStatus.REJECTED if up.status == TransferStatus.REJECTED else UploadStatus.TIMEOUT
            return status, f"{up.reason}; read back, the vehicle does not hold the new mission ({mismatch})", mismatch, up, t1
        return UploadStatus.MISMATCH, f"read-back differs: {mismatch}", mismatch, up, t1
    status = _UPLOAD_STATUS.get(up.status, UploadStatus.FAILED)
    return status, up.reason, None, up, t1


def _upload_on(
    vehicle: Any, mission: Mission, *, backend: str, conn: Connection, t: Timeouts, t0: float,
    progress: UploadProgress | None, uav_id: str = "", warnings: Sequence[str] = (),
) -> UploadResult:
    status, reason, mismatch, up, t1 = _send_and_verify(vehicle, mission, t, progress)
    t2 = time.monotonic()
    return UploadResult(
        status=status, reason=reason, mismatch=mismatch, backend=backend, connection=str(conn),
        system_id=mission.system_id, items=len(mission.items), items_sent=up.items_sent, retries=up.retries,
        nacks=up.nacks, elapsed_s=t2 - t0, upload_s=t1 - t0, verify_s=t2 - t1, uav_id=uav_id or mission.vehicle_id,
        profile=mission.profile.name, warnings=tuple(warnings), mission=mission,
    )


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
    """Upload a built ``mission`` to the vehicle with its system id, read it back, and compare.

    Returns a result with a status (VERIFIED only when the read-back equals what was sent) and, when
    the vehicle's autopilot differs from the mission's profile, warnings. Raises InputError for bad
    arguments, LinkTimeout when no heartbeat comes, LinkError on a system id mismatch, UploadError when
    the mission's seq-0 convention does not fit the vehicle's autopilot. :func:`upload_plan` builds the
    mission for the vehicle instead.

    Parameters
    ----------
    connection : str or Connection
        Where the vehicle is (:func:`parse_connection`'s forms).
    mission : Mission
        The built mission; its system id names the vehicle.
    backend : {"pymavlink", "mavsdk"}
        The back end to talk over.
    signing_key : bytes or None
        A MAVLink 2 signing key (32 bytes; pymavlink only).
    timeout_s : float
        A hard stop for each transfer (s), when ``timeouts`` is not given.
    heartbeat_timeout_s : float
        How long to wait for the vehicle's HEARTBEAT (s).
    timeouts : Timeouts or None
        The protocol's timeouts and retries, in place of ``timeout_s``.
    progress : callable or None
        Called with (phase "upload" | "verify", items done, items in all).

    Returns
    -------
    UploadResult
        What happened; only status VERIFIED is success.
    """
    conn = connection if isinstance(connection, Connection) else parse_connection(connection)
    _check_backend(backend, signing_key)
    if not mission.items:
        raise InputError("the mission has no items")
    t = timeouts or Timeouts(overall_s=timeout_s)
    t0 = time.monotonic()
    with _ops(backend).open_vehicle(conn, mission.system_id, signing_key=signing_key, heartbeat_timeout_s=heartbeat_timeout_s) as vehicle:
        profile = _vehicle_profile(vehicle)
        problem = expected_autopilot_matches(mission, profile)
        if problem:
            raise UploadError(problem)
        return _upload_on(vehicle, mission, backend=backend, conn=conn, t=t, t0=t0, progress=progress,
                          warnings=profile_warnings(mission, profile))


@dataclass(frozen=True)
class UploadTarget:
    """Where one UAV of a plan is, and how to talk to it.

    Attributes
    ----------
    uav_id : str
        The UAV's id in the plan.
    connection : str or Connection
        Where the vehicle is (:func:`parse_connection`'s forms).
    backend : {"pymavlink", "mavsdk"}
        The back end to talk over.
    signing_key : bytes or None
        A MAVLink 2 signing key (32 bytes; pymavlink only).
    """

    uav_id: str
    connection: str | Connection
    backend: Backend = "pymavlink"
    signing_key: bytes | None = field(default=None, repr=False)


FleetProgress = Callable[[str, str, int, int], None]  # (uav id, phase "upload" | "verify", done, total)


def upload_plan(
    plan: Plan,
    targets: Sequence[UploadTarget],
    *,
    options: MissionOptions | None = None,
    timeout_s: float = 60.0,
    heartbeat_timeout_s: float = 10.0,
    timeouts: Timeouts | None = None,
    progress: FleetProgress | None = None,
    parallel: bool = True,
    in_flight: bool = False,
) -> list[UploadResult]:
    """Upload a plan to a fleet: one result per target, in the targets' order.

    Per UAV: wait for the vehicle's HEARTBEAT, build the mission for the autopilot profile it reports
    (the plan stays flavour-free; ``options.autopilot`` and ``options.vehicle_kind`` are overridden by
    the vehicle), upload, read back and compare. A vehicle that cannot be reached is a LINK_ERROR
    result; the others go on. Raises InputError for bad arguments (an unknown UAV, a UAV without a
    route, a bad back end) before anything is sent.

    Parameters
    ----------
    plan : Plan
        The plan whose routes are uploaded.
    targets : sequence of UploadTarget
        One per UAV to upload to.
    options : MissionOptions or None
        How to build the missions (the autopilot and vehicle kind come from each vehicle).
    timeout_s : float
        A hard stop for each transfer (s), when ``timeouts`` is not given.
    heartbeat_timeout_s : float
        How long to wait for each vehicle's HEARTBEAT (s).
    timeouts : Timeouts or None
        The protocol's timeouts and retries, in place of ``timeout_s``.
    progress : callable or None
        Called with (UAV id, phase "upload" | "verify", items done, items in all).
    parallel : bool
        Upload to all targets at once (one thread each) rather than one after the other.
    in_flight : bool
        Replace the mission of a vehicle flying one in AUTO and go on from its current item
        (pymavlink only); without it such a vehicle is an IN_FLIGHT result.

    Returns
    -------
    list of UploadResult
        One per target, in the targets' order.
    """
    for tg in targets:
        _check_backend(tg.backend, tg.signing_key)
        if in_flight and tg.backend != "pymavlink":
            raise InputError("an in-flight replacement needs the pymavlink back end (it sets the current item)")
        vp = plan.vehicle(tg.uav_id)
        if not vp.route.ok:
            raise InputError(f"UAV {tg.uav_id}'s route is {vp.route.status.value}: nothing to upload")
    system_ids = {tg.uav_id: plan.problem().vehicle(tg.uav_id).system_id for tg in targets}

    def one(tg: UploadTarget) -> UploadResult:
        conn = tg.connection if isinstance(tg.connection, Connection) else parse_connection(tg.connection)
        t = timeouts or Timeouts(overall_s=timeout_s)
        t0 = time.monotonic()
        sid = system_ids[tg.uav_id]
        report = (lambda ph, d, n: progress(tg.uav_id, ph, d, n)) if progress else None
        try:
            with _ops(tg.backend).open_vehicle(conn, sid, signing_key=tg.signing_key, heartbeat_timeout_s=heartbeat_timeout_s) as vehicle:
                profile = _vehicle_profile(vehicle)
                flying = _flying_auto(vehicle, profile)
                if flying and not in_flight:
                    return UploadResult.not_sent(
                        UploadStatus.IN_FLIGHT,
                        f"{tg.uav_id} is armed and flying its mission in AUTO; a new mission would replace it "
                        "under it (pass --in-flight to replace it and go on from the current item)",
                        backend=tg.backend, connection=str(conn), system_id=sid, uav_id=tg.uav_id,
                        elapsed_s=time.monotonic() - t0,
                    )
                keep = vehicle.mission_current() if flying else None
                mission = build_mission(plan, tg.uav_id, options, profile=profile)
                res = _upload_on(vehicle, mission, backend=tg.backend, conn=conn, t=t, t0=t0, progress=report,
                                 uav_id=tg.uav_id, warnings=mission.warnings)
                return _replace_in_flight(vehicle, mission, res, keep) if flying and res.verified else res
        except LinkError as exc:  # LinkTimeout included: no heartbeat
            return UploadResult.not_sent(UploadStatus.LINK_ERROR, str(exc), backend=tg.backend, connection=str(conn),
                                         system_id=sid, uav_id=tg.uav_id, elapsed_s=time.monotonic() - t0)

    if not parallel or len(targets) <= 1:
        return [one(tg) for tg in targets]
    with ThreadPoolExecutor(max_workers=len(targets)) as pool:
        return list(pool.map(one, targets))


def read_mission(
    connection: str | Connection,
    system_id: int,
    *,
    backend: Backend = "pymavlink",
    signing_key: bytes | None = None,
    timeout_s: float = 60.0,
    heartbeat_timeout_s: float = 10.0,
    timeouts: Timeouts | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> Mission:
    """The mission a vehicle holds, for the autopilot profile its heartbeat reports (home at seq 0 kept).

    Raises UploadError when the transfer fails (the error tree has no separate download error).

    Parameters
    ----------
    connection : str or Connection
        Where the vehicle is (:func:`parse_connection`'s forms).
    system_id : int
        The vehicle's MAVLink system id.
    backend : {"pymavlink", "mavsdk"}
        The back end to talk over.
    signing_key : bytes or None
        A MAVLink 2 signing key (32 bytes; pymavlink only).
    timeout_s : float
        A hard stop for each transfer (s), when ``timeouts`` is not given.
    heartbeat_timeout_s : float
        How long to wait for the vehicle's HEARTBEAT (s).
    timeouts : Timeouts or None
        The protocol's timeouts and retries, in place of ``timeout_s``.
    progress : callable or None
        Called with (items done, items in all).

    Returns
    -------
    Mission
        The mission the vehicle holds.
    """
    conn = connection if isinstance(connection, Connection) else parse_connection(connection)
    _check_backend(backend, signing_key)
    t = timeouts or Timeouts(overall_s=timeout_s)
    with _ops(backend).open_vehicle(conn, system_id, signing_key=signing_key, heartbeat_timeout_s=heartbeat_timeout_s) as vehicle:
        profile = _vehicle_profile(vehicle)
        down = vehicle.download(timeouts=t, progress=progress)
    if down.status != TransferStatus.DONE or down.items is None:
        raise UploadError(f"download from system {system_id} at {conn} failed: {down.reason}")
    return mission_from_items(list(down.items), profile, system_id=system_id)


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

    Parameters are those of :func:`read_mission`.

    Returns
    -------
    list of MissionItem
        The items in seq order.
    """
    return list(
        read_mission(
            connection, system_id, backend=backend, signing_key=signing_key, timeout_s=timeout_s,
            heartbeat_timeout_s=heartbeat_timeout_s, timeouts=timeouts, progress=progress,
        ).items
    )


def vehicle_profile(connection: str | Connection, system_id: int, *, heartbeat_timeout_s: float = 10.0) -> AutopilotProfile:
    """The autopilot profile a vehicle's heartbeat reports.

    Parameters
    ----------
    connection : str or Connection
        Where the vehicle is (:func:`parse_connection`'s forms).
    system_id : int
        The vehicle's MAVLink system id.
    heartbeat_timeout_s : float
        How long to wait for its HEARTBEAT (s).

    Returns
    -------
    AutopilotProfile
        The profile for its autopilot and vehicle type.
    """
    conn = connection if isinstance(connection, Connection) else parse_connection(connection)
    with _ops("pymavlink").open_vehicle(conn, system_id, signing_key=None, heartbeat_timeout_s=heartbeat_timeout_s) as vehicle:
        return _vehicle_profile(vehicle)


def vehicle_autopilot(connection: str | Connection, system_id: int, *, heartbeat_timeout_s: float = 10.0) -> str:
    """The autopilot family a vehicle reports in its heartbeat (generic, px4 or ardupilot).

    Parameters are those of :func:`vehicle_profile`.

    Returns
    -------
    str
        "generic", "px4" or "ardupilot".
    """
    return vehicle_profile(connection, system_id, heartbeat_timeout_s=heartbeat_timeout_s).family
