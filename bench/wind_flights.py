"""Plans flown in the wind they were made for: the emulator's airframe, gusts and sensors, in-process.

Used by ``bench/wind.py --only flights`` and ``--only emulator-margins``. A flight is the emulator's
own physics and mission code (``sim.flight.Flight`` stepped every 0.05 s with ``sim.wind.GustProcess``,
the same objects an ``EmulatedVehicle`` steps from its thread; no sockets, so no thread timing enters
the result). Navigation is dead reckoning from airspeed, heading and the believed mean wind — GNSS
lost, as in many disaster zones — so the true track drifts from the believed one by the integrated
gusts, which is what the margins are sized for; with GNSS a vehicle corrects it and every release
lands on its site. The estimation window is flown before, with GNSS, and recorded the way the
emulator records telemetry (``sim.sensors.Sensors``, the default sensor noise, one row per second).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import pymap3d
from releases import _to_sim

from gcs_planner.mission import build_mission
from gcs_planner.model import Disturbance, Problem
from gcs_planner.plan import Plan, PlanStatus, VehiclePlan
from gcs_planner.trajectory import RouteResult, TrajectoryOptions, plan_route
from sim import NavigationConfig, Origin, VehicleConfig, WindConfig
from sim.autopilot import attitude
from sim.flight import Flight
from sim.mission import MissionItem
from sim.sensors import SensorNoise, Sensors
from sim.wind import GustProcess

STEP_S = 0.05
SEQUENCE = ("1", "2", "3", "4", "5")


def truth_wind(d: Disturbance, tau_s: float) -> WindConfig:
    """The emulator's wind for a disturbance: μ, long-run intensity Σc, box Λ, Gauss–Markov τ (0: white, held 1 s)."""
    return WindConfig(mean_m_s=d.mean_m_s, covariance_m2_s=d.covariance_m2_s, support_lo_m_s=d.support_lo_m_s,
                      support_hi_m_s=d.support_hi_m_s, correlation_time_s=tau_s,
                      gust_hold_s=None if tau_s > 0 else 1.0)


def route_for(problem: Problem, disturbance: Disturbance, method: str, K: int = 16) -> RouteResult:
    """The 5-site route planned for ``disturbance`` with margin model ``method``."""
    p = dataclasses.replace(problem, disturbance=disturbance, _site_index={})
    return plan_route(p, "uav1", SEQUENCE, TrajectoryOptions(K=K, margin_method=method))


def as_plan(route: RouteResult, scenario: dict[str, Any]) -> Plan:
    return Plan(PlanStatus.FEASIBLE, "", route.total_time_s, 5.0, 0.0, (VehiclePlan("uav1", 1, route),), scenario)


def fly(plan: Plan, uav: VehicleConfig, origin: Origin, wind: WindConfig, believed_mean_m_s: tuple[float, float],
        seed: int) -> list[tuple[float, float]]:
    """(true miss from the site, true − believed position) in m, per release of one dead-reckoning flight.

    The second is the deviation η the margin γ bounds (P(‖η‖ > γ) ≤ δ); the first is what ε judges.

    ``believed_mean_m_s`` is the mean wind the vehicle's navigation assumes (the plan's μ: the
    estimate's μ̂ for a plan made from an estimate).
    """
    rng = np.random.default_rng(seed)
    flight = Flight(uav, origin, NavigationConfig("dead-reckoning"), believed_mean_m_s, rng)
    flight.load_mission(_to_sim(build_mission(plan, "uav1")))
    flight.arm()
    flight.set_mode("AUTO")
    gusts = GustProcess(wind, STEP_S, rng)
    horizon = int(3.0 * plan.vehicles[0].route.total_time_s / STEP_S)
    winds = gusts.winds(horizon)
    for k in range(horizon):
        flight.step(STEP_S, float(winds[k, 0]), float(winds[k, 1]))
        if flight.mission_complete:
            break
    return [(dl.miss_distance_m, math.dist(dl.true_xy_m, dl.believed_xy_m)) for dl in flight.log.deliveries]


def _square(origin: Origin, side_m: float = 1500.0) -> list[MissionItem]:
    items = []
    corners = [(side_m, 0.0), (side_m, side_m), (0.0, side_m), (0.0, 0.0)] * 6
    for seq, (e, n) in enumerate(corners):
        lat, lon, _ = pymap3d.enu2geodetic(e, n, 0.0, origin.lat_deg, origin.lon_deg, origin.alt_m)
        items.append(MissionItem(seq, 6, 16, 0, 1, 0.0, 40.0, 0.0, 0.0, round(lat * 1e7), round(lon * 1e7), 100.0))
    return items


def record_window(uav: VehicleConfig, origin: Origin, wind: WindConfig, window_s: float, seed: int) -> dict[str, Any]:
    """A telemetry log of ``window_s`` seconds of GNSS flight around a square, as the emulator records it.

    One row a second of what the sensors read (default ``SensorNoise``): ground velocity, airspeed,
    yaw — exactly the rows ``EmulatedVehicle`` logs and ``gcs-plan wind estimate`` reads; never the wind.
    """
    rng = np.random.default_rng(10_000 + seed)
    flight = Flight(uav, origin, NavigationConfig("gnss"), wind.mean_m_s, rng)
    flight.load_mission(_square(origin))
    flight.arm()
    flight.set_mode("AUTO")
    sensors = Sensors(SensorNoise(), rng)
    winds = GustProcess(wind, STEP_S, rng).winds(int(math.ceil(window_s / STEP_S)) + 1)
    rows = []
    for k in range(winds.shape[0]):
        logged = len(flight.log.positions)
        flight.step(STEP_S, float(winds[k, 0]), float(winds[k, 1]))
        if len(flight.log.positions) == logged:
            continue
        roll, pitch = attitude(flight.airspeed, -flight.turn_rate_rad_s, flight.climb_m_s)
        r = sensors.read(airspeed_m_s=flight.airspeed, heading_east_ccw_rad=flight.heading,
                         turn_rate_ccw_rad_s=flight.turn_rate_rad_s, roll_rad=roll, pitch_rad=pitch,
                         ground_velocity_en_m_s=flight.believed_ground_velocity, gnss=True, flying=True)
        rows.append({"time_s": round(flight.time_s, 3), "ground_velocity_en_m_s": list(r.ground_velocity_en_m_s),
                     "airspeed_m_s": r.airspeed_m_s, "heading_from_north_rad": r.yaw_from_north_rad})
    return {"vehicle_id": uav.id, "telemetry": rows}
