"""Monte Carlo replay: known answers, the laws of each noise family, reproducibility, bad input."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs_planner.errors import InputError
from gcs_planner.model import Disturbance
from gcs_planner.trajectory.result import RouteStatus, StepGrid
from gcs_planner.validation import MonteCarloOptions, monte_carlo, run_monte_carlo, sample_arrival_deviations

ISO = Disturbance((3.0, 4.0), ((0.5, 0.0), (0.0, 0.5)), (0.0, 1.0), (6.0, 7.0))
CORR = Disturbance((3.0, 4.0), ((0.6, 0.48), (0.48, 0.6)), (1.0, 2.5), (5.0, 5.5))


def binomial_tol(p: float, n: int, z: float = 5.0) -> float:
    return z * math.sqrt(max(p * (1 - p), 1e-12) / n) + 1e-9


def test_success_rate_matches_the_rayleigh_law(five_site_problem, make_route):
    # Nominal exactly on the site, isotropic Σc = s·I: ‖η‖²/(T·s) is χ²₂, P(‖η‖ ≤ ε) = 1 − exp(−ε²/(2Ts)).
    pb = replace(five_site_problem, disturbance=ISO, _site_index={})
    route = make_route(pb, [0.0, 40.0, 100.0], [1, 2], [(0.0, 0.0), (0.0, 0.0)])
    n = 200_000
    rep = run_monte_carlo([route], pb, MonteCarloOptions(samples=n, seed=3)).report()
    for s, t in zip(rep["sites"], (40.0, 100.0), strict=True):
        expected = 1.0 - math.exp(-(100.0**2) / (2 * t * 0.5))
        assert abs(s["success_rate"] - expected) < binomial_tol(expected, n)
    # Mean of a Rayleigh distance: σ√(π/2).
    assert rep["sites"][1]["mean_m"] == pytest.approx(math.sqrt(100 * 0.5) * math.sqrt(math.pi / 2), rel=0.01)


def test_offset_nominal_gives_half_success_at_the_boundary(five_site_problem, make_route):
    # A nominal point 100 m (= ε) off the site, small spread: about half the paths land inside.
    pb = replace(five_site_problem, disturbance=ISO, _site_index={})
    route = make_route(pb, [0.0, 30.0], [1], [(100.0, 0.0)])
    rep = run_monte_carlo([route], pb, MonteCarloOptions(samples=100_000, seed=1)).report()
    assert 0.47 < rep["sites"][0]["success_rate"] < 0.50  # the circle curves away: a bit under ½


def _cov(dev: np.ndarray) -> np.ndarray:
    return np.cov(dev.reshape(-1, 2).T)


@pytest.mark.parametrize(
    ("noise", "replay", "shape"),
    [
        ("gaussian", "segments", "uniform"),
        ("gaussian", "steps", "uniform"),
        ("bounded", "auto", "uniform"),
        ("bounded", "auto", "two-point"),
    ],
)
def test_white_families_have_covariance_T_sigma(noise, replay, shape):
    rng = np.random.default_rng(7)
    t = np.cumsum(np.concatenate([[0.0], rng.uniform(2.0, 3.0, 60)]))
    grid = StepGrid(t, (20, 60))
    dev, clipped = sample_arrival_deviations(
        grid, CORR, 100_000, np.random.default_rng(0), noise=noise, replay=replay, bounded_shape=shape
    )
    assert clipped == 0.0  # the box is wide enough for these step lengths
    for i, k in enumerate(grid.arrival_node):
        cov = np.cov(dev[:, i, :].T)
        np.testing.assert_allclose(cov, (t[k] - t[0]) * CORR.sigma, atol=0.03 * (t[k] - t[0]))
        assert np.all(np.abs(dev[:, i, :].mean(axis=0)) < 5 * np.sqrt(np.diag(cov) / 100_000))


def test_correlated_wind_has_the_ou_integrated_covariance():
    tau = 8.0
    t = np.array([0.0, 10.0, 50.0, 200.0])
    dev, _ = sample_arrival_deviations(
        StepGrid(t, (1, 2, 3)),
        CORR,
        200_000,
        np.random.default_rng(5),
        noise="correlated",
        correlation_time_s=tau,
    )
    for i, big_t in enumerate(t[1:]):
        factor = big_t - tau * (1 - math.exp(-big_t / tau))
        np.testing.assert_allclose(np.cov(dev[:, i, :].T), factor * CORR.sigma, atol=0.02 * big_t)
    # Memory: increments over adjacent intervals are positively correlated (white ones are not).
    inc1, inc2 = dev[:, 0, 0], dev[:, 1, 0] - dev[:, 0, 0]
    assert np.corrcoef(inc1, inc2)[0, 1] > 0.1


@settings(max_examples=25, deadline=None)
@given(
    steps=st.lists(st.floats(0.5, 4.0), min_size=1, max_size=30),
    seed=st.integers(0, 2**31),
    shape=st.sampled_from(["uniform", "two-point"]),
)
def test_bounded_paths_never_leave_the_reachable_box(steps, seed, shape):
    # Law (paper eq. 77–78): with every step inside the support, |η_x| ≤ T·r_x and |η_y| ≤ T·r_y.
    small = Disturbance((3.0, 4.0), ((0.3, 0.1), (0.1, 0.2)), (2.0, 3.2), (4.0, 4.9))
    t = np.concatenate([[0.0], np.cumsum(steps)])
    grid = StepGrid(t, (len(steps),))
    dev, _ = sample_arrival_deviations(
        grid, small, 500, np.random.default_rng(seed), noise="bounded", bounded_shape=shape
    )
    rx, ry = small.radius_m_s
    assert np.all(np.abs(dev[:, 0, 0]) <= t[-1] * rx + 1e-9)
    assert np.all(np.abs(dev[:, 0, 1]) <= t[-1] * ry + 1e-9)


def test_clipping_is_reported_when_the_box_is_too_small_for_the_steps():
    narrow = Disturbance((3.0, 4.0), ((0.6, 0.0), (0.0, 0.6)), (2.8, 3.8), (3.2, 4.2))
    t = np.arange(0.0, 21.0, 0.5)
    _, clipped = sample_arrival_deviations(
        StepGrid(t, (40,)), narrow, 2000, np.random.default_rng(0), noise="bounded"
    )
    assert clipped > 0.5


def test_chunking_does_not_change_the_result(five_site_problem, make_route):
    pb = replace(five_site_problem, disturbance=CORR, _site_index={})
    t = np.linspace(0.0, 120.0, 61)
    route = make_route(pb, t, [15, 30, 60], [(50.0, 0.0), (0.0, 50.0), (-30.0, -30.0)])
    small = run_monte_carlo(
        [route], pb, MonteCarloOptions(samples=3000, noise="bounded", memory_budget_mb=0.05)
    )
    big = run_monte_carlo([route], pb, MonteCarloOptions(samples=3000, noise="bounded", memory_budget_mb=500))
    np.testing.assert_array_equal(small.routes[0].distances_m, big.routes[0].distances_m)


def test_same_seed_same_numbers_other_seed_other_numbers(robust_plan):
    a = monte_carlo(robust_plan, MonteCarloOptions(samples=5000, seed=11))
    b = monte_carlo(robust_plan, MonteCarloOptions(samples=5000, seed=11))
    c = monte_carlo(robust_plan, MonteCarloOptions(samples=5000, seed=12))
    assert a["sites"] == b["sites"]
    assert a["sites"] != c["sites"]
    rng_a = run_monte_carlo(
        [v.route for v in robust_plan.vehicles], robust_plan.problem(), rng=np.random.default_rng(4)
    )
    rng_b = run_monte_carlo(
        [v.route for v in robust_plan.vehicles], robust_plan.problem(), rng=np.random.default_rng(4)
    )
    np.testing.assert_array_equal(rng_a.routes[0].distances_m, rng_b.routes[0].distances_m)


def test_flying_under_a_different_mean_wind_adds_the_drift(five_site_problem, make_route):
    pb = replace(five_site_problem, disturbance=ISO, _site_index={})
    route = make_route(pb, [0.0, 50.0], [1], [(0.0, 0.0)])
    calm_spread = replace(ISO, covariance_m2_s=((1e-8, 0.0), (0.0, 1e-8)))
    shifted = replace(calm_spread, mean_m_s=(4.0, 4.0))  # 1 m/s more east than planned, for 50 s
    rep = run_monte_carlo([route], pb, MonteCarloOptions(samples=1000, disturbance=shifted)).report()
    assert rep["sites"][0]["mean_m"] == pytest.approx(50.0, abs=0.01)


def test_report_rows_have_the_paper_statistics(robust_plan):
    rep = monte_carlo(robust_plan, MonteCarloOptions(samples=20_000))
    assert set(rep) >= {"overall_success_rate", "sites", "all_sites", "max_distance", "vehicles"}
    for s in rep["sites"]:
        assert (
            s["min_m"] <= s["p5_m"] <= s["p25_m"] <= s["median_m"] <= s["p75_m"] <= s["p95_m"] <= s["max_m"]
        )
        assert s["range_m"] == pytest.approx(s["p99_m"] - s["p5_m"])
        assert s["violations"] == round((1 - s["success_rate"]) * 20_000)
    assert rep["all_sites"]["violations"] == sum(s["violations"] for s in rep["sites"])
    assert rep["overall_success_rate"] <= min(s["success_rate"] for s in rep["sites"])
    assert rep["vehicles"][0]["overall_success_rate"] == rep["overall_success_rate"]


def test_paper_tables_5_and_6_deterministic_vs_robust(deterministic_plan, robust_plan):
    det = monte_carlo(deterministic_plan, MonteCarloOptions(samples=100_000))
    rob = monte_carlo(robust_plan, MonteCarloOptions(samples=100_000))
    for s in det["sites"]:
        assert 0.46 < s["success_rate"] < 0.52  # paper: 48.3–49.9 %
        assert s["mean_m"] == pytest.approx(100.0, abs=1.5)
    assert det["overall_success_rate"] < 0.015  # paper: 0.52–0.72 %
    assert rob["overall_success_rate"] >= 0.994  # paper: ≥ 99.4 %
    assert all(s["success_rate"] >= 0.996 for s in rob["sites"])
    means = [s["mean_m"] for s in rob["sites"]]
    assert means == sorted(means, reverse=True)  # growing margins along the sequence (Table 10)


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"samples": 0}, "samples"),
        ({"samples": 2.5}, "samples"),
        ({"noise": "pink"}, "noise"),
        ({"replay": "sometimes"}, "replay"),
        ({"noise": "bounded", "replay": "segments"}, "bounded"),
        ({"bounded_shape": "cube"}, "bounded_shape"),
        ({"correlation_time_s": -1.0}, "correlation_time_s"),
    ],
)
def test_bad_options_are_named(options, match):
    with pytest.raises(InputError, match=match):
        MonteCarloOptions(**options)


def test_routes_that_cannot_be_replayed_are_refused(five_site_problem, make_route):
    route = make_route(five_site_problem, [0.0, 10.0], [1], [(0.0, 0.0)])
    from gcs_planner.validation import simulate_route

    with pytest.raises(InputError, match="no step grid"):
        simulate_route(replace(route, steps=None), five_site_problem)
    with pytest.raises(InputError, match="INFEASIBLE"):
        simulate_route(replace(route, status=RouteStatus.INFEASIBLE, reason="turn rate"), five_site_problem)
    with pytest.raises(InputError, match="outside the step grid"):
        simulate_route(replace(route, steps=StepGrid(np.array([0.0, 10.0]), (5,))), five_site_problem)
    with pytest.raises(InputError, match="must not decrease"):
        simulate_route(replace(route, steps=StepGrid(np.array([0.0, 10.0, 5.0]), (1,))), five_site_problem)


def test_progress_is_a_callback_that_reaches_one_and_leaves_the_figures_alone(five_site_problem, make_route):
    # the core reports fractions; drawing a bar is the caller's business (the CLI's fraction_bar)
    pb = replace(five_site_problem, disturbance=ISO, _site_index={})
    route = make_route(pb, [0.0, 40.0, 100.0], [1, 2], [(0.0, 0.0), (0.0, 0.0)])
    seen: list[tuple[float, str]] = []
    opts = MonteCarloOptions(samples=5_000, seed=3, replay="steps", memory_budget_mb=0.01)
    with_bar = run_monte_carlo([route], pb, opts, progress=lambda f, msg: seen.append((f, msg)))
    quiet = run_monte_carlo([route], pb, opts)
    fractions = [f for f, _ in seen]
    assert len(seen) > 2 and fractions == sorted(fractions) and fractions[-1] == pytest.approx(1.0)
    assert seen[-1][1] == "uav1: 5000 of 5000 paths"
    assert with_bar.report()["sites"] == quiet.report()["sites"]
