"""The bi-level search: surrogate screening, coarse-K local search, exact re-evaluation.

1. Seeds: the Euclidean split, a regret construction and random starts, each driven to a local
   optimum of the turn-aware surrogate (no trajectory solve). The best distinct ones form the pool.
2. The pool is solved by the real lower level at a coarse K (a few × cheaper than the default K and
   within about half a percent of it); the best admissible one is the incumbent.
3. Local search on coarse solves: every relocate / swap / 2-opt / or-opt neighbour is ranked by the
   surrogate anchored at the incumbent's solved routes; those predicted more than ``screen_tol``
   slower than the incumbent are not solved (most neighbours are far worse, and solving them was
   most of the search's time); the best ``batch_size`` unseen ones are solved in parallel; the best
   improvement is taken. A round whose ``patience`` batches bring no improvement ends the descent
   at a local optimum.
3b. Iterated local search: the local optimum is perturbed (destroy a few related sites around the
   makespan UAV's route, repair by regret insertion on the corrected surrogate) and descended
   again; ``kicks`` perturbations in a row without improvement end the search ("stalled"), as does
   the budget ("budget"). From ``parallel_kicks_sites`` = 64 free sites ``parallel_kicks`` = 4
   perturbations are in flight at once, each a whole task on the executor (its surrogate work, solves and descent), taken in in
   the order started: the search's own work runs on the workers, and the plan still does not
   depend on them.
4. The best few solutions (within ``final_gap`` of the best) are solved at the default K; the plan
   is the best admissible one there.

Small instances (few enough orders to enumerate) are solved exhaustively at the default K instead,
pruned by a valid lower bound, and reported OPTIMAL.
"""

from __future__ import annotations

import heapq
import itertools
import math
import threading
import time
import uuid
from collections import Counter, deque
from collections.abc import Sequence
from concurrent.futures import Future
from dataclasses import dataclass, field, fields, replace
from typing import Any

import numpy as np

from gcs_planner.assignment.constraints import (
    Instance,
    Routes,
    assignment_problems,
)
from gcs_planner.assignment.context import Evaluated, SearchContext
from gcs_planner.assignment.euclidean import euclidean_assignment
from gcs_planner.assignment.executor import RouteEvaluator, RouteKey
from gcs_planner.assignment.search import (
    Neighbourhood,
    RouteCost,
    demand_seed,
    key_better,
    local_search,
    random_assignment,
    ranked_head,
    regret_insertion,
    scored_changes,
    solution_key,
)
from gcs_planner.assignment.surrogate import RouteEstimator, SharedLegs, SurrogateOptions
from gcs_planner.trajectory import RouteResult, TrajectoryOptions
from gcs_planner.trajectory.result import SolverStats


@dataclass(frozen=True)
class BilevelSettings:
    """Knobs of the bi-level search (surrogate seeding, coarse-K local search, default-K re-solve)."""

    batch_size: int = 8  # candidate solutions solved per batch (fixed, so results do not depend on workers)
    patience: int = 2  # batches without improvement that end a round
    # Random starts for the surrogate seeding (and the Euclidean seed's own restarts); 3 was the
    # baseline. No random start was ever the incumbent's only ancestor (the 12-site template and the
    # optima set of 8-12 sites, seeds 0 and 1: the best coarse seed always came from the regret or the
    # Euclidean start too), yet on the template they cost 0.4 s of surrogate descents and 13 of 37
    # coarse solves; destroy-and-repair does the exploring they were meant for.
    restarts: int = 0
    pool: int = 6  # seeds solved at the coarse K
    final_candidates: int = 3  # solutions re-solved at the default K
    exhaustive_limit: int = 400  # enumerate when there are at most this many (assignment, order) solutions
    full_neighbourhood_batches: int = 6  # neighbourhoods of at most this many batches are solved whole
    kicks: int = 8  # destroy-and-repair perturbations in a row without improvement that end the search
    # A neighbour whose corrected surrogate makespan (SearchContext.anchored) exceeds the incumbent's
    # by more than this fraction is not solved; None solves every neighbour the batches reach (the
    # search as it was, kept as the baseline). Most neighbours are far worse than the incumbent (the
    # median 1.8x on the 12-site template), and solving them was most of the search's time.
    screen_tol: float | None = 0.10
    first_screen_tol: float | None = 0.20  # the same for the first descent, from the seeds
    # Above this many free sites the descents are not screened: at 96 sites / 16 UAVs (quiet machine)
    # the screened search stalled at 244.10 s in 110.6 s, the unscreened one at 236.95 s in 147.7 s.
    screen_max_sites: int = 16
    # Only coarse solutions within this fraction of the best coarse makespan are re-solved at the
    # default K (coarse and default K agree within about 0.3 %); None: the best final_candidates.
    final_gap: float | None = 0.01
    redraws: int = 4  # perturbations drawn again when every solution they give was solved already
    # On granular neighbourhoods (> 16 free sites) a repair's surrogate descent moves only the
    # routes the repair changed and the makespan UAV's; False: every route (the search of before).
    focused_repairs: bool = True
    # From parallel_kicks_sites free sites the iterated local search keeps this many perturbations in
    # flight, each a whole task (destroy, repair, surrogate descent, its coarse solves and coarse
    # descent) on the executor: the search's own work then runs on the workers too, not in this
    # process between their batches. A fixed count, so the plan does not depend on how many workers
    # there are; 1: one perturbation after another, in this process (the search of before). Below
    # the size the serial search is faster on two cores: at 24 sites / 4 UAVs it took 6.9 s against
    # 12.5 s in flight (20 perturbations instead of 11), where its own work is 1.5 s of CPU.
    parallel_kicks: int = 4
    parallel_kicks_sites: int = 64


