"""The paper's grid SDP: the same dual as written in the paper, and optimistic against the exact value."""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import pytest

from gcs_planner.errors import InputError
from gcs_planner.margins import margin, worst_case_violation
from gcs_planner.margins.grid_sdp import _compiled, dual_bound, grid_side
from gcs_planner.model import Disturbance


def paper_dual(gamma_m: float, time_s: float, dist: Disturbance, side: int) -> float:
    """Eq. (101) written out in metres on the grid over Ξ, one constraint per point, nothing shared."""
    hx, hy = (time_s * r for r in dist.radius_m_s)
    points = [(x, y) for x in np.linspace(-hx, hx, side) for y in np.linspace(-hy, hy, side)]
    if side % 2 == 0:
        points.append((0.0, 0.0))
    a, b, c = cp.Variable(), cp.Variable(2), cp.Variable((2, 2), PSD=True)
    cons = []
    for x, y in points:
        eta = np.array([x, y])
        rhs = 1.0 if np.hypot(x, y) >= gamma_m else 0.0
        cons.append(a + eta @ b + cp.quad_form(eta, c) >= rhs)
    problem = cp.Problem(cp.Minimize(a + cp.trace(c @ (time_s * dist.sigma))), cons)
    problem.solve(solver="CLARABEL")
    return float(problem.value)


@pytest.mark.parametrize(("time_s", "gamma_m", "n_grid"), [(10.0, 9.0, 100), (100.0, 30.0, 300), (2.0, 4.0, 200)])
def test_normalised_compiled_dual_equals_the_paper_form(set3, time_s, gamma_m, n_grid):
    got = dual_bound(gamma_m, time_s, set3, n_grid=n_grid)
    want = paper_dual(gamma_m, time_s, set3, grid_side(n_grid))
    assert got == pytest.approx(want, rel=1e-5, abs=1e-7)


@pytest.mark.parametrize(("time_s", "gamma_m"), [(10.0, 9.0), (10.0, 12.0), (60.0, 25.0), (300.0, 50.0)])
def test_grid_dual_never_exceeds_the_true_worst_case(set3, time_s, gamma_m):
    # Remark 3: fewer dual constraints can only lower d̂, so the grid is optimistic.
    for n_grid in (100, 300, 1000):
        assert dual_bound(gamma_m, time_s, set3, n_grid=n_grid) <= worst_case_violation(gamma_m, time_s, set3) + 1e-6


@pytest.mark.parametrize("time_s", [2.0, 10.0, 100.0, 300.0])
def test_grid_margin_is_at_most_exact_plus_tolerance(set3, time_s):
    exact = margin(time_s, 0.1, set3)
    for n_grid in (100, 300):
        assert margin(time_s, 0.1, set3, "grid-sdp", n_grid=n_grid) <= exact + 0.1 + 1e-9


def test_fine_grid_approaches_the_exact_margin(set3):
    exact = margin(100.0, 0.1, set3)
    coarse = margin(100.0, 0.1, set3, "grid-sdp", n_grid=300)
    fine = margin(100.0, 0.1, set3, "grid-sdp", n_grid=4000)
    assert coarse < fine <= exact + 0.1
    assert fine == pytest.approx(exact, rel=0.02)


def test_grid_always_holds_the_origin():
    for side in (10, 11, 32):
        grid = _compiled(side).unit_grid
        assert np.any(np.all(grid == 0.0, axis=1))


def test_bad_options_are_named(set3):
    with pytest.raises(InputError, match="n_grid"):
        margin(10.0, 0.1, set3, "grid-sdp", n_grid=2)
    with pytest.raises(InputError, match="tol_m"):
        margin(10.0, 0.1, set3, "grid-sdp", tol_m=0.0)
    with pytest.raises(InputError, match="no option 'n_grid'"):
        margin(10.0, 0.1, set3, "exact", n_grid=300)


def test_flat_box_is_refused_with_a_pointer_to_exact():
    flat = Disturbance((0.0, 0.0), ((0.5, 0.0), (0.0, 0.5)), (-2.0, 0.0), (2.0, 0.0))
    with pytest.raises(InputError, match="exact method"):
        margin(10.0, 0.1, flat, "grid-sdp")
