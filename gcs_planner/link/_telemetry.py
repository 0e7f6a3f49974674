"""Recording the telemetry a wind estimate needs: GLOBAL_POSITION_INT, ATTITUDE, VFR_HUD (and GPS fix).

Rows are timed by the vehicle's own clock (``time_boot_ms`` of GLOBAL_POSITION_INT), so a window
recorded from an emulator at speed-up has the vehicle's sample spacing, not the wall clock's. A row
is made when a VFR_HUD (airspeed) arrives, from the latest position and attitude if their vehicle
times agree to within ``_PAIR_S``: in a turn, a heading one telemetry period old is off by ω·period,
which at 20 m/s and 0.1 rad/s over 1.3 s reads as a 2.6 m/s gust.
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
_PAIR_S = 0.25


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
        position: dict[str, Any] | None = None
        deadline = time.monotonic() + duration_s
        while (left := deadline - time.monotonic()) > 0:
            m = link.recv(_TYPES, min(left, 0.2))
            if m is None or m.src_system != sysid:
                continue
            if m.type == "ATTITUDE":
                attitude = m.fields
            elif m.type == "GLOBAL_POSITION_INT":
                position = m.fields
            elif m.type == "GPS_RAW_INT":
                fix = fix or int(m["fix_type"]) >= GPS_FIX_TYPE_3D
            elif m.type == "WIND_COV":
                own.append([float(m["wind_y"]), float(m["wind_x"])])
            elif m.type == "VFR_HUD" and attitude is not None and position is not None:
                t_pos = int(position["time_boot_ms"]) / 1000.0
                if abs(int(attitude["time_boot_ms"]) / 1000.0 - t_pos) <= _PAIR_S:
                    rows.append({
                        "time_s": t_pos,
                        "ground_velocity_en_m_s": [int(position["vy"]) / 100.0, int(position["vx"]) / 100.0],
                        "airspeed_m_s": float(m["airspeed"]),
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
