"""A small ground side written for these tests (pymavlink over udpout), to drive the emulator.

It implements the GCS half of the mission protocol with the spec's timeouts and retries, so tests of
the vehicle under faults exercise a well-behaved client; the project's own link layer and MAVProxy /
MAVSDK are tested against the vehicle elsewhere.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from typing import Any

os.environ.setdefault("MAVLINK20", "1")
os.environ.setdefault("MAVLINK_DIALECT", "common")

from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import common as d  # noqa: E402


@dataclass(frozen=True)
class UploadResult:
    result: int  # MAV_MISSION_RESULT of the final ACK, or -1 when none came
    nacks: int  # error ACKs seen mid-transfer (ArduPilot style) that did not end it
    retries: int


class Gcs:
    def __init__(self, host: str, port: int, *, system_id: int = 255, component_id: int = 190, signing_key: bytes | None = None):
        self.conn = mavutil.mavlink_connection(
            f"udpout:{host}:{port}", source_system=system_id, source_component=component_id, dialect="common"
        )
        if signing_key is not None:
            self.conn.setup_signing(signing_key, sign_outgoing=True)
        self.target = 0

    def close(self) -> None:
        self.conn.close()

    def recv(self, types: str | list[str], timeout_s: float) -> Any | None:
        deadline = time.monotonic() + timeout_s
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            m = self.conn.recv_match(type=types, blocking=True, timeout=min(left, 0.05))
            if m is not None:
                return m

    def connect(self, timeout_s: float = 5.0) -> int:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            self.conn.mav.heartbeat_send(type=d.MAV_TYPE_GCS, autopilot=d.MAV_AUTOPILOT_INVALID, base_mode=0, custom_mode=0, system_status=0)
            hb = self.recv("HEARTBEAT", 0.3)
            if hb is not None:
                self.target = hb.get_srcSystem()
                return self.target
        raise TimeoutError("no heartbeat from the vehicle")

    def upload(self, items: list[dict[str, Any]], *, mission_type: int = 0, timeout_s: float = 1.5, retries: int = 5) -> UploadResult:
        count_sent = 0
        nacks = 0
        n_retries = 0
        self.conn.mav.mission_count_send(target_system=self.target, target_component=1, count=len(items), mission_type=mission_type)
        last_sent = time.monotonic()
        attempts = 0
        while True:
            m = self.recv(["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"], 0.05)
            if m is None:
                if time.monotonic() - last_sent > timeout_s:
                    attempts += 1
                    n_retries += 1
                    if attempts > retries:
                        return UploadResult(-1, nacks, n_retries)
                    if count_sent == 0:
                        self.conn.mav.mission_count_send(target_system=self.target, target_component=1, count=len(items), mission_type=mission_type)
                    last_sent = time.monotonic()
                continue
            if m.get_type() == "MISSION_ACK":
                if m.type == d.MAV_MISSION_INVALID_SEQUENCE and count_sent < len(items):
                    nacks += 1
                    continue
                if m.type == d.MAV_MISSION_ACCEPTED and count_sent < len(items) and len(items) > 0:
                    continue  # a stale ACK from an earlier transfer
                return UploadResult(int(m.type), nacks, n_retries)
            seq = int(m.seq)
            if not 0 <= seq < len(items):
                continue
            it = items[seq]
            self.conn.mav.mission_item_int_send(
                target_system=self.target,
                target_component=1,
                seq=seq,
                frame=it["frame"],
                command=it["command"],
                current=it.get("current", 0),
                autocontinue=it.get("autocontinue", 1),
                param1=it.get("param1", 0.0),
                param2=it.get("param2", 0.0),
                param3=it.get("param3", 0.0),
                param4=it.get("param4", 0.0),
                x=it["x"],
                y=it["y"],
                z=it["z"],
                mission_type=mission_type,
            )
            count_sent = max(count_sent, seq + 1)
            attempts = 0
            last_sent = time.monotonic()

    def download(self, *, mission_type: int = 0, timeout_s: float = 1.5, retries: int = 5) -> list[Any] | None:
        count = None
        for _ in range(retries + 1):
            self.conn.mav.mission_request_list_send(target_system=self.target, target_component=1, mission_type=mission_type)
            m = self.recv("MISSION_COUNT", timeout_s)
            if m is not None:
                count = int(m.count)
                break
        if count is None:
            return None
        items: list[Any] = []
        while len(items) < count:
            got = None
            for _ in range(retries + 1):
                self.conn.mav.mission_request_int_send(target_system=self.target, target_component=1, seq=len(items), mission_type=mission_type)
                deadline = time.monotonic() + 0.25 if items else time.monotonic() + timeout_s
                while time.monotonic() < deadline:
                    m = self.recv("MISSION_ITEM_INT", deadline - time.monotonic())
                    if m is not None and m.seq == len(items):
                        got = m
                        break
                if got is not None:
                    break
            if got is None:
                return None
            items.append(got)
        self.conn.mav.mission_ack_send(target_system=self.target, target_component=1, type=0, mission_type=mission_type)
        return items

    def command(self, command: int, *params: float, timeout_s: float = 1.0, retries: int = 3) -> int | None:
        p = list(params) + [0.0] * (7 - len(params))
        for attempt in range(retries + 1):
            self.conn.mav.command_long_send(
                target_system=self.target, target_component=1, command=command, confirmation=attempt,
                param1=p[0], param2=p[1], param3=p[2], param4=p[3], param5=p[4], param6=p[5], param7=p[6],
            )
            deadline = time.monotonic() + timeout_s
            while time.monotonic() < deadline:
                m = self.recv("COMMAND_ACK", deadline - time.monotonic())
                if m is not None and m.command == command:
                    return int(m.result)
        return None
