"""Neighbourhoods and local search over assignments, for any per-route cost.

A route cost maps (UAV index, sequence) to seconds (math.inf = not flyable). The same machinery
serves the Euclidean baseline (cost = straight-line length / top speed), the turn-aware surrogate
screening, and the construction of seeds. Objective: lexicographic (violation, makespan, Σ t_m).
Moves: relocate (a site to any position of any route, its own included), swap (two sites of
different routes), 2-opt (reverse a stretch of one route), or-opt (move a stretch of 2–3 sites).
On large instances relocations and swaps are limited to each site's nearest neighbours
(a granular neighbourhood), which keeps a pass linear in the number of sites.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np

from gcs_planner.assignment.constraints import Instance, Routes, demand_bound, routes_from_owner, violation

RouteCost = Callable[[int, tuple[str, ...]], float]
Key = tuple[float, float, float]

_FULL_NEIGHBOURHOOD_SITES = 16
_GRANULAR_K = 8


def solution_key(inst: Instance, routes: Routes, cost: RouteCost) -> Key:
    times = [cost(m, r) for m, r in enumerate(routes)]
    over = sum(max(0.0, t - inst.max_duration_s[m]) / max(inst.max_duration_s[m], 1.0) for m, t in enumerate(times) if math.isfinite(t))
    finite = [t for t in times if math.isfinite(t)]
    if len(finite) < len(times):
        return (violation(inst, routes) + over + (len(times) - len(finite)), math.inf, math.inf)
    return (violation(inst, routes) + over, max(times, default=0.0), float(sum(times)))


def key_better(a: Key, b: Key, tol: float = 1e-6) -> bool:
    if a[0] < b[0] - 1e-9:
        return True
    if a[0] > b[0] + 1e-9:
        return False
    if a[1] < b[1] - tol:
        return True
    return abs(a[1] - b[1]) <= tol and a[2] < b[2] - tol


class Neighbourhood:
    """Generates the moves of an assignment; fixed routes are never touched."""

    def __init__(self, inst: Instance):
        self.inst = inst
        free = inst.free_sites
        xy = np.array([inst.problem.site(s).xy_m for s in free], dtype=float).reshape(-1, 2)
        self.granular = len(free) > _FULL_NEIGHBOURHOOD_SITES
        self.near: dict[str, tuple[str, ...]] = {}
        if self.granular:
            d = np.hypot(xy[:, None, 0] - xy[None, :, 0], xy[:, None, 1] - xy[None, :, 1])
            for i, s in enumerate(free):
                order = np.argsort(d[i], kind="stable")
                self.near[s] = tuple(free[j] for j in order[1 : _GRANULAR_K + 1])
        self.servable = {s: tuple(m for m in inst.free_vehicles if inst.can_serve(m, s)) for s in free}

    def moves(self, routes: Routes) -> Iterator[Routes]:
        inst = self.inst
        free_v = inst.free_vehicles
        where = {s: (m, i) for m in free_v for i, s in enumerate(routes[m])}
        # relocate
        for s, (ma, ia) in where.items():
            without = routes[ma][:ia] + routes[ma][ia + 1 :]
            for mb in self.servable[s]:
                base = without if mb == ma else routes[mb]
                for p in self._positions(s, mb, base, routes, where):
                    if mb == ma and p == ia:
                        continue
                    new_b = base[:p] + (s,) + base[p:]
                    yield _replace(routes, {ma: without, mb: new_b} if mb != ma else {ma: new_b})
        # swap
        sites = list(where)
        for a_i, s in enumerate(sites):
            ma, ia = where[s]
            partners = self.near[s] if self.granular else sites[a_i + 1 :]
            for t in partners:
                if t not in where:
                    continue
                mb, ib = where[t]
                if mb == ma or (self.granular and t < s and s in self.near.get(t, ())):
                    continue
                if mb not in self.servable[s] or ma not in self.servable[t]:
                    continue
                ra = routes[ma][:ia] + (t,) + routes[ma][ia + 1 :]
                rb = routes[mb][:ib] + (s,) + routes[mb][ib + 1 :]
                yield _replace(routes, {ma: ra, mb: rb})
        # 2-opt and or-opt inside each route
        for m in free_v:
            r = routes[m]
            n = len(r)
            for i in range(n - 1):
                for j in range(i + 2, n + 1):
                    yield _replace(routes, {m: r[:i] + r[i:j][::-1] + r[j:]})
            for length in (2, 3):
                for i in range(n - length + 1):
                    seg = r[i : i + length]
                    rest = r[:i] + r[i + length :]
                    for p in range(len(rest) + 1):
                        if p != i:
                            yield _replace(routes, {m: rest[:p] + seg + rest[p:]})
                            yield _replace(routes, {m: rest[:p] + seg[::-1] + rest[p:]})

    def _positions(self, s: str, mb: int, base: tuple[str, ...], routes: Routes, where: dict) -> Iterator[int]:
        if not self.granular or len(base) <= 4:
            yield from range(len(base) + 1)
            return
        seen: set[int] = {0, len(base)}
        yield 0
        yield len(base)
        for t in self.near[s]:
            if t in base:
                j = base.index(t)
                for p in (j, j + 1):
                    if p not in seen:
                        seen.add(p)
                        yield p


def _replace(routes: Routes, changes: dict[int, tuple[str, ...]]) -> Routes:
    return tuple(changes.get(m, r) for m, r in enumerate(routes))


@dataclass
class LocalSearchResult:
    routes: Routes
    key: Key
    iterations: int


def local_search(
    inst: Instance,
    routes: Routes,
    cost: RouteCost,
    *,
    neighbourhood: Neighbourhood | None = None,
    max_iterations: int = 500,
) -> LocalSearchResult:
    """Best-improvement descent on (violation, makespan, Σ t_m) until no move improves."""
    nb = neighbourhood or Neighbourhood(inst)
    best, best_key = routes, solution_key(inst, routes, cost)
    it = 0
    while it < max_iterations:
        it += 1
        cand, cand_key = best, best_key
        for move in nb.moves(best):
            k = solution_key(inst, move, cost)
            if key_better(k, cand_key):
                cand, cand_key = move, k
        if cand is best:
            break
        best, best_key = cand, cand_key
    return LocalSearchResult(best, best_key, it)


def nearest_neighbour_order(inst: Instance, m: int, sites: tuple[str, ...]) -> tuple[str, ...]:
    """A starting order for ``sites``: greedy nearest neighbour from the UAV's start."""
    left = list(sites)
    here = np.array(inst.problem.vehicles[m].start_xy_m, dtype=float)
    out: list[str] = []
    while left:
        d = [float(np.hypot(*(np.array(inst.problem.site(s).xy_m) - here))) for s in left]
        j = int(np.argmin(d))
        out.append(left.pop(j))
        here = np.array(inst.problem.site(out[-1]).xy_m, dtype=float)
    return tuple(out)


