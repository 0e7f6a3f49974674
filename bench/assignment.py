"""Upper-level benchmark: the bi-level planner against the paper's baselines, measured in one run.

    python bench/assignment.py [--repeats 3] [--large] [--dask]
    python bench/assignment.py --vs-ortools 12,48,96      # ours vs OR-Tools at equal wall time
    python bench/assignment.py --vs-ortools 96 --layout reachable   # where the assignment decides
    python bench/assignment.py --search-cost 12 [--executor inline]   # screened vs unscreened search
    python bench/assignment.py --driver-cost 96x16,200x24 [--layout reachable]   # the search's serial part, before / today
    python bench/assignment.py --kicks-cost 48,96x16 [--executor dask://HOST:PORT]   # perturbations one at a time / in flight
    python bench/assignment.py --scaling 24x4,48x8,96x16 [--plot docs/assignment-scaling.png]
    python bench/assignment.py --small-cost 12 [--repeats 3]   # the small-instance search before / after, inline and pool
    python bench/assignment.py --leg-tables 48,96x16,200x24 [--repeats 3]   # leg rows: one thread / threads / read from the driver

``--vs-ortools`` plans each case with the bi-level search (its default budget), then gives the
OR-Tools pipeline (``--method ortools``) that wall time as its budget, and prints both makespans and
their ratio. 12 = the paper's robust 12-site template, 48 = relief-8-uav-48-sites, any other N a
generated instance of N sites and N/6 UAVs (bench/instances.py, seed 1, ``--layout`` spread or
reachable). ``--scaling NxM,…``
plans generated instances and plots wall time and solves against N (and M).

Prints, per scenario: wall time to the final plan and its makespan (medians over the repeats), the
Euclidean baseline, the GA given the same wall-clock budget as the bi-level search took, the paper's
own assignments evaluated by our lower level, and optionally the 48-site template and the Dask
LocalCluster speed-up with 1 vs 2 workers (a real deployment, `dask scheduler` and `dask worker`
processes: bench/dask_scaling.py). Every figure is measured here; nothing is hard-coded
except the paper's numbers printed beside ours.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path

import psutil
from rich.console import Console
from rich.table import Table

from gcs_planner.assignment import BilevelSettings, GASettings, PlannerOptions, plan_problem
from gcs_planner.assignment.executor import local_pool, solve_route
from gcs_planner.assignment.surrogate import RouteEstimator, SurrogateOptions, warm_compiled_dp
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


def load_line() -> str:
    """The machine's load, printed under every table: its figures are read against it."""
    return f"load average {' / '.join(f'{x:.1f}' for x in os.getloadavg())} (1 / 5 / 15 min) on {os.cpu_count()} cores"


def cpu_s() -> float:
    """CPU seconds (user + system) of this process, its reaped children and its live ones so far.

    The pool's workers live on between plans and are never reaped, so ``resource.getrusage`` with
    RUSAGE_CHILDREN would miss them; psutil reads each live worker's own counters.
    """
    me = psutil.Process()
    t = me.cpu_times()
    total = t.user + t.system + t.children_user + t.children_system
    for child in me.children(recursive=True):
        try:
            c = child.cpu_times()
        except psutil.NoSuchProcess:  # ended between the listing and the read
            continue
        total += c.user + c.system
    return total


LAST_CPU_S: list[float] = []  # CPU seconds of each plan of the last _run, beside its wall times


LAST_PHASES_S: list[tuple[float, float, float]] = []  # wall s of each plan's seeding, coarse search, default-K re-solve


