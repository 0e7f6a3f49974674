"""The pipeline an engineer would build instead of the bi-level planner, kept as a baseline.

OR-Tools' vehicle routing solver (the only importer of ``ortools`` in the project) assigns and orders
the sites on straight-line times (distance / top airspeed, per UAV): a min-max objective (the time
dimension's global span cost), one capacity dimension per demand type, capability as the vehicles
allowed at each site, the endurance as the time dimension's bound, a first solution by cheapest
arc, then guided local search until its time limit. The demand rule is not a routing constraint;
when the routes miss V_min they are re-solved with each site's lost demand (1 − λ)·V charged on
the arcs into it, at rising prices, and as a last resort with each site allowed only on UAVs whose
success rate there is at least that of its owner in the max-demand assignment (which meets V_min
whenever any assignment does). The routes are then flown by our own lower level, as they are.
"""

from __future__ import annotations

import math
import time

import numpy as np

from gcs_planner.assignment.constraints import Instance, Routes, assignment_problems, demand_bound
from gcs_planner.assignment.euclidean import orient_tour
from gcs_planner.errors import SolverError

_TICKS_PER_S = 100  # OR-Tools works on integers: straight-line times in centiseconds
_SPAN_COST = 100  # the makespan (time dimension's global span) weighed against the sum of arc costs


# Makespan seconds charged per unit of lost demand λ·V, tried in turn while the routes miss V_min:
# the least that meets the rule costs the least makespan.
VALUE_PENALTIES_S = (0.1, 0.5, 2.0)


def ortools_routes(inst: Instance, time_limit_s: float) -> tuple[Routes | None, str]:
    """Routes from OR-Tools within ``time_limit_s`` (one solve, then the demand rule's), and how it went.

    The demand rule is no routing constraint. When the first routes miss it, the arcs into each site
    are charged its lost demand (1 − λ_mn)·V_n, priced in makespan seconds, with rising prices
    (``VALUE_PENALTIES_S``) until the rule holds — what an engineer would do with a routing solver;
    if no price meets it, the sites are limited to UAVs of at least their max-demand owner's success
    rate (which meets V_min whenever any assignment does).
    """
    deadline = time.perf_counter() + time_limit_s
    routes = _solve(inst, time_limit_s, restrict=False)
    note = f"guided local search for {time_limit_s:.1f} s"
    if routes is not None and assignment_problems(inst, routes) and inst.required_demand > 0:
        # Guided local search runs to its limit, so the re-solves that meet the demand rule get at
        # least a quarter of it more (the caller keeps 40 % of the budget for the lower level): with
        # the 1 s that was left, the 12-site template with a 190 s budget ended with no plan at all.
        left = max(0.25 * time_limit_s, deadline - time.perf_counter(), 1.0)
        again, how = _meet_demand(inst, left)
        if again is not None:
            routes, note = again, f"{note}; {how}"
    if routes is None:
        return None, "OR-Tools found no routes within the capacities and endurance"
    oriented = tuple(r if inst.fixed[m] is not None else orient_tour(inst, m, r) for m, r in enumerate(routes))
    return oriented, note


def _meet_demand(inst: Instance, time_limit_s: float) -> tuple[Routes | None, str]:
    """Re-solves for the demand rule within ``time_limit_s``: priced lost demand first, then the restriction."""
    share = time_limit_s / (len(VALUE_PENALTIES_S) + 1)
    for price in VALUE_PENALTIES_S:
        got = _solve(inst, share, restrict=False, value_penalty_s=price)
        if got is not None and not assignment_problems(inst, got):
            return got, f"re-solved with lost demand charged {price:g} s of makespan per unit of λ·V (demand rule)"
    got = _solve(inst, share, restrict=True)
    return got, "re-solved with sites limited to UAVs of at least the owner's success rate (demand rule)"


