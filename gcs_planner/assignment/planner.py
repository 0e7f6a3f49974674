"""`plan_problem`: the upper level's entry point, and the assembly of its answer into a Plan."""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field, replace
from typing import Any, Literal

import numpy as np

from gcs_planner.assignment.bilevel import BilevelSettings, SearchOutcome, bilevel
from gcs_planner.assignment.constraints import (
    Instance,
    build_instance,
    demand,
    demand_bound,
    routes_from_owner,
)
from gcs_planner.assignment.context import Evaluated, ProgressEvent, SearchContext, coarse_options_for
from gcs_planner.assignment.euclidean import euclidean_assignment
from gcs_planner.assignment.executor import (
    BudgetOverrun,
    Cancelled,
    ExecutorSpec,
    RouteEvaluator,
    open_executor,
    small_search,
)
from gcs_planner.assignment.ga import GASettings, genetic
from gcs_planner.assignment.idle import settle_idle
from gcs_planner.assignment.ortools_routing import ortools_routes
from gcs_planner.assignment.surrogate import RouteEstimator, SurrogateOptions
from gcs_planner.errors import InputError
from gcs_planner.model import Problem, scenario_dict_from_problem
from gcs_planner.plan import Plan, PlanStatus, VehiclePlan
from gcs_planner.scenario import Scenario
from gcs_planner.trajectory import RouteResult, RouteStatus, TrajectoryOptions, check_route

Method = Literal["bilevel", "euclidean", "ga", "ortools"]
METHODS: tuple[str, ...] = ("bilevel", "euclidean", "ga", "ortools")
# The ortools baseline's routing gets this share of the budget; the lower level flies its routes after.
ORTOOLS_ROUTING_SHARE = 0.6


@dataclass(frozen=True)
class PlannerOptions:
    """How the upper level searches.

    ``executor``: None (inline for up to 12 free sites while the process pool is not running, else
    the pool), "local" (process pool sized to the cores), "inline", "dask://HOST:PORT", or a
    concurrent.futures.Executor. ``fixed_sequences`` pins UAVs' whole routes {uav: (sites…)}.
    ``budget_s`` bounds the whole plan: the search stops early enough to leave time for the default-K
    re-evaluation of its answer, estimated from its solves so far (which still always runs). A solve
    still running ``overrun_s`` past the budget (default: max(10 s, budget_s / 2)) is abandoned, and
    the plan is the best found so far, stopped on its budget, whatever the input.

    ``warm_start`` {uav: (sites…)}: routes to start the search from (what is left of a plan being
    replanned); sites it names that the problem lacks are dropped, sites it misses are inserted.
    """

    method: Method = "bilevel"
    deterministic: bool = False
    refine: bool = False
    budget_s: float = 300.0
    overrun_s: float | None = None
    executor: ExecutorSpec = None
    workers: int | None = None  # size of the local pool (None: the cores available)
    fixed_sequences: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    warm_start: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    seed: int = 0
    trajectory: TrajectoryOptions = field(default_factory=TrajectoryOptions)
    coarse_k: int = 6  # steps per segment of the screening solves
    bilevel: BilevelSettings = field(default_factory=BilevelSettings)
    surrogate: SurrogateOptions = field(default_factory=SurrogateOptions)
    ga: GASettings = field(default_factory=GASettings)

    def route_options(self) -> TrajectoryOptions:
        return replace(
            self.trajectory,
            deterministic=self.deterministic or self.trajectory.deterministic,
            refine=self.refine or self.trajectory.refine,
        )

    def to_dict(self) -> dict[str, Any]:
        ex = self.executor
        return {
            "method": self.method,
            "deterministic": self.route_options().deterministic,
            "refine": self.route_options().refine,
            "budget_s": self.budget_s,
            "executor": ex if ex is None or isinstance(ex, str) else type(ex).__name__,
            "fixed_sequences": {k: list(v) for k, v in self.fixed_sequences.items()},
            "warm_start": {k: list(v) for k, v in self.warm_start.items()},
            "seed": self.seed,
            "coarse_k": self.coarse_k,
            "trajectory": self.route_options().to_dict(),
            "bilevel": asdict(self.bilevel),
            "ga": asdict(self.ga),
        }


