"""The one module that imports pymavlink: a typed link with real timeouts.

``mavutil`` reads ``MAVLINK20`` and ``MAVLINK_DIALECT`` once, at import, for the whole process, so they
are set here before that import and nowhere else. Every ``*_send`` goes through :meth:`MavLink.send`
with keyword arguments only (an extra positional argument would silently become ``force_mavlink1``).
"""

from __future__ import annotations

import os
import threading
import time
from dataclasses import dataclass, field
from typing import Any

os.environ["MAVLINK20"] = "1"
os.environ.setdefault("MAVLINK_DIALECT", "common")

from pymavlink import mavutil  # noqa: E402

from gcs_planner.errors import InputError, LinkError, LinkTimeout  # noqa: E402
from gcs_planner.link._connection import Connection  # noqa: E402

GCS_SYSTEM_ID = 255
GCS_COMPONENT_ID = 190  # MAV_COMP_ID_MISSIONPLANNER
MAV_TYPE_GCS = 6
MAV_AUTOPILOT_INVALID = 8


@dataclass(frozen=True)
class Message:
    """One received MAVLink message as plain data."""

    type: str
    src_system: int
    src_component: int
    fields: dict[str, Any] = field(default_factory=dict)

    def __getitem__(self, name: str) -> Any:
        return self.fields[name]

    def get(self, name: str, default: Any = None) -> Any:
        return self.fields.get(name, default)


@dataclass(frozen=True)
class Heartbeat:
    system_id: int
    component_id: int
    autopilot: int
    vehicle_type: int
    base_mode: int
    custom_mode: int
    system_status: int


def _guard_stream_timestamps(mav: Any) -> None:
    """Let only a correctly signed packet move a stream's replay timestamp.

    pymavlink records a packet's timestamp for its (link id, system, component) stream before it
    checks the signature, so one forged packet with a far-future timestamp would make every genuine
    packet of that vehicle look like a replay and the link go silent. MAVLink's signing spec updates
    the timestamp only once the signature matched.
    """
    check = mav.check_signature

    def checked(msgbuf: bytearray, src_system: int, src_component: int) -> bool:
        streams = mav.signing.stream_timestamps
        key = (msgbuf[-13], src_system, src_component)
        had, before = key in streams, streams.get(key)
        ok = bool(check(msgbuf, src_system, src_component))
        if not ok:
            if had:
                streams[key] = before
            else:
                streams.pop(key, None)
        return ok

    mav.check_signature = checked


