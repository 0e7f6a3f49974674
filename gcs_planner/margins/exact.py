"""The exact worst-case margin for the moment-and-box ambiguity set, in closed form.

Ambiguity set for accumulated time T: η ∈ R² with E[η] = 0, E[ηηᵀ] ⪯ S = T·Σc, support in the box
B = [−T·r_x, T·r_x] × [−T·r_y, T·r_y]. We want the smallest γ with sup_P P(‖η‖ > γ) ≤ δ.

Why the worst case is simple (docs/margins.md has the full argument):

1. Symmetrise. P and its reflection −η are both feasible with the same violation probability, so
   their mixture is too; the worst case may be taken symmetric. For a symmetric P, move the mass
   inside the disc ‖η‖ ≤ γ radially to 0 and the mass outside radially onto the circle ‖η‖ = γ: the
   result is still symmetric (mean 0), still in B (B is convex and holds 0), has a smaller second
   moment, and violates as often (in the limit γ⁺). So the worst case is 1 − p at 0 and p on the arcs
   of the circle of radius γ that lie in B.
2. With u the direction of a circle point, the moment condition reads p·γ²·M ⪯ S, M = E[uuᵀ] over
   the allowed directions. The uuᵀ lie on a circle in (M_xx, M_xy); the allowed ones are the arcs in
   the slab m_lo ≤ M_xx ≤ m_hi, m_lo = max(0, 1 − (T r_y/γ)²), m_hi = min(1, (T r_x/γ)²); their convex
   hull is the disc (M ⪰ 0, tr M = 1) cut by the slab. Empty slab: no direction fits and p = 0.
3. With N = p γ² M: maximise t = tr N subject to 0 ⪯ N ⪯ S and m_lo·t ≤ N_xx ≤ m_hi·t. If S itself
   lies in the slab, t* = tr S (Chebyshev). Otherwise the optimum has N_xx = m·t at the violated bound
   m, N = [[m t, c], [c, (1 − m) t]]; the best c is clip(S_xy, ±t√(m(1−m))), and the condition
   det(S − N) ≥ 0 turns out *linear* in t (the t² terms cancel), so t* is a ratio — closed form.
   Then p(γ) = min(1, t*(γ)/γ²).
4. p is non-increasing in γ. If the box does not bind at the Chebyshev value √(tr S/δ) it binds
   nowhere below it, so that value is exact; otherwise bisect p(γ) = δ to 1e-9 relative, keeping the
   upper end, so the result is never below the true margin.
"""

from __future__ import annotations

import math

from gcs_planner.margins._registry import register_method
from gcs_planner.model import Disturbance

# Rescaling by √T rounds; a few ulps up keep the result at or above the true margin.
_ROUND_UP = 1.0 + 8 * 2.0**-52


def _max_trace_on_ray(sxx: float, sxy: float, syy: float, m: float) -> float:
    """max tr N s.t. 0 ⪯ N ⪯ S and N_xx = m·tr N (step 3 of the module docstring)."""
    a = abs(sxy)
    w = math.sqrt(m * (1.0 - m))
    t_cap = min(sxx / m if m > 0.0 else math.inf, syy / (1.0 - m) if m < 1.0 else math.inf)
    if t_cap * w >= a:
        # c can match S_xy exactly, so only the diagonal of S − N limits t.
        return t_cap
    det = max(sxx * syy - sxy * sxy, 0.0)
    denom = sxx * (1.0 - m) + syy * m - 2.0 * a * w
    if denom <= 0.0:
        return t_cap
    return min(t_cap, det / denom)


def _violation(gamma_m: float, sxx: float, sxy: float, syy: float, hx_m: float, hy_m: float) -> float:
    if gamma_m <= 0.0:
        return 1.0
    # Ratios before squares: at very short times γ² and h² underflow while h/γ stays of order one.
    m_hi = min(1.0, (hx_m / gamma_m) ** 2)
    m_lo = max(0.0, 1.0 - (hy_m / gamma_m) ** 2)
    tr = sxx + syy
    if m_lo > m_hi or tr <= 0.0:
        return 0.0
    f = sxx / tr
    if f > m_hi:
        t = _max_trace_on_ray(sxx, sxy, syy, m_hi)
    elif f < m_lo:
        t = _max_trace_on_ray(sxx, sxy, syy, m_lo)
    else:
        t = tr
    return min(1.0, t / gamma_m / gamma_m)