def plan_problem(
    problem: Problem,
    options: PlannerOptions = PlannerOptions(),
    *,
    scenario: Scenario | None = None,
    progress: Callable[[ProgressEvent], None] | None = None,
    cancel: threading.Event | None = None,
) -> Plan:
    """Assign every site to one UAV and order each UAV's sites to minimise the makespan.

    Parameters
    ----------
    problem : Problem
        Sites, fleet, wind, δ, V_min.
    options : PlannerOptions
        Method (bilevel, euclidean, ga), budget (s), executor, fixed sequences, seed, route options.
    scenario : Scenario, optional
        Kept in the plan file; default: written from ``problem``.
    progress : callable, optional
        Called with a :class:`ProgressEvent` as the search goes.
    cancel : threading.Event, optional
        Set it to stop the search (the plan says it was cancelled).

    Returns
    -------
    Plan
        An infeasible scenario, a search that found nothing admissible, or a cancelled search are
        statuses of the plan, with the reason.

    Raises
    ------
    InputError
        Bad options or fixed sequences.
    """
    _check_options(options)
    started = time.perf_counter()
    inst = build_instance(problem, options.fixed_sequences)
    scenario_dict = scenario.model_dump(mode="json") if scenario is not None else scenario_dict_from_problem(problem)
    final_options = options.route_options()
    search: dict[str, Any] = {"method": options.method}

    def finish(status: PlanStatus, reason: str, best: Evaluated | None, stop: str, ctx: SearchContext | None) -> Plan:
        search.update(
            {
                "stop_reason": stop,
                "exact_solves": ctx.exact_solves if ctx else 0,
                "coarse_solves": ctx.coarse_solves if ctx else 0,
                "surrogate_evaluations": ctx.estimator.evaluations if ctx else 0,
                "cache_hits": ctx.evaluator.stats.cache_hits if ctx else 0,
                "solve_time": ctx.evaluator.stats.to_dict() if ctx else {},
                "wall_time_s": time.perf_counter() - started,
                "history": [{"wall_time_s": t, "makespan_s": v} for t, v in (ctx.history if ctx else [])],
                "coarse_history": [{"wall_time_s": t, "makespan_s": v} for t, v in (ctx.coarse_history if ctx else [])],
            }
        )
        if best is not None:  # the routes' own K (each records it); the options keep the K asked for
            search["plan_k"] = max(r.solver.segments_k for r in best.results)
        if progress is not None:
            progress(
                ProgressEvent(1.0, best.makespan_s if best else None, search["exact_solves"], f"done: {status.value}")
            )
        return _assemble(inst, status, reason, best, scenario_dict, search, options, final_options)

    bound = demand_bound(inst)
    if bound.problems:
        return finish(PlanStatus.INFEASIBLE, "; ".join(bound.problems), None, "infeasible", None)

    overrun_s = options.overrun_s if options.overrun_s is not None else max(10.0, options.budget_s / 2)
    with (
        open_executor(options.executor, workers=options.workers, free_sites=len(inst.free_sites)) as executor,
        RouteEvaluator(problem, executor, cancel, hard_deadline=started + options.budget_s + overrun_s) as evaluator,
    ):
        ctx = SearchContext(
            inst=inst,
            evaluator=evaluator,
            estimator=RouteEstimator(problem, options.surrogate),
            final_options=final_options,
            coarse_options=coarse_options_for(final_options, options.coarse_k),
            deadline=started + options.budget_s,
            started=started,
            progress=progress,
            warm=warm_routes(inst, options.warm_start),
            # the GA's solves are at the default K already; the others' one solve follows their search
            final_solutions=options.bilevel.final_candidates if options.method == "bilevel" else 0,
        )
        rng = np.random.default_rng(options.seed)
        try:
            outcome = _run(ctx, options, rng)
            if outcome.best is not None and not outcome.exhaustive and outcome.stop_reason != "fixed":
                outcome.best, search["idle"] = settle_idle(ctx, outcome.best, repair=options.method == "bilevel")
        except Cancelled as exc:
            return finish(*_stopped(ctx, exc, overrun_s), ctx)
    search["rounds"] = outcome.rounds
    search["perturbations"] = outcome.kicks
    search["stop_detail"] = outcome.detail or outcome.stop_reason
    if outcome.best is not None:
        status, reason = _success(outcome, options.method)
        return finish(status, reason, outcome.best, outcome.stop_reason, ctx)
    status, reason = diagnose(inst, ctx, outcome)
    return finish(status, reason, None, outcome.stop_reason, ctx)


