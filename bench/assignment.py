"""Upper-level benchmark: the bi-level planner against the paper's baselines, measured in one run.

    python bench/assignment.py [--repeats 3] [--large] [--dask]

Prints, per scenario: wall time to the final plan and its makespan (medians over the repeats), the
Euclidean baseline, the GA given the same wall-clock budget as the bi-level search took, the paper's
own assignments evaluated by our lower level, and optionally the 48-site template and the Dask
LocalCluster speed-up with 1 vs 2 workers. Every figure is measured here; nothing is hard-coded
except the paper's numbers printed beside ours.
"""

from __future__ import annotations

import argparse
import statistics
import time
from dataclasses import replace

from rich.console import Console
from rich.table import Table

from gcs_planner.assignment import GASettings, PlannerOptions, plan_problem
from gcs_planner.assignment.executor import local_pool, solve_route
from gcs_planner.model import problem_from_scenario
from gcs_planner.scenario import load_scenario, parse_scenario
from gcs_planner.trajectory import TrajectoryOptions

PAPER = {
    "paper-two-uav-12-sites-deterministic": {
        "integrated": ((("1", "2", "9", "10", "11", "6"), ("7", "8", "3", "4", "5", "12")), "66.07 / 66.07"),
        "euclidean": ((("1", "2", "3", "4", "5", "6"), ("7", "8", "9", "10", "11", "12")), "94.03 / 100.63"),
    },
    "paper-two-uav-12-sites": {
        "integrated": ((("1", "2", "9", "10", "5", "6"), ("7", "8", "3", "4", "11", "12")), "75.63 / 72.65"),
    },
}


def _scenario(name: str, *, add_demand_rule: bool = False):
    sc = load_scenario(name)
    if add_demand_rule:
        # §5.2.2's 80 % rule on the §5.2.1 case: what the search gives up to meet it
        d = sc.model_dump(mode="json")
        d["min_demand"] = {"fraction": 0.8}
        d["name"] = name + "-with-demand-rule"
        sc = parse_scenario(d)
    return sc


def _run(sc, options: PlannerOptions, repeats: int):
    pb = problem_from_scenario(sc)
    walls, plans = [], []
    for _ in range(repeats):
        t = time.perf_counter()
        plans.append(plan_problem(pb, options, scenario=sc))
        walls.append(time.perf_counter() - t)
    return statistics.median(walls), plans


def _fmt_plan(plan) -> tuple[str, str, str]:
    if not plan.ok:
        return plan.status.value, "—", plan.reason[:60]
    times = " / ".join(f"{v.route.total_time_s:.2f}" for v in plan.vehicles)
    seqs = " / ".join(",".join(v.sequence) for v in plan.vehicles)
    return f"{plan.makespan_s:.2f}", times, seqs


def _paper_assignment(sc, routes, deterministic: bool) -> str:
    pb = problem_from_scenario(sc)
    opts = TrajectoryOptions(deterministic=deterministic)
    res = [solve_route(pb, v.id, r, opts) for v, r in zip(pb.vehicles, routes, strict=True)]
    from gcs_planner.assignment.constraints import build_instance, demand

    dem = demand(build_instance(pb), routes)
    return " / ".join(f"{r.total_time_s:.2f}" if r.ok else r.status.value for r in res) + f" (demand {dem:.2f})"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--large", action="store_true", help="also plan relief-8-uav-48-sites")
    ap.add_argument("--dask", action="store_true", help="Dask LocalCluster speed-up, 1 vs 2 workers")
    args = ap.parse_args()
    console = Console(width=220)
    # Warm the pool once so no row pays the workers' start-up (each row still builds its own NLPs
    # only if the structure is new to a worker).
    local_pool()
    cases = [
        ("paper-two-uav-12-sites-deterministic", True, False),
        ("paper-two-uav-12-sites-deterministic", True, True),
        ("paper-two-uav-12-sites", False, False),
    ]
    table = Table("scenario", "method", "wall s (median)", "makespan s", "t_m s", "sequences", "paper")
    ratio_rows = []
    for name, det, add_rule in cases:
        sc = _scenario(name, add_demand_rule=add_rule)
        base = PlannerOptions(deterministic=det)
        wall_b, plans_b = _run(sc, base, args.repeats)
        table.add_row(sc.name, "bilevel", f"{wall_b:.1f}", *_fmt_plan(plans_b[0]), "")
        wall_e, plans_e = _run(sc, replace(base, method="euclidean"), args.repeats)
        table.add_row("", "euclidean", f"{wall_e:.1f}", *_fmt_plan(plans_e[0]), PAPER.get(name, {}).get("euclidean", (0, ""))[1] if not add_rule else "")
        # the GA gets the bi-level search's median wall time as its budget
        ga = replace(base, method="ga", budget_s=max(wall_b, 1.0), ga=GASettings(population=30, generations=1000, stall_generations=1000))
        wall_g, plans_g = _run(sc, ga, args.repeats)
        table.add_row("", f"ga (budget {wall_b:.1f} s)", f"{wall_g:.1f}", *_fmt_plan(plans_g[0]), "")
        for label, (routes, figure) in PAPER.get(name, {}).items():
            table.add_row("", f"paper's {label} by our lower level", "", _paper_assignment(sc, routes, det), "", ",".join(routes[0]) + " / " + ",".join(routes[1]), figure)
        if plans_b[0].ok and plans_g[0].ok:
            ratio_rows.append((sc.name, plans_g[0].makespan_s / plans_b[0].makespan_s))
    if args.large:
        sc = _scenario("relief-8-uav-48-sites")
        wall_l, plans_l = _run(sc, PlannerOptions(), 1)
        mk, times, _ = _fmt_plan(plans_l[0])
        s = plans_l[0].search
        table.add_row(sc.name, "bilevel", f"{wall_l:.1f}", mk, times, f"exact {s['exact_solves']}, coarse {s['coarse_solves']}, {s['stop_reason']}", "goal ≤ 300 s")
    console.print(table)
    for name, r in ratio_rows:
        console.print(f"{name}: GA makespan / bi-level makespan at equal wall time = {r:.3f}")
    if args.dask:
        _dask_speedup(console, args.repeats)


def _dask_speedup(console: Console, repeats: int) -> None:
    from distributed import LocalCluster

    sc = _scenario("paper-two-uav-12-sites")
    walls: dict[int, float] = {}
    for n in (1, 2):
        with LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
            spec = "dask://" + cluster.scheduler_address.removeprefix("tcp://")
            _run(sc, PlannerOptions(executor=spec), 1)  # workers build their NLPs
            walls[n], _ = _run(sc, PlannerOptions(executor=spec), repeats)
    console.print(
        f"Dask LocalCluster, {sc.name}: 1 worker {walls[1]:.1f} s, 2 workers {walls[2]:.1f} s "
        f"(median of {repeats}); speed-up {walls[1] / walls[2]:.2f}×"
    )


if __name__ == "__main__":
    main()
