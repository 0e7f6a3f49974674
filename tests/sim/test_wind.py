"""The gust process has the statistics the planner's margins assume (many seeds, sampling error)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim import WindConfig
from sim.wind import GustProcess, integrated_deviation

TABLE4_3 = WindConfig(
    mean_m_s=(3.0, 4.0),
    covariance_m2_s=((0.6, 0.48), (0.48, 0.6)),
    support_lo_m_s=(1.0, 2.5),
    support_hi_m_s=(5.0, 5.5),
)
STEP_S = 0.05
N_SEEDS = 1500


def _check_cov(dev: np.ndarray, expected: np.ndarray, rel: float) -> None:
    # sample covariance of n Gaussian vectors: each entry has standard error ≈ sqrt((s_ii s_jj + s_ij²)/n)
    n = len(dev)
    cov = np.cov(dev.T)
    se = np.sqrt((np.outer(np.diag(expected), np.diag(expected)) + expected**2) / n)
    assert np.all(np.abs(cov - expected) <= 4 * se + rel * np.abs(expected)), (cov, expected)
    mean_se = np.sqrt(np.diag(expected) / n)
    assert np.all(np.abs(dev.mean(axis=0)) <= 4 * mean_se), dev.mean(axis=0)


def test_white_gust_integral_has_covariance_T_sigma():
    T = 48.0  # a multiple of the 2.4 s hold time this support box implies
    assert TABLE4_3.hold_s(STEP_S) == pytest.approx(2.4)
    dev = integrated_deviation(TABLE4_3, T, STEP_S, range(N_SEEDS))
    # the 3-sigma box clips < 0.3 % of the variance: allow 1 % besides the sampling error
    _check_cov(dev, T * TABLE4_3.sigma, rel=0.01)


def test_gauss_markov_integral_matches_its_closed_form():
    tau = 5.0
    wind = WindConfig(
        mean_m_s=(0.0, 0.0), covariance_m2_s=((0.6, -0.3), (-0.3, 0.4)),
        support_lo_m_s=(-10.0, -10.0), support_hi_m_s=(10.0, 10.0), correlation_time_s=tau,
    )
    T = 60.0
    dev = integrated_deviation(wind, T, STEP_S, range(N_SEEDS))
    # stationary OU with covariance Σc/(2τ): Var ∫₀ᵀ g = Σc (T − τ(1 − e^(−T/τ)))
    expected = wind.sigma * (T - tau * (1 - math.exp(-T / tau)))
    _check_cov(dev, expected, rel=0.02)


def test_gauss_markov_stationary_covariance_is_sigma_over_2tau():
    wind = WindConfig(covariance_m2_s=((0.8, 0.2), (0.2, 0.5)), support_lo_m_s=(-9, -9), support_hi_m_s=(9, 9), correlation_time_s=2.0)
    g = GustProcess(wind, STEP_S, np.random.default_rng(3)).gusts(400_000)
    # 400k steps of 0.05 s = 5000 τ: about 2500 independent samples
    assert np.allclose(np.cov(g[::20].T), wind.sigma / 4.0, atol=0.03)


def test_mean_wind_is_mu():
    w = GustProcess(TABLE4_3, STEP_S, np.random.default_rng(1)).winds(200_000)
    assert np.allclose(w.mean(axis=0), TABLE4_3.mu, atol=0.05)


def test_same_seed_same_wind_other_seed_other_wind():
    a = GustProcess(TABLE4_3, STEP_S, np.random.default_rng(7)).winds(500)
    b = GustProcess(TABLE4_3, STEP_S, np.random.default_rng(7)).winds(500)
    c = GustProcess(TABLE4_3, STEP_S, np.random.default_rng(8)).winds(500)
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_calm_wind_is_exactly_zero():
    assert not np.any(GustProcess(WindConfig.calm(), STEP_S, np.random.default_rng(0)).winds(100))


@settings(max_examples=40, deadline=None)
@given(
    sxx=st.floats(0.01, 3.0), syy=st.floats(0.01, 3.0), rho=st.floats(-0.95, 0.95),
    half=st.floats(0.2, 3.0), tau=st.sampled_from([0.0, 0.5, 4.0]), seed=st.integers(0, 2**31),
)
def test_wind_never_leaves_the_support_box(sxx, syy, rho, half, tau, seed):
    cxy = rho * math.sqrt(sxx * syy)
    wind = WindConfig(
        mean_m_s=(1.0, -1.0), covariance_m2_s=((sxx, cxy), (cxy, syy)),
        support_lo_m_s=(1.0 - half, -1.0 - half), support_hi_m_s=(1.0 + half, -1.0 + 0.5 * half), correlation_time_s=tau,
    )
    w = GustProcess(wind, STEP_S, np.random.default_rng(seed)).winds(2000)
    assert np.all(w >= wind.support_lo - 1e-12) and np.all(w <= wind.support_hi + 1e-12)


def test_invalid_wind_is_named():
    from sim import EmulatorConfigError

    with pytest.raises(EmulatorConfigError, match="positive semi-definite"):
        WindConfig(covariance_m2_s=((1.0, 2.0), (2.0, 1.0)))
    with pytest.raises(EmulatorConfigError, match="outside the support box"):
        WindConfig(mean_m_s=(3.0, 0.0), support_lo_m_s=(-1.0, -1.0), support_hi_m_s=(1.0, 1.0))