@dataclass
class SearchOutcome:
    best: Evaluated | None
    stop_reason: str  # exhaustive | stalled | budget | fixed | converged (baselines) | cancelled
    rounds: int = 0
    candidates: list[Evaluated] = field(default_factory=list)  # every default-K evaluation, for diagnosis
    exhaustive: bool = False
    kicks: int = 0  # perturbations of the iterated local search
    detail: str = ""  # why the search stopped, in a sentence


def bilevel(ctx: SearchContext, settings: BilevelSettings, rng: np.random.Generator) -> SearchOutcome:
    inst = ctx.inst
    enumerated = enumerate_solutions(inst, settings.exhaustive_limit)
    if enumerated is not None:
        return exhaustive(ctx, enumerated, settings)
    nb = Neighbourhood(inst)
    if len(inst.free_sites) > settings.screen_max_sites:
        settings = replace(settings, screen_tol=None, first_screen_tol=None)
    in_tasks = settings.parallel_kicks > 1 and nb.granular and len(inst.free_sites) >= settings.parallel_kicks_sites
    if in_tasks:
        # every task's worker reads most of the leg table: filled once here, on every core, and
        # shared with the workers of this machine (_KickTasks)
        ctx.estimator.fill_site_legs()
    ctx.report("seeding on the surrogate")
    seeds = _seeds(ctx, settings, rng, nb)
    coarse = ctx.coarse_options
    ctx.report(f"solving {len(seeds)} seeds at K = {coarse.k}")
    evaluated = ctx.evaluate(seeds, coarse)
    seen: dict[Routes, Evaluated] = {e.routes: e for e in evaluated}
    best = _best(evaluated)
    rounds = 0
    stop = "no admissible seed"
    if best is not None:
        # The first descent screens more loosely: its solves teach the corrected surrogate the routes
        # around the seeds, which the repairs of every later perturbation rely on (instance 1016 of
        # the optima set: reached on seeds 1 and 2 this way, missed by 4 % with 0.10 throughout).
        first = settings.screen_tol if settings.screen_tol is None else settings.first_screen_tol
        best, stop, rounds = _descend(ctx, replace(settings, screen_tol=first), nb, best, seen)
    kicks = idle = 0
    # Iterated local search: a local optimum of the coarse descent is destroyed (a few related sites
    # taken out) and repaired (regret insertion and a descent on the surrogate corrected by every
    # solve so far), then descended again; the search ends when that many kicks in a row bring
    # nothing, or on the budget.
    if in_tasks and best is not None and stop == "local optimum":
        best, stop, kicks, r = _kicks_as_tasks(ctx, settings, nb, best, seen, rng)
        rounds += r
    while not in_tasks and best is not None and stop == "local optimum" and idle < settings.kicks:
        if ctx.out_of_budget:
            stop = "budget"
            break
        kicks += 1
        found, stop, r = _kick(ctx, settings, nb, best, seen, rng)
        rounds += r
        if found.ok and key_better(found.key, best.key):
            best, idle = found, 0
        else:
            idle += 1
        ctx.report(f"perturbation {kicks}: best K = {coarse.k} makespan {ctx.best_coarse:.2f} s")
    if stop == "local optimum":
        stop = "stalled"
    finals = sorted((e for e in seen.values() if e.ok), key=lambda e: (e.key, e.routes))
    outcome = SearchOutcome(None, stop, rounds, kicks=kicks)
    outcome.detail = _stop_detail(stop, settings, kicks)
    _finalise(ctx, finals, settings, outcome)
    return outcome


