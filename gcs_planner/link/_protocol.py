"""The ground side of the MAVLink mission protocol (mavlink.io, services/mission), over any link.

Written against a two-method link (``send(name, **fields)``, ``recv(types, timeout_s)``) so that the
state machine is plain Python; :class:`~gcs_planner.link._pymavlink.MavLink` is the real one.
Timeouts are the protocol's: 1500 ms waiting for a vehicle's answer to COUNT / REQUEST_LIST, 250 ms
while items flow, and every message that expects an answer is re-sent on timeout. The protocol's
"at most 5 retries" gives up after 1.5 s without an answer, which at 20-30 % loss each way (a round
trip then fails 36-51 % of the time) abandons most uploads of a few dozen items although the vehicle
is still waiting: here a transfer is abandoned only after at least ``retries`` re-sends *and*
``stall_s`` (8 s: ArduPilot's own upload timeout, longer than PX4's 5 s and the spec's 5 × 1.5 s)
without progress, or at ``overall_s``.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from enum import Enum, StrEnum, auto
from typing import Any, Protocol

from gcs_planner.mission import MissionItem

MAV_MISSION_ACCEPTED = 0
MAV_MISSION_INVALID_SEQUENCE = 13
MAV_MISSION_OPERATION_CANCELLED = 15
MISSION_RESULT_NAMES = {
    0: "ACCEPTED", 1: "ERROR", 2: "UNSUPPORTED_FRAME", 3: "UNSUPPORTED", 4: "NO_SPACE", 5: "INVALID",
    6: "INVALID_PARAM1", 7: "INVALID_PARAM2", 8: "INVALID_PARAM3", 9: "INVALID_PARAM4",
    10: "INVALID_PARAM5_X", 11: "INVALID_PARAM6_Y", 12: "INVALID_PARAM7", 13: "INVALID_SEQUENCE",
    14: "DENIED", 15: "OPERATION_CANCELLED",
}

Progress = Callable[[int, int], None]


class _Link(Protocol):
    def send(self, name: str, **fields: Any) -> None: ...
    def recv(self, types: set[str], timeout_s: float) -> Any: ...


@dataclass(frozen=True)
class Timeouts:
    """How long the mission protocol waits, and how often it re-sends, before giving up on a transfer.

    Attributes
    ----------
    answer_s : float
        Wait for an answer to COUNT, REQUEST_LIST or the last item (s).
    item_s : float
        Wait for the next request while items flow (s).
    retries : int
        Re-sends of one message, at least, before giving up.
    stall_s : float
        Time without progress, at least, before giving up (s).
    lookahead : int
        Items sent after a re-sent one.
    overall_s : float
        A hard stop for one transfer, whatever the retries (s).
    """

    answer_s: float = 1.5  # COUNT, REQUEST_LIST, and the last item (answered by an ACK)
    item_s: float = 0.25  # while items flow
    retries: int = 5  # at least this many re-sends of one message before giving up …
    stall_s: float = 8.0  # … and at least this long without progress
    # With a re-sent item, also send this many items after it. When the vehicle's request for the
    # next item was lost, a vehicle that ignores duplicates (as the spec allows) would ask again only
    # after its own 1-1.5 s timer; the next item in sequence is taken at once (it is the one expected),
    # and one the vehicle is not ready for is dropped or NACKed as out of sequence, which costs nothing.
    lookahead: int = 1
    overall_s: float = 60.0  # a hard stop for one transfer, whatever the retries

    def gave_up(self, tries: int, since_progress_s: float) -> bool:
        """Whether a transfer is abandoned.

        Parameters
        ----------
        tries : int
            Re-sends of the message now waiting for an answer.
        since_progress_s : float
            Time since the vehicle last made progress (s).

        Returns
        -------
        bool
            True once both ``retries`` and ``stall_s`` are reached.
        """
        return tries >= self.retries and since_progress_s >= self.stall_s


class TransferStatus(StrEnum):
    DONE = "DONE"
    REJECTED = "REJECTED"  # the vehicle answered with an error ACK and stopped
    TIMEOUT = "TIMEOUT"  # the vehicle stopped answering within the retries


@dataclass
class TransferOutcome:
    status: TransferStatus
    reason: str = ""
    items_sent: int = 0  # MISSION_ITEM_INT (upload) or MISSION_REQUEST_INT (download) messages sent
    retries: int = 0  # re-sends after a timeout
    nacks: int = 0  # error ACKs the vehicle sent but then carried on (ArduPilot does)
    items: list[MissionItem] | None = None  # download only
    # Every item went out but the final ACK never came, or an error ACK came only after the last
    # item (a duplicate's answer, or a real refusal): only a read-back can tell what the vehicle holds.
    ack_lost: bool = False

    @property
    def ok(self) -> bool:
        return self.status == TransferStatus.DONE


def item_fields(item: MissionItem, target_system: int, target_component: int) -> dict[str, Any]:
    return {
        "target_system": target_system, "target_component": target_component, "seq": item.seq,
        "frame": item.frame, "command": item.command, "current": item.current,
        "autocontinue": item.autocontinue, "param1": item.param1, "param2": item.param2,
        "param3": item.param3, "param4": item.param4, "x": item.x, "y": item.y, "z": item.z,
        "mission_type": item.mission_type,
    }


def item_from_message(msg: Any) -> MissionItem:
    f = msg.fields
    if msg.type == "MISSION_ITEM":  # float lat/lon: only from vehicles that ignore MISSION_REQUEST_INT
        x, y = int(round(f["x"] * 1e7)), int(round(f["y"] * 1e7))
    else:
        x, y = int(f["x"]), int(f["y"])
    return MissionItem(
        seq=int(f["seq"]), frame=int(f["frame"]), command=int(f["command"]), param1=f["param1"],
        param2=f["param2"], param3=f["param3"], param4=f["param4"], x=x, y=y, z=f["z"],
        current=int(f["current"]), autocontinue=int(f["autocontinue"]), mission_type=int(f.get("mission_type", 0)),
    )


def _result_name(code: int) -> str:
    return MISSION_RESULT_NAMES.get(int(code), f"result {code}")


class _Peer:
    """Filters a link's messages to one vehicle and the plain mission list (mission_type 0)."""

    def __init__(self, link: _Link, system_id: int, component_id: int):
        self.link, self.system_id, self.component_id = link, system_id, component_id

    def recv(self, types: set[str], timeout_s: float) -> Any:
        deadline = time.monotonic() + timeout_s
        while (remaining := deadline - time.monotonic()) > 0:
            msg = self.link.recv(types, remaining)
            if msg is None:
                return None
            if msg.src_system != self.system_id:
                continue
            if int(msg.fields.get("mission_type", 0) or 0) != 0:
                continue
            tgt = msg.fields.get("target_system")
            if tgt not in (None, 0) and tgt != 255:
                continue  # addressed to another ground station
            return msg
        return None

    def send(self, name: str, **fields: Any) -> None:
        self.link.send(name, target_system=self.system_id, target_component=self.component_id, mission_type=0, **fields)


