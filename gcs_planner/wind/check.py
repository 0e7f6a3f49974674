"""Is the wind being flown inside the set a plan was made for? (the live loop's wind trigger)

A plan is sized for a disturbance: its mean μ_p (± M_p), and a deviation second moment
S_p(T) = Σc·(T − τ(1 − e^{−T/τ})) + T²·M_p. The flown wind is *outside* it when the data rule it
out at the estimate's confidence — not when a point estimate merely differs, which noise does all
the time:

- mean: the estimate's mean ellipsoid {μ: (μ − μ̂)(μ − μ̂)ᵀ ⪯ M} and the plan's are separated
  along the line joining their centres (a sufficient test of disjointness: it never fires on
  overlapping sets);
- gusts: the *lower* confidence bound of the accumulated covariance Σ_lo(T) is not ⪯ S_p(T) at some
  T within the horizon (the data show more spread than the plan allowed); the bound rests on the
  lag-1 autocovariance, which white sensor noise does not reach;
- support: more than a share β of the samples lies outside the plan's support box.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum
from typing import Any

import numpy as np

from gcs_planner.errors import InputError
from gcs_planner.model import Disturbance
from gcs_planner.wind.estimate import WindEstimate


class WindCheckStatus(StrEnum):
    """Whether an estimated wind is inside the ambiguity set a plan was made for."""

    INSIDE = "INSIDE"
    OUTSIDE = "OUTSIDE"


@dataclass(frozen=True)
class WindCheck:
    """The verdict, why, and the estimate it rests on (``reasons`` lists every test that fired)."""

    status: WindCheckStatus
    reason: str
    reasons: tuple[str, ...]
    estimate: WindEstimate
    worst_spread_ratio: float  # max over T of λ_max(S_p(T)^-½ Σ_lo(T) S_p(T)^-½); > 1 is outside

    @property
    def outside(self) -> bool:
        return self.status is WindCheckStatus.OUTSIDE

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: ``status``, ``reason``, ``reasons``, ``worst_spread_ratio`` and the estimate's summary."""
        return {
            "status": self.status.value,
            "reason": self.reason,
            "reasons": list(self.reasons),
            "worst_spread_ratio": self.worst_spread_ratio if math.isfinite(self.worst_spread_ratio) else None,
            "estimate": self.estimate.summary(),
        }


def _support_radius(u: np.ndarray, m: np.ndarray) -> float:
    return math.sqrt(max(float(u @ m @ u), 0.0))


GUST_LOWER_BOUNDS = ("lag", "share")


def _spread_ratio(planned: Disturbance, estimate: WindEstimate, horizon_s: float, gust_lower: str) -> tuple[float, float]:
    bound = "lower" if gust_lower == "lag" else "lower-share"
    worst, at = 0.0, 0.0
    for t in np.geomspace(max(estimate.sample_interval_s, 1.0), horizon_s, 24):
        s_p = planned.deviation_second_moment_m2(float(t))
        s_lo = estimate.accumulated_covariance_m2(float(t), bound=bound)
        w, v = np.linalg.eigh(0.5 * (s_p + s_p.T))
        if np.any(w <= 1e-12 * max(float(w.max()), 1e-300)):
            # a plan with no spread along some axis: any spread the data show there is outside
            ratio = math.inf if float(np.trace(s_lo)) > 0 else 0.0
        else:
            root_inv = (v / np.sqrt(w)) @ v.T
            ratio = float(np.linalg.eigvalsh(root_inv @ s_lo @ root_inv).max())
        if ratio > worst:
            worst, at = ratio, float(t)
    return worst, at


def check_wind(
    estimate: WindEstimate,
    planned: Disturbance,
    *,
    horizon_s: float = 600.0,
    samples_outside_share: float | None = None,
    gust_lower: str = "lag",
) -> WindCheck:
    """Whether the wind of ``estimate`` lies outside the ``planned`` disturbance's set.

    Parameters
    ----------
    estimate : from :func:`~gcs_planner.wind.estimate_wind` over the recent window.
    planned : the disturbance the current plan was made for.
    horizon_s : the longest accumulated time the plan's margins cover (its makespan).
    samples_outside_share : the share of samples outside the planned support box, if the caller
        counted it (see :func:`share_outside_support`).
    gust_lower : the gust test's lower bound on the gusts' covariance: "lag" (the lag-1
        autocovariance, blind to white sensor noise; the default) or "share" (the baseline: the fitted
        signal share times Σ̂, which reads yaw noise across the track as gusts; docs/wind.md).
    """
    if not (isinstance(horizon_s, int | float) and math.isfinite(horizon_s) and horizon_s > 0):
        raise InputError(f"horizon_s must be a positive number of seconds, got {horizon_s!r}")
    if gust_lower not in GUST_LOWER_BOUNDS:
        raise InputError(f"gust_lower must be one of {', '.join(GUST_LOWER_BOUNDS)}, got {gust_lower!r}")
    reasons: list[str] = []
    beta = 1.0 - estimate.confidence
    d = estimate.mu - planned.mu
    dist = float(np.hypot(*d))
    if dist > 0:
        u = d / dist
        reach = _support_radius(u, np.array(estimate.mean_uncertainty_m2_s2)) + _support_radius(u, planned.mean_uncertainty)
        if dist > reach:
            reasons.append(
                f"mean wind ({estimate.mean_m_s[0]:.2f}, {estimate.mean_m_s[1]:.2f}) m/s is {dist:.2f} m/s from the "
                f"planned ({planned.mean_m_s[0]:.2f}, {planned.mean_m_s[1]:.2f}) m/s, beyond the {reach:.2f} m/s "
                f"both sets allow at {estimate.confidence:.0%} confidence"
            )
    ratio, at_s = _spread_ratio(planned, estimate, float(horizon_s), gust_lower)
    if ratio > 1.0:
        reasons.append(
            f"gusts: even the {estimate.confidence:.0%} lower bound of the accumulated covariance exceeds the "
            f"planned one {ratio:.2f}× at T = {at_s:.0f} s (τ̂ = {estimate.correlation_time_s:.1f} s)"
        )
    if samples_outside_share is not None and samples_outside_share > beta:
        reasons.append(f"{samples_outside_share:.1%} of the wind samples lie outside the planned support box")
    status = WindCheckStatus.OUTSIDE if reasons else WindCheckStatus.INSIDE
    reason = "; ".join(reasons) if reasons else (
        f"inside the planned set at {estimate.confidence:.0%} confidence (spread ratio {ratio:.2f}, mean offset {dist:.2f} m/s)"
    )
    return WindCheck(status, reason, tuple(reasons), estimate, ratio)


def share_outside_support(wind_en_m_s: np.ndarray, planned: Disturbance) -> float:
    """Share of wind samples outside the planned support box."""
    w = np.asarray(wind_en_m_s, dtype=float).reshape(-1, 2)
    if w.size == 0:
        return 0.0
    lo, hi = np.asarray(planned.support_lo_m_s), np.asarray(planned.support_hi_m_s)
    return float(np.mean(np.any((w < lo) | (w > hi), axis=1)))
