"""Wind estimation from samples: known truth, coverage of the confidence set, and bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from wind_data import MEAN, SIGMA_W, gauss_markov, true_accumulated

from gcs_planner.errors import InputError
from gcs_planner.margins import margin
from gcs_planner.model import gauss_markov_time_s
from gcs_planner.wind import (
    InsufficientWindData,
    UnboundedCorrelationTime,
    WindSamples,
    _wishart,
    estimate_wind,
    samples_from_flight_log,
    wind_samples,
)


def _samples(x: np.ndarray, h: float) -> WindSamples:
    return WindSamples(np.arange(x.shape[0]) * h, x)


def _covered(est, tau: float) -> bool:
    d = MEAN - est.mu
    mean_ok = np.linalg.eigvalsh(np.array(est.mean_uncertainty_m2_s2) - np.outer(d, d)).min() >= -1e-12
    cov_ok = np.linalg.eigvalsh(est.covariance_factor * est.sigma_w - SIGMA_W).min() >= 0
    return bool(mean_ok and cov_ok and est.correlation_time_hi_s >= tau)


def test_wishart_eigenvalue_quantiles_match_sampling():
    rng = np.random.default_rng(3)
    k = 12
    z = rng.standard_normal((40_000, k, 2))
    eig = np.linalg.eigvalsh(np.einsum("nki,nkj->nij", z, z))
    q_lo, q_hi = _wishart.min_eigenvalue_quantile(k, 0.1), _wishart.max_eigenvalue_quantile(k, 0.1)
    # 40 000 draws: the frequency's standard error is 0.0015
    assert np.mean(eig[:, 0] >= q_lo) == pytest.approx(0.9, abs=0.006)
    assert np.mean(eig[:, 1] <= q_hi) == pytest.approx(0.9, abs=0.006)


def test_long_window_recovers_the_truth():
    rng = np.random.default_rng(11)
    tau, h = 4.0, 0.5
    est = estimate_wind(_samples(gauss_markov(1200, h, tau, rng), h))
    assert est.mu == pytest.approx(MEAN, abs=0.08)
    assert est.sigma_w == pytest.approx(SIGMA_W, abs=0.02)
    assert est.correlation_time_s == pytest.approx(tau, rel=0.3)
    assert est.correlation_time_lo_s <= tau <= est.correlation_time_hi_s
    assert est.samples == 1200 and est.confidence == 0.95


def test_known_sensor_noise_is_taken_out_of_the_gust_bound():
    rng = np.random.default_rng(12)
    x = gauss_markov(1200, 0.5, 4.0, rng, noise_m_s=0.3)
    raw = estimate_wind(_samples(x, 0.5))
    known = estimate_wind(_samples(x, 0.5), sensor_noise_m_s=0.3)
    assert np.trace(known.disturbance().sigma) < 0.7 * np.trace(raw.disturbance().sigma)
    # still above the truth: Σ_w ⪯ γ_Σ·Σ̂ − R
    assert np.linalg.eigvalsh(known.gust_covariance_hi_m2_s2 - SIGMA_W).min() >= 0
    with pytest.raises(InputError, match="sensor_noise_m_s"):
        estimate_wind(_samples(x, 0.5), sensor_noise_m_s=-1.0)


@pytest.mark.parametrize(
    ("tau", "n", "h", "seeds"),
    [(2.0, 300, 1.0, 60), (8.0, 150, 1.0, 40)],
)
def test_confidence_set_covers_the_truth(tau, n, h, seeds):
    """At confidence 0.8 the set must miss the true (μ, Σ_w, τ) in at most 20 % of windows.

    A refused window (τ not bounded) makes no claim and counts as covered.
    """
    rng = np.random.default_rng(int(tau * 100) + n)
    misses = 0
    for _ in range(seeds):
        try:
            est = estimate_wind(_samples(gauss_markov(n, h, tau, rng), h), confidence=0.8)
        except InsufficientWindData:
            continue
        misses += not _covered(est, tau)
    # binomial allowance: 0.2·seeds plus three standard deviations
    assert misses <= 0.2 * seeds + 3 * math.sqrt(seeds * 0.16), misses


def test_robust_disturbance_bounds_the_accumulated_deviation():
    rng = np.random.default_rng(5)
    tau, h = 3.0, 0.5
    est = estimate_wind(_samples(gauss_markov(3000, h, tau, rng), h))
    d = est.disturbance()
    assert d.correlation_time_s == est.correlation_time_hi_s
    for t in (1.0, 10.0, 60.0, 300.0):
        gap = d.deviation_second_moment_m2(t) - true_accumulated(t, tau)
        assert np.linalg.eigvalsh(gap).min() >= 0, t
    # the support box holds every sample
    assert np.all(np.array(d.support_lo_m_s) < MEAN - 0.5) and np.all(np.array(d.support_hi_m_s) > MEAN + 0.5)


@settings(max_examples=60, deadline=None)
@given(st.floats(0.1, 1000.0), st.floats(1e-3, 1e4), st.floats(1.01, 10.0))
def test_gauss_markov_time_laws(t, tau, k):
    g = gauss_markov_time_s(t, tau)
    assert 0.0 <= g <= t * (1 + 1e-12)
    assert g <= t * t / (2 * tau) * (1 + 1e-9)
    # 2τ·(T − τ(1 − e^{−T/τ})) grows with τ: a longer memory never shrinks the accumulated covariance
    assert 2 * k * tau * gauss_markov_time_s(t, k * tau) >= 2 * tau * g * (1 - 1e-9)
    assert gauss_markov_time_s(t, 1e-9 * t) == pytest.approx(t, rel=1e-6)


def _telemetry(n: int, airspeed: float = 20.0):
    t = np.arange(n) * 1.0
    psi = np.linspace(0, 3, n)
    wind = np.array([2.0, 1.0])
    vg = airspeed * np.stack([np.sin(psi), np.cos(psi)], axis=1) + wind
    return t, vg, np.full(n, airspeed), psi


def test_samples_are_ground_minus_air_velocity():
    t, vg, va, psi = _telemetry(50)
    s = wind_samples(t, vg, va, psi)
    assert s.wind_en_m_s == pytest.approx(np.tile([2.0, 1.0], (50, 1)))


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (lambda t, vg, va, psi: (t[:10], vg[:10], va[:10], psi[:10]), "too few wind samples: 10"),
        (lambda t, vg, va, psi: (t, vg, np.where(t == 7, np.nan, va), psi), "non-finite airspeed (first at t = 7 s)"),
        (lambda t, vg, va, psi: (t, np.where(t[:, None] == 3, np.nan, vg), va, psi), "non-finite ground velocity"),
        (lambda t, vg, va, psi: (t, vg * 0, va * 0, psi), "standing still"),
        (lambda t, vg, va, psi: (t[::-1], vg, va, psi), "time_s must increase"),
        (lambda t, vg, va, psi: (t, vg[:-1], va, psi), "ground_velocity_en_m_s has 49 samples"),
        # dead reckoning: ground velocity = air velocity + forecast wind, so the samples never vary
        (lambda t, vg, va, psi: (t, vg, va, psi), "do not vary"),
    ],
)
def test_bad_telemetry_is_refused_by_name(mutate, message):
    with pytest.raises(InsufficientWindData, match=message.replace("(", r"\(").replace(")", r"\)")):
        estimate_wind(wind_samples(*mutate(*_telemetry(50))))


def test_short_window_of_correlated_gusts_is_refused_not_trusted():
    rng = np.random.default_rng(2)
    x = gauss_markov(30, 1.0, 60.0, rng)
    with pytest.raises(InsufficientWindData, match="fly longer"):
        estimate_wind(_samples(x, 1.0))
    # an outside bound on τ (believed, not checked) makes it usable and caps τ⁺
    est = estimate_wind(_samples(x, 1.0), tau_max_s=3.0)
    assert est.correlation_time_hi_s == 3.0 and est.disturbance().correlation_time_s == 3.0
    assert any("outside bound" in note for note in est.notes)
    # ...but it cannot make 30 strongly correlated samples worth more than they are
    with pytest.raises(InsufficientWindData, match="too few effective wind samples"):
        estimate_wind(_samples(x, 1.0), tau_max_s=120.0)


def test_a_refusal_says_why_and_keeps_the_fit():
    rng = np.random.default_rng(2)
    with pytest.raises(UnboundedCorrelationTime) as info:
        estimate_wind(_samples(gauss_markov(30, 1.0, 60.0, rng), 1.0))
    err = info.value
    assert isinstance(err, InsufficientWindData)
    # τ̂ is kept (for averaging over refused windows too) and never beyond what 30 samples resolve
    assert 0.0 < err.correlation_time_s <= err.resolvable_s < 10.0
    assert 0.0 <= err.signal_fraction <= 1.0
    assert ("mostly white" in str(err)) == (err.signal_fraction < 0.5)


def test_stated_sensor_noise_the_samples_cannot_hold_is_refused_not_subtracted():
    rng = np.random.default_rng(12)
    x = gauss_markov(600, 0.5, 2.0, rng)
    with pytest.raises(InputError, match="sensor_noise_m_s = 1 m/s is larger than the samples allow"):
        estimate_wind(_samples(x, 0.5), sensor_noise_m_s=1.0)
    # exact sensors (0) are a statement too, and unknown (None) keeps the noise in the set
    exact = estimate_wind(_samples(x, 0.5), sensor_noise_m_s=0.0)
    assert exact.sensor_noise_m2_s2 == ((0.0, 0.0), (0.0, 0.0))
    # a returned set is never a calm wind: its margin grows from 0 with the time flown
    assert 0.0 < margin(10.0, 0.1, exact.disturbance(), "correlated") < margin(60.0, 0.1, exact.disturbance(), "correlated")
    with pytest.raises(InputError, match="or None"):
        estimate_wind(_samples(x, 0.5), sensor_noise_m_s=True)


def test_telemetry_outage_is_refused():
    rng = np.random.default_rng(4)
    x = gauss_markov(100, 1.0, 1.0, rng)
    t = np.arange(100.0)
    t[50:] += 60.0
    with pytest.raises(InsufficientWindData, match="outages"):
        estimate_wind(WindSamples(t, x))


@pytest.mark.parametrize("confidence", [0.3, 1.0, float("nan"), True])
def test_confidence_must_be_a_probability(confidence):
    rng = np.random.default_rng(0)
    with pytest.raises(InputError, match="confidence"):
        estimate_wind(_samples(gauss_markov(100, 1.0, 1.0, rng), 1.0), confidence=confidence)


def test_emulator_flight_log_rows_give_the_wind_without_reading_the_truth():
    n = 80
    heading_east_ccw = np.linspace(0.0, 2.0, n)
    wind = np.array([1.5, -0.5])
    xy = np.zeros((n, 2))
    for k in range(1, n):
        mid = 0.5 * (heading_east_ccw[k] + heading_east_ccw[k - 1])
        xy[k] = xy[k - 1] + 18.0 * np.array([math.cos(mid), math.sin(mid)]) + wind
    rows = [
        {"time_s": float(k), "believed_xy_m": list(xy[k]), "airspeed_m_s": 18.0,
         "heading_rad": float(heading_east_ccw[k]), "wind_m_s": [99.0, 99.0]}
        for k in range(n)
    ]
    s = samples_from_flight_log({"vehicle_id": "uav1", "positions": rows})
    assert len(s) == n - 1
    assert s.wind_en_m_s == pytest.approx(np.tile(wind, (n - 1, 1)), abs=1e-3)
    with pytest.raises(InsufficientWindData, match="neither 'telemetry' nor 'positions'"):
        samples_from_flight_log({"vehicle_id": "uav1"})