class _Sender:
    """The upload's outgoing side: COUNT, items (the next ones along with a re-sent one), and whether
    the last item has gone out."""

    def __init__(self, peer: _Peer, items: Sequence[MissionItem], out: TransferOutcome, system_id: int, component_id: int, lookahead: int):
        self.peer, self.items, self.out = peer, items, out
        self.ids = (system_id, component_id)
        self.lookahead = lookahead
        self.sent_last = False

    def count(self) -> None:
        self.peer.send("MISSION_COUNT", count=len(self.items), opaque_id=0)

    def item(self, seq: int) -> None:
        fields = item_fields(self.items[seq], *self.ids)
        fields.pop("target_system"), fields.pop("target_component"), fields.pop("mission_type")
        self.peer.send("MISSION_ITEM_INT", **fields)
        self.out.items_sent += 1
        self.sent_last = self.sent_last or seq == len(self.items) - 1

    def resend(self, what: tuple[str, int]) -> None:
        if what[0] == "COUNT":
            self.count()
            return
        for seq in range(what[1], min(len(self.items), what[1] + 1 + self.lookahead)):
            self.item(seq)


class _Step(Enum):
    """What the upload does after one message (or one silence) from the vehicle."""

    GO_ON = auto()
    FINISHED = auto()  # the outcome is final as it stands
    GIVE_UP = auto()  # cancel the transfer on the vehicle and report a timeout


_UPLOAD_ANSWERS = {"MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"}


