"""Synthetic Gauss–Markov wind with known truth, shared by the wind tests."""

from __future__ import annotations

import math

import numpy as np
from scipy.signal import lfilter

from gcs_planner.model import gauss_markov_time_s

SIGMA_W = np.array([[0.09, 0.02], [0.02, 0.04]])  # stationary wind covariance, m²/s²
MEAN = np.array([3.0, -2.0])


def gauss_markov(n: int, h: float, tau: float, rng: np.random.Generator, sigma_w: np.ndarray = SIGMA_W,
                 mean: np.ndarray = MEAN, noise_m_s: float = 0.0) -> np.ndarray:
    """n samples every h seconds of μ + g, g a stationary first-order Gauss–Markov gust (exact discretisation)."""
    a = math.exp(-h / tau) if tau > 0 else 0.0
    z = rng.standard_normal((n, 2))
    z[0] /= math.sqrt(max(1.0 - a * a, 1e-300)) if a > 0 else 1.0
    g = lfilter([math.sqrt(1.0 - a * a)], [1.0, -a], z, axis=0)
    root = np.linalg.cholesky(sigma_w)
    return mean + g @ root.T + noise_m_s * rng.standard_normal((n, 2))


def true_accumulated(time_s: float, tau: float, sigma_w: np.ndarray = SIGMA_W) -> np.ndarray:
    """Σ(T) = 2Σ_w·τ·(T − τ(1 − e^{−T/τ}))."""
    return 2.0 * sigma_w * tau * gauss_markov_time_s(time_s, tau)