def _kick(
    ctx: SearchContext, settings: BilevelSettings, nb: Neighbourhood, best: Evaluated, seen: dict[Routes, Evaluated], rng: np.random.Generator
) -> tuple[Evaluated, str, int]:
    """One perturbation of ``best`` and the coarse descent from its repair: (what it found, "local
    optimum" | "budget", descent rounds)."""
    coarse = ctx.coarse_options
    # A perturbation whose repairs were all solved already teaches the search nothing: draw again
    # (the surrogate often leads a repair straight back to a solution it has seen).
    for _ in range(1 + settings.redraws):
        starts = _perturb(ctx, settings, best.routes, rng, nb)
        fresh = [r for r in starts if r not in seen]
        if fresh:
            break
    if fresh:
        seen.update({e.routes: e for e in ctx.evaluate(fresh, coarse)})
    ev = min((seen[r] for r in starts), key=lambda e: (e.key, e.routes))
    # The repairs were descended on the corrected surrogate already; a coarse descent from one
    # still more than screen_tol behind the best mostly walks back to the best (three rounds of
    # solves per such perturbation on the 12-site template), so it is skipped.
    promising = ev.ok and (settings.screen_tol is None or ev.makespan_s <= best.makespan_s * (1.0 + settings.screen_tol))
    return _descend(ctx, settings, nb, ev, seen) if promising else (ev, "local optimum", 0)


def _stop_detail(stop: str, settings: BilevelSettings, kicks: int) -> str:
    if stop == "stalled":
        return (
            f"the best coarse solution survived {settings.kicks} destroy-and-repair perturbations in a row "
            f"({kicks} in all), each followed by a local search"
        )
    if stop == "budget":
        return f"the time budget ran out after {kicks} perturbation(s); a larger budget may still improve"
    return stop


def _descend(
    ctx: SearchContext, settings: BilevelSettings, nb: Neighbourhood, incumbent: Evaluated, seen: dict[Routes, Evaluated]
) -> tuple[Evaluated, str, int]:
    """Coarse-K local search from ``incumbent``: (local optimum, "local optimum" | "budget", rounds).

    Neighbours are ranked by the surrogate calibrated to the coarse solves so far; the best
    ``batch_size`` unseen ones are solved; the best improvement is taken; ``patience`` batches
    without one end the descent.
    """
    coarse = ctx.coarse_options
    rounds = 0
    while True:
        if ctx.out_of_budget:
            return incumbent, "budget", rounds
        rounds += 1
        ranked = _ranked_neighbours(ctx, settings, nb, incumbent, seen)
        improved = False
        # A small neighbourhood is solved whole before the descent calls it a local optimum: the
        # surrogate's ranking alone can hide the one improving move (it misranks by a few percent).
        batches = math.ceil(len(ranked) / settings.batch_size)
        n = batches if batches <= settings.full_neighbourhood_batches else settings.patience
        size = settings.batch_size
        for b in range(n):
            batch = [r for _, r in ranked[b * size : (b + 1) * size]]
            after = [r for _, r in ranked[(b + 1) * size : (b + 2) * size]] if b + 1 < n else []
            if not batch or ctx.out_of_budget:
                break
            # the next batch, solved if this one brings no improvement, fills the workers this one leaves idle
            results = ctx.evaluate(batch, coarse, ahead=after)
            seen.update({e.routes: e for e in results})
            cand = _best(results)
            ctx.report(f"round {rounds}: best K = {coarse.k} makespan {ctx.best_coarse:.2f} s")
            if cand is not None and key_better(cand.key, incumbent.key):
                incumbent = cand
                improved = True
                ctx.evaluator.drop_ahead()  # the next batch will not be asked for: free the workers
                break
        if not improved:
            return incumbent, ("budget" if ctx.out_of_budget else "local optimum"), rounds


