"""The paper's improved genetic algorithm (IGA, §2.3 and its ref. [24]), kept as a baseline.

As the paper describes it: a hybrid encoding of assignment and sequence (a permutation of the sites
plus the UAV of each site; a UAV's route is its sites in permutation order), elitist archives of
feasible and of infeasible solutions that take part in parent selection, adaptive crossover and
mutation rates (Srinivas & Patnaik: individuals better than the mean are disturbed less), and a
periodic local search on the best individual. Every fitness is the exact lower level at the default
K, as in the paper; a generation's new individuals are solved in one parallel batch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gcs_planner.assignment.bilevel import SearchOutcome
from gcs_planner.assignment.constraints import Instance, Routes
from gcs_planner.assignment.context import Evaluated, SearchContext
from gcs_planner.assignment.search import Neighbourhood, key_better


@dataclass(frozen=True)
class GASettings:
    """Knobs of the paper's improved genetic algorithm (population, generations, rates, local search)."""

    population: int = 30
    generations: int = 60
    elite: int = 4  # size of each archive (feasible, infeasible)
    pc_max: float = 0.9
    pm_max: float = 0.3
    local_search_every: int = 5  # generations between local searches on the best individual
    local_search_moves: int = 8  # sampled neighbour moves solved per local search
    stall_generations: int = 15  # generations without improvement that end the run
    tournament: int = 2


Chromosome = tuple[tuple[str, ...], tuple[int, ...]]  # (permutation of free sites, UAV index per permutation slot)


def decode(inst: Instance, ch: Chromosome) -> Routes:
    perm, owner = ch
    routes: list[list[str]] = [list(r) if r is not None else [] for r in inst.fixed]
    for s, m in zip(perm, owner, strict=True):
        routes[m].append(s)
    return tuple(tuple(r) for r in routes)


def _repair(inst: Instance, perm: tuple[str, ...], owner: list[int], rng: np.random.Generator) -> tuple[int, ...]:
    """Move sites off UAVs that cannot serve them or are over capacity, to ones with room."""
    load: dict[tuple[int, str], int] = {}
    for i, s in enumerate(perm):
        typ = inst.site_types[inst.site_index(s)]
        m = owner[i]
        if not inst.can_serve(m, s) or load.get((m, typ), 0) >= inst.cap(m, typ):
            room = [v for v in inst.free_vehicles if load.get((v, typ), 0) < inst.cap(v, typ)]
            if room:
                m = room[int(rng.integers(len(room)))]
            owner[i] = m
        load[(m, typ)] = load.get((m, typ), 0) + 1
    return tuple(owner)


def _random(inst: Instance, rng: np.random.Generator) -> Chromosome:
    perm = tuple(str(s) for s in rng.permutation(np.array(inst.free_sites, dtype=object)))
    owner = [int(rng.choice(inst.free_vehicles)) for _ in perm]
    return perm, _repair(inst, perm, owner, rng)


def _order_crossover(a: tuple[str, ...], b: tuple[str, ...], rng: np.random.Generator) -> tuple[str, ...]:
    n = len(a)
    if n < 2:
        return a
    i, j = sorted(int(x) for x in rng.choice(n, size=2, replace=False))
    middle = a[i : j + 1]
    rest = [s for s in b if s not in middle]
    return tuple(rest[:i]) + middle + tuple(rest[i:])


