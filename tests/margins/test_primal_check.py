"""An independent check of the exact margin: the primal moment problem over many discrete points.

Any distribution on the points (mean 0, second moment ⪯ T·Σc) is in the ambiguity set, so its
violation probability is a lower bound on the worst case. At the exact γ it must not exceed δ (the
exact value is never optimistic); at 0.97·γ it must (the exact value is tight). The points are the
circle of radius γ(1 + 1e-9) inside the box, a grid over the box and the origin; the problem is an
LMI solved by Clarabel.
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import pytest

from gcs_planner.margins import box_binds, margin
from gcs_planner.model import Disturbance


def primal_violation(gamma_m: float, time_s: float, dist: Disturbance, *, n_circle: int = 2880, n_side: int = 41) -> float:
    s = time_s * dist.sigma
    hx, hy = (time_s * r for r in dist.radius_m_s)
    theta = np.linspace(0.0, 2 * np.pi, n_circle, endpoint=False)
    rad = gamma_m * (1 + 1e-9)
    circle = np.column_stack([rad * np.cos(theta), rad * np.sin(theta)])
    circle = circle[(np.abs(circle[:, 0]) <= hx) & (np.abs(circle[:, 1]) <= hy)]
    gx, gy = np.meshgrid(np.linspace(-hx, hx, n_side), np.linspace(-hy, hy, n_side))
    points = np.vstack([circle, np.column_stack([gx.ravel(), gy.ravel()]), [[0.0, 0.0]]])
    outside = np.hypot(points[:, 0], points[:, 1]) > gamma_m
    p = cp.Variable(len(points), nonneg=True)
    second = cp.hstack([p @ (points[:, 0] ** 2), p @ (points[:, 0] * points[:, 1]), p @ (points[:, 1] ** 2)])
    moment = cp.bmat([[second[0], second[1]], [second[1], second[2]]])
    problem = cp.Problem(
        cp.Maximize(cp.sum(p[outside])),
        [cp.sum(p) == 1, points.T @ p == 0, s - moment >> 0],
    )
    problem.solve(solver="CLARABEL")
    assert problem.status == cp.OPTIMAL, problem.status
    return float(problem.value)


def _regime(dist: Disturbance, time_s: float, delta: float) -> str:
    gamma = margin(time_s, delta, dist)
    if not box_binds(time_s, delta, dist):
        return "free"
    corner_m = time_s * float(np.hypot(*dist.radius_m_s))
    return "corner" if gamma >= corner_m * (1 - 1e-9) else "between"


def _case(seed: int, random_disturbance) -> tuple[Disturbance, float, float]:
    """Cases in three regimes by seed % 3: box not binding, margin at the box corner, and in between."""
    rng = np.random.default_rng(seed)
    want = ("free", "corner", "between")[seed % 3]
    while True:
        dist = random_disturbance(rng)
        delta = float(rng.choice([0.01, 0.05, 0.1, 0.2]))
        # Chebyshev meets the box corner near T0; the regimes change around it.
        t0 = float(np.trace(dist.sigma)) / (delta * sum(r * r for r in dist.radius_m_s))
        for time_s in rng.permutation(t0 * np.geomspace(0.05, 20.0, 40)):
            if _regime(dist, float(time_s), delta) == want:
                return dist, float(time_s), delta


@pytest.mark.parametrize("seed", range(15))
def test_exact_margin_is_tight_and_never_optimistic(seed, random_disturbance):
    dist, time_s, delta = _case(seed, random_disturbance)
    gamma = margin(time_s, delta, dist)
    assert primal_violation(gamma, time_s, dist) <= delta * (1 + 1e-5)
    assert primal_violation(0.97 * gamma, time_s, dist) > delta


def test_paper_set3_with_binding_box(set3):
    for time_s, delta in ((1.0, 0.1), (2.0, 0.1), (10.0, 0.01), (20.0, 0.01)):
        gamma = margin(time_s, delta, set3)
        assert primal_violation(gamma, time_s, set3) <= delta * (1 + 1e-5)
        assert primal_violation(0.97 * gamma, time_s, set3) > delta
