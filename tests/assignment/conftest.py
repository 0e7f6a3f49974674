"""Small scenarios built in the tests (parse_scenario), so each known answer is visible where it is used."""

from __future__ import annotations

from typing import Any

import pytest

from gcs_planner.model import problem_from_scenario
from gcs_planner.scenario import parse_scenario


def vehicle(vid: str, sysid: int, x: float, y: float, *, heading: float = 0.0, capacity: dict | None = None, **extra: Any) -> dict:
    return {
        "id": vid,
        "system_id": sysid,
        "start": {"x_m": x, "y_m": y, "speed_m_s": 15.0, "heading_rad": heading},
        "airspeed_m_s": [10.0, 30.0],
        "tangential_accel_m_s2": [-3.0, 3.0],
        "turn_rate_rad_s": [-0.3, 0.3],
        "capacity": capacity or {"relief": 4},
        **extra,
    }


def scenario_dict(sites: list[tuple[str, float, float]], fleet: list[dict], **extra: Any) -> dict:
    return {
        "name": "test",
        "origin": {"lat_deg": 47.0, "lon_deg": 8.0, "alt_m": 400.0},
        "delivery_radius_m": 40.0,
        "demand_types": ["relief"],
        "sites": [{"id": s, "x_m": x, "y_m": y, "type": "relief", "value": 10.0} for s, x, y in sites],
        "terminal": "position",
        "fleet": fleet,
        **extra,
    }


def build(d: dict):
    sc = parse_scenario(d)
    return sc, problem_from_scenario(sc)


@pytest.fixture
def two_rows():
    """Two UAVs 5 km apart, each with two sites straight ahead: the optimum gives each its own row."""
    return build(
        scenario_dict(
            [("a1", 600.0, 0.0), ("a2", 1200.0, 0.0), ("b1", 600.0, 5000.0), ("b2", 1200.0, 5000.0)],
            [vehicle("north", 2, 0.0, 5000.0), vehicle("south", 1, 0.0, 0.0)],
        )
    )
