"""The emulated vehicle flies the plan the planner made: a real route, uploaded over MAVLink, flown.

The margins γ_i only cover the drift of the true position from the believed one (the integrated
gusts), so the believed track must follow the nominal trajectory and every release must happen
inside the margin-adjusted circle ε − γ_i, at the planned time. With GNSS in calm air, or dead
reckoning in the mean wind alone, the believed track *is* the flown one and no drift exists: the
flight must reproduce the plan. Under gusts the per-site success counts must agree with the
planner's own Monte Carlo prediction.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import binom

from gcs_planner.link import VehicleMonitor, upload_mission
from gcs_planner.mission import build_mission, check_mission
from gcs_planner.model import problem_from_scenario
from gcs_planner.plan import Plan, PlanStatus, VehiclePlan
from gcs_planner.scenario import Scenario, load_scenario
from gcs_planner.trajectory import plan_route
from gcs_planner.validation import MonteCarloOptions, monte_carlo
from sim import WindConfig, setup_from_scenario

SEQUENCE = ("1", "2", "3", "4", "5")
# The physics steps 0.05 s of simulated time whatever the speed-up (time slips when the CPU cannot keep
# up), and every check here is in simulated time: the speed-up only sets the wall time a flight takes
# (150 → 1000: 1.6 s → 0.5 s a flight of the 243 s route).
SPEEDUP = 1000.0
# The L1 look-ahead starts each turn a little before the plan does, and the plan turns at the very
# rate limit the airframe has, so through a max-rate turn the vehicle sits up to a few metres inside
# it; measured: at most 2.4 m beyond ε − γ_i at the release on the two paper templates (docs/emulator.md).
RELEASE_TOL_M = 5.0
TRACK_MEDIAN_TOL_M = 3.0
TRACK_MAX_TOL_M = 12.0  # the start: 10 → 50 m/s at the acceleration limit while turning at the limit
TIME_TOL_S = 1.0


def _plan(sc: Scenario) -> Plan:
    problem = problem_from_scenario(sc)
    route = plan_route(problem, "uav1", SEQUENCE)
    assert route.ok, route.reason
    return Plan(PlanStatus.FEASIBLE, "", route.total_time_s, 5.0, 0.0, (VehiclePlan("uav1", 1, route),), sc.model_dump(mode="json"))


@pytest.fixture(scope="module")
def windy_plan() -> Plan:
    """The 5-site template as it is: mean wind (3, 4) m/s with Table 4 set 3 gusts, robust."""
    return _plan(load_scenario("paper-single-uav-5-sites"))


@pytest.fixture(scope="module")
def still_plan() -> Plan:
    """The same sites and gusts with the mean wind taken out, so calm air is the plan's own air."""
    data = load_scenario("paper-single-uav-5-sites").model_dump(mode="json")
    data["disturbance"] = {
        "mean_m_s": [0.0, 0.0],
        "covariance_m2_s": [[0.6, 0.48], [0.48, 0.6]],
        "support_m_s": {"x": [-2.0, 2.0], "y": [-1.5, 1.5]},
    }
    return _plan(Scenario.model_validate(data))


def _fly(emulator_factory, plan: Plan, *, wind: WindConfig, navigation: str, seed: int = 0):
    mission = build_mission(plan, "uav1")
    assert check_mission(plan, mission) == []
    setup = setup_from_scenario(plan.scenario)
    emu = emulator_factory(list(setup.vehicles), wind=wind, origin=setup.origin, speedup=SPEEDUP,
                           navigation=navigation, seed=seed)
    host, port = emu.endpoints["uav1"]
    res = upload_mission(f"udpout:{host}:{port}", mission, timeout_s=30.0)
    assert res.verified, res.mismatch
    mon = VehicleMonitor(f"udpout:{host}:{port}", mission.system_id).start()
    try:
        mon.arm()
        mon.set_mode_auto()
        mon.start_mission()
        v = emu.vehicle("uav1")
        wall_s = 3.0 * plan.vehicle("uav1").route.total_time_s / SPEEDUP + 20.0
        assert v.wait_until(lambda x: x.state["mission_complete"], wall_s), v.state
    finally:
        mon.stop()
        stop_flying(emu)
    return mission, v


def stop_flying(emu) -> None:
    """Stop the emulator once its flight is over (its logs stay readable).

    A vehicle home from its mission loiters on, stepping its physics at the speed-up: left running
    until the test's end, the gust test's six finished flights took the CPU from the one in the air.
    """
    emu.stop()


def _track_error_m(plan: Plan, vehicle) -> tuple[np.ndarray, np.ndarray]:
    """Distance of the believed track from the nominal path, and from where the plan is at that time."""
    traj = plan.vehicle("uav1").route.trajectory
    t_s = np.arange(0.0, float(traj.t_s[-1]), 0.05)
    px, py = np.interp(t_s, traj.t_s, traj.x_m), np.interp(t_s, traj.t_s, traj.y_m)
    start = next(e.time_s for e in vehicle.events if e.kind == "mission")
    cross, at_time = [], []
    for p in vehicle.positions:
        t = p.time_s - start
        if not 0.0 <= t <= t_s[-1]:
            continue
        bx, by = p.believed_xy_m
        # nearest point within ±30 s of the same time: a route can pass near itself
        lo, hi = np.searchsorted(t_s, t - 30.0), np.searchsorted(t_s, t + 30.0)
        cross.append(float(np.min(np.hypot(px[lo:hi] - bx, py[lo:hi] - by))))
        at_time.append(math.hypot(float(np.interp(t, t_s, px)) - bx, float(np.interp(t, t_s, py)) - by))
    return np.array(cross), np.array(at_time)


