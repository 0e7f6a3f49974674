"""The paper's decoupled baseline: min-max assignment on straight-line distance at top speed (§5.2.1).

The assignment and each UAV's order are chosen with the straight-line tour length divided by the
UAV's top airspeed as the cost (a multiple TSP with the upper level's constraints); the lower level
then flies that assignment as it is. The search is multi-start local search, exhaustive enough for
the paper's 12 sites (its result, [1..6] / [7..12], is what this finds).
"""

from __future__ import annotations

import math
import time

import numpy as np

from gcs_planner.assignment.constraints import Instance, Routes
from gcs_planner.assignment.search import (
    Neighbourhood,
    demand_seed,
    key_better,
    local_search,
    random_assignment,
    regret_insertion,
)


class EuclideanCost:
    """t(m, seq) = |start → P1 → … → PN → start| / v_max,m."""

    def __init__(self, inst: Instance):
        self.inst = inst
        # Points 0..M-1 are the UAVs' starts, then the sites: a route's length is a sum of lookups.
        starts = [v.start_xy_m for v in inst.problem.vehicles]
        pts = np.array([*starts, *(inst.problem.site(s).xy_m for s in inst.site_ids)], dtype=float).reshape(-1, 2)
        self._dist = np.hypot(pts[:, None, 0] - pts[None, :, 0], pts[:, None, 1] - pts[None, :, 1]).tolist()
        self._index = {s: inst.n_vehicles + i for i, s in enumerate(inst.site_ids)}
        self._cache: dict[tuple[int, tuple[str, ...]], float] = {}

    def length_m(self, m: int, seq: tuple[str, ...]) -> float:
        if not seq:
            return 0.0
        idx = [m, *(self._index[s] for s in seq), m]
        d = self._dist
        return float(sum(d[i][j] for i, j in zip(idx[:-1], idx[1:], strict=True)))

    def __call__(self, m: int, seq: tuple[str, ...]) -> float:
        key = (m, seq)
        got = self._cache.get(key)
        if got is None:
            got = self.length_m(m, seq) / self.inst.problem.vehicles[m].speed_bounds_m_s[1]
            self._cache[key] = got
        return got


def euclidean_assignment(
    inst: Instance, rng: np.random.Generator, restarts: int = 12, *, deadline: float | None = None
) -> Routes:
    """The min-max Euclidean assignment (best of several local-search descents).

    ``deadline`` (a ``time.perf_counter()`` value) stops the restarts and the descent in progress;
    the best assignment found so far is returned (the first construction always completes).
    """
    cost = EuclideanCost(inst)
    nb = Neighbourhood(inst)
    seeds: list[Routes] = [regret_insertion(inst, cost)]
    owners = demand_seed(inst)
    if owners is not None:
        seeds.append(owners)
    seeds.extend(random_assignment(inst, rng) for _ in range(restarts))
    best: Routes | None = None
    best_key = (math.inf, math.inf, math.inf)
    for i, seed in enumerate(seeds):
        if i > 0 and deadline is not None and time.perf_counter() >= deadline:
            break
        res = local_search(inst, seed, cost, neighbourhood=nb, deadline=deadline)
        if best is None or key_better(res.key, best_key):
            best, best_key = res.routes, res.key
    assert best is not None
    return tuple(r if inst.fixed[m] is not None else orient_tour(inst, m, r) for m, r in enumerate(best))


def orient_tour(inst: Instance, m: int, seq: tuple[str, ...]) -> tuple[str, ...]:
    """Fly the tour in the direction whose first leg turns least from the start heading.

    Straight-line length cannot tell a tour from its reverse; the decoupled method still knows which
    way the UAV points at the start, and the paper's baseline ([1..6] from a west-heading start) flies
    that way.
    """
    if len(seq) < 2:
        return seq
    veh = inst.problem.vehicles[m]
    start = np.array(veh.start_xy_m, dtype=float)

    def turn(first: str) -> float:
        d = np.array(inst.problem.site(first).xy_m, dtype=float) - start
        ang = math.atan2(d[1], d[0]) - veh.start_heading_rad
        return abs(math.atan2(math.sin(ang), math.cos(ang)))

    return seq if turn(seq[0]) <= turn(seq[-1]) else seq[::-1]
