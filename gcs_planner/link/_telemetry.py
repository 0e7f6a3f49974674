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
from collections import deque
from typing import Any

from gcs_planner.errors import InputError
from gcs_planner.link._connection import parse_connection
from gcs_planner.link._pymavlink import MavLink

GPS_FIX_TYPE_3D = 3
_PAIR_S = 0.25


class WindTelemetryRecorder:
    """Turns a vehicle's messages into wind telemetry rows (the one home of the pairing rule).

    ``feed(message)`` takes any message; ``rows`` are the rows so far (oldest dropped beyond
    ``max_rows``), ``gnss_fix`` whether a 3D fix was seen, ``autopilot_wind`` the vehicle's own
    WIND_COV estimates (east, north).
    """

    TYPES = frozenset({"GLOBAL_POSITION_INT", "ATTITUDE", "VFR_HUD", "GPS_RAW_INT", "WIND_COV"})

    def __init__(self, max_rows: int | None = None):
        self.rows: deque[dict[str, Any]] = deque(maxlen=max_rows)
        self.autopilot_wind: deque[list[float]] = deque(maxlen=max_rows)
        self.gnss_fix = False
        self._attitude: dict[str, Any] | None = None
        self._position: dict[str, Any] | None = None

    def feed(self, m: Any) -> None:
        if m.type == "ATTITUDE":
            self._attitude = m.fields
        elif m.type == "GLOBAL_POSITION_INT":
            self._position = m.fields
        elif m.type == "GPS_RAW_INT":
            self.gnss_fix = int(m["fix_type"]) >= GPS_FIX_TYPE_3D
        elif m.type == "WIND_COV":
            self.autopilot_wind.append([float(m["wind_y"]), float(m["wind_x"])])
        elif m.type == "VFR_HUD" and self._attitude is not None and self._position is not None:
            pos, att = self._position, self._attitude
            t_pos = int(pos["time_boot_ms"]) / 1000.0
            if abs(int(att["time_boot_ms"]) / 1000.0 - t_pos) > _PAIR_S:
                return
            if self.rows and self.rows[-1]["time_s"] >= t_pos:
                if self.rows[-1]["time_s"] == t_pos:
                    return  # the same position again adds nothing
                self.rows.clear()  # the vehicle's clock went back: it rebooted, start a new window
            self.rows.append({
                "time_s": t_pos,
                "ground_velocity_en_m_s": [int(pos["vy"]) / 100.0, int(pos["vx"]) / 100.0],
                "airspeed_m_s": float(m["airspeed"]),
                "heading_from_north_rad": float(att["yaw"]),
            })

    def seed(self, rows: list[dict[str, Any]], *, gnss_fix: bool) -> None:
        """Rows recorded before this recorder existed (a restarted ground station's), put before its own.

        Only rows older than its first are taken, so a seed given late never doubles or reorders a row.
        """
        first = self.rows[0]["time_s"] if self.rows else math.inf
        old = [r for r in rows if r["time_s"] < first]
        keep = list(self.rows)
        self.rows.clear()
        self.rows.extend([*old, *keep])
        self.gnss_fix = self.gnss_fix or gnss_fix

    def log(self, *, vehicle_id: str, source: str, window_s: float | None = None) -> dict[str, Any]:
        """A telemetry log (``samples_from_flight_log`` reads it) of the last ``window_s`` vehicle seconds."""
        rows = list(self.rows)
        if window_s is not None and rows:
            rows = [r for r in rows if r["time_s"] >= rows[-1]["time_s"] - window_s]
        return {"vehicle_id": vehicle_id, "source": source, "gnss_fix": self.gnss_fix, "telemetry": rows,
                "autopilot_wind": list(self.autopilot_wind)}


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

    Parameters
    ----------
    connection : str
        Where the vehicle is (:func:`~gcs_planner.link.parse_connection`'s forms).
    duration_s : float
        How long to listen (s, wall clock).
    system_id : int or None
        The vehicle's MAVLink system id; None takes the first vehicle heard.
    signing_key : bytes or None
        A MAVLink 2 signing key (32 bytes).
    heartbeat_timeout_s : float
        How long to wait for a HEARTBEAT (s).

    Returns
    -------
    dict
        The telemetry log described above.
    """
    if not (isinstance(duration_s, int | float) and math.isfinite(duration_s) and duration_s > 0):
        raise InputError(f"duration must be a positive number of seconds, got {duration_s!r}")
    conn = parse_connection(connection)
    rec = WindTelemetryRecorder()
    with MavLink(conn, signing_key=signing_key) as link:
        hb = link.wait_heartbeat(system_id=system_id, timeout_s=heartbeat_timeout_s)
        sysid = hb.system_id
        deadline = time.monotonic() + duration_s
        while (left := deadline - time.monotonic()) > 0:
            m = link.recv(WindTelemetryRecorder.TYPES, min(left, 0.2))
            if m is not None and m.src_system == sysid:
                rec.feed(m)
    return rec.log(vehicle_id=f"system {sysid}", source=str(conn)) | {"system_id": sysid}
