"""Mission items from plans: geometry, radii, autopilot rules, and the delivery check."""

from __future__ import annotations

import dataclasses
import math
import sys
from pathlib import Path

import pymap3d
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

sys.path.insert(0, str(Path(__file__).parent))
from plans import make_plan  # noqa: E402

from gcs_planner.errors import InputError  # noqa: E402
from gcs_planner.mission import (  # noqa: E402
    MissionOptions,
    build_mission,
    check_mission,
    heading_from_north_deg,
)
from gcs_planner.mission._items import (  # noqa: E402
    CMD_DO_CHANGE_SPEED,
    CMD_DO_GRIPPER,
    CMD_DO_SET_SERVO,
    CMD_NAV_LOITER_UNLIM,
    CMD_NAV_RETURN_TO_LAUNCH,
    CMD_NAV_WAYPOINT,
    FRAME_GLOBAL,
    FRAME_GLOBAL_RELATIVE_ALT_INT,
)
from gcs_planner.plan import Plan  # noqa: E402
from gcs_planner.trajectory.result import RouteResult, RouteStatus  # noqa: E402


def _enu(mission, plan, item):
    lat0, lon0, h0 = plan.problem().origin
    e, n, _ = pymap3d.geodetic2enu(item.lat_deg, item.lon_deg, h0, lat0, lon0, h0)
    return float(e), float(n)


def test_delivery_waypoints_sit_on_the_sites_with_the_plan_radius():
    plan = make_plan()
    mission = build_mission(plan, "uav1")
    pb = plan.problem()
    by_seq = {it.seq: it for it in mission.items}
    assert [d.site for d in mission.deliveries] == ["1", "2", "3", "4", "5"]
    for note, arrival in zip(mission.deliveries, plan.vehicle("uav1").route.arrivals, strict=True):
        item = by_seq[note.seq]
        assert item.command == CMD_NAV_WAYPOINT and item.frame == FRAME_GLOBAL_RELATIVE_ALT_INT
        e, n = _enu(mission, plan, item)
        sx, sy = pb.site(note.site).xy_m
        assert math.hypot(e - sx, n - sy) < 0.02  # 1e-7° encoding
        assert item.z == pytest.approx(120.0)
        assert arrival.radius_m - 0.011 <= item.param2 <= arrival.radius_m
        assert by_seq[note.seq + 1].command == CMD_DO_GRIPPER
        assert by_seq[note.seq + 1].param1 == 1 and by_seq[note.seq + 1].param2 == 0
    assert check_mission(plan, mission) == []


def test_margins_shrink_the_radius_along_the_route():
    # γ grows with accumulated time, so later deliveries get smaller acceptance circles
    mission = build_mission(make_plan(), "uav1")
    radii = [d.radius_m for d in mission.deliveries]
    assert radii == sorted(radii, reverse=True)
    assert radii[0] < 100.0


def test_mission_returns_to_start_and_loiters_or_rtl():
    plan = make_plan()
    m = build_mission(plan, "uav1")
    # the tightest circle the UAV can hold at its final airspeed: v / ω_max = 25 m/s / 0.1 rad/s
    vehicle = plan.problem().vehicle("uav1")
    omega = max(abs(w) for w in vehicle.turn_rate_bounds_rad_s)
    v_end = plan.vehicle("uav1").route.trajectory.speed_m_s[-1]
    assert m.items[-1].command == CMD_NAV_LOITER_UNLIM and m.items[-1].param3 == math.ceil(v_end / omega)
    last_wp = m.items[-2]
    assert math.hypot(*_enu(m, plan, last_wp)) < 0.02
    assert math.hypot(*_enu(m, plan, m.items[-1])) < 0.02
    rtl = build_mission(plan, "uav1", MissionOptions(end="rtl"))
    assert rtl.items[-1].command == CMD_NAV_RETURN_TO_LAUNCH


