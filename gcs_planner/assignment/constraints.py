"""The upper level's constraint model (paper eq. 12–16) and the diagnosis of infeasible scenarios.

An assignment is held as ``Routes``: one tuple of site ids per UAV, in the fleet's order. Everything
here is exact and cheap (no trajectory solve); the endurance constraint t_m ≤ t_m,max needs the lower
level's times and is checked by the caller with :func:`endurance_problems`.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from gcs_planner.errors import InputError
from gcs_planner.model import Problem

Routes = tuple[tuple[str, ...], ...]

DEMAND_TOL = 1e-9


@dataclass(frozen=True)
class Instance:
    """A problem flattened into arrays for the search: index m = UAV (fleet order), n = site."""

    problem: Problem
    vehicle_ids: tuple[str, ...]
    site_ids: tuple[str, ...]
    site_types: tuple[str, ...]
    capacity: tuple[tuple[tuple[str, int], ...], ...]  # per UAV: (type, capacity)
    rate: np.ndarray  # λ_mn, shape (M, N)
    value: np.ndarray  # V_n, shape (N,)
    required_demand: float
    max_duration_s: tuple[float, ...]
    fixed: tuple[tuple[str, ...] | None, ...]  # per UAV: a fixed route, or None when the search decides
    _site_pos: dict[str, int] = field(default_factory=dict, compare=False, repr=False)
    # capacity per (UAV, type): read in the local search's inner loop, where building the dict of
    # capacity[m] on every call showed in the profile
    _cap: dict[tuple[int, str], int] = field(default_factory=dict, compare=False, repr=False)
    # a site's type and, per (UAV, site), λ_mn·V_n as a float: the same inner loop read them through
    # numpy scalar indexing and a Counter per route (9 µs a route on the 12-site template)
    _type_of: dict[str, str] = field(default_factory=dict, compare=False, repr=False)
    _site_demand: dict[tuple[int, str], float] = field(default_factory=dict, compare=False, repr=False)
    # (capacity violation, demand) per (UAV, route) seen: a descent's ranking scores every neighbour's
    # routes afresh each round, and these two do not change with the cost being ranked on
    _route_static: dict[tuple[int, tuple[str, ...]], tuple[float, float]] = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        self._site_pos.update({s: i for i, s in enumerate(self.site_ids)})
        self._cap.update({(m, k): c for m, caps in enumerate(self.capacity) for k, c in caps})
        self._type_of.update(zip(self.site_ids, self.site_types, strict=True))
        self._site_demand.update(
            {(m, s): float(self.rate[m, i] * self.value[i]) for m in range(len(self.vehicle_ids)) for i, s in enumerate(self.site_ids)}
        )

    @property
    def n_vehicles(self) -> int:
        return len(self.vehicle_ids)

    def site_index(self, site_id: str) -> int:
        return self._site_pos[site_id]

    def cap(self, m: int, demand_type: str) -> int:
        return self._cap.get((m, demand_type), 0)

    def can_serve(self, m: int, site_id: str) -> bool:
        return self.cap(m, self.site_types[self._site_pos[site_id]]) > 0

    @property
    def free_sites(self) -> tuple[str, ...]:
        pinned = {s for r in self.fixed if r is not None for s in r}
        return tuple(s for s in self.site_ids if s not in pinned)

    @property
    def free_vehicles(self) -> tuple[int, ...]:
        return tuple(m for m in range(self.n_vehicles) if self.fixed[m] is None)


def build_instance(problem: Problem, fixed_sequences: Mapping[str, Sequence[str]] | None = None) -> Instance:
    """Flatten ``problem`` into the arrays the searches use.

    Parameters
    ----------
    problem : Problem
        Sites, fleet, capacities, success rates and V_min.
    fixed_sequences : mapping of str to sequence of str, optional
        UAV id → its whole route, pinned (the search places only the other sites).

    Returns
    -------
    Instance

    Raises
    ------
    InputError
        An unknown UAV or site, a site pinned twice, a pinned site the UAV cannot serve, or pinned
        sites beyond its capacity.
    """
    vids = tuple(v.id for v in problem.vehicles)
    sids = tuple(s.id for s in problem.sites)
    fixed: list[tuple[str, ...] | None] = [None] * len(vids)
    seen: dict[str, str] = {}
    for vid, seq in (fixed_sequences or {}).items():
        veh = problem.vehicle(str(vid))  # InputError names the fleet
        m = vids.index(veh.id)
        route = tuple(str(s) for s in seq)
        for s in route:
            site = problem.site(s)
            if s in seen:
                where = "twice in its sequence" if seen[s] == veh.id else f"in the sequences of {seen[s]} and {veh.id}"
                raise InputError(f"fixed sequences: site {s} appears {where}; every site is served exactly once")
            seen[s] = veh.id
            if not veh.can_serve(site):
                raise InputError(
                    f"fixed sequence for {veh.id}: site {s} needs demand type {site.demand_type!r}, "
                    f"which {veh.id} cannot carry (capacity 0)"
                )
        for k, n in Counter(problem.site(s).demand_type for s in route).items():
            if n > veh.capacity_for(k):
                raise InputError(
                    f"fixed sequence for {veh.id}: {n} sites of type {k!r} exceed its capacity of {veh.capacity_for(k)}"
                )
        fixed[m] = route
    rate = np.array([[v.success_rate_at(s) for s in sids] for v in problem.vehicles], dtype=float)
    return Instance(
        problem=problem,
        vehicle_ids=vids,
        site_ids=sids,
        site_types=tuple(s.demand_type for s in problem.sites),
        capacity=tuple(v.capacity for v in problem.vehicles),
        rate=rate,
        value=np.array([s.value for s in problem.sites], dtype=float),
        required_demand=float(problem.required_demand),
        max_duration_s=tuple(v.max_duration_s for v in problem.vehicles),
        fixed=tuple(fixed),
    )


def demand(inst: Instance, routes: Routes) -> float:
    """Σ q_mn λ_mn V_n (paper eq. 16)."""
    pos = inst._site_pos
    return float(sum(inst.rate[m, pos[s]] * inst.value[pos[s]] for m, r in enumerate(routes) for s in r))


def assignment_problems(inst: Instance, routes: Routes) -> list[str]:
    """Every violated upper-level constraint except endurance, each as a sentence; [] = admissible.

    Parameters
    ----------
    inst : Instance
        The flattened problem (:func:`build_instance`).
    routes : tuple of tuple of str
        Site ids per UAV, in the instance's UAV order.

    Returns
    -------
    list of str
        Each site served exactly once, capability and capacity per demand type, V_min (eq. 12–16).
    """
    out: list[str] = []
    if len(routes) != inst.n_vehicles:
        return [f"expected one route per UAV ({inst.n_vehicles}), got {len(routes)}"]
    counts = Counter(s for r in routes for s in r)
    for s in inst.site_ids:
        if counts.get(s, 0) == 0:
            out.append(f"site {s} is not served")
        elif counts[s] > 1:
            out.append(f"site {s} is served {counts[s]} times")
    for s in counts:
        if s not in inst._site_pos:
            out.append(f"unknown site {s}")
    if out:
        return out
    for m, r in enumerate(routes):
        vid = inst.vehicle_ids[m]
        if inst.fixed[m] is not None and r != inst.fixed[m]:
            out.append(f"{vid} must fly its fixed sequence {list(inst.fixed[m] or ())}, got {list(r)}")
        per_type = Counter(inst.site_types[inst._site_pos[s]] for s in r)
        for k, n in sorted(per_type.items()):
            c = inst.cap(m, k)
            if c == 0:
                out.append(f"{vid} cannot serve demand type {k!r} (sites {[s for s in r if inst.site_types[inst._site_pos[s]] == k]})")
            elif n > c:
                out.append(f"{vid} is given {n} sites of type {k!r}, above its capacity {c}")
    got = demand(inst, routes)
    if got + DEMAND_TOL < inst.required_demand:
        out.append(f"demand fulfilled {got:.2f} is below V_min = {inst.required_demand:.2f}")
    return out


def capacity_violation(inst: Instance, m: int, route: tuple[str, ...]) -> float:
    """Sites of ``route`` beyond UAV m's capacity per type (all of a type it cannot carry)."""
    type_of = inst._type_of
    per_type: dict[str, int] = {}
    for s in route:
        k = type_of[s]
        per_type[k] = per_type.get(k, 0) + 1
    v = 0.0
    for k, n in per_type.items():
        c = inst.cap(m, k)
        v += n if c == 0 else max(0, n - c)
    return v


