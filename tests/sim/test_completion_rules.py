"""Each flavour completes a waypoint by its own autopilot's rule (sim.flight.Flight, no sockets).

ArduPlane: inside param2 or past the finish line through the waypoint; PX4 fixed-wing: inside
param2 raised to the L1 switch distance; the generic vehicle: inside param2 or past the finish line.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from sim_missions import ORIGIN, wp

from sim import NavigationConfig, Origin, VehicleConfig
from sim.flight import Flight
from sim.mission import MissionItem

UAV = VehicleConfig("uav1", 1, start_speed_m_s=20.0, airspeed_m_s=(10.0, 30.0), turn_rate_rad_s=(-0.3, 0.3), start_heading_rad=0.0)


def _fly(autopilot: str, items: list[dict], seconds: float = 120.0) -> Flight:
    cfg = dataclasses.replace(UAV, autopilot=autopilot)
    f = Flight(cfg, Origin(*ORIGIN), NavigationConfig("gnss"), (0.0, 0.0), np.random.default_rng(0))
    f.load_mission([MissionItem(**it) for it in items])
    f.arm()
    f.set_mode("AUTO")
    for _ in range(int(seconds / 0.05)):
        f.step(0.05, 0.0, 0.0)
        if f.mission_complete:
            break
    return f


def _home_first(autopilot: str, items: list[dict]) -> list[dict]:
    if autopilot != "ardupilot":
        return items
    return [wp(0, 0.0, 0.0, radius_m=0.0), *({**it, "seq": it["seq"] + 1} for it in items)]


@pytest.mark.parametrize("autopilot", ["generic", "ardupilot", "px4"])
def test_a_waypoint_ahead_completes_where_the_flavour_says(autopilot):
    # straight ahead 1 km, acceptance radius 5 m, then a far one to keep flying
    items = _home_first(autopilot, [wp(0, 1000.0, 0.0, radius_m=5.0), wp(1, 3000.0, 0.0, radius_m=5.0)])
    f = _fly(autopilot, items, seconds=60.0)
    first = 1 if autopilot == "ardupilot" else 0
    [(seq, _t, dist)] = [r for r in f.log.reached if r[0] == first]
    l1_m = f.cfg.l1_damping * f.cfg.l1_period_s * 20.0 / np.pi
    if autopilot == "px4":
        # PX4 raises param2 to its switch distance: it turns for the next waypoint L1 before this one
        assert dist == pytest.approx(l1_m, rel=0.1)
    else:
        assert dist <= 5.0 + 1.0


@pytest.mark.parametrize("autopilot", ["generic", "ardupilot"])
def test_a_waypoint_passed_wide_completes_at_its_finish_line(autopilot):
    # the second leg turns back sharply: the vehicle overshoots waypoint 1 sideways by its turn radius
    items = _home_first(autopilot, [wp(0, 400.0, 0.0, radius_m=5.0), wp(1, 400.0, 30.0, radius_m=2.0), wp(2, -2000.0, 30.0)])
    f = _fly(autopilot, items, seconds=90.0)
    first = 1 if autopilot == "ardupilot" else 0
    reached = {seq: dist for seq, _t, dist in f.log.reached}
    assert first + 1 in reached  # completed although never within its 2 m: the finish line
    assert reached[first + 1] > 2.0


@pytest.fixture(scope="module")
def five_site_plan():
    from gcs_planner.model import problem_from_scenario
    from gcs_planner.plan import Plan, PlanStatus, VehiclePlan
    from gcs_planner.scenario import load_scenario
    from gcs_planner.trajectory import plan_route

    sc = load_scenario("paper-single-uav-5-sites")
    route = plan_route(problem_from_scenario(sc), "uav1", ("1", "2", "3", "4", "5"))
    return Plan(PlanStatus.FEASIBLE, "", route.total_time_s, 5.0, 0.0, (VehiclePlan("uav1", 1, route),), sc.model_dump(mode="json"))


def _fly_built(plan, profile_name: str, placement: str = "flavour"):
    from gcs_planner.autopilots import PROFILES
    from gcs_planner.mission import MissionOptions, build_mission
    from sim import setup_from_scenario

    profile = PROFILES[profile_name]
    mission = build_mission(plan, "uav1", MissionOptions(delivery_placement=placement), profile=profile)  # type: ignore[arg-type]
    setup = setup_from_scenario(plan.scenario)
    cfg = dataclasses.replace(setup.vehicles[0], autopilot=profile.family, kind=profile.kind)
    f = Flight(cfg, setup.origin, NavigationConfig("gnss"), setup.wind.mean_m_s, np.random.default_rng(0))
    f.load_mission([MissionItem.copy_of(it) for it in mission.items])
    f.arm()
    f.set_mode("AUTO")
    mu = setup.wind.mean_m_s
    for _ in range(int(2 * plan.vehicle("uav1").route.total_time_s / 0.05)):
        f.step(0.05, mu[0], mu[1])
        if f.mission_complete:
            break
    pb = plan.problem()
    by_seq = {d.waypoint_seq: d for d in f.log.deliveries}
    return [(math.dist(by_seq[n.seq].true_xy_m, pb.site(n.site).xy_m) if n.seq in by_seq else math.inf, n.planned_radius_m)
            for n in mission.deliveries]


@pytest.mark.parametrize("profile_name", ["arduplane", "px4-fixed-wing", "arducopter", "px4-multicopter"])
def test_a_mission_built_for_the_flavour_releases_inside_its_delivery_radius(five_site_plan, profile_name):
    """Each delivery placed for the flavour's completion rule (ArduPlane: the release point, inside
    its radius or at its finish line; PX4 fixed-wing: a lead point its switch distance ahead; the
    copters: the release point) releases inside ε − γ_i of the *site* in the mean wind; with the
    waypoint at the site, the same vehicle does not (PX4 fixed-wing switches its L1 distance early,
    ArduCopter ignores param2 and flies to the site)."""
    misses = _fly_built(five_site_plan, profile_name)
    assert all(miss <= radius for miss, radius in misses), misses
    if profile_name in ("px4-fixed-wing", "arducopter"):
        before = _fly_built(five_site_plan, profile_name, "site")
        assert all(miss > radius for miss, radius in before), before


@pytest.mark.parametrize(("autopilot", "radius_m", "completes_m"), [("ardupilot", 5.0, 2.0), ("px4", 5.0, 5.0), ("px4", 0.0, 10.0)])
def test_a_copter_completes_where_its_autopilot_says(autopilot, radius_m, completes_m):
    # ArduCopter ignores param2 (WPNAV_RADIUS 2 m, or its target reaching the waypoint); PX4 MC takes
    # param2, NAV_ACC_RAD (10 m) for 0
    cfg = dataclasses.replace(UAV, autopilot=autopilot, kind="copter")
    f = Flight(cfg, Origin(*ORIGIN), NavigationConfig("gnss"), (0.0, 0.0), np.random.default_rng(0))
    items = _home_first(autopilot, [wp(0, 1000.0, 0.0, radius_m=radius_m), wp(1, 3000.0, 0.0, radius_m=radius_m)])
    f.load_mission([MissionItem(**it) for it in items])
    f.arm()
    f.set_mode("AUTO")
    for _ in range(int(60.0 / 0.05)):
        f.step(0.05, 0.0, 0.0)
    first = 1 if autopilot == "ardupilot" else 0
    [(_seq, _t, dist)] = [r for r in f.log.reached if r[0] == first]
    assert completes_m - 1.1 <= dist <= completes_m + 0.1
