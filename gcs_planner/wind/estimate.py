"""From wind samples to a disturbance: mean, covariance, support, Gauss–Markov τ — with confidence.

docs/wind.md derives every step. In short, for N samples ξ_k on a regular grid of spacing h:

- μ̂ = sample mean, Σ̂ = sample covariance (sensor noise included, which only makes it larger).
- τ̂ from the autocovariance c(k) = tr Ĉ(k) at lags k ≥ 1 (lag 0 also holds the sensor noise, which
  is white): c(k) ≈ s·φ^k, φ = e^{−h/τ}, fitted over the lags that stand out of the noise.
- Effective sample counts for an AR(1) with coefficient φ: n_μ = N(1 − φ)/(1 + φ) for the mean and
  n_Σ = N(1 − φ²)/(1 + φ²) for the covariance (Bartlett 1946); taken at the upper bound φ⁺.
- A confidence 1 − β is split in three (β/3 each, union bound):
  τ ≤ τ⁺ from φ⁺ = φ̂ + (1 + 3φ̂)/N + z·√((1 − φ̂²)/N) (bias-corrected, one-sided normal);
  Σ_w ⪯ γ_Σ·Σ̂ with γ_Σ = (n_Σ − 1)/q, q the β/3 quantile of λ_min of a W₂(n_Σ − 1, I);
  (μ − μ̂)(μ − μ̂)ᵀ ⪯ M = γ_μ·Σ̂ with γ_μ = γ_Σ·χ²₂(1 − β/3)/n_μ.
  This is the shape of Delage & Ye (2010) — mean in an ellipsoid about μ̂, covariance bounded by a
  multiple of Σ̂, both shrinking with n — with Gaussian (Wishart, χ²) constants in place of their
  distribution-free ones, which need thousands of independent samples before they are finite.
- The robust disturbance: Σc = 2·γ_Σ·Σ̂·τ⁺ with τ⁺, so that Σc·(T − τ⁺(1 − e^{−T/τ⁺})) bounds the
  true Σ(T) = 2Σ_w·τ·(T − τ(1 − e^{−T/τ})) (increasing in Σ_w and in τ), and M for the mean.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gcs_planner.errors import InputError
from gcs_planner.model import Disturbance, disturbance_block, gauss_markov_time_s
from gcs_planner.wind.samples import InsufficientWindData, WindSamples

MIN_SAMPLES = 20
MIN_EFFECTIVE_SAMPLES = 5.0
# A gap longer than this many sample intervals is a telemetry outage, not jitter.
_GAP_FACTOR = 2.5
_MAX_GAP_SHARE = 0.2
# The support cannot be learnt from a minute of data: take it wide (a wider box only enlarges the
# margin) — at least this many upper-bound standard deviations beyond the mean, and past every sample.
SUPPORT_SIGMAS = 4.0
_SUPPORT_SLACK = 1.1


# Below this signal share the window's lag correlations are mostly white noise: the refusal says so.
_WEAK_SIGNAL_SHARE = 0.5


class UnboundedCorrelationTime(InsufficientWindData):
    """A window whose gusts' correlation time cannot be bounded from above, with the fit it did make.

    Attributes
    ----------
    correlation_time_s : the point estimate τ̂ (s) the window gives; median-unbiased over all windows,
        so a caller counting refusals can still average it (docs/wind.md).
    resolvable_s : the longest τ (s) the window's samples can tell from a drift; τ̂ never exceeds it.
    signal_fraction : the share of the samples' variance the fit puts in the correlated part.
    effective_samples : the window's worth in independent samples at the bound that was needed
        (``nan`` when no bound exists at all).
    """

    def __init__(self, message: str, *, correlation_time_s: float, resolvable_s: float, signal_fraction: float,
                 effective_samples: float = math.nan):
        super().__init__(message)
        self.correlation_time_s = correlation_time_s
        self.resolvable_s = resolvable_s
        self.signal_fraction = signal_fraction
        self.effective_samples = effective_samples


@dataclass(frozen=True)
class WindEstimate:
    """A wind estimate from one window of samples, with its confidence set.

    Point estimates: ``mean_m_s`` μ̂, ``covariance_m2_s2`` Σ̂ (stationary wind covariance),
    ``correlation_time_s`` τ̂ and ``intensity_m2_s`` Σ̂c = 2Σ̂τ̂. Confidence ``confidence`` = 1 − β:
    with at least that probability the true mean, covariance and τ satisfy
    (μ − μ̂)(μ − μ̂)ᵀ ⪯ ``mean_uncertainty_m2_s2``, Σ_w ⪯ ``covariance_factor``·Σ̂ and
    ``correlation_time_lo_s`` ≤ τ ≤ ``correlation_time_hi_s``; :meth:`disturbance` is the ambiguity
    set that contains the truth then.
    """

    mean_m_s: tuple[float, float]
    covariance_m2_s2: tuple[tuple[float, float], tuple[float, float]]
    correlation_time_s: float
    correlation_time_lo_s: float
    correlation_time_hi_s: float
    samples: int
    effective_samples_mean: float
    effective_samples_covariance: float
    sample_interval_s: float
    duration_s: float
    confidence: float
    covariance_factor: float
    covariance_factor_lo: float
    mean_uncertainty_m2_s2: tuple[tuple[float, float], tuple[float, float]]
    support_lo_m_s: tuple[float, float]
    support_hi_m_s: tuple[float, float]
    signal_fraction: float
    source: str = "telemetry"
    sensor_noise_m2_s2: tuple[tuple[float, float], tuple[float, float]] = ((0.0, 0.0), (0.0, 0.0))
    notes: tuple[str, ...] = field(default=())
    # the lag-1 autocovariance, symmetrised: white sensor noise adds nothing to it (see gust_covariance_lo_m2_s2)
    lag_covariance_m2_s2: tuple[tuple[float, float], tuple[float, float]] = ((0.0, 0.0), (0.0, 0.0))

    @property
    def mu(self) -> np.ndarray:
        return np.array(self.mean_m_s, dtype=float)

    @property
    def sigma_w(self) -> np.ndarray:
        return np.array(self.covariance_m2_s2, dtype=float)

    @property
    def intensity_m2_s(self) -> np.ndarray:
        """Point estimate of the long-run intensity Σc = 2Σ̂τ̂ (m²/s); Σ̂·h when the samples look white (τ̂ = 0)."""
        if self.correlation_time_s <= 0.0:
            return self.sigma_w * self.sample_interval_s
        return 2.0 * self.sigma_w * self.correlation_time_s

    def accumulated_covariance_m2(self, time_s: float, *, bound: str = "upper") -> np.ndarray:
        """Σ(T) = 2Σ_w·τ·(T − τ(1 − e^{−T/τ})) at the point estimate, the upper or the lower confidence bound.

        Where the τ used is 0 the samples look white at their spacing h and each stands for h seconds:
        Σ·h·T. (For the lower bound that assumes the gusts hold at least h — true when the telemetry is
        faster than the gusts, as at 2 Hz and more; sparse telemetry of fast gusts overstates it.)
        """
        if bound == "point":
            sw, tau = self.sigma_w, self.correlation_time_s
        elif bound == "upper":
            sw, tau = self.covariance_factor * self.sigma_w, self.correlation_time_hi_s
        elif bound == "lower":
            sw, tau = self.gust_covariance_lo_m2_s2, self.correlation_time_lo_s
        elif bound == "lower-share":
            # the baseline: the signal share of the major axis applied to all of Σ̂ (counts sensor noise
            # as gusts along an axis where the noise dominates: docs/wind.md, "False alarms")
            sw, tau = self.covariance_factor_lo * self.signal_fraction * self.sigma_w, self.correlation_time_lo_s
        else:
            raise InputError(f"bound must be 'point', 'upper', 'lower' or 'lower-share', got {bound!r}")
        if tau <= 0.0:
            # white at the sampling interval: each sample independent over h
            return sw * self.sample_interval_s * max(time_s, 0.0)
        return 2.0 * sw * tau * gauss_markov_time_s(time_s, tau)

    @property
    def gust_covariance_lo_m2_s2(self) -> np.ndarray:
        """Lower confidence bound on the gusts' stationary covariance, blind to white sensor noise.

        Under the Gauss–Markov model the lag-1 autocovariance is C₁ = φ·Σ_w, so C₁/φ⁺ ⪯ Σ_w for the
        upper bound φ⁺ (taken at least ½, which only lowers the bound), and white sensor noise
        (one draw per reading) adds nothing to it, along any axis — unlike Σ̂, where the yaw's noise
        V·σ_ψ across the track can exceed the gusts. Two sampling errors: the gusts' scale, as for Σ̂
        (``covariance_factor_lo``, at the effective count), and the noise's additive spread of Ĉ₁ along
        u, about uᵀΣ̂u/√N for N nearly independent readings (Bartlett):
        (``covariance_factor_lo``·Ĉ₁ − z_{β/3}·Σ̂/√N)/φ⁺, clipped to positive semi-definite.
        """
        from scipy import stats  # deferred: SciPy's ~1 s off the CLI's start

        z = float(stats.norm.ppf(1.0 - (1.0 - self.confidence) / 3.0))
        c1 = np.array(self.lag_covariance_m2_s2, dtype=float)
        tau_hi = self.correlation_time_hi_s
        phi_hi = math.exp(-self.sample_interval_s / tau_hi) if tau_hi > 0 else 0.0
        m = (self.covariance_factor_lo * c1 - z * _noise_spread(self.sigma_w, c1) / math.sqrt(max(self.samples, 1))) / max(phi_hi, 0.5)
        return _psd(m)

    @property
    def gust_covariance_hi_m2_s2(self) -> np.ndarray:
        """Upper confidence bound on the gusts' stationary covariance: γ_Σ·Σ̂ − R for known sensor noise R.

        Σ̂ estimates gusts plus white sensor noise, Σ_w + R; with R known, Σ_w ⪯ γ_Σ·Σ̂ − R holds
        whenever Σ_w + R ⪯ γ_Σ·Σ̂ does (clipped to positive semi-definite, which only raises it).
        """
        m = self.covariance_factor * self.sigma_w - np.array(self.sensor_noise_m2_s2, dtype=float)
        w, v = np.linalg.eigh(0.5 * (m + m.T))
        return (v * np.clip(w, 0.0, None)) @ v.T

    def disturbance(self) -> Disturbance:
        """The ambiguity set with confidence ``confidence``, for the ``correlated`` margin."""
        tau = self.correlation_time_hi_s
        sigma_c = 2.0 * self.gust_covariance_hi_m2_s2 * tau
        return Disturbance(
            mean_m_s=self.mean_m_s,
            covariance_m2_s=_pair(sigma_c),
            support_lo_m_s=self.support_lo_m_s,
            support_hi_m_s=self.support_hi_m_s,
            correlation_time_s=tau,
            mean_uncertainty_m2_s2=self.mean_uncertainty_m2_s2,
        )

    def disturbance_block(self) -> dict[str, Any]:
        """The ``disturbance`` block of a scenario (what ``gcs-plan wind estimate`` prints), to 6 digits."""
        block = disturbance_block(self.disturbance())
        block.setdefault("mean_uncertainty_m2_s2", [[0.0, 0.0], [0.0, 0.0]])
        return _rounded(block)

    def summary(self) -> dict[str, Any]:
        """The point estimate in the shape the demo reports (``mean_m_s``, ``covariance_m2_s``, ``tau_s``, …).

        ``covariance_m2_s`` is the point estimate of the long-run intensity Σc = 2Σ̂τ̂ (the quantity a
        scenario's ``covariance_m2_s`` holds), ``wind_covariance_m2_s2`` the stationary Σ̂.
        """
        return {
            "mean_m_s": [float(x) for x in self.mean_m_s],
            "covariance_m2_s": [[float(x) for x in row] for row in self.intensity_m2_s],
            "wind_covariance_m2_s2": [list(map(float, row)) for row in self.covariance_m2_s2],
            "tau_s": self.correlation_time_s,
            "tau_bounds_s": [self.correlation_time_lo_s, self.correlation_time_hi_s],
            "samples": self.samples,
            "effective_samples": self.effective_samples_covariance,
            "confidence": self.confidence,
        }


def _r(x: float) -> float:
    return float(f"{x:.6g}")


def _rounded(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _rounded(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_rounded(v) for v in value]
    return _r(value) if isinstance(value, float) else value


def _pair(m: np.ndarray) -> tuple[tuple[float, float], tuple[float, float]]:
    s = 0.5 * (m + m.T)
    return ((float(s[0, 0]), float(s[0, 1])), (float(s[1, 0]), float(s[1, 1])))


def _regular_grid(samples: WindSamples) -> tuple[np.ndarray, float, list[str]]:
    """Samples on a grid of their median interval (linear interpolation over jitter), or an error for outages."""
    t, x = samples.time_s, samples.wind_en_m_s
    dt = np.diff(t)
    h = float(np.median(dt))
    notes: list[str] = []
    gaps = dt[dt > _GAP_FACTOR * h]
    if gaps.sum() > _MAX_GAP_SHARE * samples.duration_s:
        raise InsufficientWindData(
            f"telemetry has outages: {gaps.size} gaps longer than {_GAP_FACTOR:g}× the {h:g} s sample "
            f"interval cover {gaps.sum():.1f} of {samples.duration_s:.1f} s; estimate from a window without them"
        )
    if gaps.size:
        notes.append(f"{gaps.size} telemetry gaps ({gaps.sum():.1f} s) bridged by interpolation")
    if np.allclose(dt, h, rtol=1e-3, atol=1e-6):
        return x, h, notes
    grid = t[0] + h * np.arange(int(math.floor((t[-1] - t[0]) / h + 1e-9)) + 1)
    out = np.stack([np.interp(grid, t, x[:, i]) for i in range(2)], axis=1)
    return out, h, notes


# The AR(1)-plus-noise fit: autocovariances at lags 1..L, a grid of candidate φ, and the law of the
# fitted φ̂ simulated on PATHS paths at TAU_GRID candidate correlation times (common random numbers).
_MAX_LAG = 8
_PATHS = 200
_TAU_GRID_POINTS = 40
_FIT_GRID_POINTS = 240
_SIM_MAX_N = 1200


def _acov(y: np.ndarray, weights: np.ndarray, lags: int) -> np.ndarray:
    """Variance-weighted trace autocovariance at lags 0..lags, per path; y is (paths, n, axes)."""
    r = y - y.mean(axis=1, keepdims=True)
    n = r.shape[1]
    out = np.empty((r.shape[0], lags + 1))
    for k in range(lags + 1):
        out[:, k] = np.einsum("pna,pna,a->p", r[:, : n - k], r[:, k:], weights) / n
    return out


def _tau_max_h(n: int) -> float:
    """The longest τ (in sample intervals) n samples can resolve: where the sample mean takes a third of
    the lag-k covariance, V(φ)/n = 1/3; beyond it a window looks like a drift and the fit stops
    rising with τ (a bound there would be unsound)."""
    phi_max = (n / 3.0 - 1.0) / (n / 3.0 + 1.0)
    return -1.0 / math.log(phi_max)


def _fit_grid(n: int) -> np.ndarray:
    return np.concatenate([[0.0], np.exp(-1.0 / np.geomspace(0.02, _tau_max_h(n), _FIT_GRID_POINTS))])


def _fit(c: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares φ̂ (on the grid) and signal share per path from autocovariances c (paths, L+1).

    Model for lags k ≥ 1 (lag 0 also holds the white sensor noise): c(k) ≈ s·(φ^k − V(φ)/n), the
    second term the part of the covariance the sample mean takes away, V = (1 + φ)/(1 − φ).
    """
    lags = c.shape[1] - 1
    k = np.arange(1, lags + 1)[:, None]
    grid = _fit_grid(n)
    phi = grid[None, :]
    basis = phi**k - ((1.0 + phi) / (1.0 - phi)) / n  # (L, grid)
    cb = c[:, 1:] @ basis  # (paths, grid)
    bb = np.sum(basis * basis, axis=0)
    score = np.where(cb > 0, cb * cb / bb, -np.inf)  # explained energy (s must be positive)
    best = np.argmax(score, axis=1)
    s = cb[np.arange(c.shape[0]), best] / bb[best]
    white = ~np.isfinite(score[np.arange(c.shape[0]), best])
    phi_hat = np.where(white, 0.0, grid[best])
    v = (1.0 + phi_hat) / (1.0 - phi_hat)
    share = np.where(white, 1.0, np.clip(s * (1.0 - v / n) / np.maximum(c[:, 0], 1e-300), 0.0, 1.0))
    return phi_hat, share


def _phi_bounds(
    resid: np.ndarray, cov: np.ndarray, beta: float, h: float, noise_var_m2_s2: float | None = None
) -> tuple[float, float, float | None, float, float]:
    """Median-unbiased φ̂, its lower and upper confidence bounds, the signal share, and the spacing used.

    Test inversion (Neyman): for each candidate τ, the law of the fitted φ̂ under an AR(1) of that τ
    plus white noise of the signal share is simulated; the bounds are the τ at which the observed
    φ̂ sits at the β/3 and 1 − β/3 quantiles. Returns φ per original sample interval.

    The signal share is the nuisance of the test: the smaller it is, the wider the law of φ̂ and the
    larger τ⁺. Fitted from lags 1…8 of a short window it is noisy (white windows come out anywhere
    from 0.1 to 1), and a window fitted with a small share is refused. With the sensors' noise known
    (``noise_var_m2_s2``, per axis) the share is not a free parameter under the model — Gauss–Markov
    gusts plus white sensor noise — and is taken as 1 − noise / variance instead.
    """
    step = max(1, math.ceil(resid.shape[0] / _SIM_MAX_N))
    x = resid[::step]
    n = x.shape[0]
    lags = max(2, min(_MAX_LAG, n // 4))
    w, v = np.linalg.eigh(cov)
    w = np.clip(w, 0.0, None)
    weights = w / max(float(w.sum()), 1e-300)
    rot = x @ v
    obs_phi, obs_share = _fit(_acov(rot[None], weights, lags), n)
    obs, share = float(obs_phi[0]), float(obs_share[0])
    if noise_var_m2_s2 is not None:
        # c(0) of the weighted trace is Σ weights·eigenvalues; white noise r²·I adds r²·Σ weights = r² to it.
        # (Fixing the fit's amplitude to this share as well was tried: it refused 80 of 100 five-minute
        # windows with noise, against 1 — the fit's model of the sample mean's bias is not exact enough.)
        share = float(np.clip(1.0 - noise_var_m2_s2 / max(float(weights @ w), 1e-300), 0.0, 1.0))
    rng = np.random.default_rng(20100101)  # the same window always gives the same estimate
    z = rng.standard_normal((_PATHS, n, 2))
    e = rng.standard_normal((_PATHS, n, 2))
    from scipy.signal import lfilter

    tau_grid_h = np.geomspace(0.03, _tau_max_h(n), _TAU_GRID_POINTS)
    below = np.empty(tau_grid_h.size)
    for i, tau_h in enumerate(tau_grid_h):
        a = math.exp(-1.0 / tau_h)
        zz = z.copy()
        zz[:, 0] /= math.sqrt(1.0 - a * a)
        g = lfilter([math.sqrt(1.0 - a * a)], [1.0, -a], zz, axis=1)
        y = math.sqrt(share) * g + math.sqrt(1.0 - share) * e
        sim_phi, _ = _fit(_acov(y, weights, lags), n)
        below[i] = float(np.mean(sim_phi <= obs))
    log_tau = np.log(tau_grid_h)

    def crossing(level: float) -> float | None:
        # below[] falls (not strictly) as τ grows; the τ where it passes the level, in sample intervals
        if below[-1] >= level:
            return None
        if below[0] <= level:
            return 0.0
        j = int(np.argmax(below < level))
        f0, f1 = below[j - 1], below[j]
        t = 0.0 if f0 == f1 else (f0 - level) / (f0 - f1)
        return float(math.exp(log_tau[j - 1] + t * (log_tau[j] - log_tau[j - 1])))

    def to_phi(tau_h: float | None) -> float | None:
        if tau_h is None:
            return None
        return 0.0 if tau_h <= 0 else math.exp(-1.0 / (tau_h * step))

    med = to_phi(crossing(0.5))
    lo = to_phi(crossing(1.0 - beta))
    hi = to_phi(crossing(beta))
    top = math.exp(-1.0 / (tau_grid_h[-1] * step))
    return (top if med is None else med), (top if lo is None else lo), hi, share, h


def estimate_wind(
    samples: WindSamples,
    *,
    confidence: float = 0.95,
    tau_max_s: float | None = None,
    sensor_noise_m_s: float | None = None,
) -> WindEstimate:
    """Estimate the wind's mean, covariance, support and Gauss–Markov τ from one window of samples.

    Parameters
    ----------
    samples : the window (see :func:`~gcs_planner.wind.wind_samples`).
    confidence : 1 − β, the probability with which the returned set holds the true mean, covariance
        and correlation time (split evenly between the three, union bound).
    tau_max_s : an outside bound on τ (site meteorology, the autopilot's wind model). Without it a
        window too short to bound τ from above is refused; with it τ⁺ never exceeds it.
    sensor_noise_m_s : the known 1σ noise of one wind sample per axis (m/s, from the sensors'
        specifications; 0 for exact sensors), or ``None`` when it is not known. Known, it is taken
        out of the gust bound (γ_Σ·Σ̂ − R) and fixes the share of white variance in the τ test, so
        that fewer windows are refused; unknown, the share is fitted and the noise stays in the set.

    Raises
    ------
    InsufficientWindData
        Fewer than ``MIN_SAMPLES`` samples, long telemetry outages, or samples that do not vary (no
        ground-velocity measurement).
    UnboundedCorrelationTime
        (an ``InsufficientWindData``) a τ that the window cannot bound, or fewer than
        ``MIN_EFFECTIVE_SAMPLES`` effective samples at the bound; it carries the fit's τ̂, the
        longest resolvable τ and the signal share, and its message says which of the two it was.
    """
    _check_arguments(confidence, tau_max_s, sensor_noise_m_s)
    if len(samples) < MIN_SAMPLES:
        raise InsufficientWindData(
            f"too few wind samples: {len(samples)} from {samples.source}, at least {MIN_SAMPLES} are needed "
            f"(samples of a vehicle not flying are not counted: {samples.dropped_not_flying} dropped)"
        )
    x, h, notes = _regular_grid(samples)
    n = x.shape[0]
    mu = x.mean(axis=0)
    resid = x - mu
    cov = np.cov(x, rowvar=False, ddof=1)
    _require_variation(cov, n, samples.source)
    beta = (1.0 - confidence) / 3.0
    noise_var = None if sensor_noise_m_s is None else float(sensor_noise_m_s) ** 2
    _require_noise_below_variance(noise_var, cov, axis="most")
    phi, phi_lo, phi_hi_or_none, signal, _ = _phi_bounds(resid, cov, beta, h, noise_var)
    tau_lo = _tau(phi_lo, h)
    fit = _Fit(tau=_tau(phi, h), resolvable_s=_tau_max_h(n) * h, signal=signal, samples=n,
               duration_s=samples.duration_s)
    tau, tau_hi, phi_hi = _correlation_time_hi(fit, phi_hi_or_none, h, tau_max_s, confidence, notes)
    n_mean, n_cov = _effective_samples(fit, phi_hi, tau_hi)
    dof = n_cov - 1.0
    from scipy import stats  # deferred: SciPy's ~1 s off the CLI's start

    from gcs_planner.wind import _wishart  # deferred: it imports SciPy

    gamma_cov = dof / _wishart.min_eigenvalue_quantile(round(dof, 3), beta)
    gamma_cov_lo = dof / _wishart.max_eigenvalue_quantile(round(dof, 3), beta)
    _require_noise_below_variance(noise_var, gamma_cov * cov, axis="least")
    gamma_mean = gamma_cov * float(stats.chi2.ppf(1.0 - beta, 2)) / n_mean
    mean_unc = gamma_mean * cov
    half = _support_half_width_m_s(resid, cov, gamma_cov, mean_unc)
    return WindEstimate(
        mean_m_s=(float(mu[0]), float(mu[1])),
        covariance_m2_s2=_pair(cov),
        correlation_time_s=tau,
        correlation_time_lo_s=tau_lo,
        correlation_time_hi_s=tau_hi,
        samples=n,
        effective_samples_mean=n_mean,
        effective_samples_covariance=n_cov,
        sample_interval_s=h,
        duration_s=samples.duration_s,
        confidence=float(confidence),
        covariance_factor=gamma_cov,
        covariance_factor_lo=gamma_cov_lo,
        mean_uncertainty_m2_s2=_pair(mean_unc),
        support_lo_m_s=(float(mu[0] - half[0]), float(mu[1] - half[1])),
        support_hi_m_s=(float(mu[0] + half[0]), float(mu[1] + half[1])),
        signal_fraction=signal,
        source=samples.source,
        sensor_noise_m2_s2=((noise_var or 0.0, 0.0), (0.0, noise_var or 0.0)),
        notes=tuple(notes),
        lag_covariance_m2_s2=_pair(_lag1_covariance(resid)),
    )


def _psd(m: np.ndarray) -> np.ndarray:
    w, v = np.linalg.eigh(0.5 * (m + m.T))
    return (v * np.clip(w, 0.0, None)) @ v.T


def _noise_spread(cov: np.ndarray, c1: np.ndarray) -> np.ndarray:
    """√(R(R + 2C₁)) as a matrix (R = (Σ̂ − Ĉ₁)₊ the white part): the noise's share of Ĉ₁'s sampling spread."""
    r, c = _psd(cov - c1), _psd(c1)
    w, v = np.linalg.eigh(r)
    root = (v * np.sqrt(np.clip(w, 0.0, None))) @ v.T
    g = _psd(root @ (r + 2.0 * c) @ root)
    w, v = np.linalg.eigh(g)
    return (v * np.sqrt(np.clip(w, 0.0, None))) @ v.T


def _lag1_covariance(resid: np.ndarray) -> np.ndarray:
    """Symmetrised lag-1 autocovariance of the residuals (n, 2), divided by n like the fit's."""
    c = resid[:-1].T @ resid[1:] / resid.shape[0]
    return 0.5 * (c + c.T)


def _check_arguments(confidence: float, tau_max_s: float | None, sensor_noise_m_s: float | None) -> None:
    """Refuse a confidence outside [0.5, 1), a non-positive ``tau_max_s`` or a negative sensor noise."""
    if not isinstance(confidence, int | float) or isinstance(confidence, bool) or not (0.5 <= confidence < 1.0):
        raise InputError(f"confidence must lie in [0.5, 1), got {confidence!r}")
    if tau_max_s is not None and not (isinstance(tau_max_s, int | float) and math.isfinite(tau_max_s) and tau_max_s > 0):
        raise InputError(f"tau_max_s must be a positive number of seconds, got {tau_max_s!r}")
    if sensor_noise_m_s is not None and not (
        isinstance(sensor_noise_m_s, int | float) and not isinstance(sensor_noise_m_s, bool)
        and math.isfinite(sensor_noise_m_s) and sensor_noise_m_s >= 0
    ):
        raise InputError(f"sensor_noise_m_s must be a number >= 0 (m/s, 1σ per axis) or None (unknown), got {sensor_noise_m_s!r}")


def _require_variation(cov_m2_s2: np.ndarray, n: int, source: str) -> None:
    """Refuse samples that do not vary: without a ground-velocity measurement there is no wind to see."""
    spread = float(np.trace(cov_m2_s2))
    if not spread > 1e-10:
        raise InsufficientWindData(
            f"the {n} wind samples from {source} do not vary (total variance {spread:.3g} m²/s²): "
            "the ground velocity is not being measured (no GNSS fix: dead reckoning reports air velocity + "
            "forecast wind), so the wind cannot be estimated"
        )


@dataclass(frozen=True)
class _Fit:
    """What the window's Gauss–Markov fit found, for the bounds and for a refusal's message."""

    tau: float  # τ̂, s
    resolvable_s: float  # the longest τ the window resolves, s
    signal: float  # the correlated share of the variance
    samples: int
    duration_s: float

    def refuse(self, message: str, effective_samples: float = math.nan) -> UnboundedCorrelationTime:
        return UnboundedCorrelationTime(message, correlation_time_s=self.tau, resolvable_s=self.resolvable_s,
                                        signal_fraction=self.signal, effective_samples=effective_samples)


def _unbounded_message(fit: _Fit, h: float, confidence: float) -> str:
    """Why a window does not bound τ: a weak correlated part, or gusts longer than the window resolves."""
    head = f"{fit.duration_s:.0f} s of samples do not bound the gusts' correlation time at {confidence:.0%} confidence"
    if fit.signal < _WEAK_SIGNAL_SHARE:
        why = (f"the samples look mostly white, but a correlated part of {fit.signal:.0%} of their variance "
               "cannot be ruled out, and so weak a part's correlation time is not resolved")
    else:
        why = (f"τ̂ ≈ {fit.tau:.1f} s, and {fit.samples} samples cannot exclude gusts correlated for longer "
               f"than they resolve (about {fit.resolvable_s:.0f} s)")
    return f"{head} ({why}): fly longer or give an outside bound tau_max_s"


def _require_noise_below_variance(noise_var_m2_s2: float | None, cov_m2_s2: np.ndarray, *, axis: str) -> None:
    """Refuse a stated sensor noise that the samples' variance cannot hold.

    The samples' covariance is gusts plus noise. Checked twice: before the τ fit against the sample
    covariance's largest eigenvalue (``axis="most"``: samples that vary less than the noise alone
    would make them on every axis), and after it against the least-varying axis of the upper
    confidence bound γ_Σ·Σ̂ (``axis="least"``). Taking out a noise the data contradict would leave
    no gusts, and a margin of 0.
    """
    if noise_var_m2_s2 is None:
        return
    eig = np.linalg.eigvalsh(cov_m2_s2)
    top = float(eig.max() if axis == "most" else eig.min())
    if noise_var_m2_s2 > top:
        bound = "is" if axis == "most" else "is at most"
        raise InputError(
            f"sensor_noise_m_s = {math.sqrt(noise_var_m2_s2):.3g} m/s is larger than the samples allow: their "
            f"variance along the {axis}-varying axis {bound} {top:.3g} m²/s², so the stated noise "
            f"({noise_var_m2_s2:.3g} m²/s²) cannot be in them; check the sensors' specifications"
        )


def _correlation_time_hi(
    fit: _Fit,
    phi_hi_or_none: float | None,
    h: float,
    tau_max_s: float | None,
    confidence: float,
    notes: list[str],
) -> tuple[float, float, float]:
    """The point τ̂, the upper bound τ⁺ and its φ⁺, with the outside bound ``tau_max_s`` applied.

    Parameters
    ----------
    fit : the window's fit (τ̂, the resolvable τ, the signal share, the size of the window).
    phi_hi_or_none : the upper confidence bound of the lag-``h`` correlation, ``None`` when the
        window does not bound it.
    h : the sample interval, s.
    tau_max_s : an outside bound on τ, s, or ``None``.
    confidence : 1 − β (for the message).
    notes : the estimate's notes; one is added when the outside bound stands in for the data's.

    Returns
    -------
    tuple of float
        τ̂ (s), τ⁺ (s) and φ⁺ = e^{−h/τ⁺}.

    Raises
    ------
    UnboundedCorrelationTime
        No bound from the data and no outside bound.
    """
    tau = fit.tau
    if phi_hi_or_none is None:
        if tau_max_s is None:
            raise fit.refuse(_unbounded_message(fit, h, confidence))
        tau_hi = float(tau_max_s)
        notes.append(f"τ not bounded by the data; the outside bound τ ≤ {tau_max_s:g} s is used")
        return min(tau, tau_hi), tau_hi, math.exp(-h / tau_hi)
    phi_hi = phi_hi_or_none
    tau_hi = _tau(phi_hi, h)
    if tau_max_s is not None and tau_hi > tau_max_s:
        tau_hi = float(tau_max_s)
        phi_hi = math.exp(-h / tau_hi)
    return tau, tau_hi, phi_hi


def _effective_samples(fit: _Fit, phi_hi: float, tau_hi_s: float) -> tuple[float, float]:
    """Effective sample counts (n_μ, n_Σ) of an AR(1) at φ⁺, or an error when n_Σ is too small to bound Σ."""
    n = fit.samples
    n_mean = min(n * (1.0 - phi_hi) / (1.0 + phi_hi), float(n))
    n_cov = min(n * (1.0 - phi_hi**2) / (1.0 + phi_hi**2), float(n))
    if n_cov < MIN_EFFECTIVE_SAMPLES:
        raise fit.refuse(
            f"too few effective wind samples: {n} samples over {fit.duration_s:.0f} s with gusts "
            f"correlated up to τ ≈ {tau_hi_s:.1f} s are worth {n_cov:.1f} independent ones; at least "
            f"{MIN_EFFECTIVE_SAMPLES:g} are needed (fly longer)",
            effective_samples=n_cov,
        )
    return n_mean, n_cov


def _support_half_width_m_s(
    resid_m_s: np.ndarray, cov_m2_s2: np.ndarray, gamma_cov: float, mean_unc_m2_s2: np.ndarray
) -> np.ndarray:
    """Half-width of the support box per axis (m/s): wide, past every sample, plus the mean's uncertainty."""
    return np.maximum(
        _SUPPORT_SLACK * np.max(np.abs(resid_m_s), axis=0), SUPPORT_SIGMAS * np.sqrt(gamma_cov * np.diag(cov_m2_s2))
    ) + np.sqrt(np.diag(mean_unc_m2_s2))


def _tau(phi: float, h: float) -> float:
    # φ = e^{−h/τ}; φ = 0 is white at this sampling interval (τ = 0)
    return 0.0 if phi <= 0.0 else -h / math.log(phi)
