"""Hand-written missions for the emulator tests (items as the emulator stores them)."""

from __future__ import annotations

import pymap3d

ORIGIN = (34.25, 108.95, 400.0)


def wp(seq: int, east_m: float, north_m: float, *, command: int = 16, radius_m: float = 10.0, alt_m: float = 100.0, mission_type: int = 0) -> dict:
    lat, lon, _ = pymap3d.enu2geodetic(east_m, north_m, 0.0, *ORIGIN)
    return {
        "seq": seq, "frame": 6, "command": command, "current": 0, "autocontinue": 1,
        "param1": 0.0, "param2": radius_m if command == 16 else 0.0, "param3": 0.0, "param4": 0.0,
        "x": round(lat * 1e7), "y": round(lon * 1e7), "z": alt_m, "mission_type": mission_type,
    }


def do(seq: int, command: int, p1: float = 0.0, p2: float = 0.0) -> dict:
    return {"seq": seq, "frame": 2, "command": command, "current": 0, "autocontinue": 1,
            "param1": p1, "param2": p2, "param3": 0.0, "param4": 0.0, "x": 0, "y": 0, "z": 0.0, "mission_type": 0}


def square_mission(n_laps: int = 1, side_m: float = 800.0) -> list[dict]:
    pts = [(side_m, 0.0), (side_m, side_m), (0.0, side_m), (0.0, 0.0)] * n_laps
    items = []
    for e, n in pts:
        items.append(wp(len(items), e, n, radius_m=30.0))
        items.append(do(len(items), 211, 1, 0))  # release at each corner
    items.append(wp(len(items), 0.0, 0.0, command=17))
    return items