def genetic(ctx: SearchContext, settings: GASettings, rng: np.random.Generator) -> SearchOutcome:
    inst = ctx.inst
    opts = ctx.final_options
    if not inst.free_sites:
        [ev] = ctx.evaluate([decode(inst, ((), ()))], opts)
        return SearchOutcome(ev if ev.ok else None, "converged", 0, [ev])
    nb = Neighbourhood(inst)
    population = [_random(inst, rng) for _ in range(settings.population)]
    feasible: list[Evaluated] = []
    infeasible: list[Evaluated] = []
    all_evals: list[Evaluated] = []
    best: Evaluated | None = None
    stall = 0
    stop = "converged"
    gen = 0

    def fitness(e: Evaluated) -> float:
        # One scalar for the adaptive rates: makespan plus a penalty per violated constraint.
        mk = e.key[1] if math.isfinite(e.key[1]) else 10_000.0
        return mk + 1_000.0 * e.key[0]

    def merge_archives(evs: list[Evaluated]) -> None:
        nonlocal feasible, infeasible
        pool_f = {e.routes: e for e in [*feasible, *(e for e in evs if e.ok)]}
        pool_i = {e.routes: e for e in [*infeasible, *(e for e in evs if not e.ok)]}
        feasible = sorted(pool_f.values(), key=lambda e: (e.key, e.routes))[: settings.elite]
        infeasible = sorted(pool_i.values(), key=lambda e: (fitness(e), e.routes))[: settings.elite]

    scored: list[tuple[Chromosome, Evaluated]] = []
    for gen in range(1, settings.generations + 1):
        if ctx.out_of_budget:
            stop = "budget"
            break
        evs = ctx.evaluate([decode(inst, c) for c in population], opts)
        all_evals.extend(evs)
        scored = list(zip(population, evs, strict=True))
        merge_archives(evs)
        improved = False
        if feasible and (best is None or key_better(feasible[0].key, best.key, tol=1e-3)):
            best, improved = feasible[0], True
        if gen % settings.local_search_every == 0 and best is not None and not ctx.out_of_budget:
            moves = list(dict.fromkeys(nb.moves(best.routes)))
            picks = [moves[int(i)] for i in rng.choice(len(moves), size=min(settings.local_search_moves, len(moves)), replace=False)]
            ls = ctx.evaluate(picks, opts)
            all_evals.extend(ls)
            merge_archives(ls)
            if feasible and key_better(feasible[0].key, best.key, tol=1e-3):
                best, improved = feasible[0], True
        stall = 0 if improved else stall + 1
        ctx.report(f"GA generation {gen}: best {best.makespan_s:.2f} s" if best else f"GA generation {gen}: none feasible")
        if stall >= settings.stall_generations:
            break
        population = _next_generation(inst, scored, feasible, infeasible, settings, rng, fitness)
    return SearchOutcome(best, stop, gen, sorted(all_evals, key=lambda e: e.key)[:3])


def _chromosome_of(inst: Instance, routes: Routes) -> Chromosome:
    perm: list[str] = []
    owner: list[int] = []
    for m, r in enumerate(routes):
        if inst.fixed[m] is None:
            perm.extend(r)
            owner.extend([m] * len(r))
    return tuple(perm), tuple(owner)


def _next_generation(
    inst: Instance,
    scored: list[tuple[Chromosome, Evaluated]],
    feasible: list[Evaluated],
    infeasible: list[Evaluated],
    settings: GASettings,
    rng: np.random.Generator,
    fitness,
) -> list[Chromosome]:
    pool = [(c, fitness(e)) for c, e in scored]
    pool += [(_chromosome_of(inst, e.routes), fitness(e)) for e in [*feasible, *infeasible]]
    fits = np.array([f for _, f in pool])
    f_min, f_avg = float(fits.min()), float(fits.mean())

    def rate(f: float, r_max: float) -> float:
        if f <= f_avg and f_avg > f_min:
            return r_max * (f - f_min) / (f_avg - f_min)
        return r_max

    def pick() -> tuple[Chromosome, float]:
        idx = rng.choice(len(pool), size=settings.tournament, replace=False)
        return min((pool[int(i)] for i in idx), key=lambda e: e[1])

    nxt: list[Chromosome] = [_chromosome_of(inst, e.routes) for e in feasible[: max(1, settings.elite // 2)]]
    while len(nxt) < settings.population:
        (a, fa), (b, fb) = pick(), pick()
        child_perm, child_owner = a
        if rng.random() < rate(min(fa, fb), settings.pc_max):
            child_perm = _order_crossover(a[0], b[0], rng)
            own_a = dict(zip(a[0], a[1], strict=True))
            own_b = dict(zip(b[0], b[1], strict=True))
            child_owner = tuple(own_a[s] if rng.random() < 0.5 else own_b[s] for s in child_perm)
        perm, owner = list(child_perm), list(child_owner)
        if rng.random() < rate(fa, settings.pm_max) and len(perm) > 1:
            i, j = (int(x) for x in rng.choice(len(perm), size=2, replace=False))
            perm[i], perm[j] = perm[j], perm[i]
            owner[i], owner[j] = owner[j], owner[i]
        if rng.random() < rate(fa, settings.pm_max):
            i = int(rng.integers(len(perm)))
            capable = [m for m in inst.free_vehicles if inst.can_serve(m, perm[i])]
            owner[i] = int(capable[int(rng.integers(len(capable)))])
        nxt.append((tuple(perm), _repair(inst, tuple(perm), owner, rng)))
    return nxt