def worst_case_violation(gamma_m: float, time_s: float, disturbance: Disturbance) -> float:
    """sup over the ambiguity set at ``time_s`` of P(‖η‖ ≥ γ); its right limit in γ is sup P(‖η‖ > γ).

    Parameters
    ----------
    gamma_m : float
        Radius γ (m).
    time_s : float
        Accumulated time T (s).
    disturbance : Disturbance
        Wind: mean μ (m/s), intensity Σc (m²/s), support box Λ (m/s).

    Returns
    -------
    float
        The worst-case probability, in [0, 1].
    """
    (sxx, sxy), (_, syy) = disturbance.covariance_m2_s
    rx, ry = disturbance.radius_m_s
    t = max(time_s, 0.0)
    return _violation(gamma_m, t * sxx, t * sxy, t * syy, t * rx, t * ry)


def chebyshev_margin(time_s: float, delta: float, disturbance: Disturbance) -> float:
    """The multivariate Chebyshev value √(T·tr Σc/δ): the box ignored, never below the exact margin.

    Parameters
    ----------
    time_s : float
        Accumulated time T (s) since the last position fix.
    delta : float
        Allowed violation probability δ, in (0, 1).
    disturbance : Disturbance
        Wind: mean μ (m/s), intensity Σc (m²/s), support box Λ (m/s).

    Returns
    -------
    float
        γ in metres.
    """
    (sxx, _), (_, syy) = disturbance.covariance_m2_s
    return math.sqrt(time_s * (sxx + syy) / delta)


def box_binds(time_s: float, delta: float, disturbance: Disturbance) -> bool:
    """Whether the support box changes the margin, i.e. exact < Chebyshev.

    Parameters
    ----------
    time_s : float
        Accumulated time T (s) since the last position fix.
    delta : float
        Allowed violation probability δ, in (0, 1).
    disturbance : Disturbance
        Wind: mean μ (m/s), intensity Σc (m²/s), support box Λ (m/s).

    Returns
    -------
    bool
        True when the box Λ·T binds (the exact margin is below √(T·tr Σc/δ)).
    """
    (sxx, _), (_, syy) = disturbance.covariance_m2_s
    rx, ry = disturbance.radius_m_s
    return not _free_at(chebyshev_margin(time_s, delta, disturbance), time_s * sxx, time_s * syy, time_s * rx, time_s * ry)


def _free_at(gamma_m: float, sxx: float, syy: float, hx_m: float, hy_m: float) -> bool:
    tr = sxx + syy
    if tr <= 0.0 or gamma_m <= 0.0:
        return True
    f = sxx / tr
    return max(0.0, 1.0 - (hy_m / gamma_m) ** 2) <= f <= min(1.0, (hx_m / gamma_m) ** 2)


def exact_margin(time_s: float, delta: float, disturbance: Disturbance, *, tol_rel: float = 1e-9) -> float:
    """The exact moment-and-box margin (closed form, bisection only where the box binds).

    Parameters
    ----------
    time_s : float
        Accumulated time T (s) since the last position fix.
    delta : float
        Allowed violation probability δ, in (0, 1).
    disturbance : Disturbance
        Wind: mean μ (m/s), intensity Σc (m²/s), support box Λ (m/s).
    tol_rel : float
        Relative tolerance of the bisection where the box binds.

    Returns
    -------
    float
        γ in metres: the smallest radius with sup P(‖η‖ > γ) ≤ δ over mean 0, second moment ⪯ T·Σc
        and support in the box T·Λ (paper eq. 74–80).
    """
    if time_s <= 0.0:
        return 0.0
    (sxx, sxy), (_, syy) = disturbance.covariance_m2_s
    rx, ry = disturbance.radius_m_s
    # Work in units of √T metres: the second-moment bound becomes Σc itself and the box √T·r, so
    # nothing under- or overflows however short or long T is. γ = √T · (margin in those units).
    root_t = math.sqrt(time_s)
    hx, hy = root_t * rx, root_t * ry
    tr = sxx + syy
    if tr <= 0.0:
        return 0.0
    g_cheb = math.sqrt(tr / delta)
    if _free_at(g_cheb, sxx, syy, hx, hy):
        return root_t * g_cheb * _ROUND_UP
    # Invariant: p(lo) > δ and the true margin is ≤ hi (p(γ_cheb) ≤ δ; nothing exceeds the box corner).
    lo, hi = 0.0, min(g_cheb, math.hypot(hx, hy))
    while hi - lo > tol_rel * hi:
        mid = 0.5 * (lo + hi)
        if not lo < mid < hi:
            break
        if _violation(mid, sxx, sxy, syy, hx, hy) <= delta:
            hi = mid
        else:
            lo = mid
    return root_t * hi * _ROUND_UP


register_method("exact", exact_margin, summary="exact worst case for mean, second moment and support box")
register_method("chebyshev", chebyshev_margin, summary="multivariate Chebyshev √(T·tr Σc/δ), support ignored")