class _Upload:
    """The upload state machine: what a timeout re-sends, how far the vehicle got, a pending error ACK."""

    def __init__(self, tx: _Sender, timeouts: Timeouts, progress: Progress | None):
        self.tx, self.out, self.t, self.progress = tx, tx.out, timeouts, progress
        self.n = len(tx.items)
        self.deadline_s = time.monotonic() + timeouts.overall_s
        self.last_sent: tuple[str, int] = ("COUNT", -1)  # what a timeout re-sends
        self.tries = 0  # re-sends of last_sent
        self.highest = -1  # highest seq the vehicle asked for
        self.pending_nack: str | None = None
        self.last_progress_s = time.monotonic()

    def step(self) -> _Step:
        """Wait for the vehicle's next message (or its silence) and act on it."""
        now = time.monotonic()
        if now >= self.deadline_s:
            self.out.reason = f"upload of {self.n} items did not finish within {self.t.overall_s:g} s"
            return _Step.GIVE_UP
        waiting_ack = self.last_sent[0] == "COUNT" or (self.last_sent[1] == self.n - 1)
        wait_s = self.t.answer_s if waiting_ack else self.t.item_s
        msg = self.tx.peer.recv(_UPLOAD_ANSWERS, min(wait_s, self.deadline_s - now))
        if msg is None:
            return self._on_silence()
        if msg.type == "MISSION_ACK":
            return self._on_ack(int(msg["type"]))
        self._on_request(int(msg["seq"]))
        return _Step.GO_ON

    def _on_silence(self) -> _Step:
        out, tx = self.out, self.tx
        if self.pending_nack is not None:
            out.status, out.reason = TransferStatus.REJECTED, f"vehicle rejected the upload: {self.pending_nack}"
            out.ack_lost = tx.sent_last
            return _Step.FINISHED
        # Waiting for the final ACK, the re-sends alone decide: a vehicle that stored the list may
        # never repeat a lost ACK, and the read-back then tells what it holds.
        final = tx.sent_last and self.highest == self.n - 1
        if (final and self.tries >= self.t.retries) or self.t.gave_up(self.tries, time.monotonic() - self.last_progress_s):
            self._explain_giving_up()
            return _Step.GIVE_UP
        self.tries += 1
        out.retries += 1
        tx.resend(self.last_sent)
        return _Step.GO_ON

    def _explain_giving_up(self) -> None:
        what = "MISSION_COUNT" if self.last_sent[0] == "COUNT" else f"item {self.last_sent[1]}"
        if self.tx.sent_last:
            # the vehicle may have taken the last item (asked for or sent ahead) and its ACK be lost
            self.out.ack_lost = True
            self.out.reason = f"every item was sent but the vehicle's MISSION_ACK never came ({self.tries} re-sends)"
        else:
            since_s = time.monotonic() - self.last_progress_s
            self.out.reason = f"no answer to {what} after {self.tries} re-sends and {since_s:.1f} s"

    def _on_ack(self, code: int) -> _Step:
        if code == MAV_MISSION_ACCEPTED:
            if self.tx.sent_last or self.n == 0:
                self.out.status = TransferStatus.DONE
                return _Step.FINISHED
            return _Step.GO_ON  # a stale ACK of an earlier transfer, delayed on the way
        self.out.nacks += 1
        if code == MAV_MISSION_INVALID_SEQUENCE and self.highest >= 0:
            return _Step.GO_ON  # ArduPilot: an out-of-order item; it will ask again
        # Per the protocol an error ACK ends the transfer; ArduPilot may still carry on, so give it
        # one timeout to ask for another item before calling it a rejection.
        self.pending_nack = _result_name(code)
        return _Step.GO_ON

    def _on_request(self, seq: int) -> None:
        if not 0 <= seq < self.n:
            return
        self.pending_nack = None
        if seq > self.highest:
            self.highest = seq
            self._progressed()
            if self.progress is not None:
                self.progress(seq, self.n)
        elif self.last_sent != ("ITEM", seq):
            self._progressed()  # the vehicle went back for a lost item: that is progress too
        self.tx.item(seq)
        self.last_sent = ("ITEM", seq)

    def _progressed(self) -> None:
        self.tries = 0
        self.last_progress_s = time.monotonic()