def test_a_loiter_radius_tighter_than_the_turn_radius_is_raised_and_said():
    plan = make_plan()
    m = build_mission(plan, "uav1", MissionOptions(loiter_radius_m=80.0))
    assert m.items[-1].param3 > 80.0
    assert any("loiter radius 80 m is tighter" in w for w in m.warnings)
    wide = build_mission(plan, "uav1", MissionOptions(loiter_radius_m=900.0))
    assert wide.items[-1].param3 == 900.0 and not any("loiter" in w for w in wide.warnings)


def test_pass_through_spacing_follows_the_option():
    plan = make_plan()
    sparse = build_mission(plan, "uav1", MissionOptions(waypoint_spacing_m=400.0))
    dense = build_mission(plan, "uav1", MissionOptions(waypoint_spacing_m=150.0))
    delivery_seqs = {d.seq for d in dense.deliveries}
    n_pass = lambda m: sum(1 for it in m.items if it.command == CMD_NAV_WAYPOINT and it.seq not in {d.seq for d in m.deliveries})  # noqa: E731
    assert n_pass(dense) > 2 * n_pass(sparse)
    # consecutive waypoints on the dense mission are never much further apart than the spacing
    navs = [it for it in dense.items if it.command == CMD_NAV_WAYPOINT]
    for a, b in zip(navs, navs[1:], strict=False):
        d = math.dist(_enu(dense, plan, a), _enu(dense, plan, b))
        assert d <= 150.0 * 1.6, (a.seq, b.seq, d, delivery_seqs)


def test_speed_changes_follow_the_planned_airspeed():
    plan = make_plan(speeds_m_s=(20.0, 20.5, 30.0, 30.0, 15.0, 15.0))
    m = build_mission(plan, "uav1", MissionOptions(speed_change_m_s=2.0))
    speeds = [it.param2 for it in m.items if it.command == CMD_DO_CHANGE_SPEED]
    assert speeds == [20.0, 30.0, 15.0]  # 20 → 20.5 is below the threshold
    for it in m.items:
        if it.command == CMD_DO_CHANGE_SPEED:
            assert it.param1 == 0 and it.param3 == -1


def test_ardupilot_flavour_puts_home_first_and_whole_metre_radii():
    plan = make_plan(autopilot="ardupilot")
    m = build_mission(plan, "uav1")
    home = m.items[0]
    assert home.seq == 0 and home.frame == FRAME_GLOBAL and home.z == pytest.approx(400.0)
    assert (home.lat_deg, home.lon_deg) == pytest.approx((34.25, 108.95))
    pb = plan.problem()
    by_seq = {it.seq: it for it in m.items}
    for d in m.deliveries:
        # the waypoint is the release point, its whole-metre radius the slack left inside ε − γ_i
        assert d.placement == "release_point" and d.radius_m == math.floor(d.radius_m) >= 1
        off = math.dist(_enu(m, plan, by_seq[d.seq]), pb.site(d.site).xy_m)
        assert off + d.radius_m <= d.planned_radius_m + 0.02
        assert "rounded down" in d.note
    assert any("finish line" in w for w in m.warnings)
    assert check_mission(plan, m) == []
    # the baseline placement keeps the waypoint at the site with ε − γ_i rounded down
    site = build_mission(plan, "uav1", MissionOptions(delivery_placement="site"))
    assert all(d.radius_m == math.floor(d.planned_radius_m) and d.placement == "site" for d in site.deliveries)
    assert check_mission(plan, site) == []


