"""The paper's flat transcription as a baseline: node constraints, between-node violations, known answer."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from gcs_planner.cli import app
from gcs_planner.errors import InputError
from gcs_planner.trajectory import (
    RouteResult,
    RouteStatus,
    TrajectoryOptions,
    check_route,
    limit_excess,
    plan_route,
)
from gcs_planner.trajectory.flat import sample_flat

FIVE = ["1", "2", "3", "4", "5"]
FLAT = "paper-flat"


def _node_values(res):
    """Speed, tangential acceleration and turn rate at each control node (node k with control k)."""
    tr, nodes = res.trajectory, res.steps.node_t_s
    idx = np.searchsorted(tr.t_s, nodes[:-1])
    assert np.allclose(tr.t_s[idx], nodes[:-1], rtol=0, atol=1e-9)
    v = np.vstack([tr.vx_m_s[idx], tr.vy_m_s[idx]])
    a = np.vstack([tr.ax_m_s2[idx], tr.ay_m_s2[idx]])
    s2 = np.sum(v**2, axis=0)
    speed_all = np.hypot(tr.vx_m_s[np.searchsorted(tr.t_s, nodes)], tr.vy_m_s[np.searchsorted(tr.t_s, nodes)])
    return speed_all, np.sum(v * a, axis=0) / np.sqrt(s2), (v[0] * a[1] - v[1] * a[0]) / s2


@pytest.fixture(scope="module")
def five_k6(five_sites):
    opts = {"K": 6}
    return {
        tr: plan_route(five_sites, "uav1", FIVE, TrajectoryOptions(transcription=tr, **opts))
        for tr in ("unicycle", FLAT)
    }


def _within(values, lo, hi, rel=1e-5):
    span = max(abs(lo), abs(hi))
    return bool(np.all(values >= lo - rel * span) and np.all(values <= hi + rel * span))


def test_flat_result_meets_its_node_constraints(five_sites, five_k6):
    res = five_k6[FLAT]
    assert res.status is RouteStatus.OPTIMAL and res.transcription == FLAT
    veh = five_sites.vehicle("uav1")
    speed, tangential, turn = _node_values(res)
    assert _within(speed, *veh.speed_bounds_m_s)
    assert _within(tangential, *veh.accel_bounds_m_s2)
    assert _within(turn, *veh.turn_rate_bounds_rad_s)
    # the turn-rate bound is active at some nodes: the dense excess below is not slack elsewhere
    assert np.max(np.abs(turn)) == pytest.approx(0.1, rel=1e-4)
    for a in res.arrivals:
        assert 0.0 < a.margin_m < 100.0 and a.distance_m <= a.radius_m + 1e-3


def test_between_node_turn_rate_violation_is_found_for_flat_and_not_for_unicycle(five_sites, five_k6):
    flat, uni = five_k6[FLAT], five_k6["unicycle"]
    found = check_route(five_sites, "uav1", flat)
    assert any(f.startswith("turn rate") for f in found), found
    # kept in the result, not turned into a failure
    assert flat.ok and list(flat.violations) == found and "between nodes" in flat.reason
    assert limit_excess(five_sites, "uav1", flat)["turn_rate"] > 0.2
    assert check_route(five_sites, "uav1", uni) == [] and uni.violations == ()
    assert max(limit_excess(five_sites, "uav1", uni).values()) < 1e-6  # IPOPT bound relaxation


def test_twelve_site_route_exceeds_the_turn_rate_by_forty_percent_between_nodes(fx):
    pb = fx.template("paper-two-uav-12-sites-deterministic")
    res = plan_route(
        pb, "uav2", ["7", "8", "3", "4", "5", "12"], TrajectoryOptions(deterministic=True, transcription=FLAT)
    )
    assert res.ok, res.reason
    assert limit_excess(pb, "uav2", res)["turn_rate"] >= 0.4
    _, _, turn = _node_values(res)
    assert _within(turn, *pb.vehicle("uav2").turn_rate_bounds_rad_s)


def test_asymmetric_acceleration_bounds_keep_their_sign(fx):
    # (v·a)² ≤ amax²|v|² would allow braking at 3 m/s²; the signed form holds it to 1 m/s²
    pb = fx.make_problem([(1500.0, 800.0), (300.0, 1600.0)], accel_bounds_m_s2=(-1.0, 3.0))
    res = plan_route(pb, "uav1", ["1", "2"], TrajectoryOptions(deterministic=True, K=8, transcription=FLAT))
    assert res.ok, res.reason
    _, tangential, _ = _node_values(res)
    assert _within(tangential, -1.0, 3.0)
    assert float(np.min(tangential)) == pytest.approx(-1.0, rel=1e-3)  # braking is used, at its bound


@pytest.mark.parametrize("transcription", ["unicycle", FLAT])
def test_straight_out_and_back_meets_the_double_integrator_time(fx, transcription):
    # Ramp from v0 to vmax at amax, cruise over 2(D − ε); a turn radius of ε/1 adds only ~1 %.
    d_m, eps_m, v0, vmax, amax = 2000.0, 50.0, 10.0, 50.0, 3.0
    pb = fx.make_problem([(d_m, 0.0)], turn_rate_bounds_rad_s=(-1.0, 1.0), delivery_radius_m=eps_m)
    res = plan_route(
        pb, "uav1", ["1"], TrajectoryOptions(deterministic=True, K=30, transcription=transcription)
    )
    assert res.ok, res.reason
    ramp_s = (vmax - v0) / amax
    ramp_m = (vmax**2 - v0**2) / (2 * amax)
    closed_form_s = ramp_s + (2 * (d_m - eps_m) - ramp_m) / vmax
    assert closed_form_s * (1 - 2e-3) <= res.total_time_s <= closed_form_s * 1.02
    assert float(np.max(res.trajectory.speed_m_s)) == pytest.approx(vmax, rel=1e-4)


def test_flat_result_survives_its_json_form(five_sites, five_k6):
    res = five_k6[FLAT]
    back = RouteResult.from_dict(json.loads(json.dumps(res.to_dict())))
    assert back.transcription == FLAT and back.violations == res.violations
    assert check_route(five_sites, "uav1", back) == list(res.violations)


def test_unknown_transcription_is_bad_input(five_sites):
    with pytest.raises(InputError, match="unknown transcription 'flat'"):
        plan_route(five_sites, "uav1", ["1"], TrajectoryOptions(transcription="flat"))


def test_cli_selects_the_transcription():
    out = CliRunner().invoke(
        app,
        [
            "trajectory",
            "paper-single-uav-5-sites",
            "--vehicle",
            "uav1",
            "--sequence",
            "1,2,3",
            "--K",
            "6",
            "--transcription",
            FLAT,
            "--json",
        ],
    )
    assert out.exit_code == 0, out.output
    d = json.loads(out.stdout)
    assert d["transcription"] == FLAT and d["status"] == "OPTIMAL"
    assert isinstance(d["violations"], list)


@settings(max_examples=60, deadline=None)
@given(
    v=st.tuples(st.floats(-50, 50), st.floats(-50, 50)).filter(lambda v: math.hypot(*v) > 1.0),
    a=st.tuples(st.floats(-8, 8), st.floats(-8, 8)),
    dt=st.floats(0.2, 8.0),
)
@example(v=(0.09375, 2.0), a=(1.0078125, -4.0), dt=7.0)  # a peak between the old grid's points
def test_samples_hold_each_steps_speed_minimum_and_turn_rate_peak(v, a, dt):
    states = np.array([[0.0, 0.0], [0.0, 0.0], [v[0], v[0] + a[0] * dt], [v[1], v[1] + a[1] * dt]])
    accel = np.array([[a[0]], [a[1]]])
    traj, _ = sample_flat(np.array([0.0, dt]), states, accel, np.zeros(2), 0.5)
    tau = np.linspace(0.0, dt, 20001)
    vx, vy = v[0] + a[0] * tau, v[1] + a[1] * tau
    s2 = vx**2 + vy**2
    # closed form, not the grid: a sharp turn-rate peak falls between grid points (seen: 7.1e-6 relative)
    a2 = a[0] ** 2 + a[1] ** 2
    tau_min = min(max(-(v[0] * a[0] + v[1] * a[1]) / a2, 0.0), dt) if a2 > 0 else 0.0
    s2_min = (v[0] + a[0] * tau_min) ** 2 + (v[1] + a[1] * tau_min) ** 2
    speed_min = math.sqrt(s2_min)
    assert float(np.min(traj.speed_m_s)) <= speed_min + 1e-9 * max(1.0, speed_min)
    if speed_min > 0.5:
        peak = abs(v[0] * a[1] - v[1] * a[0]) / s2_min  # v × a is constant along the step
        assert float(np.max(np.abs(traj.turn_rate_rad_s))) == pytest.approx(peak, rel=1e-6, abs=1e-12)
        tangential = (vx * a[0] + vy * a[1]) / np.sqrt(s2)
        assert float(np.max(traj.tangential_accel_m_s2)) == pytest.approx(
            float(np.max(tangential)), rel=1e-4, abs=1e-6
        )