def upload_items(
    link: _Link,
    system_id: int,
    component_id: int,
    items: list[MissionItem] | tuple[MissionItem, ...],
    *,
    timeouts: Timeouts = Timeouts(),
    progress: Progress | None = None,
) -> TransferOutcome:
    """Send a mission: COUNT, then each item the vehicle requests, until its ACK."""
    peer = _Peer(link, system_id, component_id)
    out = TransferOutcome(TransferStatus.TIMEOUT)
    tx = _Sender(peer, items, out, system_id, component_id, timeouts.lookahead)
    upload = _Upload(tx, timeouts, progress)
    tx.count()
    step = _Step.GO_ON
    while step is _Step.GO_ON:
        step = upload.step()
    if step is _Step.GIVE_UP:
        # Tell the vehicle we gave up so it leaves the transfer (and keeps its old mission).
        peer.send("MISSION_ACK", type=MAV_MISSION_OPERATION_CANCELLED, opaque_id=0)
        out.status = TransferStatus.TIMEOUT
    return out


def download_items(
    link: _Link,
    system_id: int,
    component_id: int,
    *,
    timeouts: Timeouts = Timeouts(),
    progress: Progress | None = None,
) -> TransferOutcome:
    """Read a vehicle's mission: REQUEST_LIST, COUNT, then REQUEST_INT for each item, then ACK."""
    peer = _Peer(link, system_id, component_id)
    out = TransferOutcome(TransferStatus.TIMEOUT)
    deadline = time.monotonic() + timeouts.overall_s

    count: int | None = None
    started = time.monotonic()
    attempt = 0
    while count is None and time.monotonic() < deadline and not timeouts.gave_up(attempt, time.monotonic() - started):
        if attempt:
            out.retries += 1
        attempt += 1
        peer.send("MISSION_REQUEST_LIST")
        msg = peer.recv({"MISSION_COUNT"}, min(timeouts.answer_s, max(0.0, deadline - time.monotonic())))
        if msg is not None:
            count = int(msg["count"])
    if count is None:
        out.reason = f"no MISSION_COUNT after {max(0, attempt - 1)} re-sends of MISSION_REQUEST_LIST"
        return out

    items: list[MissionItem] = []
    for seq in range(count):
        got: MissionItem | None = None
        asked_since = time.monotonic()
        attempt = 0
        while not timeouts.gave_up(attempt, time.monotonic() - asked_since):
            if time.monotonic() >= deadline:
                out.reason = f"download of {count} items did not finish within {timeouts.overall_s:g} s"
                return out
            if attempt:
                out.retries += 1
            attempt += 1
            peer.send("MISSION_REQUEST_INT", seq=seq)
            out.items_sent += 1
            wait_until = time.monotonic() + timeouts.item_s
            while (remaining := wait_until - time.monotonic()) > 0:
                msg = peer.recv({"MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_ACK"}, remaining)
                if msg is None:
                    break
                if msg.type == "MISSION_ACK":
                    code = int(msg["type"])
                    if code != MAV_MISSION_ACCEPTED:
                        out.status, out.reason = TransferStatus.REJECTED, f"vehicle ended the download: {_result_name(code)}"
                        return out
                    continue
                if int(msg["seq"]) == seq:
                    got = item_from_message(msg)
                    break
            if got is not None:
                break
        if got is None:
            out.reason = f"no answer for item {seq} of {count} after {attempt - 1} re-sends"
            return out
        items.append(got)
        if progress is not None:
            progress(seq + 1, count)
    peer.send("MISSION_ACK", type=MAV_MISSION_ACCEPTED, opaque_id=0)
    out.status, out.items = TransferStatus.DONE, items
    return out


def clear_items(link: _Link, system_id: int, component_id: int, *, timeouts: Timeouts = Timeouts()) -> TransferOutcome:
    """MISSION_CLEAR_ALL, re-sent until the vehicle ACKs."""
    peer = _Peer(link, system_id, component_id)
    out = TransferOutcome(TransferStatus.TIMEOUT)
    for attempt in range(timeouts.retries + 1):
        if attempt:
            out.retries += 1
        peer.send("MISSION_CLEAR_ALL")
        msg = peer.recv({"MISSION_ACK"}, timeouts.answer_s)
        if msg is not None:
            code = int(msg["type"])
            if code == MAV_MISSION_ACCEPTED:
                out.status = TransferStatus.DONE
            else:
                out.status, out.reason = TransferStatus.REJECTED, f"vehicle refused to clear: {_result_name(code)}"
            return out
    out.reason = f"no answer to MISSION_CLEAR_ALL after {timeouts.retries} retries"
    return out