def test_px4_fixed_wing_delivery_leads_the_release_point_by_its_acceptance_radius():
    """PX4 fixed-wing completes within max(param2, its switch distance): the waypoint goes param2
    ahead of the release point on the planned course, param2 above PX4's default switch distance."""
    plan = make_plan(autopilot="px4")
    m = build_mission(plan, "uav1")
    pb = plan.problem()
    by_seq = {it.seq: it for it in m.items}
    for d, arrival in zip(m.deliveries, plan.vehicle("uav1").route.arrivals, strict=True):
        assert d.placement == "lead_point"
        wp = _enu(m, plan, by_seq[d.seq])
        lat0, lon0, h0 = pb.origin
        release = pymap3d.geodetic2enu(d.release_lat_deg, d.release_lon_deg, h0, lat0, lon0, h0)[:2]
        assert math.dist(release, pb.site(d.site).xy_m) <= d.planned_radius_m
        assert math.dist(wp, release) == pytest.approx(d.radius_m, abs=0.05)
        assert d.radius_m >= 0.75 * 20.0 / math.pi * 25.0  # FW_L1_PERIOD 20 s, damping 0.75 at 25 m/s
        assert by_seq[d.seq + 1].command == CMD_DO_GRIPPER
        assert arrival.radius_m > 0
    assert check_mission(plan, m) == []
    # the lead point moved onto the site with its large radius: PX4 would release far out; caught
    first = m.deliveries[0]
    site_item = next(it for it in build_mission(plan, "uav1", MissionOptions(delivery_placement="site")).items
                     if it.command == CMD_NAV_WAYPOINT and it.param2 > 5.0)
    moved = dataclasses.replace(by_seq[first.seq], x=site_item.x, y=site_item.y)
    bad = dataclasses.replace(m, items=tuple(moved if it.seq == first.seq else it for it in m.items))
    assert any("lead point" in p for p in check_mission(plan, bad))


@pytest.mark.parametrize(
    ("autopilot", "kind", "fragment"),
    [("px4", "plane", "lower bound"), ("ardupilot", "copter", "WPNAV_RADIUS")],
)
def test_warns_when_the_autopilot_will_not_honour_the_radius(autopilot, kind, fragment):
    m = build_mission(make_plan(autopilot=autopilot), "uav1", MissionOptions(vehicle_kind=kind))
    assert any(fragment in w for w in m.warnings)


def test_generic_plane_has_no_radius_warning():
    assert build_mission(make_plan(), "uav1").warnings == ()


def test_fallback_is_recorded_with_its_reason():
    plan = make_plan(fallback_site="3")
    m = build_mission(plan, "uav1")
    note = next(d for d in m.deliveries if d.site == "3")
    assert note.fallback and "0.5ε" in note.fallback_reason
    assert note.radius_m == pytest.approx(50.0)
    assert any("site 3" in w and "fell back" in w for w in m.warnings)


def test_servo_release_option():
    m = build_mission(make_plan(), "uav1", MissionOptions(release="servo", servo_number=7, servo_release_pwm=1100))
    releases = [it for it in m.items if it.command == CMD_DO_SET_SERVO]
    assert len(releases) == 5 and all(r.param1 == 7 and r.param2 == 1100 for r in releases)


def test_yaw_uses_mavlink_heading_convention():
    assert heading_from_north_deg(0.0) == pytest.approx(90.0)  # east
    assert heading_from_north_deg(math.pi / 2) == pytest.approx(0.0)  # north
    assert heading_from_north_deg(math.pi) == pytest.approx(270.0)  # west
    assert heading_from_north_deg(-math.pi / 2) == pytest.approx(180.0)  # south
    m = build_mission(make_plan(), "uav1", MissionOptions(yaw_at_deliveries=True, vehicle_kind="copter"))
    first = next(it for it in m.items if it.seq == m.deliveries[0].seq)
    # site 1 is reached flying north-north-east from (0, 0) to (1000, 2000)
    assert first.param4 == pytest.approx(math.degrees(math.atan2(1000, 2000)), abs=0.5)


def test_tiny_radius_is_raised_to_the_minimum_and_noted():
    plan = make_plan(offset_m=0.2)
    data = plan.to_dict()
    data["vehicles"][0]["arrivals"][0]["radius_m"] = 0.3
    m = build_mission(Plan.from_dict(data), "uav1", MissionOptions(min_delivery_radius_m=1.0))
    assert m.deliveries[0].radius_m == 1.0 and "minimum" in m.deliveries[0].note


