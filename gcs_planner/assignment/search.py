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
import time
from collections.abc import Callable, Container, Iterator
from dataclasses import dataclass

import numpy as np

from gcs_planner.assignment.constraints import (
    DEMAND_TOL,
    Instance,
    Routes,
    demand_bound,
    route_static,
    routes_from_owner,
)

RouteCost = Callable[[int, tuple[str, ...]], float]
Key = tuple[float, float, float]

_FULL_NEIGHBOURHOOD_SITES = 16
_GRANULAR_K = 8


class RouteParts:
    """The per-route pieces of a solution's key, cached per (UAV, sequence), so a move that changes
    one or two routes is scored from those alone (the local search's inner loop)."""

    def __init__(self, inst: Instance, cost: RouteCost):
        self.inst = inst
        self.cost = cost
        self._cache: dict[tuple[int, tuple[str, ...]], tuple[float, float, float, float]] = {}
        self.value_scale = max(1.0, float(inst.value.max(initial=1.0)))

    def __call__(self, m: int, seq: tuple[str, ...]) -> tuple[float, float, float, float]:
        """(time s, capacity violation, demand fulfilled, endurance overrun fraction) of one route."""
        key = (m, seq)
        got = self._cache.get(key)
        if got is None:
            inst = self.inst
            t = self.cost(m, seq)
            over = max(0.0, t - inst.max_duration_s[m]) / max(inst.max_duration_s[m], 1.0) if math.isfinite(t) else 0.0
            cap, dem = route_static(inst, m, seq)
            got = (t, cap, dem, over)
            self._cache[key] = got
        return got

    def key(self, parts: list[tuple[float, float, float, float]]) -> Key:
        inst = self.inst
        cap = sum(p[1] for p in parts)
        short = inst.required_demand - sum(p[2] for p in parts)
        viol = cap + (short / self.value_scale if short > DEMAND_TOL else 0.0) + sum(p[3] for p in parts)
        times = [p[0] for p in parts]
        n_inf = sum(1 for t in times if not math.isfinite(t))
        if n_inf:
            return (viol + n_inf, math.inf, math.inf)
        return (viol, max(times, default=0.0), float(sum(times)))


def solution_key(inst: Instance, routes: Routes, cost: RouteCost) -> Key:
    parts = RouteParts(inst, cost)
    return parts.key([parts(m, r) for m, r in enumerate(routes)])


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
        """Every neighbour of ``routes`` as a whole solution."""
        for change in self.changes(routes):
            yield with_changes(routes, change)

    def changes(
        self,
        routes: Routes,
        *,
        critical: int = -1,
        active: frozenset[int] | None = None,
        focus: frozenset[int] | None = None,
        skip_critical: bool = False,
    ) -> Iterator[dict[int, tuple[str, ...]]]:
        """Every neighbour of ``routes`` as the routes it changes {UAV index: new route}.

        With ``critical`` (the UAV flying the makespan) on a granular neighbourhood, the moves that
        change its route come first: a first-improvement descent then finds a shorter makespan
        after a small share of the pass. With ``active``, only the moves that change one of those
        routes (or the critical one) are given; with ``focus``, only those that change one of the
        ``focus`` routes; with ``skip_critical``, none of the critical route's.
        """
        if self.granular and critical >= 0:
            if not skip_critical:
                yield from self._changes(routes, frozenset((critical,)), also=focus)
            scope = focus if focus is not None else active
            rest = scope - {critical} if scope is not None else None
            if rest is None or rest:
                yield from self._changes(routes, rest, avoid=critical)
            return
        yield from self._changes(routes, active)

    def _changes(
        self,
        routes: Routes,
        involving: frozenset[int] | None = None,
        avoid: int = -1,
        also: frozenset[int] | None = None,
    ) -> Iterator[dict[int, tuple[str, ...]]]:
        """The moves in a fixed order; only those changing a route of ``involving`` (None: any), one
        of ``also`` too (None: any), and not the route ``avoid`` — a filter that keeps the order of
        the whole neighbourhood."""
        inst = self.inst
        free_v = inst.free_vehicles
        where = {s: (m, i) for m in free_v for i, s in enumerate(routes[m])}

        def wanted(ma: int, mb: int) -> bool:
            return _wanted(ma, mb, involving, avoid, also)

        # relocate
        for s, (ma, ia) in where.items():
            without = routes[ma][:ia] + routes[ma][ia + 1 :]
            for mb in self.servable[s]:
                if not wanted(ma, mb):
                    continue
                base = without if mb == ma else routes[mb]
                for p in self._positions(s, mb, base, routes, where):
                    if mb == ma and p == ia:
                        continue
                    new_b = base[:p] + (s,) + base[p:]
                    yield {ma: without, mb: new_b} if mb != ma else {ma: new_b}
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
                if mb not in self.servable[s] or ma not in self.servable[t] or not wanted(ma, mb):
                    continue
                ra = routes[ma][:ia] + (t,) + routes[ma][ia + 1 :]
                rb = routes[mb][:ib] + (s,) + routes[mb][ib + 1 :]
                yield {ma: ra, mb: rb}
        # 2-opt and or-opt inside each route
        for m in free_v:
            if not wanted(m, m):
                continue
            r = routes[m]
            n = len(r)
            for i in range(n - 1):
                for j in range(i + 2, n + 1):
                    yield {m: r[:i] + r[i:j][::-1] + r[j:]}
            for length in (2, 3):
                for i in range(n - length + 1):
                    seg = r[i : i + length]
                    rest = r[:i] + r[i + length :]
                    for p in range(len(rest) + 1):
                        if p != i:
                            yield {m: rest[:p] + seg + rest[p:]}
                            yield {m: rest[:p] + seg[::-1] + rest[p:]}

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