def small_enough_inline(problem: Problem, options: PlannerOptions) -> bool:
    """Whether the default executor would run this search inline while no pool is warm: at most
    :data:`~gcs_planner.assignment.executor.INLINE_SITES` sites left free by ``options.fixed_sequences``.

    For a caller that would otherwise start a pool of its own (the service's per-job pools): a
    fresh pool's start costs more than such a search.

    Raises
    ------
    InputError
        Fixed sequences that name an unknown UAV or site, as :func:`plan_problem` would.
    """
    return small_search(len(build_instance(problem, options.fixed_sequences).free_sites))


def _check_options(options: PlannerOptions) -> None:
    if options.method not in METHODS:
        raise InputError(f"unknown method {options.method!r}; choose one of {', '.join(METHODS)}")
    if not options.budget_s > 0:
        raise InputError(f"budget_s must be positive, got {options.budget_s}")
    if options.coarse_k < 1:
        raise InputError(f"coarse_k must be a positive number of steps, got {options.coarse_k}")


def _success(outcome: SearchOutcome, method: str) -> tuple[PlanStatus, str]:
    if outcome.stop_reason == "fixed":
        return PlanStatus.FEASIBLE, "every UAV's sequence is fixed: the plan flies them as given, nothing was searched"
    if outcome.exhaustive:
        return PlanStatus.OPTIMAL, "best over every assignment and order (exhaustive)"
    why = f"{outcome.stop_reason}: {outcome.detail}" if outcome.detail else outcome.stop_reason
    return PlanStatus.FEASIBLE, f"best found by {method} ({why})"


def warm_routes(inst: Instance, warm: Mapping[str, tuple[str, ...]]) -> tuple[tuple[str, ...], ...] | None:
    """``warm`` as routes of ``inst``: unknown sites dropped, the rest each inserted where it adds least.

    None when ``warm`` is empty or names no UAV of the instance. Fixed routes stay as they are.
    """
    if not warm or not any(vid in warm for vid in inst.vehicle_ids):
        return None
    free = set(inst.free_sites)
    routes = [
        list(fixed) if (fixed := inst.fixed[m]) is not None else [s for s in warm.get(vid, ()) if s in free]
        for m, vid in enumerate(inst.vehicle_ids)
    ]
    placed = {s for m, r in enumerate(routes) if inst.fixed[m] is None for s in r}
    xy = {s.id: np.array(s.xy_m, dtype=float) for s in inst.problem.sites}
    kind = dict(zip(inst.site_ids, inst.site_types, strict=True))

    def room(m: int, sid: str) -> bool:
        return sum(kind[s] == kind[sid] for s in routes[m]) < inst.cap(m, kind[sid])

    for sid in (s for s in inst.free_sites if s not in placed):
        best: tuple[float, int, int] | None = None
        for m in inst.free_vehicles:
            if not room(m, sid):
                continue
            veh = inst.problem.vehicles[m]
            pts = [np.array(veh.start_xy_m, float), *(xy[s] for s in routes[m]), np.array(veh.return_xy_m, float)]
            for i in range(len(pts) - 1):
                added = float(np.hypot(*(pts[i] - xy[sid])) + np.hypot(*(xy[sid] - pts[i + 1])) - np.hypot(*(pts[i] - pts[i + 1])))
                if best is None or added < best[0]:
                    best = (added, m, i)
        if best is None:
            return None  # a site no free UAV can serve: the search reports why
        routes[best[1]].insert(best[2], sid)
    return tuple(tuple(r) for r in routes)


