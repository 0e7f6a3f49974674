"""The surrogate's route DP compiled (numba): :meth:`RouteEstimator._dp` over index arrays.

The same sums in the same order as the numpy DP, and minima are exact, so the value is the same bit
for bit (tests/assignment/test_surrogate.py); numba because the numpy DP's time went into the overhead
of array calls on 12 × 4 arrays, which a compiled loop does not have. Imported only by estimators that
use it: numba's import and loading its cached machine code cost about half a second once per process.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def route_dp(
    out: np.ndarray,
    legs: np.ndarray,
    back: np.ndarray,
    idx: np.ndarray,
    penalty: np.ndarray,
    start_penalty: np.ndarray,
    end_penalty: np.ndarray,
    state: bool,
) -> float:  # pragma: no cover - compiled; checked against RouteEstimator._dp bit for bit
    """One route's estimate (s).

    Parameters
    ----------
    out : ndarray
        (N, H, S): start → site n, arriving on heading h at airspeed s.
    legs : ndarray
        (N, N, H, H, S): site a → site b, leaving on h_a, arriving on h_b, at airspeed s (the rows the
        route leaves from filled).
    back : ndarray
        (N, H, H_end, S): site n → start (H_end = 1 for a "state" terminal: the start heading).
    idx : ndarray
        The route's site indices, in order (at least one).
    penalty, start_penalty, end_penalty : ndarray
        Time lost changing airspeed s → s' (S, S), from the start speed (S,), back to it (S,).
    state : bool
        A "state" terminal (end on the start speed and heading) rather than a "position" one.
    """
    nh, ns = out.shape[1], out.shape[2]
    cost = np.empty((nh, ns))
    for h in range(nh):
        for s in range(ns):
            cost[h, s] = out[idx[0], h, s] + start_penalty[s]
    through = np.empty((nh, ns))
    for i in range(1, idx.shape[0]):
        leg = legs[idx[i - 1], idx[i]]
        _after_speed_change(cost, penalty, through)
        for hb in range(nh):
            for s in range(ns):
                best = np.inf
                for ha in range(nh):
                    v = through[ha, s] + leg[ha, hb, s]
                    if v < best:
                        best = v
                cost[hb, s] = best
    _after_speed_change(cost, penalty, through)
    home = back[idx[-1]]
    best = np.inf
    for ha in range(nh):
        for s in range(ns):
            if state:
                v = (through[ha, s] + home[ha, 0, s]) + end_penalty[s]
                if v < best:
                    best = v
            else:
                for he in range(home.shape[1]):
                    v = through[ha, s] + home[ha, he, s]
                    if v < best:
                        best = v
    return best


@numba.njit(cache=True, nogil=True)
def _after_speed_change(cost: np.ndarray, penalty: np.ndarray, through: np.ndarray) -> None:  # pragma: no cover - compiled
    """through[h, s'] = min over s of cost[h, s] + penalty[s, s'] (the numpy DP's first reduction)."""
    nh, ns = cost.shape
    for h in range(nh):
        for s2 in range(ns):
            best = np.inf
            for s1 in range(ns):
                v = cost[h, s1] + penalty[s1, s2]
                if v < best:
                    best = v
            through[h, s2] = best
