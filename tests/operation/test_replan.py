"""The replanner's residual problem and the lower level's start in flight (no sockets)."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs_planner.margins import margin
from gcs_planner.model import Disturbance
from gcs_planner.operation import (
    ReplanOptions,
    ReplanStatus,
    ResidualInput,
    UavStart,
    deviation_time_s,
    replan,
    residual_problem,
    uav_lost_reason,
)
from gcs_planner.operation.state import UavPhase, UavState
from gcs_planner.operation.triggers import silence_limit_wall_s
from gcs_planner.trajectory import check_route, plan_route


def _start(uid, xy=(-300.0, 200.0), cap=4, endurance=500.0, dev=0.0):
    return UavStart(uid, xy, 22.0, math.pi, {"relief": cap}, endurance, deviation_time_s=dev)


def test_residual_problem_starts_in_flight_and_keeps_home(small_plan):
    base = small_plan.problem()
    inp = ResidualInput(base, {"uav1": _start("uav1", cap=3, endurance=400.0, dev=12.0)}, ("b", "c"), 1.0)
    p = residual_problem(inp)
    assert [v.id for v in p.vehicles] == ["uav1"]  # the lost uav2 is gone
    assert [s.id for s in p.sites] == ["b", "c"]
    v = p.vehicles[0]
    assert v.start_xy_m == (-300.0, 200.0) and v.capacity == (("relief", 3),)
    assert v.max_duration_s == 400.0 and v.deviation_time_s == 12.0
    orig = base.vehicle("uav1")
    assert v.return_xy_m == orig.start_xy_m and v.return_heading_rad == orig.start_heading_rad
    assert p.required_demand == max(0.0, base.required_demand - 1.0)


def test_a_route_from_a_start_in_flight_ends_home_with_the_grown_margins(small_plan):
    base = small_plan.problem()
    margins = {}
    for dev in (0.0, 40.0):
        p = residual_problem(ResidualInput(base, {"uav1": _start("uav1", dev=dev)}, ("b",), 0.0))
        r = plan_route(p, "uav1", ["b"])
        assert r.ok, r.reason
        assert check_route(p, "uav1", r) == []
        tr = r.trajectory
        assert math.hypot(tr.x_m[0] + 300.0, tr.y_m[0] - 200.0) < 1e-3  # starts where the UAV is
        assert math.hypot(tr.x_m[-1], tr.y_m[-1]) < 1.0  # and ends at its launch point
        margins[dev] = r.arrivals[0].margin_m
    # the stage-2 margin is γ(T̂ + time already grown) with T̂ the stage-1 arrival: larger than either part
    assert margins[40.0] > margins[0.0] > 0
    assert margins[40.0] > margin(40.0, base.delta, base.disturbance, "exact")


@given(carried=st.floats(0, 1e4), flown=st.floats(0, 1e4))
@settings(max_examples=50, deadline=None)
def test_margins_restart_under_gnss_and_carry_under_dead_reckoning(carried, flown):
    assert deviation_time_s("gnss", carried, flown) == 0.0
    assert deviation_time_s("dead-reckoning", carried, flown) == pytest.approx(carried + flown)


def test_replan_without_enough_capacity_is_infeasible_and_says_why(small_plan):
    base = small_plan.problem()
    inp = ResidualInput(base, {"uav1": _start("uav1", cap=1)}, ("b", "c", "d"), 0.0)
    res = replan(inp, {"uav1": ("b",)}, ReplanOptions(budget_s=2.0))
    assert res.status == ReplanStatus.INFEASIBLE and "capacity" in res.reason


def test_repair_keeps_the_order_and_inserts_the_orphans(small_plan):
    base = small_plan.problem()
    inp = ResidualInput(base, {"uav1": _start("uav1")}, ("a", "b", "d"), 0.0)
    res = replan(inp, {"uav1": ("a", "b")}, ReplanOptions(budget_s=3.0))
    assert res.status == ReplanStatus.REPLANNED, res.reason
    seq = res.sequences["uav1"]
    assert sorted(seq) == ["a", "b", "d"] and seq.index("a") < seq.index("b")
    assert res.reason.startswith("repair")


def test_nothing_left_and_nobody_left():
    from gcs_planner.model import Problem

    p = Problem("x", (0.0, 0.0, 0.0), (), (), Disturbance.calm(), 0.1, "position")
    assert replan(ResidualInput(p, {}, (), 0.0), {}).status == ReplanStatus.NOTHING_LEFT


def test_lost_reasons():
    u = UavState("uav1", 1, {"relief": 1}, math.inf, phase=UavPhase.FLYING, heartbeat_age_s=6.2, mode="AUTO")
    assert "no heartbeat for 6.2 s" in uav_lost_reason(u, lost_after_s=5.0)
    u.heartbeat_age_s = 0.5
    assert uav_lost_reason(u, lost_after_s=5.0) is None
    u.mode = "RTL"
    assert "failsafe" in uav_lost_reason(u, lost_after_s=5.0)
    u.phase = UavPhase.DONE
    assert uav_lost_reason(u, lost_after_s=5.0) is None


def test_the_silence_limit_counts_flight_seconds_at_a_speed_up():
    # 1.2 s of wall silence at a 4× speed-up is 4.8 s of flight: past a 2.5 s limit (wall-clock counting missed it)
    u = UavState("uav1", 1, {"relief": 1}, math.inf, phase=UavPhase.FLYING, heartbeat_age_s=1.2, mode="AUTO")
    why = uav_lost_reason(u, lost_after_s=2.5, clock_rate=4.0, min_wall_s=1.0)
    assert why is not None and "4.8 s of flight" in why, why
    assert uav_lost_reason(u, lost_after_s=2.5, clock_rate=1.0, min_wall_s=1.0) is None  # a real vehicle: 2.5 s wall
    # the wall floor: at 8× a heartbeat every wall second is 8 s of flight apart; 0.9 s of silence is no loss
    u.heartbeat_age_s = 0.9
    assert uav_lost_reason(u, lost_after_s=2.5, clock_rate=8.0, min_wall_s=1.0) is None


@settings(max_examples=200)
@given(lost=st.floats(0.1, 60.0), rate=st.floats(0.01, 100.0), floor=st.floats(0.1, 10.0),
       age=st.floats(0.0, 100.0))
def test_the_silence_limit_laws(lost, rate, floor, age):
    limit = silence_limit_wall_s(lost, clock_rate=rate, min_wall_s=floor)
    assert limit <= lost + 1e-12  # never later than the option says of a real link
    assert limit >= min(floor, lost) - 1e-12  # never inside the heartbeats' wall period
    assert limit * max(rate, 1.0) >= min(lost, floor * max(rate, 1.0)) - 1e-9  # vehicle seconds where the floor allows
    if rate <= 1.0:
        assert limit == lost  # a clock no faster than the wall's: the option's seconds exactly
    u = UavState("u", 1, {}, math.inf, phase=UavPhase.FLYING, heartbeat_age_s=age, mode="AUTO")
    assert (uav_lost_reason(u, lost_after_s=lost, clock_rate=rate, min_wall_s=floor) is not None) == (age > limit)


def test_operate_site_specs():
    from gcs_planner.cli.operate import parse_site_spec

    site, at = parse_site_spec("n1:-600,700,relief,2@20")
    assert (site.id, site.xy_m, site.demand_type, site.value, at) == ("n1", (-600.0, 700.0), "relief", 2.0, 20.0)
    for bad in ("n1:-600,700,relief@20", "n1:-600,700,relief,2", "n1:x,700,relief,2@20", "n1:-600,700,relief,2@-1"):
        with pytest.raises(ValueError, match="--add-site"):
            parse_site_spec(bad)
