"""Recording the telemetry a wind estimate needs: GLOBAL_POSITION_INT, ATTITUDE, VFR_HUD (and GPS fix).

Rows are timed by the vehicle's own clock (``time_boot_ms`` of GLOBAL_POSITION_INT), so a window
recorded from an emulator at speed-up has the vehicle's sample spacing, not the wall clock's. Each
row pairs a position message's ground velocity with the latest attitude and airspeed.
"""

from __future__ import annotations

import math
import time
from typing import Any

from gcs_planner.errors import InputError
from gcs_planner.link._connection import parse_connection
from gcs_planner.link._pymavlink import MavLink

_TYPES = frozenset({"GLOBAL_POSITION_INT", "ATTITUDE", "VFR_HUD", "GPS_RAW_INT", "WIND_COV", "HEARTBEAT"})
GPS_FIX_TYPE_3D = 3


def record_wind_telemetry(
    connection: str,
    *,
    duration_s: float,
    system_id: int | None = None,
    signing_key: bytes | None = None,
    heartbeat_timeout_s: float = 10.0,
) -> dict[str, Any]:
    """Listen to one vehicle for ``duration_s`` wall-clock seconds; a telemetry log for the wind estimate.

    Returns ``{"vehicle_id", "system_id", "telemetry": [rows], "gnss_fix": bool, "autopilot_wind": [...]}``
    where rows are ``{"time_s", "ground_velocity_en_m_s", "airspeed_m_s", "heading_from_north_rad"}``
    and ``autopilot_wind`` holds the vehicle's own WIND_COV estimates (east, north), if it sends them.
    Raises :class:`~gcs_planner.errors.LinkTimeout` when no vehicle is heard.
    """
    if not (isinstance(duration_s, int | float) and math.isfinite(duration_s) and duration_s > 0):
        raise InputError(f"duration must be a positive number of seconds, got {duration_s!r}")
    conn = parse_connection(connection)
    rows: list[dict[str, Any]] = []
    own: list[list[float]] = []
    fix = False
    with MavLink(conn, signing_key=signing_key) as link:
        hb = link.wait_heartbeat(system_id=system_id, timeout_s=heartbeat_timeout_s)
        sysid = hb.system_id
        attitude: dict[str, Any] | None = None
        hud: dict[str, Any] | None = None
        deadline = time.monotonic() + duration_s
        while (left := deadline - time.monotonic()) > 0:
            m = link.recv(_TYPES, min(left, 0.2))
            if m is None or m.src_system != sysid:
                continue
            if m.type == "ATTITUDE":
                attitude = m.fields
            elif m.type == "VFR_HUD":
                hud = m.fields
            elif m.type == "GPS_RAW_INT":
                fix = fix or int(m["fix_type"]) >= GPS_FIX_TYPE_3D
            elif m.type == "WIND_COV":
                own.append([float(m["wind_y"]), float(m["wind_x"])])
            elif m.type == "GLOBAL_POSITION_INT" and attitude is not None and hud is not None:
                rows.append({
                    "time_s": int(m["time_boot_ms"]) / 1000.0,
                    "ground_velocity_en_m_s": [int(m["vy"]) / 100.0, int(m["vx"]) / 100.0],
                    "airspeed_m_s": float(hud["airspeed"]),
                    "heading_from_north_rad": float(attitude["yaw"]),
                })
    # a repeated position message (the same vehicle time) adds nothing
    dedup: dict[float, dict[str, Any]] = {r["time_s"]: r for r in rows}
    return {
        "vehicle_id": f"system {sysid}",
        "system_id": sysid,
        "source": str(conn),
        "gnss_fix": fix,
        "telemetry": [dedup[t] for t in sorted(dedup)],
        "autopilot_wind": own,
    }