def _solve(inst: Instance, time_limit_s: float, *, restrict: bool, value_penalty_s: float = 0.0) -> Routes | None:
    try:
        from ortools.constraint_solver import pywrapcp, routing_enums_pb2
    except ImportError as exc:  # pragma: no cover - a dependency of the package
        raise SolverError("the ortools baseline needs the ortools package (pip install ortools)") from exc
    free_v = list(inst.free_vehicles)
    sites = list(inst.free_sites)
    n_v = len(free_v)
    # nodes 0..n_v-1: the free UAVs' starts (each its own depot), then the free sites
    starts = [inst.problem.vehicles[m].start_xy_m for m in free_v]
    pts = np.array([*starts, *(inst.problem.site(s).xy_m for s in sites)], dtype=float).reshape(-1, 2)
    dist = np.hypot(pts[:, None, 0] - pts[None, :, 0], pts[:, None, 1] - pts[None, :, 1])
    manager = pywrapcp.RoutingIndexManager(len(pts), n_v, list(range(n_v)), list(range(n_v)))
    routing = pywrapcp.RoutingModel(manager)
    transits = []
    for j, m in enumerate(free_v):
        seconds = dist / inst.problem.vehicles[m].speed_bounds_m_s[1]
        ticks = np.rint(seconds * _TICKS_PER_S).astype(np.int64).tolist()

        def transit(a: int, b: int, ticks: list[list[int]] = ticks) -> int:
            return ticks[manager.IndexToNode(a)][manager.IndexToNode(b)]

        cb = routing.RegisterTransitCallback(transit)
        transits.append(cb)
        if value_penalty_s > 0:
            # Arcs are summed once and the span _SPAN_COST times, so a makespan second is _SPAN_COST
            # arc seconds; the charge goes on the arc cost only, never into the time dimension.
            lost = [0.0] * n_v + [(1 - inst.rate[m, inst.site_index(s)]) * inst.value[inst.site_index(s)] for s in sites]
            charged = np.rint((seconds + _SPAN_COST * value_penalty_s * np.array(lost)[None, :]) * _TICKS_PER_S)
            costs = charged.astype(np.int64).tolist()

            def cost(a: int, b: int, costs: list[list[int]] = costs) -> int:
                return costs[manager.IndexToNode(a)][manager.IndexToNode(b)]

            routing.SetArcCostEvaluatorOfVehicle(routing.RegisterTransitCallback(cost), j)
        else:
            routing.SetArcCostEvaluatorOfVehicle(cb, j)
    horizon = [
        int(min(inst.max_duration_s[m], 1e7) * _TICKS_PER_S) if math.isfinite(inst.max_duration_s[m]) else 10**9
        for m in free_v
    ]
    routing.AddDimensionWithVehicleTransitAndCapacity(transits, 0, horizon, True, "time")
    routing.GetDimensionOrDie("time").SetGlobalSpanCostCoefficient(_SPAN_COST)  # min-max: the makespan
    _capacities(inst, routing, manager, free_v, sites)
    _allowed(inst, routing, manager, free_v, sites, restrict=restrict)
    params = pywrapcp.DefaultRoutingSearchParameters()
    params.first_solution_strategy = routing_enums_pb2.FirstSolutionStrategy.PATH_CHEAPEST_ARC
    params.local_search_metaheuristic = routing_enums_pb2.LocalSearchMetaheuristic.GUIDED_LOCAL_SEARCH
    params.time_limit.FromMilliseconds(max(100, int(time_limit_s * 1000)))
    solution = routing.SolveWithParameters(params)
    if solution is None:
        return None
    out: list[tuple[str, ...]] = [r if r is not None else () for r in inst.fixed]
    for j, m in enumerate(free_v):
        idx = solution.Value(routing.NextVar(routing.Start(j)))
        seq: list[str] = []
        while not routing.IsEnd(idx):
            seq.append(sites[manager.IndexToNode(idx) - n_v])
            idx = solution.Value(routing.NextVar(idx))
        out[m] = tuple(seq)
    return tuple(out)


def _capacities(inst: Instance, routing: object, manager: object, free_v: list[int], sites: list[str]) -> None:
    n_v = len(free_v)
    used = {(m, k): sum(1 for s in inst.fixed[m] or () if inst.site_types[inst.site_index(s)] == k) for m in free_v for k in set(inst.site_types)}
    for k in sorted(set(inst.site_types[inst.site_index(s)] for s in sites)):
        need = [0] * n_v + [1 if inst.site_types[inst.site_index(s)] == k else 0 for s in sites]

        def load(a: int, need: list[int] = need) -> int:
            return need[manager.IndexToNode(a)]  # type: ignore[attr-defined]

        cb = routing.RegisterUnaryTransitCallback(load)  # type: ignore[attr-defined]
        caps = [max(0, inst.cap(m, k) - used[(m, k)]) for m in free_v]
        routing.AddDimensionWithVehicleCapacity(cb, 0, caps, True, f"capacity-{k}")  # type: ignore[attr-defined]


def _allowed(inst: Instance, routing: object, manager: object, free_v: list[int], sites: list[str], *, restrict: bool) -> None:
    n_v = len(free_v)
    owner = demand_bound(inst).owner if restrict else {}
    for i, s in enumerate(sites):
        n = inst.site_index(s)
        ok = [j for j, m in enumerate(free_v) if inst.can_serve(m, s)]
        if s in owner:
            floor = inst.rate[owner[s], n]
            ok = [j for j in ok if inst.rate[free_v[j], n] >= floor - 1e-12] or ok
        if len(ok) < n_v:  # -1 stays allowed: the solver's "unperformed" value (never taken, no disjunction)
            routing.VehicleVar(manager.NodeToIndex(n_v + i)).SetValues([-1, *ok])  # type: ignore[attr-defined]
