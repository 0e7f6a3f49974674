"""The paper's margin (§3.2.5): dual SDP (101) on a grid over the support box, bisection on γ.

Kept as the baseline the exact method is measured against. Dropping the dual constraints between grid
points enlarges the dual feasible set, so d̂(γ) under-estimates the worst-case violation probability
and the resulting γ is *below* the true margin (optimistic, i.e. unsafe); docs/margins.md measures by
how much.

The SDP is written in box-normalised coordinates u ∈ [−1, 1]², η = diag(T·r)·u, where the grid is
the same for every disturbance and every T. Only the objective weights (the normalised second-moment
bound) and the 0/1 right-hand sides (which grid points lie outside the circle of radius γ) change, so
both are cvxpy Parameters and the problem is compiled once per grid size (DPP).
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, field
from functools import lru_cache

import cvxpy as cp
import numpy as np

from gcs_planner.errors import InputError, SolverError
from gcs_planner.margins._registry import register_method
from gcs_planner.model import Disturbance


@dataclass(frozen=True)
class _GridSdp:
    problem: cp.Problem
    weights: cp.Parameter  # [S̃xx, 2 S̃xy, S̃yy], S̃ = diag(1/h) S diag(1/h)
    outside: cp.Parameter  # 1.0 where the grid point is at or beyond γ, else 0.0
    unit_grid: np.ndarray  # (n, 2) points of [−1, 1]²
    lock: threading.Lock = field(default_factory=threading.Lock, compare=False, repr=False)


def grid_side(n_grid: int) -> int:
    """Points per axis of the square grid with at least ``n_grid`` points (the origin is always added)."""
    return max(2, math.ceil(math.sqrt(n_grid)))


@lru_cache(maxsize=16)
def _compiled(side: int) -> _GridSdp:
    axis = np.linspace(-1.0, 1.0, side)
    unit_grid = np.column_stack([g.ravel() for g in np.meshgrid(axis, axis, indexing="ij")])
    if side % 2 == 0:
        # An even grid misses 0. Once T·Σc is small against the grid spacing no distribution on the
        # grid has a small enough second moment: the discrete primal is infeasible, the dual unbounded.
        unit_grid = np.vstack([unit_grid, [0.0, 0.0]])
    ux, uy = unit_grid[:, 0], unit_grid[:, 1]
    quad = np.column_stack([ux * ux, 2.0 * ux * uy, uy * uy])

    a = cp.Variable()
    b = cp.Variable(2)
    c = cp.Variable((2, 2), PSD=True)
    c3 = cp.hstack([c[0, 0], c[0, 1], c[1, 1]])
    weights = cp.Parameter(3)
    outside = cp.Parameter(len(unit_grid))
    value_at_points = a + unit_grid @ b + quad @ c3
    problem = cp.Problem(cp.Minimize(a + weights @ c3), [value_at_points >= outside])
    return _GridSdp(problem, weights, outside, unit_grid)


def dual_bound(gamma_m: float, time_s: float, disturbance: Disturbance, *, n_grid: int = 300, solver: str = "CLARABEL") -> float:
    """d̂(γ) of the paper's eq. (101): the grid's estimate of the worst-case violation probability."""
    sdp, norms, weights = _setup(time_s, disturbance, n_grid)
    return _solve(sdp, weights, (norms >= gamma_m).astype(float), solver)


def _setup(time_s: float, disturbance: Disturbance, n_grid: int) -> tuple[_GridSdp, np.ndarray, np.ndarray]:
    if not isinstance(n_grid, int) or n_grid < 4:
        raise InputError(f"grid-sdp option n_grid must be an integer ≥ 4, got {n_grid!r}")
    rx, ry = disturbance.radius_m_s
    hx, hy = time_s * rx, time_s * ry
    if hx <= 0.0 or hy <= 0.0:
        raise InputError(
            "grid-sdp needs a support box of positive width on both axes "
            f"(half-widths per second {rx:g}, {ry:g} m/s); the exact method handles flat boxes"
        )
    (sxx, sxy), (_, syy) = disturbance.covariance_m2_s
    weights = np.array([sxx * time_s / hx**2, 2.0 * sxy * time_s / (hx * hy), syy * time_s / hy**2])
    sdp = _compiled(grid_side(n_grid))
    norms = np.hypot(hx * sdp.unit_grid[:, 0], hy * sdp.unit_grid[:, 1])
    return sdp, norms, weights


def _solve(sdp: _GridSdp, weights: np.ndarray, outside: np.ndarray, solver: str) -> float:
    if not outside.any():
        return 0.0
    with sdp.lock:  # the compiled problem's parameters and answer are shared by every thread
        sdp.weights.value = weights
        sdp.outside.value = outside
        try:
            sdp.problem.solve(solver=solver)
        except cp.error.SolverError as exc:
            raise SolverError(f"grid-sdp: {solver} failed on the dual SDP: {exc}") from exc
        if sdp.problem.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or sdp.problem.value is None:
            # The dual is always feasible (a = 1, b = 0, C = 0), so anything else is a broken solve.
            raise SolverError(f"grid-sdp: {solver} returned status {sdp.problem.status!r} on the dual SDP")
        return float(sdp.problem.value)


def grid_sdp_margin(
    time_s: float,
    delta: float,
    disturbance: Disturbance,
    *,
    n_grid: int = 300,
    tol_m: float = 0.1,
    solver: str = "CLARABEL",
) -> float:
    """The paper's grid-discretised dual SDP with bisection on [0, R_max] to ``tol_m``, taking γ_max."""
    if not (isinstance(tol_m, int | float) and tol_m > 0 and math.isfinite(tol_m)):
        raise InputError(f"grid-sdp option tol_m must be a positive number of metres, got {tol_m!r}")
    sdp, norms, weights = _setup(time_s, disturbance, n_grid)
    # The outside set is {j : ‖η_j‖ ≥ γ}, fixed by how many of the sorted norms reach γ; cache by count.
    sorted_norms = np.sort(norms)
    seen: dict[int, float] = {}
    lo, hi = 0.0, float(sorted_norms[-1])
    while hi - lo >= tol_m:
        mid = 0.5 * (lo + hi)
        first_out = int(np.searchsorted(sorted_norms, mid, side="left"))
        if first_out not in seen:
            seen[first_out] = _solve(sdp, weights, (norms >= mid).astype(float), solver)
        if seen[first_out] <= delta:
            hi = mid
        else:
            lo = mid
    return hi


register_method("grid-sdp", grid_sdp_margin, summary="the paper's dual SDP on a grid (cvxpy + Clarabel), bisection to 0.1 m")