def test_check_mission_catches_a_misplaced_delivery():
    plan = make_plan()
    m = build_mission(plan, "uav1")
    seq = m.deliveries[1].seq
    moved = tuple(it if it.seq != seq else type(it)(**{**it.__dict__, "x": it.x + 20000}) for it in m.items)
    from dataclasses import replace

    problems = check_mission(plan, replace(m, items=moved))
    assert len(problems) == 1 and "site 2" in problems[0]


def test_a_failed_route_has_no_mission():
    plan = make_plan()
    vp = plan.vehicles[0]
    bad = RouteResult(RouteStatus.INFEASIBLE, "turn rate too low for site 2", "uav1", vp.route.sequence, math.inf)
    from dataclasses import replace

    broken = replace(plan, vehicles=(replace(vp, route=bad),))
    with pytest.raises(InputError, match="INFEASIBLE: turn rate too low"):
        build_mission(broken, "uav1")
    with pytest.raises(InputError, match="uav9"):
        build_mission(plan, "uav9")


def test_bad_options_are_named():
    with pytest.raises(InputError, match="waypoint_spacing_m"):
        MissionOptions(waypoint_spacing_m=-5)
    with pytest.raises(InputError, match="release"):
        MissionOptions(release="drop")  # type: ignore[arg-type]


@settings(max_examples=25, deadline=None)
@given(
    offset=st.floats(0.0, 20.0),  # the last site's ε − γ is about 29 m
    spacing=st.floats(80.0, 600.0),
    autopilot=st.sampled_from(["generic", "px4", "ardupilot"]),
)
def test_every_delivery_is_within_its_radius_of_the_nominal_arrival(offset, spacing, autopilot):
    plan = make_plan(offset_m=offset, autopilot=autopilot)
    m = build_mission(plan, "uav1", MissionOptions(waypoint_spacing_m=spacing))
    assert check_mission(plan, m) == []
    assert [it.seq for it in m.items] == list(range(len(m.items)))


def test_a_real_planned_route_gives_a_sound_mission():
    from gcs_planner.plan import PlanStatus, VehiclePlan
    from gcs_planner.scenario import load_scenario
    from gcs_planner.trajectory import plan_route

    sc = load_scenario("paper-single-uav-5-sites")
    from gcs_planner.model import problem_from_scenario

    pb = problem_from_scenario(sc)
    route = plan_route(pb, "uav1", ("1", "2", "3", "4", "5"))
    assert route.ok, route.reason
    plan = Plan(PlanStatus.FEASIBLE, "", route.total_time_s, 5.0, 0.0, (VehiclePlan("uav1", 1, route),), sc.model_dump(mode="json"))
    m = build_mission(plan, "uav1")
    assert check_mission(plan, m) == []
    assert [d.site for d in m.deliveries] == ["1", "2", "3", "4", "5"]
    assert any(it.command == CMD_DO_CHANGE_SPEED for it in m.items)


def _path_points(plan, m):
    """The waypoints that shape the path: every NAV_WAYPOINT but a delivery waypoint off the path (at
    the site behind an approach point, or a lead point), consecutive repeats dropped."""
    releases = _release_points(plan, m)
    off_path = {d.seq for d, r in zip(m.deliveries, releases, strict=True)
                if math.dist(_enu(m, plan, next(it for it in m.items if it.seq == d.seq)), r) > 0.5}
    pts = [tuple(plan.problem().vehicle(m.vehicle_id).start_xy_m)]  # the mission starts where the UAV is
    for it in m.items:
        if it.command == CMD_NAV_WAYPOINT and it.frame == FRAME_GLOBAL_RELATIVE_ALT_INT and it.seq not in off_path:
            p = _enu(m, plan, it)
            if not pts or math.dist(p, pts[-1]) > 0.05:
                pts.append(p)
    return pts