def route_demand(inst: Instance, m: int, route: tuple[str, ...]) -> float:
    """Σ λ_mn V_n over the sites of UAV m's route (summed in route order, as the search always did)."""
    d = inst._site_demand
    return float(sum(d[(m, s)] for s in route))


_ROUTE_STATIC_ENTRIES = 500_000  # about 150 B each; dropped whole past this (only speed is lost)


def route_static(inst: Instance, m: int, route: tuple[str, ...]) -> tuple[float, float]:
    """(:func:`capacity_violation`, :func:`route_demand`) of UAV m's route, cached on ``inst``."""
    key = (m, route)
    got = inst._route_static.get(key)
    if got is None:
        if len(inst._route_static) >= _ROUTE_STATIC_ENTRIES:
            inst._route_static.clear()
        got = (capacity_violation(inst, m, route), route_demand(inst, m, route))
        inst._route_static[key] = got
    return got


def violation(inst: Instance, routes: Routes) -> float:
    """A graded measure of the constraint violation (0 = admissible), for penalised search."""
    v = sum(capacity_violation(inst, m, r) for m, r in enumerate(routes))
    short = inst.required_demand - demand(inst, routes)
    if short > DEMAND_TOL:
        v += short / max(1.0, float(inst.value.max(initial=1.0)))
    return v


