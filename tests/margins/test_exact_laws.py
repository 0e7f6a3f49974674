"""Laws the exact margin obeys for any wind (hypothesis), and its input checks."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs_planner.errors import InputError
from gcs_planner.margins import box_binds, chebyshev_margin, margin, worst_case_violation
from gcs_planner.model import Disturbance


@st.composite
def disturbances(draw) -> Disturbance:
    sx = draw(st.floats(0.05, 3.0))
    sy = draw(st.floats(0.05, 3.0))
    rho = draw(st.floats(-0.99, 0.99))
    mx = draw(st.floats(-10, 10))
    my = draw(st.floats(-10, 10))
    lo = (mx - draw(st.floats(0.01, 4.0)), my - draw(st.floats(0.01, 4.0)))
    hi = (mx + draw(st.floats(0.01, 4.0)), my + draw(st.floats(0.01, 4.0)))
    cov = ((sx * sx, rho * sx * sy), (rho * sx * sy, sy * sy))
    return Disturbance((mx, my), cov, lo, hi)


times = st.floats(0.01, 2000.0)
deltas = st.floats(0.001, 0.6)
_LAWS = settings(max_examples=300, deadline=None)


@_LAWS
@given(disturbances(), times, times, deltas)
def test_monotone_in_time(dist, t1, t2, delta):
    lo, hi = sorted((t1, t2))
    assert margin(lo, delta, dist) <= margin(hi, delta, dist) * (1 + 1e-8)


@_LAWS
@given(disturbances(), times, deltas, deltas)
def test_non_increasing_in_delta(dist, t, d1, d2):
    small, large = sorted((d1, d2))
    assert margin(t, large, dist) <= margin(t, small, dist) * (1 + 1e-8)


@_LAWS
@given(disturbances(), times, deltas)
def test_at_most_chebyshev_and_equal_where_the_box_does_not_bind(dist, t, delta):
    exact = margin(t, delta, dist)
    cheb = chebyshev_margin(t, delta, dist)
    assert exact <= cheb * (1 + 1e-12)
    if not box_binds(t, delta, dist):
        assert exact == pytest.approx(cheb, rel=1e-12)
    rx, ry = dist.radius_m_s
    assert exact <= t * math.hypot(rx, ry) * (1 + 1e-12)


@_LAWS
@given(disturbances(), times, deltas)
def test_is_the_smallest_gamma_meeting_delta(dist, t, delta):
    # The worst case meets δ at the returned γ and exceeds it just below: tight, not padded.
    gamma = margin(t, delta, dist)
    assert worst_case_violation(gamma * (1 + 1e-12), t, dist) <= delta
    assert worst_case_violation(gamma * (1 - 1e-7), t, dist) > delta


@_LAWS
@given(disturbances(), times, deltas, st.floats(0.1, 10.0))
def test_scales_with_the_wind(dist, t, delta, k):
    # η ↦ kη maps the ambiguity set of (Σc, r) onto that of (k²Σc, k·r).
    (sxx, sxy), (_, syy) = dist.covariance_m2_s
    mx, my = dist.mean_m_s
    scaled = Disturbance(
        (k * mx, k * my),
        ((k * k * sxx, k * k * sxy), (k * k * sxy, k * k * syy)),
        tuple(k * v for v in dist.support_lo_m_s),
        tuple(k * v for v in dist.support_hi_m_s),
    )
    assert margin(t, delta, scaled) == pytest.approx(k * margin(t, delta, dist), rel=1e-7)


@_LAWS
@given(disturbances(), times, deltas)
def test_invariant_under_axis_swap_and_reflection(dist, t, delta):
    (sxx, sxy), (_, syy) = dist.covariance_m2_s
    (lx, ly), (hx, hy) = dist.support_lo_m_s, dist.support_hi_m_s
    mx, my = dist.mean_m_s
    swapped = Disturbance((my, mx), ((syy, sxy), (sxy, sxx)), (ly, lx), (hy, hx))
    mirrored = Disturbance((mx, -my), ((sxx, -sxy), (-sxy, syy)), (lx, -hy), (hx, -ly))
    base = margin(t, delta, dist)
    assert margin(t, delta, swapped) == pytest.approx(base, rel=1e-7)
    assert margin(t, delta, mirrored) == pytest.approx(base, rel=1e-7)


def test_zero_time_and_calm_wind_give_zero(set3):
    assert margin(0.0, 0.1, set3) == 0.0
    assert margin(-5.0, 0.1, set3) == 0.0
    assert margin(100.0, 0.1, Disturbance.calm()) == 0.0


def test_no_variance_means_no_deviation():
    steady = Disturbance((3.0, 4.0), ((0.0, 0.0), (0.0, 0.0)), (1.0, 2.0), (5.0, 6.0))
    assert margin(100.0, 0.1, steady) == 0.0


def test_flat_box_confines_the_deviation_to_one_axis():
    # No spread across y: the margin is the 1-D worst case along x, √(T·σx²/δ) capped by T·r_x.
    flat = Disturbance((0.0, 0.0), ((0.5, 0.0), (0.0, 0.5)), (-2.0, 0.0), (2.0, 0.0))
    assert margin(10.0, 0.1, flat) == pytest.approx(math.sqrt(10 * 0.5 / 0.1), rel=1e-8)
    assert margin(1.0, 0.1, flat) == pytest.approx(2.0, rel=1e-8)


@pytest.mark.parametrize(
    ("time_s", "delta", "message"),
    [
        (10.0, 0.0, "strictly between 0 and 1"),
        (10.0, 1.0, "strictly between 0 and 1"),
        (10.0, math.nan, "strictly between 0 and 1"),
        (math.inf, 0.1, "time_s must be a finite"),
        (math.nan, 0.1, "time_s must be a finite"),
    ],
)
def test_bad_time_or_delta_is_named(set3, time_s, delta, message):
    with pytest.raises(InputError, match=message):
        margin(time_s, delta, set3)


@pytest.mark.parametrize(
    ("cov", "message"),
    [
        (((0.6, 0.9), (0.9, 0.6)), "positive semi-definite"),
        (((-0.1, 0.0), (0.0, 0.6)), "positive semi-definite"),
        (((0.6, 0.1), (0.2, 0.6)), "symmetric"),
        (((math.nan, 0.0), (0.0, 0.6)), "finite"),
    ],
)
def test_bad_covariance_is_named(cov, message):
    dist = Disturbance((0.0, 0.0), cov, (-1.0, -1.0), (1.0, 1.0))
    with pytest.raises(InputError, match=message):
        margin(10.0, 0.1, dist)


def test_not_a_disturbance_is_named():
    with pytest.raises(InputError, match="Disturbance"):
        margin(10.0, 0.1, {"sigma": 1})  # type: ignore[arg-type]