def _ranked_neighbours(
    ctx: SearchContext, settings: BilevelSettings, nb: Neighbourhood, incumbent: Evaluated, seen: dict[Routes, Evaluated]
) -> list[tuple[tuple[float, float, float], Routes]]:
    """The unseen admissible neighbours of ``incumbent``, best predicted first, screened by ``screen_tol``.

    All of them when they fill at most ``full_neighbourhood_batches`` batches (the descent then
    solves them all); else the head of that list, longer than those batches.
    """
    inst = ctx.inst
    coarse = ctx.coarse_options
    screened = settings.screen_tol is not None
    cost = ctx.anchored(coarse, incumbent.routes) if screened else ctx.calibrated(coarse)
    limit = incumbent.makespan_s * (1.0 + settings.screen_tol) if settings.screen_tol is not None else math.inf
    # Only the first few of thousands of neighbours at scale are ever solved (ranked_head)
    scored: list[tuple[tuple[float, float, float], dict[int, tuple[str, ...]]]] = []
    for key, admissible, change in scored_changes(inst, incumbent.routes, cost, nb, critical_only=nb.granular and screened):
        if not admissible:
            continue
        if screened and (key[0] > 1e-9 or key[1] > limit):
            continue  # predicted infeasible or far slower: solving it would only confirm that
        scored.append((key, change))
    want = max(settings.full_neighbourhood_batches * settings.batch_size + 1, (settings.patience + 1) * settings.batch_size)
    return ranked_head(incumbent.routes, scored, seen, want)