def _distance_to_polyline(xy, pts):
    """Distance of each point of ``xy`` (n × 2) from the polyline ``pts``."""
    import numpy as np

    p = np.asarray(xy, float)[:, None, :]
    a, b = np.asarray(pts[:-1], float)[None], np.asarray(pts[1:], float)[None]
    ab = b - a
    L2 = np.maximum((ab**2).sum(-1), 1e-12)
    f = np.clip(((p - a) * ab).sum(-1) / L2, 0.0, 1.0)
    return np.linalg.norm(p - a - f[..., None] * ab, axis=-1).min(axis=1)


def _check_legs_and_track(plan, m, options):
    from gcs_planner.mission._build import min_leg_m

    route = plan.vehicle("uav1").route
    traj = route.trajectory
    pts = _path_points(plan, m)
    shortest = min_leg_m(float(min(traj.speed_m_s)), options)
    legs = [math.dist(a, b) for a, b in zip(pts[:-1], pts[1:], strict=True)]
    releases = _release_points(plan, m)
    # legs that end or start at a release point are the plan's own geometry around a site, not spacing
    spacing_legs = [L for L, a, b in zip(legs, pts[:-1], pts[1:], strict=True)
                    if not any(math.dist(q, r) < 0.5 for q in (a, b) for r in releases)]
    assert min(spacing_legs) >= shortest - 0.05, (min(spacing_legs), shortest)
    # the path the waypoints draw stays near the plan's: chord tolerance, plus the approach point's
    # inset at a delivery and the last leg's extra bow before one (min_leg²/(2R) at the turn radius)
    omega = max(abs(w) for w in plan.problem().vehicle("uav1").turn_rate_bounds_rad_s)
    bow = shortest**2 * omega / (2.0 * float(max(traj.speed_m_s)))
    inset = max(math.dist(r, a.nominal_xy_m) for r, a in zip(releases, route.arrivals, strict=True))
    tol = options.chord_tolerance_m + inset + bow + 0.1
    worst = float(_distance_to_polyline(list(zip(traj.x_m, traj.y_m, strict=True)), pts).max())
    assert worst <= tol, (worst, tol)


def _release_points(plan, m):
    lat0, lon0, h0 = plan.problem().origin
    return [pymap3d.geodetic2enu(d.release_lat_deg, d.release_lon_deg, h0, lat0, lon0, h0)[:2] for d in m.deliveries]


@settings(max_examples=30, deadline=None)
@given(
    offset=st.floats(0.0, 20.0),
    spacing=st.floats(60.0, 400.0),
    min_leg_s=st.floats(0.2, 3.0),
    autopilot=st.sampled_from(["generic", "px4", "ardupilot"]),
    kind=st.sampled_from(["plane", "copter"]),
)
def test_no_leg_is_shorter_than_the_uav_can_fly_and_the_path_stays_on_the_plan(offset, spacing, min_leg_s, autopilot, kind):
    plan = make_plan(offset_m=offset, autopilot=autopilot)
    options = MissionOptions(waypoint_spacing_m=spacing, min_leg_s=min_leg_s, vehicle_kind=kind)
    m = build_mission(plan, "uav1", options)
    _check_legs_and_track(plan, m, options)
    assert check_mission(plan, m) == []


def test_a_turning_route_keeps_its_legs_and_its_track():
    from gcs_planner.model import problem_from_scenario
    from gcs_planner.plan import PlanStatus, VehiclePlan
    from gcs_planner.scenario import load_scenario
    from gcs_planner.trajectory import plan_route

    sc = load_scenario("paper-single-uav-5-sites")
    route = plan_route(problem_from_scenario(sc), "uav1", ("1", "2", "3", "4", "5"))
    plan = Plan(PlanStatus.FEASIBLE, "", route.total_time_s, 5.0, 0.0, (VehiclePlan("uav1", 1, route),), sc.model_dump(mode="json"))
    for autopilot in ("generic", "ardupilot", "px4"):
        options = MissionOptions(autopilot=autopilot)
        _check_legs_and_track(plan, build_mission(plan, "uav1", options), options)