def _assert_flies_the_plan(plan: Plan, mission, vehicle) -> None:
    route = plan.vehicle("uav1").route
    pb = plan.problem()
    by_seq = {n.seq: n for n in mission.deliveries}
    deliveries = vehicle.deliveries
    assert [by_seq[d.waypoint_seq].site for d in deliveries] == list(SEQUENCE)
    for d, arrival in zip(deliveries, route.arrivals, strict=True):
        site_xy = pb.site(arrival.site).xy_m
        believed = math.dist(d.believed_xy_m, site_xy)
        assert believed <= arrival.radius_m + RELEASE_TOL_M, (arrival.site, believed, arrival.radius_m)
        assert abs(d.mission_time_s - arrival.time_s) <= TIME_TOL_S, (arrival.site, d.mission_time_s, arrival.time_s)
        # no drift without gusts: where it thought it was is where it was
        assert d.miss_distance_m == pytest.approx(d.believed_miss_m, abs=1e-6)
    cross, at_time = _track_error_m(plan, vehicle)
    assert len(cross) > 0.8 * route.total_time_s  # one sample a second over the whole route
    assert np.median(cross) <= TRACK_MEDIAN_TOL_M and cross.max() <= TRACK_MAX_TOL_M, (np.median(cross), cross.max())
    # on schedule too, not only on the path
    assert at_time.max() <= TRACK_MAX_TOL_M + 5.0, at_time.max()
    back = [t for seq, t, _ in vehicle.flight.log.reached if seq == mission.items[-2].seq]
    start = next(e.time_s for e in vehicle.events if e.kind == "mission")
    assert back and abs(back[0] - start - route.total_time_s) <= 2.0 * TIME_TOL_S


def test_calm_air_with_gnss_flies_the_nominal_trajectory(emulator_factory, still_plan):
    mission, v = _fly(emulator_factory, still_plan, wind=WindConfig.calm(), navigation="gnss")
    _assert_flies_the_plan(still_plan, mission, v)


def test_mean_wind_with_dead_reckoning_flies_the_nominal_trajectory(emulator_factory, windy_plan):
    mu = windy_plan.problem().disturbance.mu
    wind = WindConfig(mean_m_s=(float(mu[0]), float(mu[1])))
    mission, v = _fly(emulator_factory, windy_plan, wind=wind, navigation="dead-reckoning")
    _assert_flies_the_plan(windy_plan, mission, v)
    # the wind really blew: the ground track is the plan's only because the plan allowed for it
    assert any(p.wind_m_s == pytest.approx((float(mu[0]), float(mu[1]))) for p in v.positions)


def test_gusts_with_dead_reckoning_succeed_as_often_as_monte_carlo_predicts(emulator_factory, windy_plan):
    setup = setup_from_scenario(windy_plan.scenario)
    flights = 6
    eps = windy_plan.problem().vehicle("uav1").delivery_radius_m
    hits = dict.fromkeys(SEQUENCE, 0)
    for seed in range(flights):
        mission, v = _fly(emulator_factory, windy_plan, wind=setup.wind, navigation="dead-reckoning", seed=100 + seed)
        by_seq = {n.seq: n.site for n in mission.deliveries}
        drifted = False
        for d in v.deliveries:
            hits[by_seq[d.waypoint_seq]] += d.miss_distance_m <= eps
            drifted |= abs(d.miss_distance_m - d.believed_miss_m) > 0.5
        assert drifted  # the gusts moved the vehicle off its belief
    report = monte_carlo(windy_plan, MonteCarloOptions(samples=20000, seed=1))
    predicted = {str(s["site"]): float(s["success_rate"]) for s in report["sites"]}
    for site, k in hits.items():
        # one-sided: the emulator may not do worse than the plan's own prediction (P(X ≤ k) ≥ 0.1 %)
        assert binom.cdf(k, flights, predicted[site]) >= 1e-3, (site, k, flights, predicted[site])


def test_the_old_mission_shape_does_not_fly_the_plan(emulator_factory, still_plan):
    """A check that the measurement can fail: waypoints 200 m apart whatever the turn, straight at the
    site centres, with speed changes only above 2 m/s, leave the nominal trajectory by far more."""
    from gcs_planner.mission import MissionOptions

    old = MissionOptions(chord_tolerance_m=1e6, heading_change_deg=180.0, pass_radius_m=60.0, speed_change_m_s=2.0,
                         mark_arrivals=False)
    mission = build_mission(still_plan, "uav1", old)
    setup = setup_from_scenario(still_plan.scenario)
    emu = emulator_factory(list(setup.vehicles), origin=setup.origin, speedup=SPEEDUP)
    host, port = emu.endpoints["uav1"]
    assert upload_mission(f"udpout:{host}:{port}", mission, timeout_s=30.0).verified
    mon = VehicleMonitor(f"udpout:{host}:{port}", mission.system_id).start()
    try:
        mon.arm()
        mon.set_mode_auto()
        mon.start_mission()
        v = emu.vehicle("uav1")
        assert v.wait_until(lambda x: x.state["mission_complete"], 3.0 * still_plan.makespan_s / SPEEDUP + 20.0)
    finally:
        mon.stop()
        stop_flying(emu)
    _, at_time = _track_error_m(still_plan, v)
    assert at_time.max() > 3 * (TRACK_MAX_TOL_M + 5.0)
