"""Proven optima of small random instances, by exhaustive search in our own model (offline).

    python bench/optima.py [--count 20] [--out tests/assignment/data/optima.json]
    python bench/optima.py --no-planner --append --sizes 8x3,9x3,10x3,11x3,12x3,8x2,9x2 --first-seed 2000 --count 14
    python bench/optima.py --check [--seeds 4] [--from-seed 2] [--min-sites 8]   # the planner's gap to each optimum, every seed

"Our own model" is the planner's: every route solved by the lower level at the default K with the
scenario's robust margins, the upper level's constraints (capability, capacity per type, demand
rule, endurance) checked exactly. The instances come from bench/instances.py (2–3 UAVs of both
kinds, random wind, both terminal conditions, capability limits, a demand rule).

The proof (``--proof bnb``, the default) is a best-first branch and bound over assignments:

1. every site → UAV map within capability, capacity and the demand rule is listed, each bounded by
   the largest, over its UAVs, of the least lower bound over the orders of that UAV's sites (per leg:
   the least time between the two ε-discs at top airspeed with the mean wind, valid for any
   trajectory of the nominal dynamics; ``surrogate.leg_lower_bound_s``);
2. by increasing bound, each assignment's site sets (the largest bound first) are resolved: a set's
   orders are solved at the default K by increasing lower bound until the next bound reaches its best
   solved order or the incumbent makespan; a set no better than the incumbent drops the assignment;
3. the first assignment whose bound reaches the incumbent ends it: the incumbent is the optimum.

The incumbent starts at the planner's makespan U (or at infinity with ``--no-planner``). The
previous proof (``--proof enumerate``: every (UAV, ordered subset) whose bound is below U solved,
then every admissible assignment scored) is kept as the baseline. The file keeps each scenario, its
optimum, the routes reaching it and how it was proven; tests/assignment checks that the planner gets
within 0.5 % of it.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import sys
import time
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from assignment import cpu_s  # noqa: E402
from instances import generate  # noqa: E402

from gcs_planner.assignment import PlannerOptions, build_instance, plan_problem  # noqa: E402
from gcs_planner.assignment.constraints import Instance, Routes, assignment_problems  # noqa: E402
from gcs_planner.assignment.executor import RouteEvaluator, local_pool  # noqa: E402
from gcs_planner.assignment.surrogate import RouteEstimator  # noqa: E402
from gcs_planner.model import Problem, problem_from_scenario  # noqa: E402
from gcs_planner.scenario import parse_scenario  # noqa: E402

MAX_ROUTES = 700  # routes to solve per instance: keeps one proof under a few minutes


def candidate_routes(inst: Instance, est: RouteEstimator, bound_s: float) -> list[tuple[int, tuple[str, ...]]]:
    """Every (UAV, order) within capability and capacity whose lower bound is below ``bound_s``."""
    out: list[tuple[int, tuple[str, ...]]] = []
    for m in range(inst.n_vehicles):
        able = [s for s in inst.site_ids if inst.can_serve(m, s)]
        for k in range(1, len(able) + 1):
            for perm in itertools.permutations(able, k):
                per_type = Counter(inst.site_types[inst.site_index(s)] for s in perm)
                if any(n > inst.cap(m, t) for t, n in per_type.items()):
                    continue
                if est.lower_bound(inst.vehicle_ids[m], perm) < bound_s:
                    out.append((m, perm))
    return out


def prove(d: dict[str, Any], pb: Problem, upper_s: float, executor: Any, *, max_routes: int = MAX_ROUTES) -> dict[str, Any] | None:
    """The optimum of ``pb`` by enumeration (the previous proof, kept as the baseline), or None if too many routes."""
    inst = build_instance(pb)
    est = RouteEstimator(pb)
    routes = candidate_routes(inst, est, upper_s * (1 + 1e-9))
    if len(routes) > max_routes:
        return None
    options = PlannerOptions().route_options()
    ev = RouteEvaluator(pb, executor)
    results = ev.evaluate([(inst.vehicle_ids[m], seq, options) for m, seq in routes])
    best: dict[tuple[int, frozenset[str]], tuple[float, tuple[str, ...]]] = {}
    for (m, seq), res in zip(routes, results, strict=True):
        if not res.ok or res.total_time_s > inst.max_duration_s[m] * (1 + 1e-9):
            continue
        key = (m, frozenset(seq))
        if key not in best or res.total_time_s < best[key][0]:
            best[key] = (res.total_time_s, seq)
    optimum, argbest = upper_s, None
    for groups in admissible_assignments(inst):
        times, orders = [], []
        for m, g in enumerate(groups):
            if not g:
                times.append(0.0)
                orders.append(())
                continue
            got = best.get((m, frozenset(g)))
            if got is None:  # every order of g is at least U long (lower bound) or failed
                break
            times.append(got[0])
            orders.append(got[1])
        else:
            if max(times) < optimum - 1e-9:
                optimum, argbest = max(times), orders
    return {
        "scenario": d,
        "optimum_makespan_s": optimum,
        "optimal_routes": {inst.vehicle_ids[m]: list(r) for m, r in enumerate(argbest)} if argbest else None,
        "planner_makespan_s": upper_s,
        "routes_solved": len(routes),
        "proof": {"method": "enumerate", "bound": BOUND, "routes_solved": len(routes)},
    }


BOUND = "per leg: discs of radius ε, top airspeed plus the mean wind along the leg (surrogate.leg_lower_bound_s)"


def admissible_assignments(inst: Instance) -> list[Routes]:
    """Every site → UAV map within capability, capacity and the demand rule, as site groups per UAV."""
    options_per_site = [[m for m in range(inst.n_vehicles) if inst.can_serve(m, s)] for s in inst.site_ids]
    out: list[Routes] = []
    for owners in itertools.product(*options_per_site):
        groups = tuple(tuple(s for s, o in zip(inst.site_ids, owners, strict=True) if o == m) for m in range(inst.n_vehicles))
        if not assignment_problems(inst, groups):  # capacity, demand rule (order-free)
            out.append(groups)
    return out


class _Orders:
    """One UAV's orders of one site set, by increasing lower bound, solved lazily from the cheapest bound on."""

    def __init__(self, legs: np.ndarray, index: dict[str, int], group: tuple[str, ...]):
        self.group = group
        perms = np.array(list(itertools.permutations(range(len(group)))), dtype=int)
        ids = np.array([index[s] + 1 for s in group], dtype=int)[perms]
        path = np.hstack([np.zeros((len(ids), 1), dtype=int), ids, np.zeros((len(ids), 1), dtype=int)])
        lb = legs[path[:, :-1], path[:, 1:]].sum(axis=1)
        order = np.argsort(lb, kind="stable")
        self.lb = lb[order]
        self.perms = perms[order]
        self.next = 0  # orders before this one are solved
        self.best_s = math.inf
        self.best_order: tuple[str, ...] = ()

    @property
    def bound_s(self) -> float:
        """A valid lower bound on this set's best order: the best solved, or the least unsolved bound."""
        rest = float(self.lb[self.next]) if self.next < len(self.lb) else math.inf
        return min(self.best_s, rest)

    def pending(self, cutoff_s: float, batch: int) -> list[tuple[str, ...]]:
        """The next orders that could still beat both ``cutoff_s`` and the best solved one."""
        limit = min(cutoff_s, self.best_s)
        stop = int(np.searchsorted(self.lb, limit, side="left"))
        stop = min(stop, self.next + batch)
        return [tuple(self.group[i] for i in p) for p in self.perms[self.next : stop]]


