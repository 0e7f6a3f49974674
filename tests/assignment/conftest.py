"""Small scenarios built in the tests (parse_scenario), so each known answer is visible where it is used."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from gcs_planner.assignment import BilevelSettings, PlannerOptions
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


# Perturbations in flight (BilevelSettings.parallel_kicks) on a case small enough for the tests:
# exhaustive search off; small batches and seed pool, so the iterated local search runs several kicks;
# in flight from 17 free sites (the default waits for 64)
IN_FLIGHT = BilevelSettings(exhaustive_limit=0, batch_size=4, pool=3, kicks=4, parallel_kicks=3, parallel_kicks_sites=17)


def eighteen_sites():
    """18 sites at random 0.6–2.2 km from three UAVs near the origin: a granular neighbourhood (> 16 free sites)."""
    rng = np.random.default_rng(7)
    angles = rng.uniform(0.0, 2.0 * math.pi, 18)
    radii = rng.uniform(600.0, 2200.0, 18)
    sites = [(f"s{i:02d}", float(r * math.cos(a)), float(r * math.sin(a))) for i, (a, r) in enumerate(zip(angles, radii, strict=True))]
    fleet = [
        vehicle("u1", 1, 0.0, 0.0, capacity={"relief": 7}),
        vehicle("u2", 2, 400.0, 0.0, heading=1.5707963, capacity={"relief": 7}),
        vehicle("u3", 3, 0.0, 400.0, heading=3.14159265, capacity={"relief": 7}),
    ]
    return build(scenario_dict(sites, fleet))


def in_flight_options(**extra) -> PlannerOptions:
    return PlannerOptions(deterministic=True, bilevel=IN_FLIGHT, seed=1, budget_s=600, **extra)


def assert_same_plan(a, b) -> None:
    assert [v.sequence for v in a.vehicles] == [v.sequence for v in b.vehicles]
    assert a.makespan_s == b.makespan_s
    for key in ("coarse_solves", "exact_solves", "perturbations", "rounds", "stop_reason"):
        assert a.search[key] == b.search[key], key