def endurance_problems(inst: Instance, times_s: Sequence[float]) -> list[str]:
    return [
        f"{inst.vehicle_ids[m]} needs {t:.2f} s, above its endurance {inst.max_duration_s[m]:.2f} s"
        for m, t in enumerate(times_s)
        if t > inst.max_duration_s[m] * (1 + 1e-9)
    ]


@dataclass(frozen=True)
class DemandBound:
    """The most demand any capacity-respecting assignment can fulfil, and one assignment reaching it."""

    best_demand: float
    owner: dict[str, int]  # site id -> UAV index; empty when capacities alone are infeasible
    problems: tuple[str, ...]  # capacity/capability reasons no assignment exists


def demand_bound(inst: Instance) -> DemandBound:
    """Max Σ λ V over assignments meeting capability, capacity and the fixed routes.

    Parameters
    ----------
    inst : Instance
        The flattened problem.

    Returns
    -------
    DemandBound
        The best reachable demand, an owner per site reaching it, and why V_min cannot be met (if so).

    Demand types partition the sites and capacities are per type, so the problem splits into one
    rectangular assignment per type: sites × capacity slots (one slot per unit of capacity).
    """
    pos = inst._site_pos
    owner: dict[str, int] = {}
    problems: list[str] = []
    used: Counter[tuple[int, str]] = Counter()
    for m, r in enumerate(inst.fixed):
        for s in r or ():
            owner[s] = m
            used[(m, inst.site_types[pos[s]])] += 1
    free = inst.free_sites
    best = sum(inst.rate[m, pos[s]] * inst.value[pos[s]] for s, m in owner.items())
    for k in sorted({inst.site_types[pos[s]] for s in free}):
        sites_k = [s for s in free if inst.site_types[pos[s]] == k]
        slots = [m for m in inst.free_vehicles for _ in range(inst.cap(m, k) - used[(m, k)])]
        if len(slots) < len(sites_k):
            have = {inst.vehicle_ids[m]: inst.cap(m, k) for m in inst.free_vehicles if inst.cap(m, k) > 0}
            problems.append(
                f"type {k!r} lacks capacity: {len(sites_k)} site(s) to serve but the UAVs the search may use "
                f"can take {len(slots)} ({', '.join(f'{v}: {c}' for v, c in have.items()) or 'none can carry it'})"
            )
            continue
        gain = np.array([[inst.rate[m, pos[s]] * inst.value[pos[s]] for m in slots] for s in sites_k])
        from scipy.optimize import linear_sum_assignment  # deferred: SciPy's ~1 s off the CLI's start

        rows, cols = linear_sum_assignment(gain, maximize=True)
        for i, j in zip(rows, cols, strict=True):
            owner[sites_k[i]] = slots[j]
        best += float(gain[rows, cols].sum())
    if problems:
        return DemandBound(0.0, {}, tuple(problems))
    if best + DEMAND_TOL < inst.required_demand:
        problems.append(
            f"the best demand reachable under the capacities is {best:.2f}, below V_min = {inst.required_demand:.2f}"
        )
    return DemandBound(float(best), owner, tuple(problems))


def routes_from_owner(inst: Instance, owner: Mapping[str, int]) -> Routes:
    """Group an owner map into routes, keeping fixed routes and site order of the scenario."""
    out: list[tuple[str, ...]] = []
    for m in range(inst.n_vehicles):
        fixed = inst.fixed[m]
        out.append(fixed if fixed is not None else tuple(s for s in inst.site_ids if owner.get(s) == m))
    return tuple(out)
