"""Eigenvalue laws of a 2×2 Wishart matrix W ~ W₂(k, I): what bounds a covariance from k samples.

With k degrees of freedom the eigenvalues l₁ ≥ l₂ of W have the joint density
∝ (l₁ l₂)^((k−3)/2) e^{−(l₁+l₂)/2} (l₁ − l₂) (Anderson 2003, §13.3). Integrating l₁ out in closed
form leaves one integral over l₂ whose integrand is built from χ² densities and distribution
functions, so every probability here is a 1-D quadrature; k need not be an integer (effective
sample counts are not).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from scipy import optimize, special

# Gauss–Legendre nodes on [−1, 1]; the integrand is smooth, so a few hundred nodes over the bulk of
# the χ² law are exact to ~1e-10 and far cheaper than adaptive quadrature.
_NODES, _WEIGHTS = np.polynomial.legendre.leggauss(400)


def _chi2_cdf(x: np.ndarray | float, k: float) -> np.ndarray:
    return special.gammainc(0.5 * k, 0.5 * np.asarray(x, dtype=float))


def _chi2_pdf(x: np.ndarray, k: float) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    with np.errstate(divide="ignore"):
        log = (0.5 * k - 1.0) * np.log(x) - 0.5 * x - 0.5 * k * math.log(2.0) - special.gammaln(0.5 * k)
    return np.where(x > 0, np.exp(log), 0.0)


def _mass(k: float, lo: float, hi: float) -> float:
    """Unnormalised P(lo ≤ l₂ ≤ l₁ ≤ hi): ∫ χ²_{k−1}(l₂)·[(k−1)(F_{k+1}(hi) − F_{k+1}(l₂)) − l₂(F_{k−1}(hi) − F_{k−1}(l₂))] dl₂."""
    top = k + 14.0 * math.sqrt(2.0 * k) + 40.0  # beyond it the χ² tails are below 1e-20
    a, b = max(lo, 0.0), min(hi, top)
    if b <= a:
        return 0.0
    l2 = 0.5 * (b - a) * _NODES + 0.5 * (b + a)
    up_k1 = 1.0 if math.isinf(hi) else float(_chi2_cdf(hi, k + 1))
    up_km1 = 1.0 if math.isinf(hi) else float(_chi2_cdf(hi, k - 1))
    inner = (k - 1.0) * (up_k1 - _chi2_cdf(l2, k + 1)) - l2 * (up_km1 - _chi2_cdf(l2, k - 1))
    return float(0.5 * (b - a) * np.sum(_WEIGHTS * _chi2_pdf(l2, k - 1) * inner))


@lru_cache(maxsize=512)
def _norm(k: float) -> float:
    return _mass(k, 0.0, math.inf)


def prob_min_eigenvalue_at_least(x: float, k: float) -> float:
    """P(λ_min(W) ≥ x) for W ~ W₂(k, I), k > 2."""
    return min(1.0, max(0.0, _mass(k, max(x, 0.0), math.inf) / _norm(k)))


def prob_max_eigenvalue_at_most(x: float, k: float) -> float:
    """P(λ_max(W) ≤ x) for W ~ W₂(k, I), k > 2."""
    return min(1.0, max(0.0, _mass(k, 0.0, x) / _norm(k)))


@lru_cache(maxsize=512)
def min_eigenvalue_quantile(k: float, beta: float) -> float:
    """q with P(λ_min(W) ≥ q) = 1 − β: Σ ⪯ (k/q)·Σ̂ then holds with probability 1 − β."""
    return float(optimize.brentq(lambda q: prob_min_eigenvalue_at_least(q, k) - (1.0 - beta), 1e-12, k + 10 * math.sqrt(k) + 10, xtol=1e-10 * k))


@lru_cache(maxsize=512)
def max_eigenvalue_quantile(k: float, beta: float) -> float:
    """q with P(λ_max(W) ≤ q) = 1 − β: Σ ⪰ (k/q)·Σ̂ then holds with probability 1 − β."""
    top = 10 * k + 100
    return float(optimize.brentq(lambda q: prob_max_eigenvalue_at_most(q, k) - (1.0 - beta), 1e-9, top, xtol=1e-10 * k))