class MavLink:
    """A MAVLink 2 connection to one vehicle; sends a 1 Hz GCS heartbeat while open.

    ``recv`` is for one reading thread at a time; ``send`` may be called from any thread.
    """

    def __init__(self, connection: Connection, *, signing_key: bytes | None = None, heartbeat_hz: float = 1.0):
        self.connection = connection
        try:
            if connection.kind == "serial":
                self._conn = mavutil.mavlink_connection(
                    connection.device, baud=connection.baud, source_system=GCS_SYSTEM_ID,
                    source_component=GCS_COMPONENT_ID, autoreconnect=False,
                )
            else:
                self._conn = mavutil.mavlink_connection(
                    connection.pymavlink_url, source_system=GCS_SYSTEM_ID, source_component=GCS_COMPONENT_ID,
                    autoreconnect=False,
                )
        except OSError as exc:
            raise LinkError(f"cannot open {connection}: {exc.strerror or exc}") from exc
        except Exception as exc:  # pymavlink raises bare Exceptions for unusable addresses
            raise LinkError(f"cannot open {connection}: {exc}") from exc
        self._send_lock = threading.Lock()
        self._closed = threading.Event()
        self.signed = signing_key is not None
        if signing_key is not None:
            if len(signing_key) != 32:
                self._conn.close()
                raise InputError(f"a MAVLink 2 signing key has 32 bytes, got {len(signing_key)}")
            # no allow_unsigned_callback: unsigned packets from the vehicle are rejected
            self._conn.setup_signing(signing_key, sign_outgoing=True)
            _guard_stream_timestamps(self._conn.mav)
        self._fields: dict[str, frozenset[str]] = {}
        self.send_heartbeat()
        self._hb_thread: threading.Thread | None = None
        if heartbeat_hz > 0:
            self._hb_thread = threading.Thread(
                target=self._heartbeats, args=(1.0 / heartbeat_hz,), name=f"gcs-heartbeat {connection}", daemon=True
            )
            self._hb_thread.start()

    def _heartbeats(self, period_s: float) -> None:
        while not self._closed.wait(period_s):
            try:
                self.send_heartbeat()
            except LinkError:
                return

    def send_heartbeat(self) -> None:
        self.send(
            "HEARTBEAT", type=MAV_TYPE_GCS, autopilot=MAV_AUTOPILOT_INVALID, base_mode=0, custom_mode=0,
            system_status=4, mavlink_version=3,
        )

    def send(self, name: str, **fields: Any) -> None:
        """Send one message by name with keyword fields; fields this dialect lacks are dropped."""
        known = self._fields.get(name)
        if known is None:
            cls = getattr(mavutil.mavlink, f"MAVLink_{name.lower()}_message")
            known = self._fields[name] = frozenset(cls.fieldnames)
        kw = {k: v for k, v in fields.items() if k in known}
        method = getattr(self._conn.mav, f"{name.lower()}_send")
        with self._send_lock:
            if self._closed.is_set() and name != "HEARTBEAT":
                raise LinkError(f"link to {self.connection} is closed")
            try:
                method(**kw)
            except OSError as exc:
                raise LinkError(f"sending {name} to {self.connection} failed: {exc.strerror or exc}") from exc

    def recv(self, types: set[str] | frozenset[str], timeout_s: float) -> Message | None:
        """The next message of one of ``types`` within ``timeout_s`` seconds, else None (a real timeout)."""
        deadline = time.monotonic() + max(0.0, timeout_s)
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return None
            try:
                msg = self._conn.recv_match(type=list(types), blocking=True, timeout=min(remaining, 0.1))
            except OSError as exc:
                raise LinkError(f"receiving from {self.connection} failed: {exc.strerror or exc}") from exc
            if msg is None:
                continue
            mtype = msg.get_type()
            if mtype == "BAD_DATA":
                continue
            d = msg.to_dict()
            d.pop("mavpackettype", None)
            return Message(mtype, int(msg.get_srcSystem()), int(msg.get_srcComponent()), d)

    def wait_heartbeat(self, *, system_id: int | None, timeout_s: float) -> Heartbeat:
        """The first autopilot heartbeat (from ``system_id`` when given).

        Raises LinkTimeout when no vehicle is heard, LinkError when only other system ids answer.
        """
        deadline = time.monotonic() + timeout_s
        others: set[int] = set()
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                break
            # udpout must speak first; resend so a vehicle that started late still learns our address
            self.send_heartbeat()
            msg = self.recv({"HEARTBEAT"}, min(remaining, 1.0))
            if msg is None or msg["autopilot"] == MAV_AUTOPILOT_INVALID or msg["type"] == MAV_TYPE_GCS:
                continue
            if system_id is not None and msg.src_system != system_id:
                others.add(msg.src_system)
                continue
            return Heartbeat(
                msg.src_system, msg.src_component, int(msg["autopilot"]), int(msg["type"]),
                int(msg["base_mode"]), int(msg["custom_mode"]), int(msg["system_status"]),
            )
        if others:
            raise LinkError(
                f"system id mismatch at {self.connection}: expected system {system_id}, "
                f"heard system {', '.join(str(s) for s in sorted(others))}"
            )
        raise LinkTimeout(f"no heartbeat from {'a vehicle' if system_id is None else f'system {system_id}'} at {self.connection} within {timeout_s:g} s")

    def close(self) -> None:
        if self._closed.is_set():
            return
        self._closed.set()
        with self._send_lock:
            self._conn.close()
        if self._hb_thread is not None:
            self._hb_thread.join(timeout=2.0)

    def __enter__(self) -> MavLink:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
