"""The lower level on known answers, the paper's figures and the contract other stages rely on."""

from __future__ import annotations

import math
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

from gcs_planner.errors import InputError
from gcs_planner.trajectory import RouteResult, RouteStatus, TrajectoryOptions, _nlp, check_route, plan_route

PAPER_SEQ = ["1", "2", "3", "4", "5"]


@pytest.fixture(scope="module")
def paper_results(five_sites):
    return {
        "deterministic": plan_route(five_sites, "uav1", PAPER_SEQ, TrajectoryOptions(deterministic=True)),
        "robust": plan_route(five_sites, "uav1", PAPER_SEQ, TrajectoryOptions()),
        "refined": plan_route(five_sites, "uav1", PAPER_SEQ, TrajectoryOptions(refine=True)),
    }


@pytest.mark.parametrize(
    ("mode", "paper_s"), [("deterministic", 239.87), ("robust", 244.71), ("refined", 243.71)]
)
def test_five_site_template_matches_the_paper_within_one_percent(paper_results, five_sites, mode, paper_s):
    res = paper_results[mode]
    assert res.status is RouteStatus.OPTIMAL, res.reason
    assert res.total_time_s == pytest.approx(paper_s, rel=0.01)
    assert check_route(five_sites, "uav1", res) == []


def test_robust_margins_grow_with_arrival_time_and_cost_time(paper_results):
    det, rob = paper_results["deterministic"], paper_results["robust"]
    margins = [a.margin_m for a in rob.arrivals]
    times = [a.time_s for a in rob.arrivals]
    assert all(m > 0 for m in margins)
    assert np.all(np.diff(times) > 0) and np.all(np.diff(margins) > 0)
    assert all(a.margin_m == 0.0 and a.radius_m == 100.0 for a in det.arrivals)
    assert rob.total_time_s > det.total_time_s
    for a in rob.arrivals:
        assert a.radius_m == pytest.approx(100.0 - a.margin_m)
        assert a.distance_m <= a.radius_m + 0.05


def test_straight_out_and_back_meets_the_one_dimensional_bound(fx):
    # With an (almost) unlimited turn rate the best route is a speed ramp to v_max, out to the edge of
    # the delivery disc and straight back: t ≥ ramp + cruise over 2(D − ε), and only the turn adds to it.
    d_m, eps_m, v0, vmax, amax = 2000.0, 50.0, 10.0, 50.0, 3.0
    pb = fx.make_problem([(d_m, 0.0)], turn_rate_bounds_rad_s=(-10.0, 10.0), delivery_radius_m=eps_m)
    res = plan_route(pb, "uav1", ["1"], TrajectoryOptions(deterministic=True, K=30))
    assert res.ok, res.reason
    ramp_s = (vmax - v0) / amax
    ramp_m = (vmax**2 - v0**2) / (2 * amax)
    bound_s = ramp_s + (2 * (d_m - eps_m) - ramp_m) / vmax
    assert bound_s - 1e-3 <= res.total_time_s <= bound_s * 1.02
    assert res.arrivals[0].distance_m == pytest.approx(eps_m, abs=0.5)
    assert float(np.max(res.trajectory.speed_m_s)) == pytest.approx(vmax, rel=1e-4)


def test_turn_limited_time_exceeds_the_unlimited_one(fx):
    sites = [(1000.0, 1000.0), (1500.0, -500.0)]
    fast = plan_route(fx.make_problem(sites, turn_rate_bounds_rad_s=(-1.0, 1.0)), "uav1", ["1", "2"])
    slow = plan_route(fx.make_problem(sites, turn_rate_bounds_rad_s=(-0.1, 0.1)), "uav1", ["1", "2"])
    assert fast.ok and slow.ok
    assert slow.total_time_s > fast.total_time_s + 1.0


def test_fallback_passes_through_sites_whose_margin_exceeds_the_radius(fx, five_sites):
    pb = fx.with_vehicle(five_sites, delivery_radius_m=30.0)
    res = plan_route(pb, "uav1", PAPER_SEQ)
    assert res.status is RouteStatus.FALLBACK_USED
    fell = [a for a in res.arrivals if a.fallback]
    kept = [a for a in res.arrivals if not a.fallback]
    assert fell and kept  # early sites keep γ < ε, late ones do not
    for a in fell:
        assert a.margin_m == 30.0 and a.radius_m == 0.0
        assert a.distance_m < 0.3
        assert "§4.2" in a.fallback_reason and a.site in res.reason
    assert check_route(pb, "uav1", res) == []