def _run(sc, options: PlannerOptions, repeats: int):
    pb = problem_from_scenario(sc)
    walls, plans = [], []
    LAST_CPU_S.clear()
    LAST_PHASES_S.clear()
    for _ in range(repeats):
        marks: dict[str, float] = {}

        def mark(event, marks=marks) -> None:
            # the first "solving … seeds" ends the seeding, the first "re-solving" the coarse search
            for word in ("solving", "re-solving"):
                if event.message.startswith(word):
                    marks.setdefault(word, time.perf_counter())

        t, c = time.perf_counter(), cpu_s()
        plans.append(plan_problem(pb, options, scenario=sc, progress=mark))
        end = time.perf_counter()
        walls.append(end - t)
        LAST_CPU_S.append(cpu_s() - c)
        seeded, coarse = marks.get("solving", t), marks.get("re-solving", end)
        LAST_PHASES_S.append((seeded - t, coarse - seeded, end - coarse))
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
    ap.add_argument("--vs-ortools", metavar="CASES", help="e.g. 12,48,96: ours vs OR-Tools at equal wall time")
    ap.add_argument("--scaling", metavar="CASES", help="e.g. 24x4,48x8,96x16: cost against N and M")
    ap.add_argument("--plot", help="with --scaling: write the figure here")
    ap.add_argument("--budget", type=float, default=300.0, help="with --vs-ortools: our search's budget (s)")
    ap.add_argument("--layout", choices=["spread", "reachable"], default="spread", help="generated cases: bench/instances.py's site layout")
    ap.add_argument("--search-cost", metavar="CASES", help="e.g. 12: the screened search against the unscreened one")
    ap.add_argument("--executor", help="with --search-cost / --lower-level: inline, local, dask://HOST:PORT (default: the planner's)")
    ap.add_argument("--leg-tables", metavar="CASES", help="e.g. 96x16: every leg row filled on one thread, in threads, and read from a shared file")
    ap.add_argument("--small-cost", metavar="CASES", help="e.g. 12: the seeding of before (3 random starts) against today's, inline and on the warm pool")
    ap.add_argument("--driver-cost", metavar="CASES", help="e.g. 96x16,200x24: the search's own serial work of before against today's")
    ap.add_argument("--kicks-cost", metavar="CASES", help="e.g. 48,96x16: one perturbation after another (parallel_kicks=1) against today's in flight")
    ap.add_argument("--lower-level", metavar="CASES", help="e.g. 12,96x16: the search with the lower level of before (RK4, cold multipliers) against today's")
    args = ap.parse_args()
    console = Console(width=220)
    sys.path.insert(0, str(Path(__file__).resolve().parent))  # bench/instances.py
    if args.vs_ortools:
        return vs_ortools(console, args.vs_ortools.split(","), args.budget, args.layout)
    if args.search_cost:
        return search_cost(console, args.search_cost.split(","), args.executor)
    if args.small_cost:
        return small_cost(console, args.small_cost.split(","), args.repeats)
    if args.leg_tables:
        return leg_tables(console, args.leg_tables.split(","), args.repeats)
    if args.driver_cost:
        return driver_cost(console, args.driver_cost.split(","), args.executor, args.budget, args.layout)
    if args.kicks_cost:
        return driver_cost(console, args.kicks_cost.split(","), args.executor, args.budget, args.layout, ONE_KICK_AT_A_TIME)
    if args.lower_level:
        return lower_level_cost(console, args.lower_level.split(","), args.executor, args.budget)
    if args.scaling:
        return scaling(console, args.scaling.split(","), args.plot)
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
    import dask.config
    from distributed import LocalCluster

    from gcs_planner.assignment.dask_deployment import NANNY_KEEPS_MALLOC, environ_kept

    sc = _scenario("paper-two-uav-12-sites")
    walls: dict[int, float] = {}
    for n in (1, 2):
        # the nannies as docs/assignment.md recommends (glibc's trim threshold left alone), and this
        # process's environment left without what they write into it
        with (
            environ_kept(),
            dask.config.set(NANNY_KEEPS_MALLOC),
            LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None) as cluster,
        ):
            spec = "dask://" + cluster.scheduler_address.removeprefix("tcp://")
            _run(sc, PlannerOptions(executor=spec), 1)  # workers build their NLPs
            walls[n], _ = _run(sc, PlannerOptions(executor=spec), repeats)
    console.print(
        f"Dask LocalCluster, {sc.name}: 1 worker {walls[1]:.1f} s, 2 workers {walls[2]:.1f} s "
        f"(median of {repeats}); speed-up {walls[1] / walls[2]:.2f}×"
    )


