"""The wind the vehicle flies in: μ + a zero-mean gust process, clipped to the support box.

The gust is generated in blocks (numpy, one Generator per vehicle) so that the per-step physics loop
stays in plain floats; tests draw the same blocks to check the statistics the planner relies on.
"""

from __future__ import annotations

import math

import numpy as np

from sim.config import WindConfig


def _sqrt_psd(cov: np.ndarray) -> np.ndarray:
    # sim/ never imports gcs_planner, so this is its own copy of validation.montecarlo's root.
    # Cholesky fails on singular covariances (one calm axis, perfectly correlated axes); the symmetric
    # square root works for every PSD matrix and gives the same distribution.
    w, v = np.linalg.eigh(cov)
    return (v * np.sqrt(np.clip(w, 0.0, None))) @ v.T


class GustProcess:
    """Wind samples, one per physics step of ``step_s`` seconds.

    White case (τ = 0): a Gaussian sample of covariance Σc/h held for h = ``config.hold_s(step_s)``
    seconds, so the integral over T (a multiple of h) has covariance T·Σc. Correlated case (τ > 0):
    exact discretisation of the Gauss–Markov process g' = −g/τ + w with stationary covariance
    Σc/(2τ), started in its stationary law; its integral over T ≫ τ has covariance ≈ T·Σc. The wind
    returned is μ + g clipped to the support box (the gust state itself is not clipped, so clipping
    never feeds back into the process).
    """

    def __init__(self, config: WindConfig, step_s: float, rng: np.random.Generator):
        if not step_s > 0:
            raise ValueError(f"step_s must be positive, got {step_s}")
        self.config = config
        self.step_s = float(step_s)
        self._rng = rng
        self._mu = config.mu
        self._lo = config.support_lo
        self._hi = config.support_hi
        self._calm = not np.any(config.sigma)
        tau = config.correlation_time_s
        if tau > 0:
            self._a = math.exp(-self.step_s / tau)
            self._root = _sqrt_psd(config.sigma / (2.0 * tau))
            self._state = self._root @ rng.standard_normal(2)
        else:
            self.hold_s = config.hold_s(self.step_s)
            self._steps_per_hold = max(1, round(self.hold_s / self.step_s))
            self._root = _sqrt_psd(config.sigma / (self._steps_per_hold * self.step_s))
            self._held = np.zeros(2)
            self._left_in_hold = 0

    def gusts(self, n_steps: int) -> np.ndarray:
        """The next ``n_steps`` zero-mean gust samples (n, 2), before clipping."""
        if self._calm:
            return np.zeros((n_steps, 2))
        rng = self._rng
        if self.config.correlation_time_s > 0:
            a = self._a
            b = math.sqrt(1.0 - a * a)
            noise = rng.standard_normal((n_steps, 2)) @ self._root.T * b
            out = np.empty((n_steps, 2))
            g = self._state
            # a first-order recursion: a short Python loop over the block is cheaper than scipy.lfilter
            # set-up for the block sizes used here, and keeps the state exact across blocks
            for k in range(n_steps):
                g = a * g + noise[k]
                out[k] = g
            self._state = g
            return out
        out = np.empty((n_steps, 2))
        k = 0
        while k < n_steps:
            if self._left_in_hold == 0:
                self._held = self._root @ rng.standard_normal(2)
                self._left_in_hold = self._steps_per_hold
            take = min(self._left_in_hold, n_steps - k)
            out[k : k + take] = self._held
            self._left_in_hold -= take
            k += take
        return out

    def shift_mean(self, mean_m_s: tuple[float, float]) -> None:
        """The mean wind becomes ``mean_m_s``; the support box moves with it."""
        delta = np.asarray(mean_m_s, dtype=float) - self._mu
        self._mu = self._mu + delta
        self._lo = self._lo + delta
        self._hi = self._hi + delta

    def winds(self, n_steps: int) -> np.ndarray:
        """The next ``n_steps`` wind vectors (east, north) m/s: μ + gust, clipped to the support box."""
        return np.clip(self._mu + self.gusts(n_steps), self._lo, self._hi)


def integrated_deviation(
    config: WindConfig, duration_s: float, step_s: float, seeds: list[int] | range
) -> np.ndarray:
    """∫₀ᵀ (wind − μ) dt for each seed: the drift of a dead-reckoning vehicle from its belief (m)."""
    n = max(1, round(duration_s / step_s))
    out = np.empty((len(seeds), 2))
    for i, seed in enumerate(seeds):
        proc = GustProcess(config, step_s, np.random.default_rng(seed))
        out[i] = (proc.winds(n) - config.mu).sum(axis=0) * step_s
    return out
