"""The one module that imports pymavlink: MAVLink 2, ``common`` dialect, encode/decode and signing.

The emulator opens its own sockets and uses only the dialect's codec, so ``mavutil`` and its
process-wide protocol switches stay out; the two environment variables are still set (before any
pymavlink import, and only if unset) so that a pymavlink client started in the same process, such as
a test's ground side, speaks the same protocol.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from typing import Any

os.environ.setdefault("MAVLINK20", "1")
os.environ.setdefault("MAVLINK_DIALECT", "common")

from pymavlink.dialects.v20 import ardupilotmega as _ardupilot  # noqa: E402
from pymavlink.dialects.v20 import common as dialect  # noqa: E402

MAVMessage = Any  # pymavlink's message classes are untyped at the package level
MAVError = dialect.MAVError
SIGNING_EPOCH_UNIX_S = 1420070400  # MAVLink 2 signing timestamps count 10 µs units from 2015-01-01


# Messages an ArduPilot vehicle sends that ``common`` lacks (WIND #168); packed with their own
# definition but through the vehicle's codec, so sequence numbers and signing stay one stream.
_ARDUPILOT_ONLY = frozenset({"wind"})


def _message_class(name: str) -> Any:
    source = _ardupilot if name in _ARDUPILOT_ONLY else dialect
    return getattr(source, f"MAVLink_{name}_message")


def message_fields(name: str) -> tuple[str, ...]:
    """Field names of a message (lower-case name, e.g. ``mission_count``) in this dialect."""
    return tuple(_message_class(name).fieldnames)


class Codec:
    """Packs outgoing and parses incoming MAVLink 2 for one vehicle (one system id, component 1)."""

    def __init__(self, system_id: int, component_id: int = 1):
        self._sink: list[bytes] = []
        self.mav = dialect.MAVLink(self, srcSystem=system_id, srcComponent=component_id, use_native=False)
        self.mav.robust_parsing = True
        self._fields_cache: dict[str, frozenset[str]] = {}
        self.rejected = 0

    # pymavlink writes packed frames to its "file"; we collect them so the caller decides where they go
    def write(self, buf: bytes) -> None:
        self._sink.append(bytes(buf))

    def setup_signing(self, key: bytes, *, required: bool, link_id: int = 0) -> None:
        if len(key) != 32:
            raise ValueError(f"a MAVLink 2 signing key has 32 bytes, got {len(key)}")
        s = self.mav.signing
        s.secret_key = key
        s.sign_outgoing = True
        s.link_id = link_id
        s.timestamp = int((max(time.time(), SIGNING_EPOCH_UNIX_S) - SIGNING_EPOCH_UNIX_S) * 100_000)
        s.allow_unsigned_callback = None if required else _accept_unsigned
        guard_stream_timestamps(self.mav)

    def encode(self, name: str, **fields: Any) -> tuple[str, bytes]:
        """Pack one message; fields the dialect lacks (e.g. ``opaque_id`` in older ones) are dropped."""
        known = self._fields_cache.get(name)
        if known is None:
            known = frozenset(message_fields(name))
            self._fields_cache[name] = known
        kwargs = {k: v for k, v in fields.items() if k in known}
        if name in _ARDUPILOT_ONLY:
            msg = _message_class(name)(**kwargs)
        else:
            msg = getattr(self.mav, f"{name}_encode")(**kwargs)
        self.mav.send(msg)
        buf = b"".join(self._sink)
        self._sink.clear()
        return msg.get_type(), buf

    def decode(self, data: bytes) -> list[MAVMessage]:
        out: list[MAVMessage] = []
        try:
            msgs = self.mav.parse_buffer(data) or []
        except MAVError:
            self.rejected += 1
            return out
        for m in msgs:
            if m.get_type() == "BAD_DATA":
                self.rejected += 1
            else:
                out.append(m)
        return out

    def peek_type(self, data: bytes) -> str:
        """Message name of a raw frame without parsing state (for fault rules on incoming packets)."""
        try:
            if data[0] == dialect.PROTOCOL_MARKER_V2 and len(data) >= 10:
                msg_id = data[7] | (data[8] << 8) | (data[9] << 16)
            elif data[0] == dialect.PROTOCOL_MARKER_V1 and len(data) >= 6:
                msg_id = data[5]
            else:
                return "BAD_DATA"
            return str(dialect.mavlink_map[msg_id].msgname)
        except (KeyError, IndexError):
            return "UNKNOWN"


def guard_stream_timestamps(mav: Any) -> None:
    """Let only a correctly signed packet move a stream's replay timestamp.

    pymavlink records a packet's timestamp for its (link id, system, component) stream before it
    checks the signature, so one forged packet with a far-future timestamp would make every later,
    genuine packet of that stream look like a replay: a lock-out by anyone who can send a datagram.
    MAVLink's signing spec updates the timestamp only once the signature matched.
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


def _accept_unsigned(_mav: Any, _msg_id: int) -> bool:
    return True


UnsignedPolicy = Callable[[Any, int], bool]