def _wanted(ma: int, mb: int, involving: frozenset[int] | None, avoid: int, also: frozenset[int] | None) -> bool:
    """Whether a move changing routes ma and mb passes :meth:`Neighbourhood._changes`' filter."""
    if ma == avoid or mb == avoid:
        return False
    if also is not None and ma not in also and mb not in also:
        return False
    return involving is None or ma in involving or mb in involving


def with_changes(routes: Routes, changes: dict[int, tuple[str, ...]]) -> Routes:
    """``routes`` with the routes a move changes ({UAV index: new route}) put in."""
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
    deadline: float | None = None,
    active: frozenset[int] | None = None,
) -> LocalSearchResult:
    """Best-improvement descent on (violation, makespan, Σ t_m) until no move improves.

    A move is scored from the one or two routes it changes (:class:`RouteParts`), not the whole
    solution, which keeps a pass over 10 000 moves of a 96-site case well under a second. On granular
    (large) neighbourhoods the descent takes the first improving move instead of the best: a pass
    there is the expensive part, and the first improvement is found after a small share of it.
    ``deadline`` (a ``time.perf_counter()`` value) ends the descent early with the best so far.
    ``active`` (UAV indices) limits the moves to those changing one of these routes, the makespan
    UAV's or a route the descent has changed: from a solution that differs from a local optimum in
    a few routes (a perturbation's repair), the moves among the others were tried already.
    """
    nb = neighbourhood or Neighbourhood(inst)
    rp = RouteParts(inst, cost)
    current = routes
    state = _Totals(rp, [rp(m, r) for m, r in enumerate(current)])
    # A focused descent (``active``) on a granular neighbourhood, after a move that left the makespan
    # route alone, looks first at the moves that change a route that move changed (the others were
    # scanned without improvement, and stay so while the makespan route and the next longest do);
    # only when none improves is the rest scanned again. Rescanning the makespan route's ~700 moves
    # and the tie-breaks around them on every iteration was most of a repair's descent at 96 sites.
    # (A heuristic: a demand rule could make a skipped move improving; the full scan before the
    # descent stops sees every move but the makespan route's known ones.)
    clean: tuple[int, tuple[str, ...], list[float]] | None = None
    stale: frozenset[int] = frozenset()
    it = 0
    while it < max_iterations and (deadline is None or time.perf_counter() < deadline):
        it += 1
        critical = state.critical
        scope = active | {critical} if active is not None else None
        known = clean is not None and clean[:2] == (critical, current[critical]) and _no_lower(state.runners_up(), clean[2])
        best_change = _first_or_best(nb, state, rp, nb.changes(current, critical=critical, active=scope, focus=stale if known else None))
        if best_change is None and known:
            best_change = _first_or_best(nb, state, rp, nb.changes(current, critical=critical, active=scope, skip_critical=True))
        if best_change is None:
            break
        if active is not None:
            clean = None if critical in best_change else (critical, current[critical], state.runners_up())
            active = active | best_change.keys()
            stale = frozenset(best_change)
        current = with_changes(current, best_change)
        parts = list(state.parts)
        for m, r in best_change.items():
            parts[m] = rp(m, r)
        state = _Totals(rp, parts)
    return LocalSearchResult(current, state.key, it)


