"""A margin that also uses that the wind's per-step deviations are independent and bounded.

The moment margin (``exact``) holds for *every* η with mean 0, second moment ⪯ T·Σc and support in
the box T·Λ — including a two-point law that puts all its mass on the circle. But η is not arbitrary:
it is a sum of many independent steps (paper eq. 70), η = Σ_j X_j with X_j = Δt_j·(ξ_j − μ). Such sums
concentrate. Assumptions of this model (the ambiguity set it is robust over):

A1. The deviation ξ_j − μ is constant over step j and independent across steps (white in time).
A2. It has mean 0 and covariance Σc/Δt_j, so Cov(X_j) = Δt_j·Σc and Σ_j Cov(X_j) = T·Σc.
A3. It lies in the support box Λ − μ, and every step is at most ``step_s`` long. Then for every unit
    direction u, ⟨u, X_j⟩ ≤ Δt_j·c_u ≤ step_s·c_u with c_u = Σ_i max(u_i·(lo_i − μ_i), u_i·(hi_i − μ_i)).

Bound. Take N ≥ 3 evenly spaced directions u_k; for every vector η, max_k ⟨u_k, η⟩ ≥ ‖η‖·cos(π/N).
Hence P(‖η‖ > γ) ≤ Σ_k P(⟨u_k, η⟩ ≥ γ·cos(π/N)), and each term is a sum of independent, zero-mean
scalars bounded above by b_k = min(step_s, T)·c_{u_k} with total variance v_k = T·u_kᵀΣc u_k, so
Bennett's inequality (1962) gives

    P(⟨u_k, η⟩ ≥ s) ≤ exp(−(v_k/b_k²)·h(b_k·s/v_k)),   h(x) = (1 + x)·ln(1 + x) − x.

Every N gives a valid bound, so does their minimum; ‖η‖ ≤ T·‖r‖ always (eq. 80); and every law of
this model is also in the moment ambiguity set, so the moment margin is a valid bound too. The
margin is the smallest γ at which the best of these bounds is ≤ δ.

It also holds for Gaussian steps (unbounded): their projections are exactly Gaussian, with tail
≤ exp(−s²/2v), which Bennett's bound dominates for any b ≥ 0. It does *not* hold for temporally
correlated wind (A1), and it depends on the step length through A3 — a longer step is a bigger,
rarer jump. The larger the step, the larger the margin; ``step_s`` must be at least the plan's
largest step (Monte Carlo reports the plan's ``max_step_s``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from gcs_planner.errors import InputError
from gcs_planner.margins._registry import register_method
from gcs_planner.margins.exact import exact_margin
from gcs_planner.model import Disturbance

DEFAULT_STEP_S = 5.0
DEFAULT_DIRECTIONS: tuple[int, ...] = (6, 8, 12, 16, 24, 32, 48, 64)


def _bennett_log_tail(s: float, v: np.ndarray, b: np.ndarray) -> np.ndarray:
    """log of Bennett's bound on P(S ≥ s) per direction (−inf where S ≥ s is impossible)."""
    out = np.full(v.shape, -np.inf)
    live = (v > 0) & (b > 0) & (s < np.inf)
    x = b[live] * s / v[live]
    out[live] = -(v[live] / b[live] ** 2) * ((1.0 + x) * np.log1p(x) - x)
    # b ≤ 0: the projection can never be positive, so only s ≤ 0 is possible.
    out[(v > 0) & (b <= 0)] = 0.0 if s <= 0 else -np.inf
    return out


def _polygon_log_bound(gamma_m: float, n: int, v: np.ndarray, b: np.ndarray) -> float:
    s = gamma_m * math.cos(math.pi / n)
    logs = _bennett_log_tail(s, v, b)
    top = float(np.max(logs))
    if top == -np.inf:
        return -math.inf
    return top + math.log(float(np.sum(np.exp(logs - top))))


