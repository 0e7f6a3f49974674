"""Files a ground station opens: QGroundControl ``.plan`` (JSON) and ``QGC WPL 110`` (text).

Both carry the wire items exactly (x/y as degrees, params as float32 values), so export → import gives
the same items back. The QGC file keeps ArduPilot's home out of its item list (QGC puts it in
``plannedHomePosition`` and inserts seq 0 itself). Every WPL file starts with a home line, because
QGroundControl takes line 0 as home whatever the firmware: for ArduPilot it is the mission's own seq 0,
for the other profiles a line added before the items (and dropped again on reading).
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from typing import Any

from gcs_planner.autopilots import (
    MAV_TYPE_FIXED_WING,
    AutopilotProfile,
    family_of,
    kind_of,
    mav_type_of,
    profile_for,
)
from gcs_planner.errors import InputError
from gcs_planner.mission._build import DeliveryNote, Mission
from gcs_planner.mission._items import (
    CMD_NAV_WAYPOINT,
    FRAME_GLOBAL,
    FRAME_GLOBAL_RELATIVE_ALT,
    FRAME_GLOBAL_RELATIVE_ALT_INT,
    MissionItem,
    deg_to_e7,
)

WPL_HEADER = "QGC WPL 110"
_RELATIVE_FRAMES = (FRAME_GLOBAL_RELATIVE_ALT, FRAME_GLOBAL_RELATIVE_ALT_INT)


def _num(value: float) -> float | None:
    return None if math.isnan(value) else value


def _item_to_qgc(item: MissionItem, jump_id: int) -> dict[str, Any]:
    lat, lon = (item.lat_deg, item.lon_deg) if item.has_position else (0.0, 0.0)
    alt = item.z if item.has_position else 0.0
    out: dict[str, Any] = {
        "type": "SimpleItem",
        "autoContinue": bool(item.autocontinue),
        "command": item.command,
        "doJumpId": jump_id,
        "frame": item.frame,
        "params": [_num(p) for p in item.params] + [lat, lon, alt],
    }
    if item.has_position:
        out["Altitude"] = alt
        out["AltitudeMode"] = 1 if item.frame in _RELATIVE_FRAMES else 2  # 1 relative, 2 AMSL
        out["AMSLAltAboveTerrain"] = None
    return out


def to_qgc_plan(mission: Mission) -> dict[str, Any]:
    """The mission as a QGroundControl ``.plan`` document (``json.dumps`` it to write the file).

    Parameters
    ----------
    mission : Mission
        One UAV's mission; a home item at seq 0 (ArduPilot) becomes the plan's home, not an item.

    Returns
    -------
    dict
        The ``.plan`` JSON: ``mission.items`` as SimpleItems (lat/lon deg, altitude m in the item's frame),
        ``plannedHomePosition``, cruise speed (m/s), and our delivery notes under ``gcsPlanner``.
    """
    items = mission.items[1:] if mission.has_home_item else mission.items
    return {
        "fileType": "Plan",
        "version": 1,
        "groundStation": "gcs-planner",
        "mission": {
            "version": 2,
            "firmwareType": mission.profile.mav_autopilot,
            "vehicleType": mav_type_of(mission.vehicle_kind),
            "cruiseSpeed": mission.cruise_speed_m_s,
            "hoverSpeed": 5,
            "plannedHomePosition": list(mission.home),
            # QGC numbers its list from 1 (its home is 0, whatever the firmware), and DO_JUMP targets
            # in the file refer to these numbers
            "items": [_item_to_qgc(it, k) for k, it in enumerate(items, start=1)],
        },
        "geoFence": {"circles": [], "polygons": [], "version": 2},
        "rallyPoints": {"points": [], "version": 2},
        # QGC ignores keys it does not know; ours bring the delivery notes back on import.
        "gcsPlanner": {
            "vehicle_id": mission.vehicle_id,
            "system_id": mission.system_id,
            "deliveries": [d.to_dict() for d in mission.deliveries],
            "warnings": list(mission.warnings),
            "metadata": mission.metadata,
        },
    }


def from_qgc_plan(doc: dict[str, Any] | str) -> Mission:
    """Read a QGroundControl ``.plan`` (its text or parsed JSON).

    Parameters
    ----------
    doc : dict or str
        The parsed document or its JSON text.

    Returns
    -------
    Mission

    Raises
    ------
    InputError
        Not JSON, not a ``Plan`` file, or an item that is not a MAVLink mission item.
    """
    if isinstance(doc, str):
        try:
            doc = json.loads(doc)
        except json.JSONDecodeError as exc:
            raise InputError(f"QGC plan is not JSON: {exc}") from exc
    if not isinstance(doc, dict) or doc.get("fileType") != "Plan":
        raise InputError('not a QGroundControl plan (expected "fileType": "Plan")')
    try:
        m = doc["mission"]
        if m.get("version") != 2:
            raise InputError(f"QGC mission version {m.get('version')!r} is not supported (expected 2)")
        profile = profile_for(family_of(int(m.get("firmwareType", 0))), kind_of(int(m.get("vehicleType", MAV_TYPE_FIXED_WING))))
        home = tuple(float(v) for v in m["plannedHomePosition"])
        if len(home) != 3:
            raise InputError("plannedHomePosition must be [lat, lon, alt]")
        items: list[MissionItem] = []
        if profile.home_at_seq0:
            items.append(
                MissionItem(seq=0, frame=FRAME_GLOBAL, command=CMD_NAV_WAYPOINT, x=deg_to_e7(home[0]), y=deg_to_e7(home[1]), z=home[2], current=1)
            )
        for i, q in enumerate(m["items"]):
            if q.get("type") != "SimpleItem":
                raise InputError(f"mission.items[{i}]: only SimpleItem is supported, got {q.get('type')!r}")
            p = [math.nan if v is None else float(v) for v in q["params"]]
            if len(p) != 7:
                raise InputError(f"mission.items[{i}].params must hold 7 values, got {len(p)}")
            seq = len(items)
            items.append(
                MissionItem(
                    seq=seq,
                    frame=int(q["frame"]),
                    command=int(q["command"]),
                    param1=p[0],
                    param2=p[1],
                    param3=p[2],
                    param4=p[3],
                    x=deg_to_e7(p[4]),
                    y=deg_to_e7(p[5]),
                    z=p[6],
                    autocontinue=int(bool(q.get("autoContinue", True))),
                )
            )
        if items and not any(it.current for it in items):
            items[0] = replace(items[0], current=1)  # QGC files carry no "current"; the first item is
        extra = doc.get("gcsPlanner", {})
        return Mission(
            vehicle_id=str(extra.get("vehicle_id", "")),
            system_id=int(extra.get("system_id", 1)),
            autopilot=profile.family,
            vehicle_kind=profile.kind,
            items=tuple(items),
            home=(home[0], home[1], home[2]),
            deliveries=tuple(DeliveryNote.from_dict(d) for d in extra.get("deliveries", ())),
            warnings=tuple(extra.get("warnings", ())),
            cruise_speed_m_s=float(m.get("cruiseSpeed", 0.0)),
            metadata=dict(extra.get("metadata", {})),
        )
    except InputError:
        raise
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise InputError(f"malformed QGC plan: {exc!r}") from exc


def _fmt(value: float) -> str:
    # repr of a float32-valued double is short and reads back to the same float32
    return "nan" if math.isnan(value) else repr(value)


def _home_item(home: tuple[float, float, float]) -> MissionItem:
    return MissionItem(seq=0, frame=FRAME_GLOBAL, command=CMD_NAV_WAYPOINT, x=deg_to_e7(home[0]), y=deg_to_e7(home[1]), z=home[2], current=1)


def _is_home_line(item: MissionItem) -> bool:
    return item.seq == 0 and item.frame == FRAME_GLOBAL and item.command == CMD_NAV_WAYPOINT


def to_wpl(mission: Mission) -> str:
    """The mission as ``QGC WPL 110`` text: a home line, then one tab-separated line per wire item.

    For a profile that keeps home at seq 0 (ArduPilot) the first item is that home; for the others a
    home line (the planned start, absolute altitude) is written before the items, which follow from
    seq 1 — QGroundControl reads line 0 as home and would otherwise drop the first item.

    Parameters
    ----------
    mission : Mission
        One UAV's mission.

    Returns
    -------
    str
        The file's text (lat/lon in degrees, altitudes in metres per item frame).
    """
    items = list(mission.items)
    if mission.profile.wpl_home_line == "added":
        items = [_home_item(mission.home), *(replace(it, seq=it.seq + 1, current=0) for it in items)]
    lines = [WPL_HEADER]
    for it in items:
        fields = [
            str(it.seq),
            str(it.current),
            str(it.frame),
            str(it.command),
            *(_fmt(p) for p in it.params),
            f"{it.x / 1e7:.7f}",
            f"{it.y / 1e7:.7f}",
            _fmt(it.z),
            str(it.autocontinue),
        ]
        lines.append("\t".join(fields))
    return "\n".join(lines) + "\n"


def _parse_wpl_items(text: str) -> list[MissionItem]:
    lines = [ln for ln in text.splitlines() if ln.strip()]
    if not lines or lines[0].strip() != WPL_HEADER:
        raise InputError(f"not a waypoint file: the first line must be {WPL_HEADER!r}")
    items: list[MissionItem] = []
    for n, line in enumerate(lines[1:], start=2):
        parts = line.split("\t") if "\t" in line else line.split()
        if len(parts) != 12:
            raise InputError(f"waypoint file line {n}: expected 12 fields, got {len(parts)}")
        try:
            seq, current, frame, command = (int(v) for v in parts[:4])
            p = [float(v) for v in parts[4:8]]
            lat, lon, alt = (float(v) for v in parts[8:11])
            autocontinue = int(parts[11])
        except ValueError as exc:
            raise InputError(f"waypoint file line {n}: {exc}") from None
        if seq != len(items):
            raise InputError(f"waypoint file line {n}: seq {seq} out of order (expected {len(items)})")
        items.append(
            MissionItem(
                seq=seq, frame=frame, command=command, param1=p[0], param2=p[1], param3=p[2], param4=p[3],
                x=deg_to_e7(lat), y=deg_to_e7(lon), z=alt, current=current, autocontinue=autocontinue,
            )
        )
    if not items:
        raise InputError("waypoint file holds no items")
    return items


def mission_from_items(
    items: list[MissionItem], profile: AutopilotProfile, *, vehicle_id: str = "", system_id: int = 1
) -> Mission:
    """A mission from wire items as the vehicle of ``profile`` holds them (its seq-0 home included)."""
    if profile.home_at_seq0 and items and _is_home_line(items[0]):
        home = (items[0].lat_deg, items[0].lon_deg, items[0].z)
    else:
        pos = next((it for it in items if it.has_position), None)
        home = (pos.lat_deg, pos.lon_deg, 0.0) if pos is not None else (0.0, 0.0, 0.0)
    return Mission(vehicle_id=vehicle_id, system_id=system_id, autopilot=profile.family, vehicle_kind=profile.kind, items=tuple(items), home=home)


def from_wpl(
    text: str,
    *,
    vehicle_id: str = "",
    system_id: int = 1,
    autopilot: str | None = None,
    vehicle_kind: str = "plane",
) -> Mission:
    """Read ``QGC WPL 110`` text written for ``autopilot`` (None: generic).

    Line 0 is home when it is one (absolute altitude NAV_WAYPOINT at seq 0). For a profile that keeps
    home at seq 0 it stays the mission's seq 0; for the others it is taken as home and the items that
    follow are renumbered from 0. A file without a home line (written before every file had one) is
    read as it stands.

    Parameters
    ----------
    text : str
        The file's text.
    vehicle_id, system_id : str, int
        Whose mission it is (the file does not say).
    autopilot, vehicle_kind : str
        The flavour it was written for (its profile decides where home is).

    Returns
    -------
    Mission

    Raises
    ------
    InputError
        Not a ``QGC WPL 110`` file, a malformed line, or a home line with no items after it.
    """
    profile = profile_for(autopilot or "generic", vehicle_kind)
    items = _parse_wpl_items(text)
    if profile.home_at_seq0 or not _is_home_line(items[0]):
        return mission_from_items(items, profile, vehicle_id=vehicle_id, system_id=system_id)
    home_line, rest = items[0], items[1:]
    if not rest:
        raise InputError("waypoint file holds a home line and no items")
    rest = [replace(it, seq=it.seq - 1, current=0) for it in rest]
    rest[0] = replace(rest[0], current=1)
    mission = mission_from_items(rest, profile, vehicle_id=vehicle_id, system_id=system_id)
    return replace(mission, home=(home_line.lat_deg, home_line.lon_deg, home_line.z))
