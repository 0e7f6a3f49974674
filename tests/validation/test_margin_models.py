"""The competing margin models: the Wasserstein baseline (§5.1.3) and the independent-steps bound."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs_planner.errors import InputError
from gcs_planner.margins import margin, method_names
from gcs_planner.margins.independent import (
    DEFAULT_DIRECTIONS,
    independent_margin,
    independent_violation_bound,
)
from gcs_planner.margins.wasserstein import deviation_samples, empirical_cvar, wasserstein_radius
from gcs_planner.model import Disturbance
from gcs_planner.trajectory.result import StepGrid
from gcs_planner.validation import sample_arrival_deviations

P3 = Disturbance((3.0, 4.0), ((0.6, 0.48), (0.48, 0.6)), (1.0, 2.5), (5.0, 5.5))
TIMES = [float(t) for t in range(10, 301, 10)]


def test_both_models_are_registered_and_reachable_by_name():
    assert {"wasserstein", "independent"} <= set(method_names())
    assert margin(100.0, 0.1, P3, "wasserstein") > 0
    assert margin(100.0, 0.1, P3, "independent", step_s=2.0) > 0


def test_wasserstein_radius_is_the_papers():
    assert wasserstein_radius(30) == pytest.approx(math.sqrt(math.log(10) / 3.0))
    assert round(wasserstein_radius(30), 2) == 0.88


def test_empirical_cvar_matches_its_definition():
    x = np.random.default_rng(2).exponential(3.0, 30)
    taus = np.linspace(0, 30, 30001)
    brute = np.min(taus + np.mean(np.maximum(x[None, :] - taus[:, None], 0.0), axis=1) / 0.1)
    assert empirical_cvar(x, 0.1) == pytest.approx(brute, abs=1e-3)
    # With δ·L = 3 the CVaR is the mean of the three largest samples.
    assert empirical_cvar(x, 0.1) == pytest.approx(np.sort(x)[-3:].mean())


@pytest.mark.parametrize("time_s", [10.0, 90.0, 300.0])
def test_wasserstein_closed_form_equals_the_lp_bisection(time_s):
    closed = margin(time_s, 0.1, P3, "wasserstein", seed=4)
    lp = margin(time_s, 0.1, P3, "wasserstein", seed=4, solver="lp", tol_m=1e-4)
    assert lp == pytest.approx(closed, abs=2e-3)


def test_table_11_shape_moment_monotone_wasserstein_oscillating():
    moment = np.array([margin(t, 0.1, P3, "exact") for t in TIMES])
    wass = np.array([margin(t, 0.1, P3, "wasserstein", seed=0) for t in TIMES])
    assert np.all(np.diff(moment) > 0)
    assert moment[0] == pytest.approx(10.95, abs=0.01) and moment[-1] == pytest.approx(60.0, abs=0.01)
    assert np.sum(np.diff(wass) < 0) >= 5  # drops despite longer exposure, as in the paper
    # Same seed, same batch: the baseline is reproducible.
    assert margin(160.0, 0.1, P3, "wasserstein", seed=0) == wass[TIMES.index(160.0)]
    assert margin(160.0, 0.1, P3, "wasserstein", seed=1) != wass[TIMES.index(160.0)]


def test_wasserstein_samples_are_gaussian_with_covariance_T_sigma():
    eta = np.concatenate([deviation_samples(50.0, P3, 30, seed) for seed in range(2000)])
    np.testing.assert_allclose(np.cov(eta.T), 50.0 * P3.sigma, rtol=0.05, atol=0.5)


def test_independent_pays_off_at_small_delta_not_at_large():
    raw = {d: margin(100.0, d, P3, "independent", step_s=3.0, with_moment=False) for d in (0.01, 0.2)}
    assert raw[0.01] < 0.5 * margin(100.0, 0.01, P3, "exact")
    assert raw[0.2] > margin(100.0, 0.2, P3, "exact")
    # Combined with the moment bound (the default) it is never worse than the moment margin.
    assert margin(100.0, 0.2, P3, "independent", step_s=3.0) == pytest.approx(margin(100.0, 0.2, P3, "exact"))


@settings(max_examples=30, deadline=None)
@given(
    time_s=st.floats(5.0, 400.0),
    delta=st.floats(0.005, 0.3),
    step_a=st.floats(0.5, 5.0),
    step_b=st.floats(0.5, 5.0),
)
def test_independent_margin_grows_with_the_step_length(time_s, delta, step_a, step_b):
    lo, hi = sorted((step_a, step_b))
    g_lo = independent_margin(time_s, delta, P3, step_s=lo, with_moment=False)
    g_hi = independent_margin(time_s, delta, P3, step_s=hi, with_moment=False)
    assert g_lo <= g_hi + 1e-5
    # At the returned γ one of the bounds it combines holds: some polygon's, or the reachable-set radius.
    best = min(
        independent_violation_bound(g_lo, time_s, P3, step_s=lo, directions=n) for n in DEFAULT_DIRECTIONS
    )
    assert best <= delta * (1 + 1e-6) or g_lo >= time_s * math.hypot(*P3.radius_m_s) - 1e-9


@settings(max_examples=30, deadline=None)
@given(gamma_a=st.floats(0.0, 200.0), gamma_b=st.floats(0.0, 200.0), time_s=st.floats(1.0, 300.0))
def test_violation_bound_falls_with_gamma(gamma_a, gamma_b, time_s):
    lo, hi = sorted((gamma_a, gamma_b))
    assert independent_violation_bound(hi, time_s, P3, step_s=2.0) <= independent_violation_bound(
        lo, time_s, P3, step_s=2.0
    )


@pytest.mark.parametrize("shape", ["two-point", "uniform"])
def test_independent_margin_holds_for_bounded_steps(shape):
    # The two-point law is the heaviest-tailed bounded one with these moments: the bound must hold for it.
    step_s, time_s, delta = 2.5, 100.0, 0.01
    gamma = margin(time_s, delta, P3, "independent", step_s=step_s, with_moment=False)
    grid = StepGrid(np.arange(0.0, time_s + 1e-9, step_s), (int(time_s / step_s),))
    dev, clipped = sample_arrival_deviations(
        grid, P3, 200_000, np.random.default_rng(9), noise="bounded", bounded_shape=shape
    )
    assert clipped == 0.0
    p = float(np.mean(np.linalg.norm(dev[:, 0, :], axis=1) > gamma))
    assert p <= delta


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"step_s": 0.0}, "step_s"),
        ({"step_s": -1.0}, "step_s"),
        ({"directions": (2,)}, "directions"),
        ({"steps": 3}, "no option"),
    ],
)
def test_independent_bad_options_are_named(options, match):
    with pytest.raises(InputError, match=match):
        margin(50.0, 0.1, P3, "independent", **options)


@pytest.mark.parametrize(
    ("options", "match"), [({"samples": 0}, "samples"), ({"beta": 1.5}, "β"), ({"solver": "magic"}, "solver")]
)
def test_wasserstein_bad_options_are_named(options, match):
    with pytest.raises(InputError, match=match):
        margin(50.0, 0.1, P3, "wasserstein", **options)