def prove_bnb(
    d: dict[str, Any], pb: Problem, upper_s: float, executor: Any, *, batch: int = 4, max_routes: int = MAX_ROUTES, max_set: int = 9,
    log: Callable[[str], None] | None = None,
) -> dict[str, Any] | None:
    """The optimum of ``pb`` by best-first branch and bound over assignments (``upper_s``: a plan's makespan).

    Assignments are taken by increasing bound, max over UAVs of the least lower bound over the orders
    of its set; one whose bound reaches the incumbent ends the proof. For a taken assignment each
    UAV's set (the largest bound first) is resolved lazily: its orders are solved at the default K by
    increasing lower bound until the next bound reaches the best solved order or the incumbent, so
    the set's best order is known exactly, or known to be no better than the incumbent. A set's
    solved orders serve every assignment that contains it.
    """
    inst = build_instance(pb)
    est = RouteEstimator(pb)
    legs = [est.bound_matrix(v) for v in inst.vehicle_ids]
    index = {s: i for i, s in enumerate(inst.site_ids)}
    options = PlannerOptions().route_options()
    ev = RouteEvaluator(pb, executor)
    sets: dict[tuple[int, tuple[str, ...]], _Orders] = {}

    def orders(m: int, g: tuple[str, ...]) -> _Orders:
        key = (m, g)
        if key not in sets:
            sets[key] = _Orders(legs[m], index, g)
        return sets[key]

    assignments = admissible_assignments(inst)
    if any(len(g) > max_set for a in assignments for g in a):
        return None  # a UAV could take more than max_set sites: too many orders to rank
    keyed = sorted(
        ((max((orders(m, g).bound_s for m, g in enumerate(a) if g), default=0.0), a) for a in assignments),
        key=lambda t: t[0],
    )
    incumbent, argbest, solved, taken = upper_s, None, 0, 0
    for bound, a in keyed:
        if bound >= incumbent - 1e-9:
            break
        taken += 1
        times: list[float] = []
        for m in sorted((m for m, g in enumerate(a) if g), key=lambda m: -orders(m, a[m]).bound_s):
            o = orders(m, a[m])
            while True:
                todo = o.pending(incumbent, batch)
                if not todo:
                    break
                if solved + len(todo) > max_routes:
                    return None
                res = ev.evaluate([(inst.vehicle_ids[m], seq, options) for seq in todo])
                solved += len(todo)
                o.next += len(todo)
                for seq, r in zip(todo, res, strict=True):
                    if r.ok and r.total_time_s <= inst.max_duration_s[m] * (1 + 1e-9) and r.total_time_s < o.best_s:
                        o.best_s, o.best_order = r.total_time_s, seq
            if log is not None:
                log(f"  {inst.vehicle_ids[m]} {len(a[m])} sites: {o.next}/{len(o.lb)} orders solved, best {o.best_s:.2f} s, "
                    f"least bound {float(o.lb[0]):.2f} s, incumbent {incumbent:.2f} s, {solved} routes")
            if o.best_s >= incumbent:
                break
            times.append(o.best_s)
        else:
            span = max(times, default=0.0)
            if span < incumbent - 1e-9:
                incumbent = span
                argbest = tuple(orders(m, g).best_order if g else () for m, g in enumerate(a))
    return {
        "scenario": d,
        "optimum_makespan_s": incumbent,
        "optimal_routes": {inst.vehicle_ids[m]: list(r) for m, r in enumerate(argbest)} if argbest else None,
        "planner_makespan_s": upper_s,
        "routes_solved": solved,
        "proof": {
            "method": "branch and bound over assignments, orders by lower bound",
            "bound": BOUND,
            "routes_solved": solved,
            "admissible_assignments": len(assignments),
            "assignments_taken": taken,
            "site_sets_bounded": len(sets),
        },
    }


