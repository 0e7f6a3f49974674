"""The independent checker finds every kind of broken route, and every planned route passes it."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gcs_planner.trajectory import TrajectoryOptions, check_route, plan_route


@pytest.fixture(scope="module")
def good(five_sites):
    res = plan_route(five_sites, "uav1", ["1", "2", "3"])
    assert res.ok and check_route(five_sites, "uav1", res) == []
    return res


def _with_traj(res, **arrays):
    return dataclasses.replace(res, trajectory=dataclasses.replace(res.trajectory, **arrays))


def test_too_fast_is_found(five_sites, good):
    tr = good.trajectory
    bad = _with_traj(good, vx_m_s=tr.vx_m_s * 1.3, vy_m_s=tr.vy_m_s * 1.3, speed_m_s=tr.speed_m_s * 1.3)
    found = check_route(five_sites, "uav1", bad)
    assert any(f.startswith("airspeed above its bound 50") for f in found), found


def test_turning_faster_between_nodes_is_found(five_sites, good):
    # a heading wiggle between samples: the node values could look fine, the flown path does not
    tr = good.trajectory
    heading = np.arctan2(tr.vy_m_s, tr.vx_m_s) + 0.2 * np.sin(np.arange(tr.t_s.size) * 1.7)
    bad = _with_traj(good, vx_m_s=tr.speed_m_s * np.cos(heading), vy_m_s=tr.speed_m_s * np.sin(heading))
    found = check_route(five_sites, "uav1", bad)
    assert any(f.startswith("turn rate") for f in found), found


def test_positions_that_do_not_follow_from_the_velocity_are_found(five_sites, good):
    tr = good.trajectory
    bad = _with_traj(good, x_m=tr.x_m + np.linspace(0.0, 40.0, tr.t_s.size))
    found = check_route(five_sites, "uav1", bad)
    assert any("do not follow" in f for f in found), found


def test_a_missed_waypoint_is_found(five_sites, good):
    arr = list(good.arrivals)
    arr[1] = dataclasses.replace(arr[1], radius_m=5.0)
    found = check_route(five_sites, "uav1", dataclasses.replace(good, arrivals=tuple(arr)))
    assert any(f.startswith("site 2: nominal arrival") for f in found), found


def test_ignoring_the_mean_wind_is_found(fx, five_sites, good):
    calm = dataclasses.replace(five_sites, disturbance=fx.paper_wind().__class__.calm(), _site_index={})
    found = check_route(calm, "uav1", good)
    assert any("do not follow" in f for f in found), found


def test_a_route_that_does_not_come_home_is_found(five_sites, good):
    n = good.trajectory.t_s.size - 40
    tr = good.trajectory
    cut = dataclasses.replace(
        tr,
        **{
            f: getattr(tr, f)[:n]
            for f in (
                "t_s",
                "x_m",
                "y_m",
                "vx_m_s",
                "vy_m_s",
                "ax_m_s2",
                "ay_m_s2",
                "speed_m_s",
                "tangential_accel_m_s2",
                "turn_rate_rad_s",
            )
        },
    )
    steps = dataclasses.replace(
        good.steps,
        node_t_s=np.append(good.steps.node_t_s[good.steps.node_t_s < tr.t_s[n - 1]], tr.t_s[n - 1]),
    )
    bad = dataclasses.replace(good, trajectory=cut, steps=steps, total_time_s=float(tr.t_s[n - 1]))
    found = check_route(five_sites, "uav1", bad)
    assert any("from the start position" in f for f in found), found


def test_the_wrong_start_state_is_found(fx, five_sites, good):
    moved = fx.with_vehicle(five_sites, start_heading_rad=0.5)
    found = check_route(moved, "uav1", good)
    assert any(f.startswith("start heading") for f in found), found


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    sites=st.lists(
        st.tuples(st.floats(-2500, 2500), st.floats(-2500, 2500)).filter(lambda p: math.hypot(*p) > 150),
        min_size=1,
        max_size=4,
    ),
    heading=st.floats(-math.pi, math.pi),
    windy=st.booleans(),
    terminal=st.sampled_from(["position", "state"]),
)
def test_every_planned_route_passes_the_checker(fx, sites, heading, windy, terminal):
    pb = fx.make_problem(
        sites, start_heading_rad=heading, disturbance=fx.paper_wind() if windy else None, terminal=terminal
    )
    seq = [s.id for s in pb.sites]
    res = plan_route(pb, "uav1", seq, TrajectoryOptions(K=10))
    assert res.ok, res.reason
    assert check_route(pb, "uav1", res) == []
    # nothing beats flying the polygon, less the delivery discs, at top speed plus the wind
    pts = np.array([(0.0, 0.0), *sites, (0.0, 0.0)])
    legs_m = float(np.sum(np.hypot(*np.diff(pts, axis=0).T)))
    ground_max = 50.0 + (5.0 if windy else 0.0)
    assert res.total_time_s >= (legs_m - 2 * 100.0 * len(sites)) / ground_max - 1e-6


@pytest.mark.parametrize("field", ["turn_rate_rad_s", "x_m", "t_s"])
def test_a_non_finite_sample_is_found(five_sites, good, field):
    # NaN compares False with every bound: without an explicit check it would pass them all
    values = np.array(getattr(good.trajectory, field), dtype=float)
    values[len(values) // 2] = np.nan
    found = check_route(five_sites, "uav1", _with_traj(good, **{field: values}))
    assert found and any(field in f and "non-finite" in f for f in found), found


def test_a_truncated_trajectory_is_found(five_sites, good):
    found = check_route(five_sites, "uav1", _with_traj(good, x_m=good.trajectory.x_m[:-3]))
    assert any("differ in length" in f for f in found), found