def _first_or_best(
    nb: Neighbourhood, state: _Totals, rp: RouteParts, changes: Iterator[dict[int, tuple[str, ...]]]
) -> dict[int, tuple[str, ...]] | None:
    """The improving move a descent takes: the first on a granular neighbourhood, else the best."""
    best_change: dict[int, tuple[str, ...]] | None = None
    best_key = state.key
    for change in changes:
        k = state.key_after({m: rp(m, r) for m, r in change.items()})
        if key_better(k, best_key):
            best_change, best_key = change, k
            if nb.granular:
                break
    return best_change


def _no_lower(now: list[float], then: list[float]) -> bool:
    return len(now) == len(then) and all(a >= b for a, b in zip(now, then, strict=True))


def scored_changes(
    inst: Instance, routes: Routes, cost: RouteCost, nb: Neighbourhood, *, critical_only: bool = False
) -> Iterator[tuple[Key, bool, dict[int, tuple[str, ...]]]]:
    """Every neighbour of ``routes`` with its key and whether it is admissible (capacity, V_min).

    Each is scored from the one or two routes it changes, as in :func:`local_search`: at 96 sites
    scoring every neighbour as a whole solution (16 routes, a demand count each) was 48 s of a
    descent's ranking (profiled), against the solves it chose between. With ``critical_only`` only
    the moves that change the route of the UAV flying the makespan (on ``cost``) are given: no other
    move can shorten the makespan.

    Parameters
    ----------
    inst : Instance
        The flattened problem.
    routes : tuple of tuple of str
        The solution whose neighbours are wanted, one route per UAV.
    cost : callable
        Route time (s) of (UAV index, sequence); ``math.inf`` = not flyable.
    nb : Neighbourhood
        The moves (full or granular).
    critical_only : bool
        Only the moves that change the makespan UAV's route.

    Yields
    ------
    tuple
        (key (violation, makespan s, Σ t s), admissible, the routes it changes {UAV index: route}), in
        the neighbourhood's order.
    """
    rp = RouteParts(inst, cost)
    state = _Totals(rp, [rp(m, r) for m, r in enumerate(routes)])
    critical = state.critical
    for change in nb.changes(routes, critical=critical):
        if critical_only and critical not in change:
            continue
        parts = {m: rp(m, r) for m, r in change.items()}
        yield state.key_after(parts), state.admissible_after(parts), change


def ranked_head(
    routes: Routes,
    scored: list[tuple[Key, dict[int, tuple[str, ...]]]],
    seen: Container[Routes],
    want: int,
) -> list[tuple[Key, Routes]]:
    """The distinct neighbours not in ``seen``, sorted by (key, routes), at least the first ``want``.

    ``scored`` holds (key, change) for neighbours of ``routes`` (:func:`scored_changes`). Sorting by key
    first and building whole solutions only in that order, until ``want`` are found, gives the head of
    the full list without building every neighbour: at 96 sites thousands, of which a descent solves 16.
    Ties on the key are ordered by their routes, as the full sort does.
    """
    order = sorted(scored, key=lambda e: e[0])
    out: list[tuple[Key, Routes]] = []
    taken: set[Routes] = set()
    i = 0
    while i < len(order) and len(out) < want:
        j = i
        while j < len(order) and order[j][0] == order[i][0]:
            j += 1
        tied = []
        for key, change in order[i:j]:
            move = with_changes(routes, change)
            if move not in seen and move not in taken:
                taken.add(move)
                tied.append((key, move))
        out.extend(sorted(tied, key=lambda e: e[1]))
        i = j
    return out


