"""MAVLink mission items as plain values, and the wire's rounding.

The numbers are MAVLink's (common.xml); they are spelled out here because only the link adapter may
import pymavlink, and the mission builder must stay a pure function of the plan.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

# MAV_FRAME
FRAME_GLOBAL = 0  # altitude above mean sea level (ArduPilot's home item)
FRAME_MISSION = 2  # no position: DO_ commands
FRAME_GLOBAL_RELATIVE_ALT = 3
FRAME_GLOBAL_INT = 5
FRAME_GLOBAL_RELATIVE_ALT_INT = 6

# MAV_CMD
CMD_NAV_WAYPOINT = 16
CMD_NAV_LOITER_UNLIM = 17
CMD_NAV_RETURN_TO_LAUNCH = 20
CMD_DO_CHANGE_SPEED = 178
CMD_DO_SET_SERVO = 183
CMD_DO_GRIPPER = 211

COMMAND_NAMES: dict[int, str] = {
    CMD_NAV_WAYPOINT: "NAV_WAYPOINT",
    CMD_NAV_LOITER_UNLIM: "NAV_LOITER_UNLIM",
    CMD_NAV_RETURN_TO_LAUNCH: "NAV_RETURN_TO_LAUNCH",
    CMD_DO_CHANGE_SPEED: "DO_CHANGE_SPEED",
    CMD_DO_SET_SERVO: "DO_SET_SERVO",
    CMD_DO_GRIPPER: "DO_GRIPPER",
}

_POSITIONLESS_FRAMES = frozenset({FRAME_MISSION})


def f32(value: float) -> float:
    """A float as MISSION_ITEM_INT carries it (float32); NaN stays NaN."""
    return float(np.float32(value))


@dataclass(frozen=True, eq=False)
class MissionItem:
    """One MISSION_ITEM_INT: ``x``/``y`` are latitude/longitude in degrees·1e7, ``z`` metres in ``frame``.

    Values are normalised to what the wire can carry (float32 params and z, int32 x/y) on construction,
    so a mission built here, written to a file and read back compares equal field by field.
    """

    seq: int
    frame: int
    command: int
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int = 0
    y: int = 0
    z: float = 0.0
    current: int = 0
    autocontinue: int = 1
    mission_type: int = 0

    def __post_init__(self) -> None:
        for name in ("param1", "param2", "param3", "param4", "z"):
            object.__setattr__(self, name, f32(getattr(self, name)))
        for name in ("seq", "frame", "command", "x", "y", "current", "autocontinue", "mission_type"):
            object.__setattr__(self, name, int(getattr(self, name)))

    def _key(self) -> tuple[Any, ...]:
        # NaN is a value here (yaw "keep"), so two items with NaN in the same place are equal
        return tuple(
            "nan" if isinstance(v, float) and math.isnan(v) else v
            for v in (self.seq, self.frame, self.command, *self.params, self.x, self.y, self.z,
                      self.current, self.autocontinue, self.mission_type)
        )

    def __eq__(self, other: object) -> bool:
        return isinstance(other, MissionItem) and self._key() == other._key()

    def __hash__(self) -> int:
        return hash(self._key())

    @property
    def lat_deg(self) -> float:
        return self.x / 1e7

    @property
    def lon_deg(self) -> float:
        return self.y / 1e7

    @property
    def has_position(self) -> bool:
        return self.frame not in _POSITIONLESS_FRAMES

    @property
    def command_name(self) -> str:
        return COMMAND_NAMES.get(self.command, f"MAV_CMD_{self.command}")

    @property
    def params(self) -> tuple[float, float, float, float]:
        return (self.param1, self.param2, self.param3, self.param4)

    def with_seq(self, seq: int) -> MissionItem:
        return replace(self, seq=seq)

    def to_dict(self) -> dict[str, Any]:
        return {
            "seq": self.seq,
            "frame": self.frame,
            "command": self.command,
            "command_name": self.command_name,
            "current": self.current,
            "autocontinue": self.autocontinue,
            "params": [None if math.isnan(p) else p for p in self.params],
            "x": self.x,
            "y": self.y,
            "z": self.z,
            "mission_type": self.mission_type,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> MissionItem:
        params = [math.nan if p is None else float(p) for p in d["params"]]
        if len(params) != 4:
            raise ValueError(f"item {d.get('seq')}: params must hold 4 numbers, got {len(params)}")
        return cls(
            seq=int(d["seq"]),
            frame=int(d["frame"]),
            command=int(d["command"]),
            param1=params[0],
            param2=params[1],
            param3=params[2],
            param4=params[3],
            x=int(d["x"]),
            y=int(d["y"]),
            z=float(d["z"]),
            current=int(d.get("current", 0)),
            autocontinue=int(d.get("autocontinue", 1)),
            mission_type=int(d.get("mission_type", 0)),
        )


def deg_to_e7(value_deg: float) -> int:
    return int(round(value_deg * 1e7))


def _param_equal(a: float, b: float) -> bool:
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    # float32 carries ~7 significant digits; both sides went through float32 once at most
    return math.isclose(f32(a), f32(b), rel_tol=2e-7, abs_tol=1e-6)


def first_mismatch(
    sent: list[MissionItem] | tuple[MissionItem, ...],
    received: list[MissionItem] | tuple[MissionItem, ...],
    *,
    home_at_seq0: bool = False,
) -> str | None:
    """Compare a mission with its read-back item by item; None when they agree, else the first difference.

    Tolerances are the wire's: 1 unit of 1e-7° in x/y, float32 in params and z. ``current`` is not
    compared (the vehicle owns it); x, y, z are compared for every item (param5..7 of a DO command).
    With ``home_at_seq0`` (the profile's) the position of seq 0 is not compared: ArduPilot replaces it
    with the vehicle's own home.

    Parameters
    ----------
    sent, received : sequence of MissionItem
        What was uploaded and what the vehicle returned.
    home_at_seq0 : bool
        The autopilot keeps its own home at seq 0.

    Returns
    -------
    str or None
        The first difference (item count, seq, field and both values), or None.
    """
    if len(sent) != len(received):
        return f"item count: sent {len(sent)}, vehicle holds {len(received)}"
    for a, b in zip(sent, received, strict=True):
        where = f"item {a.seq} ({a.command_name})"
        if a.seq != b.seq:
            return f"{where}: read back as seq {b.seq}"
        for name in ("frame", "command", "autocontinue", "mission_type"):
            if getattr(a, name) != getattr(b, name):
                return f"{where}: {name} sent {getattr(a, name)}, read back {getattr(b, name)}"
        if home_at_seq0 and a.seq == 0:
            continue
        for i, (pa, pb) in enumerate(zip(a.params, b.params, strict=True), start=1):
            if not _param_equal(pa, pb):
                return f"{where}: param{i} sent {pa!r}, read back {pb!r}"
        # Without a position (frame MISSION) x, y, z are param5..7 and count just the same.
        if abs(a.x - b.x) > 1 or abs(a.y - b.y) > 1:
            if a.has_position:
                return f"{where}: position sent ({a.x}, {a.y}), read back ({b.x}, {b.y}) [deg·1e7]"
            return f"{where}: param5/param6 (x, y) sent ({a.x}, {a.y}), read back ({b.x}, {b.y})"
        if not _param_equal(a.z, b.z):
            return f"{where}: {'z' if a.has_position else 'param7 (z)'} sent {a.z!r}, read back {b.z!r}"
    return None
