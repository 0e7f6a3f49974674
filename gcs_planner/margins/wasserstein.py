"""The paper's data-driven baseline (§5.1.3, after Mohajerin Esfahani & Kuhn): a Wasserstein-ball margin.

Draw L samples η_1..η_L of the deviation at accumulated time T (here N(0, T·Σc), seeded), centre a
1-Wasserstein ball of radius ρ = (log(q1/β)/(q2·L))^½ on their empirical law, and require the
CVaR approximation of the chance constraint to hold for every law in the ball:

    sup_{P ∈ W_ρ} CVaR_δ(‖η‖ − γ) ≤ 0
    ⇔ min_{τ, λ ≥ 1, s ≥ 0}  τ + (λ·ρ + (1/L)·Σ s_i)/δ  ≤ 0,   s_i ≥ ‖η_i‖ − γ − τ.

The dual is the finite LP on the right: the loss (‖η‖ − γ − τ)⁺ is 1-Lipschitz, so the inner supremum
of the Wasserstein dual is finite only for λ ≥ 1 and then equals the loss at the sample (support
taken as all of R², as in the reference). γ_W is the smallest γ for which the LP value is ≤ 0, found
by bisection (``solver="lp"``, cvxpy). The LP's value is that of a shifted γ, so the bisection also
has a closed form, γ_W = ρ/δ + CVaR_δ of the empirical ‖η‖ (``solver="closed-form"``, the default,
checked against the LP in the tests).

Each (seed, T) draws its own batch, so γ_W is reproducible but not monotone in T — the paper's point
in Table 11.
"""

from __future__ import annotations

import math

import numpy as np

from gcs_planner.errors import InputError, SolverError
from gcs_planner.margins._registry import register_method
from gcs_planner.model import Disturbance

SOLVERS = ("closed-form", "lp")


def wasserstein_radius(samples: int, beta: float = 0.1, q1: float = 1.0, q2: float = 0.1) -> float:
    """ρ = (log(q1/β)/(q2·L))^½ — 0.876 for the paper's L = 30, β = 0.1, q1 = 1, q2 = 0.1."""
    return math.sqrt(math.log(q1 / beta) / (q2 * samples))


def deviation_samples(time_s: float, disturbance: Disturbance, samples: int, seed: int) -> np.ndarray:
    """L samples of η ~ N(0, T·Σc), one reproducible batch per (seed, T)."""
    t_bits = int(np.float64(time_s).view(np.int64))
    rng = np.random.default_rng([int(seed), abs(t_bits)])
    w, v = np.linalg.eigh(disturbance.sigma * time_s)
    root = (v * np.sqrt(np.clip(w, 0.0, None))) @ v.T
    return rng.standard_normal((samples, 2)) @ root.T


def empirical_cvar(values: np.ndarray, delta: float) -> float:
    """min_τ τ + E[(X − τ)⁺]/δ over the empirical law (attained at one of the samples)."""
    x = np.sort(np.asarray(values, dtype=float))
    cand = x[:, None]
    obj = cand[:, 0] + np.mean(np.maximum(x[None, :] - cand, 0.0), axis=1) / delta
    return float(np.min(obj))


def _lp_value(gamma_m: float, norms: np.ndarray, rho: float, delta: float) -> float:
    import cvxpy as cp

    n = norms.size
    tau, lam, s = cp.Variable(), cp.Variable(), cp.Variable(n)
    cons = [lam >= 1.0, s >= 0.0, s >= norms - gamma_m - tau]
    prob = cp.Problem(cp.Minimize(tau + (lam * rho + cp.sum(s) / n) / delta), cons)
    try:
        prob.solve(solver=cp.CLARABEL)
    except cp.SolverError as exc:
        raise SolverError(f"Wasserstein CVaR LP failed at γ = {gamma_m:g} m: {exc}") from exc
    if prob.status not in ("optimal", "optimal_inaccurate") or prob.value is None:
        raise SolverError(f"Wasserstein CVaR LP ended {prob.status} at γ = {gamma_m:g} m")
    return float(prob.value)


def wasserstein_margin(
    time_s: float,
    delta: float,
    disturbance: Disturbance,
    *,
    seed: int = 0,
    samples: int = 30,
    beta: float = 0.1,
    q1: float = 1.0,
    q2: float = 0.1,
    solver: str = "closed-form",
    tol_m: float = 1e-3,
) -> float:
    """γ_W (m): Wasserstein-ball CVaR margin from ``samples`` seeded draws of η (paper §5.1.3)."""
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise InputError(f"samples (L) must be a positive whole number, got {samples!r}")
    if not (0.0 < beta < 1.0) or q1 <= 0 or q2 <= 0:
        raise InputError(f"need 0 < β < 1 and q1, q2 > 0, got β={beta!r}, q1={q1!r}, q2={q2!r}")
    if solver not in SOLVERS:
        raise InputError(f"solver must be one of {', '.join(SOLVERS)}, got {solver!r}")
    rho = wasserstein_radius(samples, beta, q1, q2)
    norms = np.linalg.norm(deviation_samples(time_s, disturbance, samples, seed), axis=1)
    if solver == "closed-form":
        return rho / delta + empirical_cvar(norms, delta)
    # Bisection as in the paper; the LP value falls by exactly 1 per metre of γ, so hi is safe.
    lo, hi = 0.0, float(norms.max()) + rho / delta + 1.0
    if _lp_value(lo, norms, rho, delta) <= 0.0:
        return 0.0
    while hi - lo > tol_m:
        mid = 0.5 * (lo + hi)
        if _lp_value(mid, norms, rho, delta) <= 0.0:
            hi = mid
        else:
            lo = mid
    return hi


register_method(
    "wasserstein",
    wasserstein_margin,
    summary="paper's §5.1.3 baseline: 1-Wasserstein ball around 30 seeded samples, CVaR, bisection",
)