def _run(ctx: SearchContext, options: PlannerOptions, rng: np.random.Generator) -> SearchOutcome:
    if not ctx.inst.free_vehicles:
        # Nothing to decide: one solution, solved as given; neither OPTIMAL nor a search's result.
        routes = tuple(r or () for r in ctx.inst.fixed)
        [ev] = ctx.evaluate([routes], ctx.final_options)
        return SearchOutcome(ev if ev.ok else None, "fixed", 0, [ev])
    if options.method == "bilevel":
        return bilevel(ctx, options.bilevel, rng)
    if options.method == "ga":
        return genetic(ctx, options.ga, rng)
    if options.method == "ortools":
        return _ortools(ctx)
    ctx.report("Euclidean min-max assignment")
    routes = euclidean_assignment(ctx.inst, rng, deadline=ctx.deadline)
    stop = "budget" if ctx.out_of_budget else "converged"
    [ev] = ctx.evaluate([routes], ctx.final_options)
    return SearchOutcome(ev if ev.ok else None, stop, 1, [ev])


def _ortools(ctx: SearchContext) -> SearchOutcome:
    limit_s = max(1.0, ORTOOLS_ROUTING_SHARE * (ctx.deadline - time.perf_counter()))
    ctx.report(f"OR-Tools routing on straight-line times ({limit_s:.1f} s)")
    routes, note = ortools_routes(ctx.inst, limit_s)
    if routes is None:
        return SearchOutcome(None, "infeasible", 0, [], detail=note)
    [ev] = ctx.evaluate([routes], ctx.final_options)
    return SearchOutcome(ev if ev.ok else None, "budget", 1, [ev], detail=note + ", then our lower level on its routes")


def _stopped(ctx: SearchContext, exc: Cancelled, overrun_s: float) -> tuple[PlanStatus, str, Evaluated | None, str]:
    """A cancelled or overrun search's answer: (status, reason, best so far, stop reason)."""
    if isinstance(exc, BudgetOverrun):
        why, stop = f"a solve overran the time budget by {overrun_s:g} s and was abandoned", "budget"
    else:
        why, stop = "cancelled", "cancelled"
    best = _best_so_far(ctx)
    if best is not None:
        return PlanStatus.FEASIBLE, f"{why}; best plan found so far", best, stop
    coarse = ctx.best_coarse_solution
    if coarse is None:
        return PlanStatus.INFEASIBLE, f"{why} before an admissible plan was found", None, stop
    # Most of a large search runs at the coarse K, where the default-K re-solve comes last: its best
    # is a plan (each route solved, checked and flyable at its own K), only a little longer.
    reason = (
        f"{why}; best plan found so far, solved at the search's coarse K = {ctx.coarse_options.k} "
        f"(not yet re-solved at K = {ctx.final_options.k})"
    )
    return PlanStatus.FEASIBLE, reason, coarse, stop


def _best_so_far(ctx: SearchContext) -> Evaluated | None:
    """On cancel: the best admissible solution among those fully solved at the default K."""
    by_routes: dict[tuple[tuple[str, ...], ...], None] = {}
    per_vehicle: dict[int, set[tuple[str, ...]]] = {}
    for vid, seq, opt in ctx.evaluator.cache:
        if opt == ctx.final_options:
            per_vehicle.setdefault(ctx.inst.vehicle_ids.index(vid), set()).add(seq)
    if len(per_vehicle) < ctx.inst.n_vehicles:
        return None
    best: Evaluated | None = None
    # Only solutions whose every route was solved can be scored; bounded to keep cancel prompt.
    for combo in _bounded_product([sorted(per_vehicle[m]) for m in range(ctx.inst.n_vehicles)], 20000):
        by_routes[combo] = None
    for routes in by_routes:
        ev = ctx.score(routes, ctx.final_options)
        if ev.ok and (best is None or ev.key < best.key):
            best = ev
    return best


