"""Helpers of the live-operation tests: a small two-UAV scenario, plan variants, an emulated flight."""

from __future__ import annotations

import copy
import time
from collections.abc import Callable
from typing import Any

from gcs_planner.operation import Operation, OperationOptions, VehicleLink
from gcs_planner.plan import Plan
from sim import Emulator, setup_from_scenario


def small_scenario(*, capacity: int = 4, autopilot: str = "generic") -> dict[str, Any]:
    """Two UAVs 1200 m apart, two sites each on the way west; spare capacity for the other's sites."""
    veh = {
        "airspeed_m_s": [15, 30], "tangential_accel_m_s2": [-3, 3], "turn_rate_rad_s": [-0.3, 0.3],
        "capacity": {"relief": capacity}, "autopilot": autopilot,
    }
    return {
        "name": "ops-small",
        "origin": {"lat_deg": 34.25, "lon_deg": 108.95, "alt_m": 400.0},
        "delivery_radius_m": 50.0,
        "violation_probability": 0.1,
        "demand_types": ["relief", "medical"],
        "sites": [
            {"id": "a", "x_m": -400, "y_m": 300, "type": "relief", "value": 1},
            {"id": "b", "x_m": -800, "y_m": 100, "type": "relief", "value": 1},
            {"id": "c", "x_m": -400, "y_m": 1300, "type": "relief", "value": 1},
            {"id": "d", "x_m": -800, "y_m": 1100, "type": "relief", "value": 1},
        ],
        "disturbance": {
            "mean_m_s": [0, 0], "covariance_m2_s": [[0.6, 0.0], [0.0, 0.6]], "support_m_s": {"x": [-2, 2], "y": [-2, 2]},
        },
        "fleet": [
            {"id": "uav1", "system_id": 1, "start": {"x_m": 0, "y_m": 0, "speed_m_s": 20, "heading_rad": 3.14159}, **veh},
            {"id": "uav2", "system_id": 2, "start": {"x_m": 0, "y_m": 1200, "speed_m_s": 20, "heading_rad": 3.14159}, **veh},
        ],
    }


def variant(plan: Plan, *, autopilot: str | None = None, capacity: int | None = None) -> Plan:
    """The same routes with another autopilot flavour or capacity in the plan's scenario."""
    d = copy.deepcopy(plan.to_dict())
    for v in d["scenario"]["fleet"]:
        if autopilot is not None:
            v["autopilot"] = autopilot
        if capacity is not None:
            v["capacity"] = {"relief": capacity}
    return Plan.from_dict(d)


class Flight:
    """An operation over a fresh emulator, its events collected; everything stopped on close."""

    def __init__(self, plan: Plan, *, speedup: float = 8.0, seed: int = 1, options: OperationOptions | None = None,
                 **emu_kw: Any) -> None:
        setup = setup_from_scenario(plan.scenario)
        emu_kw.setdefault("wind", setup.wind)  # a test may fly another wind than the plan's
        self.emu = Emulator(list(setup.vehicles), origin=setup.origin, speedup=speedup, seed=seed, **emu_kw).start()
        links = [VehicleLink(u, f"udpout:{h}:{p}", self.emu.vehicle(u).config.system_id) for u, (h, p) in self.emu.endpoints.items()]
        self.op = Operation(plan, links, options or OperationOptions(lost_after_s=2.5, replan=_fast()))

    def kinds(self) -> list[str]:
        return [e.kind.value for e in self.op.events]

    def wait_for(self, pred: Callable[[], bool], timeout_s: float = 60.0) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if pred():
                return True
            time.sleep(0.05)
        return pred()

    def close(self) -> None:
        self.op.stop()
        self.emu.stop()


def _fast() -> Any:
    from gcs_planner.operation import ReplanOptions

    return ReplanOptions(budget_s=3.0)


