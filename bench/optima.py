"""Proven optima of small random instances, by exhaustive search in our own model (offline).

    python bench/optima.py [--count 20] [--out tests/assignment/data/optima.json]
    python bench/optima.py --check [--seeds 4]    # the planner's gap to each optimum, every seed

"Our own model" is the planner's: every route solved by the lower level at the default K with the
scenario's robust margins, the upper level's constraints (capability, capacity per type, demand
rule, endurance) checked exactly. For each instance (bench/instances.py, 5–7 sites, 2–3 UAVs of both
kinds, random wind, both terminal conditions, a demand rule):

1. an upper bound U: the planner's own plan;
2. every (UAV, ordered subset of the sites it can serve within its capacities) whose valid lower
   bound (discs of radius ε flown at top ground speed) is below U is solved at the default K — any
   other route cannot take part in a plan shorter than U;
3. every assignment of sites to UAVs meeting capability, capacity and the demand rule is scored
   with each UAV's best solved order of its sites; the least makespan over them (or U, when none is
   shorter) is the optimum.

The file keeps each scenario, its optimum and the routes reaching it; tests/assignment checks that
the planner gets within 0.5 % of it on every seed.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import sys
import time
from collections import Counter
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

from instances import generate  # noqa: E402

from gcs_planner.assignment import PlannerOptions, build_instance, plan_problem  # noqa: E402
from gcs_planner.assignment.constraints import Instance, assignment_problems  # noqa: E402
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


def prove(d: dict[str, Any], pb: Problem, upper_s: float, executor: Any) -> dict[str, Any] | None:
    """The optimum of ``pb`` given an upper bound (a plan's makespan), or None if too many routes."""
    inst = build_instance(pb)
    est = RouteEstimator(pb)
    routes = candidate_routes(inst, est, upper_s * (1 + 1e-9))
    if len(routes) > MAX_ROUTES:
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
    options_per_site = [[m for m in range(inst.n_vehicles) if inst.can_serve(m, s)] for s in inst.site_ids]
    for owners in itertools.product(*options_per_site):
        groups = [tuple(s for s, o in zip(inst.site_ids, owners, strict=True) if o == m) for m in range(inst.n_vehicles)]
        if assignment_problems(inst, groups):  # capacity, demand rule (order-free)
            continue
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
    }


def check(path: str, seeds: int, exhaustive_limit: int) -> None:
    """Plan every stored instance on seeds 0..seeds-1 (heuristic search forced) and print the gaps."""
    from gcs_planner.assignment import BilevelSettings

    entries = json.loads(Path(path).read_text(encoding="utf-8"))["instances"]
    pool = local_pool()
    gaps: list[float] = []
    for e in entries:
        sc = parse_scenario(e["scenario"])
        pb = problem_from_scenario(sc)
        row = []
        for seed in range(seeds):
            t = time.perf_counter()
            opts = PlannerOptions(executor=pool, seed=seed, bilevel=BilevelSettings(exhaustive_limit=exhaustive_limit))
            plan = plan_problem(pb, opts, scenario=sc)
            gap = plan.makespan_s / e["optimum_makespan_s"] - 1 if plan.ok else math.inf
            gaps.append(gap)
            row.append(f"{100 * gap:+.2f} % ({time.perf_counter() - t:.0f} s, {plan.search['stop_reason']})")
        print(f"seed {e['seed']} optimum {e['optimum_makespan_s']:.2f} s: " + ", ".join(row), flush=True)
    within = sum(1 for g in gaps if g <= 0.005)
    print(f"{within}/{len(gaps)} runs within 0.5 %; worst {100 * max(gaps):+.2f} %")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=20)
    ap.add_argument("--first-seed", type=int, default=1000)
    ap.add_argument("--out", default="tests/assignment/data/optima.json")
    ap.add_argument("--check", action="store_true", help="plan the stored instances (heuristic search) and print the gaps")
    ap.add_argument("--seeds", type=int, default=4)
    args = ap.parse_args()
    if args.check:
        check(args.out, args.seeds, 0)
        return
    pool = local_pool()
    found: list[dict[str, Any]] = []
    seed = args.first_seed
    while len(found) < args.count:
        seed += 1
        sites, uavs = [(5, 2), (6, 2), (5, 3), (6, 3), (7, 2)][seed % 5]
        d = generate(sites, uavs, seed, terminal=("position", "state")[seed % 2])
        sc = parse_scenario(d)
        pb = problem_from_scenario(sc)
        t = time.perf_counter()
        plan = plan_problem(pb, PlannerOptions(executor=pool), scenario=sc)
        if not plan.ok:
            print(f"seed {seed}: {plan.status.value} ({plan.reason[:80]}), skipped", flush=True)
            continue
        entry = prove(d, pb, plan.makespan_s, pool)
        if entry is None:
            print(f"seed {seed}: too many routes to prove, skipped", flush=True)
            continue
        entry["seed"] = seed
        found.append(entry)
        gap = plan.makespan_s / entry["optimum_makespan_s"] - 1
        print(
            f"seed {seed}: {sites} sites, {uavs} UAVs, {d['terminal']}: optimum {entry['optimum_makespan_s']:.2f} s, "
            f"planner {plan.makespan_s:.2f} s (+{100 * gap:.2f} %), {entry['routes_solved']} routes, "
            f"{time.perf_counter() - t:.0f} s",
            flush=True,
        )
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps({"instances": found}, indent=1) + "\n", encoding="utf-8")
    if any(math.isnan(e["optimum_makespan_s"]) for e in found):
        sys.exit("a NaN optimum: the lower level returned NaN")


if __name__ == "__main__":
    main()