def _perturb(
    ctx: SearchContext, settings: BilevelSettings, routes: Routes, rng: np.random.Generator, nb: Neighbourhood
) -> list[Routes]:
    """Destroy and repair: take out a few related sites, re-insert them, descend on the surrogate.

    The sites taken out are a random one of the makespan UAV's route and, on alternate draws, its
    nearest neighbours (so the repair can re-cut the boundary between UAVs there) or random other
    sites; the repair inserts them in random order, each at its best place,
    on the surrogate calibrated to the coarse solves, where a route solved already costs its solved
    time (the surrogate corrected by exact solves); returned are the repaired solution and the one a
    descent on that cost reaches from it.
    """
    inst = ctx.inst
    cost = ctx.calibrated(ctx.coarse_options)
    free = set(inst.free_sites)
    times = [cost(m, r) for m, r in enumerate(routes)]
    critical = max(inst.free_vehicles, key=lambda m: (times[m], -m))
    pool = [s for s in routes[critical] if s in free] or sorted(free)
    if not pool:
        return [routes]
    centre = pool[int(rng.integers(len(pool)))]
    k = int(rng.integers(2, max(3, min(len(free) // 2, 12)) + 1))
    if rng.random() < 0.5:
        xy = {s: np.array(inst.problem.site(s).xy_m) for s in free}
        near = sorted(free, key=lambda s: (float(np.hypot(*(xy[s] - xy[centre]))), s))[:k]
    else:
        # Unrelated sites too: a binding capacity can tie sites far apart (two UAVs trading sites of
        # one type), which a neighbourhood of the centre never frees together.
        others = sorted(free - {centre})
        near = [centre, *(others[int(i)] for i in rng.choice(len(others), size=min(k - 1, len(others)), replace=False))]
    removed = set(near)
    partial = tuple(r if inst.fixed[m] is not None else tuple(s for s in r if s not in removed) for m, r in enumerate(routes))
    order = [near[int(i)] for i in rng.permutation(len(near))]
    if rng.random() < 0.5:
        repaired = regret_insertion(inst, cost, order, partial=partial, by_regret=False)
    else:
        repaired = _random_repair(inst, partial, order, cost, rng)
    # the repair is solved whatever the descent finds (unless seen already): the workers start on it
    # while this process descends (at 96 sites the descent is the perturbation's longest serial step)
    ctx.prefetch([repaired], ctx.coarse_options)
    # At scale the descent keeps to the routes the repair changed (and the makespan UAV's): the
    # others are the local optimum's, and their Σ t tie-breaks cost most of a full descent
    changed = frozenset(m for m, (a, b) in enumerate(zip(routes, repaired, strict=True)) if a != b)
    active = changed if nb.granular and settings.focused_repairs else None
    descended = local_search(inst, repaired, cost, neighbourhood=nb, deadline=ctx.search_deadline, active=active).routes
    # Both go to the lower level: the surrogate's descent often leads straight back to the local
    # optimum it misranks (a 6-site case: the surrogate put the optimum 3.8 % behind, K = 6 4 % ahead).
    return list(dict.fromkeys([repaired, descended]))


def _finalise(ctx: SearchContext, ranked: list[Evaluated], settings: BilevelSettings, outcome: SearchOutcome) -> None:
    """Re-solve the best coarse solutions at the default K until one is admissible there."""
    start = 0
    while start < len(ranked):
        if start == 0:
            chunk = _first_finals(ranked, settings)
            start = len(chunk) if settings.final_gap is not None else settings.final_candidates
        else:
            chunk = [e.routes for e in ranked[start : start + settings.final_candidates]]
            start += settings.final_candidates
        ctx.report(f"re-solving {len(chunk)} best at K = {ctx.final_options.k}")
        results = ctx.evaluate(chunk, ctx.final_options)
        outcome.candidates.extend(results)
        best = _best(results)
        if best is not None:
            outcome.best = best
            return
        if start >= 4 * settings.final_candidates and ctx.out_of_budget:
            return


def _first_finals(ranked: Sequence[Evaluated], settings: BilevelSettings) -> list[Routes]:
    """The solutions re-solved first at the default K, of ``ranked`` (admissible ones, best first)."""
    head = ranked[: settings.final_candidates]
    if settings.final_gap is None or not head:
        return [e.routes for e in head]
    # the coarse solve is within about 0.3 % of the default K's: a solution further behind the best
    # than final_gap cannot overtake it there
    limit = head[0].makespan_s * (1.0 + settings.final_gap)
    return [e.routes for e in head if e.makespan_s <= limit]


def _best(evaluated: list[Evaluated]) -> Evaluated | None:
    best: Evaluated | None = None
    for e in evaluated:
        if e.ok and (best is None or key_better(e.key, best.key, tol=1e-3)):
            best = e
    return best


def _seeds(ctx: SearchContext, settings: BilevelSettings, rng: np.random.Generator, nb: Neighbourhood) -> list[Routes]:
    inst = ctx.inst
    if nb.granular:
        # At scale a descent from a random start, the Euclidean split's own descents or the
        # max-demand owners' nearest-neighbour orders costs tens of seconds (52 s of a 118 s seeding
        # at 96 sites, profiled) and ends no better than the one from regret insertion on the
        # surrogate; the owners' start is kept only when regret insertion misses the demand rule.
        starts = [regret_insertion(inst, ctx.surrogate)]
        owners = demand_seed(inst) if assignment_problems(inst, starts[0]) else None
        if owners is not None:
            starts.append(owners)
    else:
        starts = [
            euclidean_assignment(inst, rng, restarts=settings.restarts, deadline=ctx.search_deadline),
            regret_insertion(inst, ctx.surrogate),
        ]
        owners = demand_seed(inst)
        if owners is not None:
            starts.append(owners)
        starts.extend(random_assignment(inst, rng) for _ in range(settings.restarts))
    if ctx.warm is not None:
        starts.insert(0, ctx.warm)  # the current plan of a live operation, when re-planning
    optima: dict[Routes, tuple[float, float, float]] = {}
    for s in starts:
        if ctx.out_of_budget:
            break
        res = local_search(inst, s, ctx.surrogate, neighbourhood=nb, deadline=ctx.search_deadline)
        optima[res.routes] = res.key
    admissible = [(k, r) for r, k in optima.items() if not assignment_problems(inst, r)]
    admissible.sort(key=lambda e: (e[0], e[1]))
    pool = [r for _, r in admissible[: settings.pool]]
    if not pool:
        # Nothing admissible from the surrogate's descents: hand the lower level the raw starts so the
        # diagnosis sees real route results.
        pool = list(dict.fromkeys(starts))[: settings.pool]
    return pool


def _random_repair(inst: Instance, partial: Routes, order: list[str], cost: RouteCost, rng: np.random.Generator) -> Routes:
    """Each site to a random UAV that can take it (capability, capacity left), at its cheapest place.

    The surrogate's ranking can keep a greedy repair from ever leaving a local optimum it misranks;
    a random owner gets the lower level to judge an assignment the surrogate would not pick.
    """
    routes = list(partial)
    load = Counter((m, inst.site_types[inst.site_index(s)]) for m, r in enumerate(routes) for s in r)
    for s in order:
        typ = inst.site_types[inst.site_index(s)]
        able = [m for m in inst.free_vehicles if load[(m, typ)] < inst.cap(m, typ)]
        if not able:
            able = [m for m in inst.free_vehicles if inst.can_serve(m, s)]
        m = able[int(rng.integers(len(able)))]
        r = routes[m]
        routes[m] = min((r[:p] + (s,) + r[p:] for p in range(len(r) + 1)), key=lambda q: (cost(m, q), q))
        load[(m, typ)] += 1
    return tuple(routes)


def enumerate_solutions(inst: Instance, limit: int) -> list[Routes] | None:
    """Every admissible (assignment, order) solution, or None when there are more than ``limit``."""
    free = inst.free_sites
    if len(free) > 8:
        return None
    options = [[m for m in inst.free_vehicles if inst.can_serve(m, s)] for s in free]
    if math.prod(len(o) for o in options) > 50 * limit:
        return None
    out: list[Routes] = []
    for owners in itertools.product(*options):
        groups: list[list[str]] = [[] for _ in range(inst.n_vehicles)]
        for s, m in zip(free, owners, strict=True):
            groups[m].append(s)
        over = False
        for m, g in enumerate(groups):
            for k, n in Counter(inst.site_types[inst.site_index(s)] for s in g).items():
                if n > inst.cap(m, k):
                    over = True
        if over:
            continue
        base: Routes = tuple(_or(inst.fixed[m], tuple(groups[m])) for m in range(inst.n_vehicles))
        if assignment_problems(inst, base):  # demand does not depend on the order
            continue
        perms: list[list[tuple[str, ...]]] = [
            [r] if inst.fixed[m] is not None else list(itertools.permutations(r)) for m, r in enumerate(base)
        ]
        if len(out) + math.prod(len(p) for p in perms) > limit:
            return None
        out.extend(tuple(combo) for combo in itertools.product(*perms))
    return out


def _or(fixed: tuple[str, ...] | None, free: tuple[str, ...]) -> tuple[str, ...]:
    return fixed if fixed is not None else free


def exhaustive(ctx: SearchContext, solutions: list[Routes], settings: BilevelSettings) -> SearchOutcome:
    """Solve every admissible solution at the default K, skipping those a lower bound rules out."""
    inst = ctx.inst
    outcome = SearchOutcome(None, "exhaustive", exhaustive=True)
    if not solutions:
        return outcome

    def lb(routes: Routes) -> float:
        return max(ctx.estimator.lower_bound(inst.vehicle_ids[m], r) for m, r in enumerate(routes))

    order = sorted(solutions, key=lambda r: (solution_key(inst, r, ctx.surrogate), r))
    i = 0
    while i < len(order):
        if ctx.out_of_budget:
            outcome.stop_reason = "budget"
            outcome.exhaustive = False
            break
        batch: list[Routes] = []
        while i < len(order) and len(batch) < settings.batch_size:
            cand = order[i]
            i += 1
            if outcome.best is not None and lb(cand) > outcome.best.makespan_s + 1e-3:
                continue
            batch.append(cand)
        if not batch:
            continue
        results = ctx.evaluate(batch, ctx.final_options)
        outcome.candidates.extend(results)
        for e in results:
            if e.ok and (outcome.best is None or key_better(e.key, outcome.best.key, tol=1e-3)):
                outcome.best = e
        ctx.report(f"exhaustive: {i}/{len(order)} solutions")
    return outcome


# Perturbations as tasks (BilevelSettings.parallel_kicks). A task carries what its perturbation
# reads of the search: the incumbent, every coarse solve so far (without trajectories: the search
# reads status and time) and the solutions seen; the worker keeps what it builds from the instance
# (the neighbourhood, the surrogate's tables) per search and thread, so each search builds them once
# per worker, starting from the driver's leg rows where it shares the driver's machine (read, not
# computed again: the same values). The answers are merged in task order, so the plan is the same on
# any executor.


@dataclass(frozen=True)
class _KickTask:
    token: str  # the search's: what a worker built for it is kept under this
    inst: Instance  # without its caches
    surrogate: SurrogateOptions
    final_options: TrajectoryOptions
    coarse_options: TrajectoryOptions
    settings: BilevelSettings
    incumbent: Routes
    solved: tuple[tuple[str, tuple[str, ...], RouteResult], ...]  # every coarse solve so far, in order
    seen: frozenset[Routes]
    seed: int
    deadline_unix_s: float  # the search's own deadline (time.time(): the same clock in every process of a machine)
    legs: SharedLegs | None  # the driver's leg rows, for a worker on its machine to read rather than compute


@dataclass(frozen=True)
class _KickAnswer:
    found: Routes
    stop: str
    rounds: int
    solved: tuple[tuple[RouteKey, RouteResult, float], ...]  # the task's own solves and their CPU s, in order
    batches: tuple[tuple[float, ...], ...]
    seen: tuple[Routes, ...]  # the solutions it evaluated that the search had not seen


class _KickTasks:
    """The driver's side: makes a perturbation's task from what the search knows, starts it on the
    evaluator's executor, and takes its answer in (its solves, the solutions it saw, what it found)."""

    def __init__(self, ctx: SearchContext, settings: BilevelSettings, nb: Neighbourhood):
        self.ctx, self.settings = ctx, settings
        self.token = uuid.uuid4().hex
        self.bare = Instance(**{f.name: getattr(ctx.inst, f.name) for f in fields(Instance) if not f.name.startswith("_")})
        self._slim: dict[tuple[str, tuple[str, ...]], RouteResult] = {}
        # inline, the tasks run in this thread on the search's own instance, neighbourhood and surrogate
        _worker_state()[self.token] = (ctx.inst, nb, ctx.estimator)
        self.legs = ctx.estimator.share_site_legs() if ctx.evaluator.executor is not None else None

    def close(self) -> None:
        _worker_state().pop(self.token, None)
        if self.legs is not None:
            self.legs.close()

    def submit(self, best: Evaluated, seen: dict[Routes, Evaluated], rng: np.random.Generator) -> Future[_KickAnswer]:
        """A perturbation of ``best`` from what the search knows now, started on the executor."""
        ctx, coarse = self.ctx, self.ctx.coarse_options
        for (vid, seq), res in ctx.evaluator.solved_at(coarse).items():
            if (vid, seq) not in self._slim:
                self._slim[(vid, seq)] = _slim(res)
        deadline = time.time() + max(0.0, ctx.search_deadline - time.perf_counter())
        task = _KickTask(
            self.token, self.bare, ctx.estimator.options, ctx.final_options, coarse, self.settings, best.routes,
            tuple((vid, seq, res) for (vid, seq), res in self._slim.items()), frozenset(seen),
            int(rng.integers(0, 2**63 - 1)), deadline, self.legs,
        )
        return ctx.evaluator.submit_task(_run_kick, task)

    def merge(self, future: Future[_KickAnswer], seen: dict[Routes, Evaluated]) -> tuple[Evaluated, str, int]:
        """Wait for a perturbation and take in what it learnt: (what it found, its stop, its rounds).

        A worker left idle meanwhile (the others wait behind this one) starts on the routes of the
        best solutions so far at the default K, which the search's end re-solves (_finalise).
        """
        ctx, coarse = self.ctx, self.ctx.coarse_options
        a = ctx.evaluator.task_result(future, idle_work=lambda: self._final_keys(seen))
        for key, res, cpu in a.solved:
            ctx.evaluator.absorb(key, res, cpu)
        ctx.evaluator.stats.batches.extend(a.batches)
        new = [ctx.score(r, coarse) for r in a.seen if r not in seen]
        seen.update({e.routes: e for e in new})
        ctx.note(new, coarse)
        return seen[a.found], a.stop, a.rounds

    def _final_keys(self, seen: dict[Routes, Evaluated]) -> list[RouteKey]:
        """The routes the search's end would re-solve first if it ended now (_finalise), best first."""
        ctx = self.ctx
        ranked = heapq.nsmallest(self.settings.final_candidates, (e for e in seen.values() if e.ok), key=lambda e: (e.key, e.routes))
        return [ctx.route_key(m, r, ctx.final_options) for routes in _first_finals(ranked, self.settings) for m, r in enumerate(routes)]


def _kicks_as_tasks(
    ctx: SearchContext, settings: BilevelSettings, nb: Neighbourhood, best: Evaluated, seen: dict[Routes, Evaluated], rng: np.random.Generator
) -> tuple[Evaluated, str, int, int]:
    """The iterated local search with ``parallel_kicks`` perturbations in flight: (best, stop, kicks, rounds).

    Perturbation i starts once perturbation i − parallel_kicks has been taken in, from the best and
    the solves known then, and the answers are taken in in the order started, so what each one saw,
    hence the plan, does not depend on the workers or on which answer came first. The window, not a
    round of tasks waited for together, keeps the workers busy when one perturbation's descent runs
    long. Once ``kicks`` in a row brought nothing (or the budget is spent) none is started; those in
    flight are still taken in. As one after another, ``kicks`` perturbations of the best in a row
    that bring nothing end the search: one started from a best beaten since does not count.
    """
    tasks = _KickTasks(ctx, settings, nb)
    pending: deque[tuple[Routes, Future[_KickAnswer]]] = deque()  # (the best it perturbs, its answer)
    stop, kicks, idle, rounds, stopping = "local optimum", 0, 0, 0, False
    try:
        while True:
            while not stopping and len(pending) < settings.parallel_kicks:
                if ctx.out_of_budget:
                    stop, stopping = "budget", True
                    break
                pending.append((best.routes, tasks.submit(best, seen, rng)))
            if not pending:
                break
            base, future = pending.popleft()
            found, why, r = tasks.merge(future, seen)
            kicks += 1
            rounds += r
            if found.ok and key_better(found.key, best.key):
                best, idle = found, 0
            elif base == best.routes:
                idle += 1  # only a perturbation of the best counts against it, not one of a best since beaten
            if why == "budget":
                stop = "budget"
            stopping = stopping or why == "budget" or idle >= settings.kicks
            ctx.report(f"perturbation {kicks}: best K = {ctx.coarse_options.k} makespan {ctx.best_coarse:.2f} s")
    finally:
        ctx.evaluator.cancel_tasks([f for _, f in pending])
        tasks.close()
    return best, stop, kicks, rounds


def _slim(res: RouteResult) -> RouteResult:
    """What a perturbation reads of a solve (status, reason, time): no trajectory, arrivals or solver stats."""
    return replace(res, arrivals=(), trajectory=None, steps=None, solver=SolverStats(), margin_basis=None)


_LOCAL = threading.local()
_KEPT_SEARCHES = 2  # per worker thread: a Dask worker may serve two searches at once


def _worker_state() -> dict[str, tuple[Instance, Neighbourhood, RouteEstimator]]:
    state: dict[str, tuple[Instance, Neighbourhood, RouteEstimator]] | None = getattr(_LOCAL, "state", None)
    if state is None:
        state = _LOCAL.state = {}
    return state


class _TaskSeen(dict[Routes, Evaluated]):
    """A task's ``seen``: the search's solutions (scored from the cache when first read) and its own."""

    def __init__(self, ctx: SearchContext, known: frozenset[Routes]):
        super().__init__()
        self.ctx, self.known = ctx, known

    def __contains__(self, routes: object) -> bool:
        return dict.__contains__(self, routes) or routes in self.known

    def __missing__(self, routes: Routes) -> Evaluated:
        if routes not in self.known:
            raise KeyError(routes)
        ev = self[routes] = self.ctx.score(routes, self.ctx.coarse_options)
        return ev

    def own(self) -> tuple[Routes, ...]:
        return tuple(r for r in self if r not in self.known)


class _TaskEvaluator(RouteEvaluator):
    """Solves inline (in the task) and keeps a log of them for the answer."""

    def __init__(self, *args: Any, **kwargs: Any):
        super().__init__(*args, **kwargs)
        self.log: list[tuple[RouteKey, RouteResult, float]] = []

    def _store(self, key: RouteKey, result: RouteResult, cpu_s: float) -> None:
        super()._store(key, result, cpu_s)
        self.log.append((key, result, cpu_s))


def _run_kick(task: _KickTask, cancel: threading.Event | None = None) -> _KickAnswer:
    """One perturbation as a task (module level: it pickles by reference); ``cancel`` only inline."""
    if time.time() >= task.deadline_unix_s:  # queued behind others past the budget: nothing to do
        return _KickAnswer(task.incumbent, "budget", 0, (), (), ())
    state = _worker_state()
    if task.token not in state:
        while len(state) >= _KEPT_SEARCHES:
            del state[next(iter(state))]
        estimator = RouteEstimator(task.inst.problem, task.surrogate)
        if task.legs is not None:
            estimator.adopt_site_legs(task.legs)
        state[task.token] = (task.inst, Neighbourhood(task.inst), estimator)
    inst, nb, estimator = state[task.token]
    evaluator = _TaskEvaluator(inst.problem, None, cancel)
    for vid, seq, res in task.solved:
        evaluator.preload((vid, seq, task.coarse_options), res)
    now = time.perf_counter()
    ctx = SearchContext(
        inst=inst, evaluator=evaluator, estimator=estimator, final_options=task.final_options,
        coarse_options=task.coarse_options, deadline=now + (task.deadline_unix_s - time.time()), started=now,
        final_solutions=0,
    )
    seen = _TaskSeen(ctx, task.seen)
    found, stop, rounds = _kick(ctx, task.settings, nb, seen[task.incumbent], seen, np.random.default_rng(task.seed))
    seen.setdefault(found.routes, found)
    return _KickAnswer(found.routes, stop, rounds, tuple(evaluator.log), tuple(evaluator.stats.batches), seen.own())
