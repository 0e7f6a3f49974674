"""Vehicle side of the MAVLink mission protocol (upload, download, clear), per mission type.

A new list replaces the stored one only once every item has arrived and passed validation; a failed,
cancelled or abandoned upload leaves the old list untouched. How the vehicle times its requests is a
:class:`MissionTiming` (the *mission peer*): ``fast`` (the default: 1500 ms for the first item, 250 ms
while items flow, at most 5 re-requests of one item), ``spec`` (mavlink.io's 1500 ms for every item,
5 retries), ``ardupilot`` (MissionItemProtocol::update: a re-request after 1 s without the item, the
upload cancelled 8 s after the last item arrived) and ``px4`` (mavlink_mission.cpp: a re-request every
250 ms, cancelled 5 s after the last message).
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Callable
from dataclasses import asdict, dataclass, fields, replace
from typing import Any

import numpy as np

from sim._mavlink import dialect as d

FIRST_ITEM_TIMEOUT_S = 1.5
ITEM_TIMEOUT_S = 0.25
MAX_RETRIES = 5


@dataclass(frozen=True)
class MissionTiming:
    """How the vehicle side of an upload waits: re-request after a timeout, give up after retries or
    after a silence (None: no such limit)."""

    name: str
    first_item_timeout_s: float
    item_timeout_s: float
    max_retries: int | None
    give_up_after_s: float | None = None
    # An item we already hold arrives again (our request was lost): "request" the next one at once,
    # "nack" it (MISSION_ACK INVALID_SEQUENCE, ArduPilot's answer to an item it did not ask for), or
    # "ignore" it and wait for the timer.
    on_duplicate: str = "request"
    # The ground side re-sends the last item because our final ACK was lost: ACK again, or stay silent
    # (the list is stored; only a read-back can then tell the ground station so).
    reack_last_item: bool = True


MISSION_PEERS: dict[str, MissionTiming] = {
    t.name: t
    for t in (
        MissionTiming("fast", FIRST_ITEM_TIMEOUT_S, ITEM_TIMEOUT_S, MAX_RETRIES),
        MissionTiming("spec", 1.5, 1.5, MAX_RETRIES, on_duplicate="ignore", reack_last_item=False),
        MissionTiming("ardupilot", 1.0, 1.0, None, 8.0, on_duplicate="nack", reack_last_item=False),
        MissionTiming("px4", 0.25, 0.25, None, 5.0, on_duplicate="request", reack_last_item=False),
    )
}
MAX_ITEMS = 4096
MISSION_TYPES = (d.MAV_MISSION_TYPE_MISSION, d.MAV_MISSION_TYPE_FENCE, d.MAV_MISSION_TYPE_RALLY)
GLOBAL_FRAMES = frozenset(
    {
        d.MAV_FRAME_GLOBAL,
        d.MAV_FRAME_GLOBAL_RELATIVE_ALT,
        d.MAV_FRAME_GLOBAL_INT,
        d.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        d.MAV_FRAME_GLOBAL_TERRAIN_ALT,
        d.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
    }
)
RELATIVE_FRAMES = frozenset(
    {
        d.MAV_FRAME_GLOBAL_RELATIVE_ALT,
        d.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        d.MAV_FRAME_GLOBAL_TERRAIN_ALT,
        d.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
    }
)
# NAV commands the emulator flies to a position; they need a geodetic frame (lat/lon 0 means "here"
# only for loiter and RTL, which ignore the position or accept zero as the current one).
POSITIONAL_NAV = frozenset(
    {
        d.MAV_CMD_NAV_WAYPOINT,
        d.MAV_CMD_NAV_LOITER_UNLIM,
        d.MAV_CMD_NAV_LOITER_TIME,
        d.MAV_CMD_NAV_LAND,
    }
)


@dataclass(frozen=True)
class MissionItem:
    """One stored item, exactly as MISSION_ITEM_INT carries it (x/y = lat/lon × 10⁷)."""

    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    y: int
    z: float
    mission_type: int = 0

    @classmethod
    def copy_of(cls, item: Any) -> MissionItem:
        """The same item from any object that names MISSION_ITEM_INT's fields (a ground station's own)."""
        return cls(*(getattr(item, f.name) for f in fields(cls)))

    @classmethod
    def from_message(cls, msg: Any) -> MissionItem:
        # MISSION_ITEM (deprecated) carries degrees as floats; store everything the _INT way
        is_int = msg.get_type() == "MISSION_ITEM_INT"
        x = int(msg.x) if is_int else round(float(msg.x) * 1e7)
        y = int(msg.y) if is_int else round(float(msg.y) * 1e7)
        return cls(
            seq=int(msg.seq),
            frame=int(msg.frame),
            command=int(msg.command),
            current=int(msg.current),
            autocontinue=int(msg.autocontinue),
            param1=float(msg.param1),
            param2=float(msg.param2),
            param3=float(msg.param3),
            param4=float(msg.param4),
            x=x,
            y=y,
            z=float(msg.z),
            mission_type=int(getattr(msg, "mission_type", 0)),
        )

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)

    @property
    def lat_deg(self) -> float:
        return self.x / 1e7

    @property
    def lon_deg(self) -> float:
        return self.y / 1e7


def validate_items(items: list[MissionItem], mission_type: int) -> int:
    """MAV_MISSION_RESULT for a complete list: ACCEPTED or the first reason to refuse it."""
    for it in items:
        if it.mission_type != mission_type:
            return int(d.MAV_MISSION_INVALID)
        if mission_type == d.MAV_MISSION_TYPE_MISSION and it.command in POSITIONAL_NAV:
            if it.frame not in GLOBAL_FRAMES:
                return int(d.MAV_MISSION_UNSUPPORTED_FRAME)
            if abs(it.x) > 900_000_000:
                return int(d.MAV_MISSION_INVALID_PARAM5_X)
            if abs(it.y) > 1_800_000_000:
                return int(d.MAV_MISSION_INVALID_PARAM6_Y)
            if not math.isfinite(it.z):
                return int(d.MAV_MISSION_INVALID_PARAM7)
        if it.command == d.MAV_CMD_NAV_WAYPOINT and not (math.isnan(it.param2) or it.param2 >= 0):
            return int(d.MAV_MISSION_INVALID_PARAM2)
        if it.command == d.MAV_CMD_DO_JUMP and not 0 <= it.param1 < len(items):
            return int(d.MAV_MISSION_INVALID_PARAM1)
    return int(d.MAV_MISSION_ACCEPTED)


def opaque_id_of(items: list[MissionItem]) -> int:
    """A 32-bit id of a stored list (nonzero when not empty), for dialects that carry ``opaque_id``."""
    if not items:
        return 0
    blob = repr([replace(it, current=0) for it in items]).encode()
    return zlib.crc32(blob) or 1


@dataclass
class _Upload:
    partner: tuple[int, int]
    mission_type: int
    count: int
    opaque_id: int
    items: list[MissionItem]
    deadline: float
    retries: int = 0
    last_received: float = 0.0


Send = Callable[..., None]  # send(message_name, **fields)


class MissionServer:
    """Holds the vehicle's lists and answers the ground side's mission messages.

    ``send(name, **fields)`` packs and transmits a message; ``on_replaced(mission_type)`` runs after a
    list is replaced (the flight then restarts from the list's first item); ``home_item()`` gives the
    item ArduPilot reports at seq 0; ``rng`` draws the ArduPilot-style NACK fault.
    """

    def __init__(
        self,
        send: Send,
        *,
        on_replaced: Callable[[int], None],
        home_item: Callable[[], MissionItem] | None = None,
        can_clear: Callable[[], bool] = lambda: True,
        can_upload: Callable[[], bool] = lambda: True,
        nack_probability: float = 0.0,
        rng: np.random.Generator | None = None,
        on_item_received: Callable[[int], None] | None = None,
        timing: MissionTiming = MISSION_PEERS["fast"],
    ):
        self._send = send
        self.timing = timing
        self._on_replaced = on_replaced
        self._home_item = home_item
        self._can_clear = can_clear
        self._can_upload = can_upload
        self._nack_probability = nack_probability
        self._rng = rng if rng is not None else np.random.default_rng(0)
        self._on_item_received = on_item_received
        self.lists: dict[int, list[MissionItem]] = {t: [] for t in MISSION_TYPES}
        self.opaque_ids: dict[int, int] = {t: 0 for t in MISSION_TYPES}
        self._upload: _Upload | None = None
        self._last_done: tuple[tuple[int, int], int, int, int, float] | None = None  # partner, type, count, result, t
        self.uploads_accepted = 0
        self.uploads_failed = 0

    # -- state the vehicle reads -------------------------------------------------------------
    @property
    def upload_in_progress(self) -> bool:
        return self._upload is not None

    def items(self, mission_type: int = 0) -> list[MissionItem]:
        return list(self.lists.get(mission_type, []))

    def reported(self, mission_type: int) -> list[MissionItem]:
        """The list as a download returns it (ArduPilot: seq 0 replaced by the current home)."""
        items = self.lists.get(mission_type, [])
        if mission_type == d.MAV_MISSION_TYPE_MISSION and self._home_item is not None:
            home = self._home_item()
            return [home, *items[1:]] if items else [home]
        return list(items)

    def reset(self, *, keep_lists: bool) -> None:
        """A reboot: any transfer is forgotten; the lists survive only if the vehicle persists them."""
        self._upload = None
        self._last_done = None
        if not keep_lists:
            for t in MISSION_TYPES:
                self.lists[t] = []
                self.opaque_ids[t] = 0

    # -- protocol ----------------------------------------------------------------------------
    def handle(self, msg: Any, now: float) -> bool:
        """Process one message if it belongs to the mission protocol; True if it did."""
        kind = msg.get_type()
        handler = {
            "MISSION_COUNT": self._on_count,
            "MISSION_ITEM_INT": self._on_item,
            "MISSION_ITEM": self._on_item,
            "MISSION_REQUEST_LIST": self._on_request_list,
            "MISSION_REQUEST_INT": self._on_request,
            "MISSION_REQUEST": self._on_request,
            "MISSION_CLEAR_ALL": self._on_clear,
            "MISSION_ACK": self._on_ack,
        }.get(kind)
        if handler is None:
            return False
        handler(msg, now)
        return True

    def poll(self, now: float) -> None:
        """Re-request on timeout; give up (cancel, old list kept) after MAX_RETRIES."""
        up = self._upload
        if up is None or now < up.deadline:
            return
        t = self.timing
        silent_too_long = t.give_up_after_s is not None and now - up.last_received > t.give_up_after_s
        if silent_too_long or (t.max_retries is not None and up.retries >= t.max_retries):
            self._upload = None
            self.uploads_failed += 1
            self._ack(up.partner, d.MAV_MISSION_OPERATION_CANCELLED, up.mission_type)
            return
        up.retries += 1
        self._request(up, now)

    def next_deadline(self) -> float | None:
        return None if self._upload is None else self._upload.deadline

    def _ack(self, partner: tuple[int, int], result: int, mission_type: int, opaque_id: int = 0) -> None:
        self._send(
            "mission_ack",
            target_system=partner[0],
            target_component=partner[1],
            type=int(result),
            mission_type=mission_type,
            opaque_id=opaque_id,
        )

    def _request(self, up: _Upload, now: float) -> None:
        seq = len(up.items)
        self._send(
            "mission_request_int",
            target_system=up.partner[0],
            target_component=up.partner[1],
            seq=seq,
            mission_type=up.mission_type,
        )
        up.deadline = now + (self.timing.first_item_timeout_s if seq == 0 else self.timing.item_timeout_s)

    def _on_count(self, msg: Any, now: float) -> None:
        partner = (msg.get_srcSystem(), msg.get_srcComponent())
        mtype = int(getattr(msg, "mission_type", 0))
        if mtype not in MISSION_TYPES:
            self._ack(partner, d.MAV_MISSION_UNSUPPORTED, mtype)
            return
        if self._upload is not None and self._upload.partner != partner:
            self._ack(partner, d.MAV_MISSION_DENIED, mtype)
            return
        if mtype == d.MAV_MISSION_TYPE_MISSION and not self._can_upload():
            self._upload = None
            self.uploads_failed += 1
            self._ack(partner, d.MAV_MISSION_DENIED, mtype)
            return
        count = int(msg.count)
        if count > MAX_ITEMS:
            self._upload = None
            self.uploads_failed += 1
            self._ack(partner, d.MAV_MISSION_NO_SPACE, mtype)
            return
        if count == 0:
            self._upload = None
            self._replace(mtype, [])
            self._last_done = (partner, mtype, 0, int(d.MAV_MISSION_ACCEPTED), now)
            self._ack(partner, d.MAV_MISSION_ACCEPTED, mtype)
            return
        # a repeated COUNT from the same partner restarts the transfer (its first request was lost)
        self._upload = _Upload(partner, mtype, count, int(getattr(msg, "opaque_id", 0)), [], now, last_received=now)
        self._request(self._upload, now)

    def _on_item(self, msg: Any, now: float) -> None:
        partner = (msg.get_srcSystem(), msg.get_srcComponent())
        up = self._upload
        seq = int(msg.seq)
        if up is None or up.partner != partner:
            done = self._last_done
            # the ground side re-sends the last item when our final ACK was lost: ACK it again
            if not self.timing.reack_last_item:
                return
            if done is not None and done[0] == partner and seq == done[2] - 1 and now - done[4] < 10.0:
                self._ack(partner, done[3], done[1], self.opaque_ids.get(done[1], 0))
            return
        if int(getattr(msg, "mission_type", 0)) != up.mission_type:
            return  # not part of this transfer; the timer re-requests the item we need
        expected = len(up.items)
        if seq != expected:
            if seq < expected:
                # a duplicate of an item we hold: our request for the next one was lost (or answered twice)
                if self.timing.on_duplicate == "request":
                    self._request(up, now)
                elif self.timing.on_duplicate == "nack":
                    self._ack(partner, d.MAV_MISSION_INVALID_SEQUENCE, up.mission_type)
            return
        if self._nack_probability and self._rng.random() < self._nack_probability:
            # ArduPilot answers an item it cannot take now with an error ACK and keeps the transfer
            # open; the item is re-requested when the timer runs out
            self._ack(partner, d.MAV_MISSION_INVALID_SEQUENCE, up.mission_type)
            return
        up.items.append(MissionItem.from_message(msg))
        up.retries = 0
        up.last_received = now
        if self._on_item_received is not None:
            self._on_item_received(len(up.items))
            if self._upload is not up:  # a reboot fault ended the transfer
                return
        if len(up.items) < up.count:
            self._request(up, now)
            return
        self._upload = None
        result = validate_items(up.items, up.mission_type)
        if result == d.MAV_MISSION_ACCEPTED:
            self._replace(up.mission_type, up.items)
            self.uploads_accepted += 1
        else:
            self.uploads_failed += 1
        self._last_done = (partner, up.mission_type, up.count, result, now)
        self._ack(partner, result, up.mission_type, self.opaque_ids[up.mission_type])

    def _replace(self, mission_type: int, items: list[MissionItem]) -> None:
        self.lists[mission_type] = list(items)
        self.opaque_ids[mission_type] = opaque_id_of(items)
        self._on_replaced(mission_type)

    def _on_request_list(self, msg: Any, now: float) -> None:
        mtype = int(getattr(msg, "mission_type", 0))
        partner = (msg.get_srcSystem(), msg.get_srcComponent())
        if mtype not in MISSION_TYPES:
            self._ack(partner, d.MAV_MISSION_UNSUPPORTED, mtype)
            return
        self._send(
            "mission_count",
            target_system=partner[0],
            target_component=partner[1],
            count=len(self.reported(mtype)),
            mission_type=mtype,
            opaque_id=self.opaque_ids[mtype],
        )

    def _on_request(self, msg: Any, now: float) -> None:
        # MISSION_REQUEST is deprecated; both get MISSION_ITEM_INT, as the protocol now requires
        mtype = int(getattr(msg, "mission_type", 0))
        partner = (msg.get_srcSystem(), msg.get_srcComponent())
        if self._upload is not None and self._upload.partner == partner:
            return  # a ground station mid-upload does not download; ignore stray requests
        items = self.reported(mtype) if mtype in MISSION_TYPES else []
        seq = int(msg.seq)
        if not 0 <= seq < len(items):
            self._ack(partner, d.MAV_MISSION_INVALID_SEQUENCE, mtype)
            return
        it = items[seq]
        self._send(
            "mission_item_int",
            target_system=partner[0],
            target_component=partner[1],
            seq=it.seq if it.seq == seq else seq,
            frame=it.frame,
            command=it.command,
            current=it.current,
            autocontinue=it.autocontinue,
            param1=it.param1,
            param2=it.param2,
            param3=it.param3,
            param4=it.param4,
            x=it.x,
            y=it.y,
            z=it.z,
            mission_type=mtype,
        )

    def _on_clear(self, msg: Any, now: float) -> None:
        mtype = int(getattr(msg, "mission_type", 0))
        partner = (msg.get_srcSystem(), msg.get_srcComponent())
        types = MISSION_TYPES if mtype == d.MAV_MISSION_TYPE_ALL else (mtype,)
        if any(t not in MISSION_TYPES for t in types):
            self._ack(partner, d.MAV_MISSION_UNSUPPORTED, mtype)
            return
        if d.MAV_MISSION_TYPE_MISSION in types and not self._can_clear():
            self._ack(partner, d.MAV_MISSION_DENIED, mtype)
            return
        if self._upload is not None and self._upload.mission_type in types:
            self._upload = None
        for t in types:
            self._replace(t, [])
        self._ack(partner, d.MAV_MISSION_ACCEPTED, mtype)

    def _on_ack(self, msg: Any, now: float) -> None:
        # The ground side ends a download with an ACK, or cancels our upload with an error ACK.
        up = self._upload
        partner = (msg.get_srcSystem(), msg.get_srcComponent())
        if up is not None and up.partner == partner and int(msg.type) != d.MAV_MISSION_ACCEPTED:
            self._upload = None
            self.uploads_failed += 1