def test_empty_sequence_stays_home(five_sites):
    res = plan_route(five_sites, "uav1", [])
    assert res.status is RouteStatus.OPTIMAL and res.total_time_s == 0.0 and res.trajectory is None
    assert check_route(five_sites, "uav1", res) == []


@pytest.mark.parametrize(
    ("vehicle", "sequence", "words"),
    [
        ("uav1", ["1", "9"], "unknown site '9'"),
        ("uav7", ["1"], "unknown UAV 'uav7'"),
        ("uav1", ["1", "2", "1"], "appears twice"),
        ("uav1", "12", "must be a list"),
    ],
)
def test_bad_input_names_what_is_wrong(five_sites, vehicle, sequence, words):
    with pytest.raises(InputError, match=words):
        plan_route(five_sites, vehicle, sequence)


def test_a_site_the_uav_cannot_serve_is_bad_input(fx, five_sites):
    pb = fx.with_vehicle(five_sites, capacity=(("medicine", 3),))
    with pytest.raises(InputError, match="cannot serve site 1"):
        plan_route(pb, "uav1", ["1"])


def test_terminal_state_returns_to_the_start_velocity(fx):
    pb = fx.template("paper-two-uav-12-sites-deterministic")
    res = plan_route(pb, "uav1", ["1", "2", "9", "10", "11", "6"], TrajectoryOptions(deterministic=True))
    assert res.ok, res.reason
    veh = pb.vehicle("uav1")
    tr = res.trajectory
    assert math.hypot(tr.x_m[-1], tr.y_m[-1]) < 0.5
    assert tr.speed_m_s[-1] == pytest.approx(veh.start_speed_m_s, abs=1e-6)
    assert math.remainder(math.atan2(tr.vy_m_s[-1], tr.vx_m_s[-1]) - veh.start_heading_rad, 2 * math.pi) == (
        pytest.approx(0.0, abs=1e-6)
    )
    assert res.total_time_s == pytest.approx(66.07, rel=0.02)  # paper Table 13


def test_step_grid_is_the_transcription_grid(paper_results):
    res = paper_results["robust"]
    k = res.solver.segments_k
    steps = res.steps
    assert len(steps.node_t_s) == 6 * k + 1 and steps.arrival_node == tuple(k * i for i in range(1, 6))
    assert np.all(np.isin(np.round(steps.node_t_s, 9), np.round(res.trajectory.t_s, 9)))
    for a, node in zip(res.arrivals, steps.arrival_node, strict=True):
        assert a.time_s == pytest.approx(steps.node_t_s[node])
    assert float(np.max(np.diff(res.trajectory.t_s))) <= 0.5 + 1e-9


def test_result_survives_its_json_form(paper_results, five_sites):
    res = paper_results["robust"]
    back = RouteResult.from_dict(res.to_dict())
    assert back.total_time_s == res.total_time_s and back.arrivals == res.arrivals
    assert check_route(five_sites, "uav1", back) == []


def test_nlp_is_built_once_per_structure(fx):
    opts = TrajectoryOptions(deterministic=True, K=7)
    plan_route(fx.make_problem([(800.0, 300.0), (200.0, 900.0)]), "uav1", ["1", "2"], opts)
    n = _nlp.cache_size()
    other = plan_route(fx.make_problem([(-600.0, 500.0), (-900.0, -400.0)]), "uav1", ["2", "1"], opts)
    assert other.ok and _nlp.cache_size() == n
    plan_route(fx.make_problem([(-600.0, 500.0)]), "uav1", ["1"], opts)
    assert _nlp.cache_size() == n + 1


def test_worker_processes_give_the_same_route(five_sites):
    local = plan_route(five_sites, "uav1", ["3", "1"])
    with ProcessPoolExecutor(max_workers=1) as pool:
        remote = pool.submit(plan_route, five_sites, "uav1", ["3", "1"]).result()
    assert remote.status is local.status
    assert remote.total_time_s == pytest.approx(local.total_time_s, rel=1e-9)


def test_time_limit_is_a_status(five_sites):
    res = plan_route(five_sites, "uav1", PAPER_SEQ, TrajectoryOptions(max_wall_time_s=1e-6, K=9))
    assert res.status is RouteStatus.TIME_LIMIT and not res.ok
    assert "time limit" in res.reason and math.isinf(res.total_time_s)


@pytest.mark.parametrize(
    "options",
    [TrajectoryOptions(K=0), TrajectoryOptions(K=100_000), TrajectoryOptions(kappa=1.5), TrajectoryOptions(caps=(0.9, 1.2))],
)
def test_bad_options_are_bad_input(five_sites, options):
    with pytest.raises(InputError):
        plan_route(five_sites, "uav1", ["1"], options)