class _Totals:
    """A solution's summed key components, so a move is scored in O(routes it changes)."""

    def __init__(self, rp: RouteParts, parts: list[tuple[float, float, float, float]]):
        self.rp = rp
        self.parts = parts
        self.cap = sum(p[1] for p in parts)
        self.dem = sum(p[2] for p in parts)
        self.over = sum(p[3] for p in parts)
        self.t_sum = sum(p[0] for p in parts if math.isfinite(p[0]))
        self.n_inf = sum(1 for p in parts if not math.isfinite(p[0]))
        self.by_time = sorted(range(len(parts)), key=lambda m: -parts[m][0])
        self.key = rp.key(parts)

    def runners_up(self) -> list[float]:
        """The next three route times after the makespan's: what the critical route's moves are
        measured against (a move is judged anew when one of these fell)."""
        return [self.parts[m][0] for m in self.by_time[1:4]]

    @property
    def critical(self) -> int:
        """The UAV flying the makespan: only moves that change its route can shorten it."""
        return self.by_time[0] if self.by_time else -1

    def admissible_after(self, new: dict[int, tuple[float, float, float, float]]) -> bool:
        """No capacity exceeded and V_min met once ``new`` replaces its routes (endurance aside)."""
        cap = self.cap + sum(p[1] - self.parts[m][1] for m, p in new.items())
        dem = self.dem + sum(p[2] - self.parts[m][2] for m, p in new.items())
        return cap <= 0.0 and dem + DEMAND_TOL >= self.rp.inst.required_demand

    def key_after(self, new: dict[int, tuple[float, float, float, float]]) -> Key:
        old = self.parts
        cap, dem, over, t_sum, n_inf = self.cap, self.dem, self.over, self.t_sum, self.n_inf
        for m, p in new.items():
            q = old[m]
            cap += p[1] - q[1]
            dem += p[2] - q[2]
            over += p[3] - q[3]
            t_sum += (p[0] if math.isfinite(p[0]) else 0.0) - (q[0] if math.isfinite(q[0]) else 0.0)
            n_inf += (not math.isfinite(p[0])) - (not math.isfinite(q[0]))
        short = self.rp.inst.required_demand - dem
        viol = cap + (short / self.rp.value_scale if short > DEMAND_TOL else 0.0) + over
        if n_inf:
            return (viol + n_inf, math.inf, math.inf)
        makespan = max((p[0] for p in new.values()), default=0.0)
        for m in self.by_time:  # the longest unchanged route: at most len(new) + 1 steps
            if m not in new:
                makespan = max(makespan, old[m][0])
                break
        return (viol, makespan, t_sum)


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


def regret_insertion(
    inst: Instance,
    cost: RouteCost,
    order: list[str] | None = None,
    *,
    partial: Routes | None = None,
    by_regret: bool = True,
) -> Routes:
    """Insert sites one by one, the one with the largest regret first, each at its best place.

    The place is judged by the solution's (makespan, Σ t) after insertion, so the construction
    balances the UAVs; regret = cost of the second-best UAV minus the best one's. ``partial``
    (routes holding some of the sites) is completed with the sites it lacks (the repair step of
    destroy-and-repair); without it the construction starts from the fixed routes alone. With
    ``by_regret`` False the sites go in ``order`` (each still at its best place): a randomised
    repair, where regret would rebuild the same solution every time.
    """
    if partial is not None:
        routes: list[tuple[str, ...]] = list(partial)
        placed = {s for r in partial for s in r}
        left = [s for s in (order if order is not None else inst.free_sites) if s not in placed]
    else:
        routes = [r if r is not None else () for r in inst.fixed]
        left = list(order if order is not None else inst.free_sites)
    count: dict[tuple[int, str], int] = {}
    for m, r in enumerate(routes):
        for s in r:
            k = (m, inst.site_types[inst.site_index(s)])
            count[k] = count.get(k, 0) + 1
    # The best place for site s on UAV m is the one of least route time (makespan and sum both grow
    # with it), so it depends only on m's route: cached per (s, m), dropped when m's route changes.
    place: dict[tuple[str, int], tuple[float, tuple[str, ...]]] = {}
    while left:
        times = [cost(j, r) for j, r in enumerate(routes)]
        total = sum(times)
        order_t = sorted(range(len(routes)), key=lambda j: -times[j])
        best_pick: tuple[float, str, int, tuple[str, ...]] | None = None
        for s in left if by_regret else left[:1]:
            typ = inst.site_types[inst.site_index(s)]
            per_vehicle: list[tuple[float, float, int, tuple[str, ...]]] = []
            for m in inst.free_vehicles:
                if count.get((m, typ), 0) >= inst.cap(m, typ):
                    continue
                got = place.get((s, m))
                if got is None:
                    got = min((cost(m, r), r) for r in (routes[m][:p] + (s,) + routes[m][p:] for p in range(len(routes[m]) + 1)))
                    place[(s, m)] = got
                t, r = got
                others = next((times[j] for j in order_t if j != m), 0.0)
                per_vehicle.append((max(t, others), total - times[m] + t, m, r))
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
        place = {k: v for k, v in place.items() if k[1] != m}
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
