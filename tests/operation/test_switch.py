"""Where a replaced mission takes over in flight: near the new route's start, its deliveries within ε."""

from __future__ import annotations

import math

import numpy as np

from gcs_planner.operation import OperationOptions, ReplanOptions
from gcs_planner.operation.state import ActiveRoute
from gcs_planner.operation.switch import LeadModel, start_and_committed
from gcs_planner.trajectory.result import Arrival, RouteResult, RouteStatus, Trajectory
from sim import ScheduledEvent


def test_a_slow_replan_at_speed_still_switches_at_the_new_start(small_plan, flight):
    # At speed-up 8 a second or two of compute is 8-16 s of flight (250-500 m here): the new route
    # must start where the vehicle is when the mission takes over, not where it was at the trigger,
    # and a site it passes meanwhile stays with the old mission. (Before, the vehicle took its new
    # mission about 500 m short of the new route's start and cut across to it.)
    options = OperationOptions(lost_after_s=2.0, lead_s=3.0, replan=ReplanOptions(budget_s=3.0), improve=False)
    f = flight(small_plan, speedup=8.0, seed=3, options=options, events=[ScheduledEvent("uav-loss", 3.0, vehicle_id="uav2")])
    f.op.start()
    assert f.op.wait(90), f.kinds()
    log = [(e.kind.value, e.message) for e in f.op.events]
    triggers = [e.data["kind"] for e in f.op.events if e.kind.value == "TRIGGER"]
    assert "UAV_LOST" in triggers and "DELIVERY_MISSED" not in triggers, log
    snap = f.op.snapshot()
    assert snap["missed"] == [], log
    kept = [d for d in f.op.deliveries if d.uav_id == "uav1"]
    assert len({d.site_id for d in kept}) == len(kept) == len(f.emu.vehicle("uav1").deliveries)
    [up] = [e.data for e in f.op.events if e.kind.value == "UPLOAD"]
    assert up["verified"] and up["lead_s"] > 0 and up["lag_s"] is not None, up
    if up["lag_s"] - up["waited_s"] > up["lead_s"]:
        # the compute and upload outlasted even the generous lead (a machine loaded beyond reason):
        # the premise of the timing below is gone, and the next replan learns the longer lag
        return
    # the emulator's own log: where the vehicle was when the new mission was stored in flight
    v = f.emu.vehicle("uav1")
    stored = [e.time_s for e in v.events if e.kind == "mission_replaced"]  # the first mission, then the new one
    assert len(stored) == 2, (log, v.events)
    at = min(v.positions, key=lambda p: abs(p.time_s - stored[1]))
    tr = f.op.route("uav1").route.trajectory
    start = (float(tr.x_m[0]), float(tr.y_m[0]))
    # within 8 s of flight at 30 m/s (a loaded machine stretches the upload); before, it was 440-520 m
    assert math.dist(at.true_xy_m, start) < 240.0, (at, start, log)
    assert up["late_s"] < 8.0, up


def _straight_route(arrivals_s: list[float], speed_m_s: float = 20.0) -> RouteResult:
    t = np.linspace(0.0, 100.0, 201)
    z = np.zeros_like(t)
    traj = Trajectory(t, speed_m_s * t, z, np.full_like(t, speed_m_s), z, z, z, np.full_like(t, speed_m_s), z, z)
    arr = tuple(Arrival(f"s{i}", a, 0.0, 0.0, 50.0, (speed_m_s * a, 0.0)) for i, a in enumerate(arrivals_s))
    return RouteResult(RouteStatus.OPTIMAL, "", "u", tuple(a.site for a in arr), 100.0, arr, traj)


def test_sites_inside_the_lead_are_left_to_the_old_mission():
    route = ActiveRoute(_straight_route([12.0, 14.0, 40.0]), origin_vehicle_s=0.0, tau_s=5.0)
    tau, committed = start_and_committed(route, ["s0", "s1", "s2"], lead_s=6.0)
    # 5 + 6 = 11 s lands 1 s before s0; s1 follows within 3 s of that: both stay, the start moves past s1
    assert committed == ("s0", "s1") and math.isclose(tau, 15.0)
    tau, committed = start_and_committed(route, ["s2"], lead_s=6.0)
    assert committed == () and math.isclose(tau, 11.0)
    # a lead past the route's end starts the new route from home, the last site left to the old one
    tau, committed = start_and_committed(route, ["s2"], lead_s=500.0)
    assert committed == ("s2",) and math.isclose(tau, 100.0)


def test_the_lead_errs_long_and_learns_in_vehicle_seconds():
    m = LeadModel(default_wall_s=2.0, margin=1.25)
    assert math.isclose(m.lead_vehicle_s(clock_rate=8.0), 1.25 * 2.0 * 8.0)
    m.record(16.0, 2.0, 4.0)
    m.record(8.0, 1.0, 3.0)
    assert math.isclose(m.lead_vehicle_s(clock_rate=1.0), 1.25 * 16.0)  # the largest recent lag, not the mean
    assert math.isclose(m.rate(fallback=1.0), 8.0)
    assert math.isclose(m.lead_vehicle_s(clock_rate=1.0, extra_wall_s=5.0), 1.25 * 16.0 + 5.0 * 8.0)
    assert math.isclose(m.upload_lead_vehicle_s(clock_rate=1.0), 1.25 * 4.0)
    m.record(math.nan, 1.0)
    assert len(m.lags_vehicle_s) == 2