def _directions(n: int) -> np.ndarray:
    theta = 2.0 * math.pi * np.arange(n) / n
    return np.stack([np.cos(theta), np.sin(theta)], axis=1)


def _projection_moments(
    n: int, time_s: float, disturbance: Disturbance, step_s: float
) -> tuple[np.ndarray, np.ndarray]:
    u = _directions(n)
    sigma = disturbance.sigma
    v = time_s * np.einsum("ki,ij,kj->k", u, sigma, u)
    lo = np.asarray(disturbance.support_lo_m_s) - disturbance.mu
    hi = np.asarray(disturbance.support_hi_m_s) - disturbance.mu
    c = np.sum(np.maximum(u * lo[None, :], u * hi[None, :]), axis=1)
    return np.clip(v, 0.0, None), min(step_s, time_s) * c


def independent_violation_bound(
    gamma_m: float,
    time_s: float,
    disturbance: Disturbance,
    *,
    step_s: float = DEFAULT_STEP_S,
    directions: int = 16,
) -> float:
    """The polygon–Bennett bound on P(‖η‖ > γ) for one number of directions (≥ 3)."""
    if directions < 3:
        raise InputError(f"directions must be at least 3, got {directions}")
    v, b = _projection_moments(directions, time_s, disturbance, step_s)
    return min(1.0, math.exp(_polygon_log_bound(gamma_m, directions, v, b)))


def independent_margin(
    time_s: float,
    delta: float,
    disturbance: Disturbance,
    *,
    step_s: float = DEFAULT_STEP_S,
    directions: tuple[int, ...] = DEFAULT_DIRECTIONS,
    with_moment: bool = True,
    tol_m: float = 1e-6,
) -> float:
    """γ (m) valid for independent, bounded per-step deviations over steps of at most ``step_s``.

    ``with_moment=False`` returns the concentration bound alone (never combined with the moment
    margin), to show where it is the smaller one.
    """
    if not (isinstance(step_s, int | float) and math.isfinite(step_s) and step_s > 0):
        raise InputError(
            f"step_s (longest step of the plan's grid) must be a positive number of seconds, got {step_s!r}"
        )
    if not directions or any(int(n) < 3 for n in directions):
        raise InputError(f"directions must be counts of at least 3, got {directions!r}")
    rx, ry = disturbance.radius_m_s
    # ‖η‖ ≤ T·‖r‖ for every admissible path (eq. 80), so nothing beyond it is ever needed.
    best = time_s * math.hypot(rx, ry)
    if with_moment:
        best = min(best, exact_margin(time_s, delta, disturbance))
    log_delta = math.log(delta)
    for n in directions:
        n = int(n)
        v, b = _projection_moments(n, time_s, disturbance, step_s)
        if not np.any(v > 0):
            return 0.0

        def excess(g: float, n: int = n, v: np.ndarray = v, b: np.ndarray = b) -> float:
            return _polygon_log_bound(g, n, v, b) - log_delta

        if excess(best) > 0:
            continue  # this N cannot beat what we have
        lo = 0.0
        if excess(lo) <= 0:
            return 0.0
        from scipy.optimize import brentq  # deferred: SciPy's ~1 s off the CLI's start

        best = float(brentq(excess, lo, best, xtol=tol_m))
        # brentq's root may sit a hair below the crossing; step up until the bound holds.
        while excess(best) > 0:
            best += tol_m
    return best


def independent_step_bound(options: Mapping[str, Any]) -> float | None:
    """Assumption A3: every step of the grid at most ``step_s`` (s); None if ``step_s`` is malformed."""
    step = options.get("step_s", DEFAULT_STEP_S)
    if isinstance(step, bool) or not isinstance(step, int | float) or not math.isfinite(step) or step <= 0:
        return None
    return float(step)


register_method(
    "independent",
    independent_margin,
    summary="independent, bounded per-step wind (Bennett bound over a polygon of directions); needs step_s",
    step_bound=independent_step_bound,
)
