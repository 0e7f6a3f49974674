"""The ``correlated`` margin: the exact worst case with the Gauss–Markov accumulated covariance."""

from __future__ import annotations

from dataclasses import replace

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs_planner.errors import InputError
from gcs_planner.margins import margin, method_names
from gcs_planner.model import Disturbance, gauss_markov_time_s


def _set3(tau: float = 0.0, m: float = 0.0) -> Disturbance:
    return Disturbance(
        (3.0, 4.0), ((0.6, 0.48), (0.48, 0.6)), (1.0, 2.5), (5.0, 5.5),
        correlation_time_s=tau, mean_uncertainty_m2_s2=((m, 0.0), (0.0, m)),
    )


def test_registered():
    assert "correlated" in method_names()


@settings(max_examples=80, deadline=None)
@given(st.floats(0.5, 3000.0), st.sampled_from([0.01, 0.05, 0.1, 0.3]))
def test_reduces_to_exact_as_tau_goes_to_zero(t, delta):
    exact = margin(t, delta, _set3())
    assert margin(t, delta, _set3(), "correlated") == exact
    assert margin(t, delta, _set3(tau=1e-7 * t), "correlated") == pytest.approx(exact, rel=1e-6)


@settings(max_examples=60, deadline=None)
@given(st.floats(1.0, 2000.0), st.floats(0.1, 500.0), st.floats(1.1, 5.0))
def test_never_above_white_and_grows_with_memory_at_fixed_stationary_variance(t, tau, k):
    white = margin(t, 0.1, _set3())
    corr = margin(t, 0.1, _set3(tau), "correlated")
    assert corr <= white * (1 + 1e-9)
    # same stationary covariance Σ_w = Σc/(2τ): a k-times longer memory means k-times the intensity
    longer = replace(_set3(k * tau), covariance_m2_s=((0.6 * k, 0.48 * k), (0.48 * k, 0.6 * k)))
    assert margin(t, 0.1, longer, "correlated") >= corr * (1 - 1e-9)


def test_closed_form_where_the_box_does_not_bind():
    tau, t = 20.0, 300.0
    expected = (1.2 * gauss_markov_time_s(t, tau) / 0.1) ** 0.5
    assert margin(t, 0.1, _set3(tau), "correlated") == pytest.approx(expected, rel=1e-9)
    # the mean term adds T²·tr M under the root
    with_mean = (1.2 * gauss_markov_time_s(t, tau) / 0.1 + t * t * 2 * 1e-4 / 0.1) ** 0.5
    assert margin(t, 0.1, _set3(tau, 1e-4), "correlated") == pytest.approx(with_mean, rel=1e-9)


def test_a_known_mean_uncertainty_alone_is_never_a_zero_margin():
    d = Disturbance((3.0, 4.0), ((0.0, 0.0), (0.0, 0.0)), (1.0, 2.5), (5.0, 5.5), mean_uncertainty_m2_s2=((0.01, 0), (0, 0.01)))
    assert margin(100.0, 0.1, d, "correlated") > 0


def test_bad_mean_uncertainty_is_named():
    bad = replace(_set3(), mean_uncertainty_m2_s2=((-1.0, 0.0), (0.0, 1.0)))
    with pytest.raises(InputError, match="mean_uncertainty_m2_s2 must be positive semi-definite"):
        margin(10.0, 0.1, bad, "correlated")
