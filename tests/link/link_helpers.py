"""Shared helpers for link tests (missions, emulated vehicle configs, stored-item views)."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parents[1] / "mission"))

from plans import make_plan  # noqa: E402

from gcs_planner.mission import Mission, MissionOptions, build_mission  # noqa: E402
from sim import VehicleConfig  # noqa: E402


def vehicle_config(autopilot: str = "generic", system_id: int = 1, vid: str = "uav1") -> VehicleConfig:
    return VehicleConfig(
        vid, system_id=system_id, autopilot=autopilot, start_speed_m_s=10.0, airspeed_m_s=(10.0, 50.0),
        turn_rate_rad_s=(-0.1, 0.1), cruise_alt_m=120.0,  # type: ignore[arg-type]
    )


def mission_for(
    autopilot: str = "generic", *, spacing_m: float = 200.0, speed_m_s: float = 25.0, sites: int = 5
) -> Mission:
    """The first ``sites`` sites of the paper's five-site scenario, in order, as one UAV's mission."""
    sequence = tuple(str(i) for i in range(1, sites + 1))
    plan = make_plan(autopilot=autopilot, sequences={"uav1": sequence}, speeds_m_s=tuple([speed_m_s] * (sites + 1)))
    return build_mission(plan, "uav1", MissionOptions(waypoint_spacing_m=spacing_m))


def held(emu, vid: str = "uav1") -> list[tuple]:
    """The vehicle's stored items, as comparable tuples (seq, command, x, y, param2)."""
    return [(it["seq"], it["command"], it["x"], it["y"], round(it["param2"], 3)) for it in emu.vehicle(vid).mission_items]


def as_tuples(mission: Mission) -> list[tuple]:
    return [(it.seq, it.command, it.x, it.y, round(it.param2, 3)) for it in mission.items]
