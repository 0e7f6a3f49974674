"""The exact worst-case margin for temporally correlated (Gauss–Markov) wind, with an uncertain mean.

The paper's ambiguity set (``exact``) bounds the deviation's second moment by T·Σc: white gusts.
Real gusts have memory; a first-order Gauss–Markov gust of correlation time τ and stationary
covariance Σc/(2τ) — the emulator's, ArduPilot SITL's (SIM_WIND_TC) and what
:mod:`gcs_planner.wind` fits to flight data — accumulates

    Σ(T) = Σc·(T − τ(1 − e^{−T/τ}))  ⪯  T·Σc,

and a mean known only to within (μ − μ̂)(μ − μ̂)ᵀ ⪯ M (an estimate's) adds T²·M. This model takes the
same moment-and-box ambiguity set as ``exact`` with S(T) = Σ(T) + T²·M in place of T·Σc, the support
box T·r as before, and computes its worst case with the same closed form: for τ = 0 and M = 0 it
*is* ``exact``. The exact worst case needs only a bound on the second moment, not a zero mean
(symmetrising keeps the second moment and the violation probability), so the mean term is sound.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from gcs_planner.errors import InputError
from gcs_planner.margins._registry import register_method
from gcs_planner.margins.exact import exact_margin
from gcs_planner.model import Disturbance


def _check(disturbance: Disturbance) -> None:
    tau = disturbance.correlation_time_s
    if not (isinstance(tau, int | float) and math.isfinite(tau) and tau >= 0):
        raise InputError(f"disturbance correlation_time_s must be a finite number of seconds >= 0, got {tau!r}")
    m = disturbance.mean_uncertainty
    if not np.all(np.isfinite(m)) or abs(m[0, 1] - m[1, 0]) > 1e-9 * max(float(np.abs(m).max()), 1e-300):
        raise InputError(f"disturbance mean_uncertainty_m2_s2 must be a finite symmetric matrix, got {disturbance.mean_uncertainty_m2_s2}")
    if np.linalg.eigvalsh(m).min() < -1e-12 * max(float(np.abs(m).max()), 1.0):
        raise InputError(f"disturbance mean_uncertainty_m2_s2 must be positive semi-definite, got {disturbance.mean_uncertainty_m2_s2}")


def correlated_margin(time_s: float, delta: float, disturbance: Disturbance, *, tol_rel: float = 1e-9) -> float:
    """γ (m) for Gauss–Markov gusts of the disturbance's ``correlation_time_s`` and its mean uncertainty.

    Parameters
    ----------
    time_s : accumulated time T since the position was last fixed.
    delta : violation probability δ.
    disturbance : Σc (long-run intensity), τ, M and the support box.
    tol_rel : bisection tolerance where the box binds (as ``exact``).
    """
    _check(disturbance)
    if time_s <= 0.0:
        return 0.0
    if disturbance.correlation_time_s == 0.0 and not np.any(disturbance.mean_uncertainty):
        return exact_margin(time_s, delta, disturbance, tol_rel=tol_rel)  # the paper's white model itself
    s = disturbance.deviation_second_moment_m2(time_s)
    s = 0.5 * (s + s.T)
    # ``exact`` scales its Σc by T: hand it S(T)/T, so its box T·r and its √T scaling stay as they are.
    per_s = s / time_s
    equivalent = replace(
        disturbance,
        covariance_m2_s=((float(per_s[0, 0]), float(per_s[0, 1])), (float(per_s[1, 0]), float(per_s[1, 1]))),
        correlation_time_s=0.0,
        mean_uncertainty_m2_s2=((0.0, 0.0), (0.0, 0.0)),
    )
    return exact_margin(time_s, delta, equivalent, tol_rel=tol_rel)


register_method(
    "correlated",
    correlated_margin,
    summary="exact worst case for Gauss–Markov gusts: Σc·(T − τ(1 − e^{−T/τ})) + T²·M (τ = 0, M = 0: exact)",
)