def _bounded_product(lists: list[list[tuple[str, ...]]], limit: int) -> list[tuple[tuple[str, ...], ...]]:
    import itertools

    if math.prod(len(x) for x in lists) > limit:
        return []
    return [tuple(c) for c in itertools.product(*lists)]


def diagnose(inst: Instance, ctx: SearchContext, outcome: SearchOutcome) -> tuple[PlanStatus, str]:
    """A reason a person can act on: which UAV cannot meet its endurance, which routes fail, and how."""
    reasons: list[str] = []
    solved: dict[int, list[RouteResult]] = {}
    for (vid, seq, _opt), res in ctx.evaluator.cache.items():
        if seq:
            solved.setdefault(inst.vehicle_ids.index(vid), []).append(res)
    any_ok = False
    only_failures = True
    for m, results in sorted(solved.items()):
        vid = inst.vehicle_ids[m]
        ok = [r for r in results if r.ok]
        any_ok = any_ok or bool(ok)
        if any(r.status == RouteStatus.INFEASIBLE for r in results):
            only_failures = False
        if ok and all(r.total_time_s > inst.max_duration_s[m] for r in ok):
            shortest = min(ok, key=lambda r: r.total_time_s)
            reasons.append(
                f"{vid} cannot meet its endurance of {inst.max_duration_s[m]:.0f} s on any route found "
                f"(shortest: {shortest.total_time_s:.1f} s for sites {','.join(shortest.sequence)}); "
                "raise max_duration_s or give it fewer sites"
            )
            only_failures = False
        elif not ok:
            reasons.append(f"every route tried for {vid} failed in the lower level (e.g. {results[0].reason})")
    if not reasons:
        for ev in outcome.candidates[:3]:
            reasons.extend(ev.problems[:2])
    bound = demand_bound(inst)
    reasons.append(f"best demand reachable {bound.best_demand:.2f} vs V_min {inst.required_demand:.2f}")
    if outcome.stop_reason == "budget":
        reasons.append("the search stopped on its time budget: a larger --budget may find a plan")
    status = PlanStatus.FAILED if (not any_ok and only_failures and solved) else PlanStatus.INFEASIBLE
    return status, "no admissible plan found: " + "; ".join(dict.fromkeys(reasons))


def _assemble(
    inst: Instance,
    status: PlanStatus,
    reason: str,
    best: Evaluated | None,
    scenario_dict: dict[str, Any],
    search: dict[str, Any],
    options: PlannerOptions,
    final_options: TrajectoryOptions,
) -> Plan:
    problem = inst.problem
    robust = not final_options.deterministic
    if best is not None:
        findings = [
            f"{r.vehicle_id}: {f}" for r in best.results for f in check_route(problem, r.vehicle_id, r)
        ]
        if findings:  # plan_route checks its own results; this guards the hand-over
            status, reason, best = PlanStatus.FAILED, "the best plan failed the constraint check: " + "; ".join(findings), None
    vehicles = []
    for m, veh in enumerate(problem.vehicles):
        if best is not None:
            route = best.results[m]
        else:
            route = RouteResult(
                RouteStatus.INFEASIBLE if status != PlanStatus.FAILED else RouteStatus.SOLVER_FAILED,
                "no admissible plan",
                veh.id,
                (),
                math.inf,
                robust=robust,
                delta=problem.delta,
                margin_method=final_options.margin_method if robust else "none",
            )
        vehicles.append(VehiclePlan(veh.id, veh.system_id, route))
    routes = best.routes if best is not None else tuple(() for _ in problem.vehicles)
    return Plan(
        status=status,
        reason=reason,
        makespan_s=best.makespan_s if best is not None else math.inf,
        demand_fulfilled=demand(inst, routes),
        demand_required=inst.required_demand,
        vehicles=tuple(vehicles),
        scenario=scenario_dict,
        search=search,
        options=options.to_dict(),
    )


__all__ = ["METHODS", "PlannerOptions", "ProgressEvent", "plan_problem", "routes_from_owner"]