def check(path: str, seeds: int, exhaustive_limit: int, min_sites: int = 0, first_seed: int = 0) -> None:
    """Plan every stored instance of at least ``min_sites`` sites on seeds first_seed..seeds-1 (heuristic search forced), print the gaps."""
    from gcs_planner.assignment import BilevelSettings

    entries = [e for e in json.loads(Path(path).read_text(encoding="utf-8"))["instances"] if len(e["scenario"]["sites"]) >= min_sites]
    pool = local_pool()
    gaps: list[float] = []
    for e in entries:
        sc = parse_scenario(e["scenario"])
        pb = problem_from_scenario(sc)
        row = []
        for seed in range(first_seed, seeds):
            t = time.perf_counter()
            opts = PlannerOptions(executor=pool, seed=seed, bilevel=BilevelSettings(exhaustive_limit=exhaustive_limit))
            plan = plan_problem(pb, opts, scenario=sc)
            gap = plan.makespan_s / e["optimum_makespan_s"] - 1 if plan.ok else math.inf
            gaps.append(gap)
            row.append(f"{100 * gap:+.2f} % ({time.perf_counter() - t:.0f} s, {plan.search['stop_reason']})")
        size = f"{len(e['scenario']['sites'])} sites, {len(e['scenario']['fleet'])} UAVs"
        print(f"seed {e['seed']} ({size}) optimum {e['optimum_makespan_s']:.2f} s: " + ", ".join(row), flush=True)
    within = sum(1 for g in gaps if g <= 0.005)
    print(f"{within}/{len(gaps)} runs within 0.5 %; worst {100 * max(gaps):+.2f} %")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=20)
    ap.add_argument("--first-seed", type=int, default=1000)
    ap.add_argument("--sizes", default="5x2,6x2,5x3,6x3,7x2", help="SITESxUAVS,… drawn in turn by seed (seed mod their number)")
    ap.add_argument("--proof", choices=["bnb", "enumerate"], default="bnb", help="branch and bound, or every route below U (the previous proof)")
    ap.add_argument("--max-routes", type=int, default=MAX_ROUTES, help="give an instance up past this many route solves")
    ap.add_argument("--verbose", action="store_true", help="print each site set the proof resolves")
    ap.add_argument("--append", action="store_true", help="keep the stored instances and add the new ones")
    ap.add_argument("--no-planner", action="store_true", help="bnb without the planner's makespan as the first incumbent (the heuristic runs in --check)")
    ap.add_argument("--out", default="tests/assignment/data/optima.json")
    ap.add_argument("--check", action="store_true", help="plan the stored instances (heuristic search) and print the gaps")
    ap.add_argument("--seeds", type=int, default=4, help="with --check: seeds below this")
    ap.add_argument("--from-seed", type=int, default=0, help="with --check: the first seed (seeds 0 and 1 run already: --from-seed 2)")
    ap.add_argument("--min-sites", type=int, default=0, help="with --check: only the instances of at least this many sites")
    args = ap.parse_args()
    if args.check:
        check(args.out, args.seeds, 0, args.min_sites, args.from_seed)
        return
    try:
        sizes = [tuple(int(x) for x in item.split("x")) for item in args.sizes.split(",")]
        if any(len(z) != 2 or min(z) < 1 for z in sizes):
            raise ValueError
    except ValueError:
        sys.exit(f"error: --sizes wants SITESxUAVS,… (e.g. 10x3,12x3), got {args.sizes!r}")
    pool = local_pool()
    stored = json.loads(Path(args.out).read_text(encoding="utf-8"))["instances"] if args.append and Path(args.out).exists() else []
    found: list[dict[str, Any]] = []
    seed = args.first_seed
    while len(found) < args.count:
        seed += 1
        sites, uavs = sizes[seed % len(sizes)]
        d = generate(sites, uavs, seed, terminal=("position", "state")[seed % 2])
        sc = parse_scenario(d)
        pb = problem_from_scenario(sc)
        t, cpu = time.perf_counter(), cpu_s()
        upper_s = math.inf
        if args.proof == "enumerate" or not args.no_planner:
            plan = plan_problem(pb, PlannerOptions(executor=pool), scenario=sc)
            if not plan.ok:
                print(f"seed {seed}: {plan.status.value} ({plan.reason[:80]}), skipped", flush=True)
                continue
            upper_s = plan.makespan_s
        if args.proof == "enumerate":
            entry = prove(d, pb, upper_s, pool, max_routes=args.max_routes)
        else:
            entry = prove_bnb(d, pb, upper_s, pool, max_routes=args.max_routes, log=(lambda m: print(m, flush=True)) if args.verbose else None)
        if entry is not None and not math.isfinite(entry["optimum_makespan_s"]):
            print(f"seed {seed}: no admissible plan, skipped", flush=True)
            continue
        if entry is None:
            print(f"seed {seed}: {sites} sites, {uavs} UAVs: too many routes to prove, skipped ({time.perf_counter() - t:.0f} s)", flush=True)
            continue
        entry["seed"] = seed
        entry["proof"]["cpu_s"] = round(cpu_s() - cpu, 1)
        found.append(entry)
        if not math.isfinite(upper_s):
            del entry["planner_makespan_s"]
        gap = f"planner {upper_s:.2f} s (+{100 * (upper_s / entry['optimum_makespan_s'] - 1):.2f} %)" if math.isfinite(upper_s) else "no planner run"
        print(
            f"seed {seed}: {sites} sites, {uavs} UAVs, {d['terminal']}: optimum {entry['optimum_makespan_s']:.2f} s, "
            f"{gap}, {entry['routes_solved']} routes, "
            f"{time.perf_counter() - t:.0f} s wall, {entry['proof']['cpu_s']} s CPU",
            flush=True,
        )
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps({"instances": stored + found}, indent=1) + "\n", encoding="utf-8")
    if any(math.isnan(e["optimum_makespan_s"]) for e in found):
        sys.exit("a NaN optimum: the lower level returned NaN")


if __name__ == "__main__":
    main()