def case_scenario(label: str, layout: str = "spread"):
    """A scenario for a case label: a template's size, or a generated instance of N sites and N/6 UAVs (``layout``: bench/instances.py's)."""
    if label == "12":
        return _scenario("paper-two-uav-12-sites")
    if label == "48":
        return _scenario("relief-8-uav-48-sites")
    n, _, m = label.partition("x")
    from instances import generate

    return parse_scenario(generate(int(n), int(m) if m else max(2, int(n) // 6), 1, layout=layout))


def vs_ortools(console: Console, labels: list[str], budget_s: float = 300.0, layout: str = "spread") -> None:
    table = Table(
        "case", "sites / UAVs", "bilevel wall s", "bilevel CPU s", "bilevel makespan s", "stop",
        "ortools wall s", "ortools CPU s", "ortools makespan s", "ortools / bilevel",
    )
    for label in labels:
        sc = case_scenario(label, layout)
        ours_wall, [ours] = _run(sc, PlannerOptions(budget_s=budget_s), 1)
        ours_cpu = LAST_CPU_S[0]
        theirs_wall, [theirs] = _run(sc, PlannerOptions(method="ortools", budget_s=max(ours_wall, 2.0)), 1)
        ratio = theirs.makespan_s / ours.makespan_s if ours.ok and theirs.ok else float("nan")
        table.add_row(
            sc.name, f"{len(sc.sites)} / {len(sc.fleet)}", f"{ours_wall:.1f}", f"{ours_cpu:.1f}", f"{ours.makespan_s:.2f}",
            str(ours.search.get("stop_reason")), f"{theirs_wall:.1f}", f"{LAST_CPU_S[0]:.1f}", f"{theirs.makespan_s:.2f}", f"{ratio:.3f}",
        )
        console.print(f"{sc.name}: ours {ours.makespan_s:.2f} s in {ours_wall:.1f} s; OR-Tools {theirs.makespan_s:.2f} s in {theirs_wall:.1f} s; ratio {ratio:.3f}")
    console.print(table)
    console.print(load_line())


# The search as it was before the screening (every neighbour the batches reach solved, the best three
# coarse solutions re-solved, no redraws): the baseline the screening's saving is measured against.
UNSCREENED = BilevelSettings(screen_tol=None, first_screen_tol=None, final_gap=None, redraws=0)


def search_cost(console: Console, labels: list[str], executor: str | None) -> None:
    """The screened search against the unscreened one, same case, same process, one after the other."""
    table = Table("case", "search", "wall s", "CPU s", "makespan s", "coarse solves", "exact solves", "perturbations", "stop")
    for label in labels:
        sc = case_scenario(label)
        for name, settings in (("unscreened (before)", UNSCREENED), ("screened (default)", BilevelSettings())):
            wall, [plan] = _run(sc, PlannerOptions(executor=executor, bilevel=settings), 1)
            s = plan.search
            table.add_row(
                sc.name, name, f"{wall:.1f}", f"{LAST_CPU_S[0]:.1f}", f"{plan.makespan_s:.2f}", str(s["coarse_solves"]),
                str(s["exact_solves"]), str(s.get("perturbations", 0)), str(s["stop_reason"]),
            )
            console.print(f"{label} {name}: {wall:.1f} s wall, {LAST_CPU_S[0]:.1f} s CPU, makespan {plan.makespan_s:.2f} s")
    console.print(table)
    console.print(load_line())


# The lower level before the closed-form step and the warm-started later stages: the baseline the
# per-solve saving is measured against (same search, same settings otherwise).
BEFORE_LOWER_LEVEL = TrajectoryOptions(integration="rk4", warm_multipliers=False)


def lower_level_cost(console: Console, labels: list[str], executor: str | None, budget_s: float) -> None:
    """The search with the lower level of before against today's, same case, same process, one after the other."""
    table = Table(
        "case", "lower level", "wall s", "CPU s", "solve CPU s", "CPU s / solve", "makespan s", "coarse / exact solves",
        "perturbations", "stop",
    )
    for label in labels:
        sc = case_scenario(label)
        per_solve = {}
        for name, traj in (("RK4, cold multipliers (before)", BEFORE_LOWER_LEVEL), ("closed form, warm (default)", TrajectoryOptions())):
            wall, [plan] = _run(sc, PlannerOptions(executor=executor, trajectory=traj, budget_s=budget_s), 1)
            s = plan.search
            solves = s["coarse_solves"] + s["exact_solves"]
            task = float(s.get("solve_time", {}).get("task_cpu_s", float("nan")))
            per_solve[name] = task / max(solves, 1)
            table.add_row(
                sc.name, name, f"{wall:.1f}", f"{LAST_CPU_S[0]:.1f}", f"{task:.1f}", f"{per_solve[name]:.3f}",
                f"{plan.makespan_s:.2f}", f"{s['coarse_solves']} / {s['exact_solves']}", str(s.get("perturbations", 0)),
                str(s["stop_reason"]),
            )
            console.print(f"{label} {name}: {wall:.1f} s wall, {LAST_CPU_S[0]:.1f} s CPU, makespan {plan.makespan_s:.2f} s")
        before, after = per_solve.values()
        console.print(f"{label}: CPU per lower-level solve before / after = {before / after:.2f}")
    console.print(table)
    console.print(load_line())


# The seeding before this round: three random starts (and three Euclidean restarts), each descended on
# the surrogate and solved at the coarse K with the other seeds.
RANDOM_SEEDS = BilevelSettings(restarts=3)


def small_cost(console: Console, labels: list[str], repeats: int) -> None:
    """The seeding of before against today's, inline and on the warm two-worker pool, medians over ``repeats``.

    The pool is started and each of its workers has built the NLPs of the case (one plan) before the
    rows are timed: a service keeps its pool between plans. CPU s counts the pool's workers too.
    """
    table = Table(
        "case", "executor", "seeding", "wall s", "CPU s", "solve CPU s", "wall s: seeding / coarse search / default K",
        "makespan s", "coarse / exact", "stop",
    )
    for label in labels:
        sc = case_scenario(label)
        walls: dict[tuple[str, str], float] = {}
        for executor in ("inline", "local"):
            warm_compiled_dp()  # as the service does at its start
            _run(sc, PlannerOptions(executor=executor), 1)  # NLPs built (and the pool started)
            for name, settings in (("3 random starts (before)", RANDOM_SEEDS), ("none (default)", BilevelSettings())):
                wall, plans = _run(sc, PlannerOptions(executor=executor, bilevel=settings), repeats)
                s = plans[0].search
                walls[(executor, name)] = wall
                table.add_row(
                    sc.name, executor, name, f"{wall:.2f}", f"{statistics.median(LAST_CPU_S):.2f}",
                    f"{float(s.get('solve_time', {}).get('task_cpu_s', float('nan'))):.2f}",
                    " / ".join(f"{statistics.median(p[i] for p in LAST_PHASES_S):.2f}" for i in range(3)), f"{plans[0].makespan_s:.2f}",
                    f"{s['coarse_solves']} / {s['exact_solves']}", str(s["stop_reason"]),
                )
        before = walls[("inline", "3 random starts (before)")]
        for executor in ("inline", "local"):
            console.print(f"{label}: wall before (inline) / today's ({executor}) = {before / walls[(executor, 'none (default)')]:.2f}")
    console.print(table)
    console.print(load_line())


def leg_tables(console: Console, labels: list[str], repeats: int) -> None:
    """Every UAV kind's site-to-site leg rows: filled on one thread (what a worker did in its first
    tasks, and the driver as the search read them), in threads (the driver at scale today), and read
    by another estimator from the driver's shared file (a worker today); medians over ``repeats``.
    Sizes past ``fill_all_max_mb`` are filled here all the same, to show the cost."""
    table = Table("case", "kinds", "MB", "one thread s", "threads s", "ratio", "shared file written s", "read by a worker s", "ratio to one thread")
    for label in labels:
        pb = problem_from_scenario(case_scenario(label))
        opts = SurrogateOptions(compiled=True, fill_all_max_mb=float("inf"))
        times: dict[str, list[float]] = {"one": [], "threads": [], "share": [], "adopt": []}
        for _ in range(repeats):
            for name, threads in (("one", 1), ("threads", None)):
                est = RouteEstimator(pb, opts)
                t = time.perf_counter()
                est.fill_site_legs(threads)
                times[name].append(time.perf_counter() - t)
            t = time.perf_counter()
            shared = est.share_site_legs()
            times["share"].append(time.perf_counter() - t)
            assert shared is not None, "no memfd on this system"
            worker = RouteEstimator(pb, opts)
            t = time.perf_counter()
            rows = worker.adopt_site_legs(shared)
            times["adopt"].append(time.perf_counter() - t)
            shared.close()
        med = {k: statistics.median(v) for k, v in times.items()}
        kinds = len(est._kind_legs)
        mb = sum(legs.nbytes for legs, _ in est._kind_legs.values()) / 1e6
        assert rows == kinds * len(pb.sites)
        table.add_row(
            label, str(kinds), f"{mb:.0f}", f"{med['one']:.2f}", f"{med['threads']:.2f}", f"{med['one'] / med['threads']:.2f}",
            f"{med['share']:.3f}", f"{med['adopt']:.3f}", f"{med['one'] / med['adopt']:.0f}",
        )
    console.print(table)
    console.print(load_line())


# The search's serial part as it was before the driver work of issue 14's last round: a repair's
# surrogate descent over every route, the numpy route DP. Same lower level, same executor.
BEFORE_DRIVER = (BilevelSettings(focused_repairs=False, parallel_kicks=1), SurrogateOptions(compiled=False))


# The iterated local search of before: one perturbation after another in this process (--kicks-cost)
ONE_KICK_AT_A_TIME = (BilevelSettings(parallel_kicks=1), SurrogateOptions())


def driver_cost(
    console: Console, labels: list[str], executor: str | None, budget_s: float, layout: str, before: tuple[BilevelSettings, SurrogateOptions] | None = None
) -> None:
    """The search with the driver of before (``before``, default the serial driver of two rounds ago)
    against today's: wall, the driver's own CPU, the solves' CPU."""
    table = Table(
        "case", "driver", "wall s", "driver CPU s", "solve CPU s", "makespan s", "coarse / exact solves", "perturbations", "stop",
    )
    for label in labels:
        sc = case_scenario(label, layout)
        walls = {}
        for name, (settings, surrogate) in (("before", before or BEFORE_DRIVER), ("today (default)", (BilevelSettings(), SurrogateOptions()))):
            driver = time.process_time()
            options = PlannerOptions(executor=executor, bilevel=settings, surrogate=surrogate, budget_s=budget_s)
            wall, [plan] = _run(sc, options, 1)
            driver = time.process_time() - driver
            s = plan.search
            task = float(s.get("solve_time", {}).get("task_cpu_s", float("nan")))
            walls[name] = wall
            table.add_row(
                sc.name, name, f"{wall:.1f}", f"{driver:.1f}", f"{task:.1f}", f"{plan.makespan_s:.2f}",
                f"{s['coarse_solves']} / {s['exact_solves']}", str(s.get("perturbations", 0)), str(s["stop_reason"]),
            )
            console.print(f"{label} {name}: {wall:.1f} s wall, driver {driver:.1f} s CPU, makespan {plan.makespan_s:.2f} s, {s['stop_reason']}")
        wall_before, wall_today = walls.values()
        console.print(f"{label}: wall before / today = {wall_before / wall_today:.2f}")
    console.print(table)
    console.print(load_line())


def scaling(console: Console, labels: list[str], plot: str | None) -> None:
    rows = []
    table = Table("sites", "UAVs", "wall s", "CPU s", "driver CPU s", "makespan s", "coarse solves", "exact solves", "perturbations", "stop")
    for label in labels:
        sc = case_scenario(label)
        driver = time.process_time()
        wall, [plan] = _run(sc, PlannerOptions(), 1)
        driver = time.process_time() - driver
        s = plan.search
        rows.append((len(sc.sites), len(sc.fleet), wall, s["coarse_solves"], s["exact_solves"], driver))
        table.add_row(
            str(len(sc.sites)), str(len(sc.fleet)), f"{wall:.1f}", f"{LAST_CPU_S[0]:.1f}", f"{driver:.1f}", f"{plan.makespan_s:.2f}",
            str(s["coarse_solves"]), str(s["exact_solves"]), str(s.get("perturbations", 0)), str(s["stop_reason"]),
        )
        console.print(f"{label}: {wall:.1f} s, makespan {plan.makespan_s:.2f} s")
    console.print(table)
    console.print(load_line())
    if plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(6, 4))
        n = [r[0] for r in rows]
        ax.plot(n, [r[2] for r in rows], "o-", label="wall time s")
        ax.plot(n, [r[5] for r in rows], "^-", label="the search's own CPU s (serial)")
        ax.plot(n, [r[3] + r[4] for r in rows], "s--", label="lower-level solves")
        for r in rows:
            ax.annotate(f"M = {r[1]}", (r[0], r[2]), textcoords="offset points", xytext=(4, 4), fontsize=8)
        ax.set_xlabel("sites N (UAVs M = N/6)")
        ax.set_yscale("log")
        ax.set_xscale("log")
        ax.set_xticks(n, [str(x) for x in n])
        ax.minorticks_off()
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
        load = os.getloadavg()[1]
        ax.set_title(f"bi-level search cost against N and M (2 cores, load {load:.1f})", fontsize=10)
        fig.tight_layout()
        fig.savefig(plot, dpi=120)
        console.print(f"plot written to {plot}")


if __name__ == "__main__":
    main()