def demand_seed(inst: Instance) -> Routes | None:
    """A start that meets the demand rule: each site with the UAV of best λ·V, in nearest-neighbour order.

    None when the rule does not single out owners (no V_min, or no best owner is needed).
    """
    bound = demand_bound(inst)
    if not bound.owner:
        return None
    owner = routes_from_owner(inst, bound.owner)
    return tuple(r if inst.fixed[m] is not None else nearest_neighbour_order(inst, m, r) for m, r in enumerate(owner))


def regret_insertion(inst: Instance, cost: RouteCost, order: list[str] | None = None) -> Routes:
    """Insert sites one by one, the one with the largest regret first, each at its best place.

    The place is judged by the solution's (makespan, Σ t) after insertion, so the construction
    balances the UAVs; regret = cost of the second-best UAV minus the best one's.
    """
    routes: list[tuple[str, ...]] = [r if r is not None else () for r in inst.fixed]
    left = list(order if order is not None else inst.free_sites)
    count: dict[tuple[int, str], int] = {}
    for m, r in enumerate(routes):
        for s in r:
            k = (m, inst.site_types[inst.site_index(s)])
            count[k] = count.get(k, 0) + 1
    while left:
        best_pick: tuple[float, str, int, tuple[str, ...]] | None = None
        for s in left:
            typ = inst.site_types[inst.site_index(s)]
            per_vehicle: list[tuple[float, float, int, tuple[str, ...]]] = []
            for m in inst.free_vehicles:
                if count.get((m, typ), 0) >= inst.cap(m, typ):
                    continue
                times = [cost(j, r) for j, r in enumerate(routes)]
                best_m: tuple[float, float, tuple[str, ...]] | None = None
                for p in range(len(routes[m]) + 1):
                    r = routes[m][:p] + (s,) + routes[m][p:]
                    t = cost(m, r)
                    mk = max([t, *(times[j] for j in range(len(routes)) if j != m)])
                    tot = sum(times) - times[m] + t
                    if best_m is None or (mk, tot) < best_m[:2]:
                        best_m = (mk, tot, r)
                if best_m is not None:
                    per_vehicle.append((best_m[0], best_m[1], m, best_m[2]))
            if not per_vehicle:
                continue
            per_vehicle.sort(key=lambda e: (e[0], e[1]))
            regret = (per_vehicle[1][0] - per_vehicle[0][0]) if len(per_vehicle) > 1 else math.inf
            if best_pick is None or regret > best_pick[0]:
                best_pick = (regret, s, per_vehicle[0][2], per_vehicle[0][3])
        if best_pick is None:
            break  # capacities exhausted; the caller's constraint check will say so
        _, s, m, r = best_pick
        routes[m] = r
        left.remove(s)
        k = (m, inst.site_types[inst.site_index(s)])
        count[k] = count.get(k, 0) + 1
    if left:
        # Park what could not be placed on the first UAV that can serve it; the violation measure
        # then steers the local search back to admissible assignments.
        for s in left:
            for m in inst.free_vehicles:
                if inst.can_serve(m, s):
                    routes[m] = routes[m] + (s,)
                    break
    return tuple(routes)


def random_assignment(inst: Instance, rng: np.random.Generator) -> Routes:
    routes: list[list[str]] = [list(r) if r is not None else [] for r in inst.fixed]
    for s in rng.permutation(np.array(inst.free_sites, dtype=object)):
        options = [m for m in inst.free_vehicles if inst.can_serve(m, str(s))]
        routes[options[int(rng.integers(len(options)))]].append(str(s))
    return tuple(tuple(r) for r in routes)
