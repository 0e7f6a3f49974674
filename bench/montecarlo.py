"""Monte Carlo speed: 10⁵ paths × 5 sites on the paper's robust 5-site plan.

Prints a table of medians (several repeats) for each wind family, and the ratio against a naive
per-path loop (one path at a time, every step drawn, as a straightforward replay would do), measured
in the same run on a subset of paths and scaled per path. Goal: ≤ 1.5 s for 10⁵ Gaussian paths.

    python bench/montecarlo.py [--samples 100000] [--repeats 5] [--naive-paths 2000]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from gcs_planner.model import problem_from_scenario
from gcs_planner.scenario import load_scenario
from gcs_planner.trajectory import TrajectoryOptions, plan_route
from gcs_planner.validation import MonteCarloOptions, run_monte_carlo


def naive_success(route, problem, n_paths: int, rng: np.random.Generator) -> float:
    """One path at a time, one step at a time: the baseline the vectorised replay is measured against."""
    d = problem.disturbance
    root = np.linalg.cholesky(d.sigma)
    t = route.steps.node_t_s
    veh = problem.vehicle(route.vehicle_id)
    sites = [np.array(problem.site(a.site).xy_m) for a in route.arrivals]
    nominal = [np.array(a.nominal_xy_m) for a in route.arrivals]
    ok = 0
    for _ in range(n_paths):
        dev = np.zeros(2)
        k = 0
        good = True
        for i, node in enumerate(route.steps.arrival_node):
            while k < node:
                dt = t[k + 1] - t[k]
                dev += dt * (root @ rng.standard_normal(2)) / np.sqrt(dt)
                k += 1
            good &= bool(np.linalg.norm(nominal[i] + dev - sites[i]) <= veh.delivery_radius_m)
        ok += good
    return ok / n_paths


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--samples", type=int, default=100_000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--naive-paths", type=int, default=2000)
    args = ap.parse_args()

    problem = problem_from_scenario(load_scenario("paper-single-uav-5-sites"))
    route = plan_route(problem, "uav1", ("1", "2", "3", "4", "5"), TrajectoryOptions())
    n_steps = route.steps.arrival_node[-1]
    print(f"plan: {route.status.value}, {route.total_time_s:.2f} s, {n_steps} steps up to the last site")

    started = time.perf_counter()
    naive_rate = naive_success(route, problem, args.naive_paths, np.random.default_rng(0))
    naive_per_path_s = (time.perf_counter() - started) / args.naive_paths
    naive_total_s = naive_per_path_s * args.samples

    rows = []
    for noise, replay in (
        ("gaussian", "auto"),
        ("gaussian", "steps"),
        ("bounded", "auto"),
        ("correlated", "auto"),
    ):
        opts = MonteCarloOptions(samples=args.samples, noise=noise, replay=replay, seed=0)
        times, rate = [], 0.0
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            res = run_monte_carlo([route], problem, opts)
            times.append(time.perf_counter() - t0)
            rate = float(res.all_success().mean())
        med = statistics.median(times)
        rows.append((f"{noise}/{replay}", med, naive_total_s / med, rate))

    print(f"\n{args.samples} paths × {len(route.arrivals)} sites, median of {args.repeats} runs")
    print(f"{'replay':<22}{'median s':>10}{'× naive':>10}{'all-sites success':>20}")
    for name, med, ratio, rate in rows:
        print(f"{name:<22}{med:>10.3f}{ratio:>10.0f}{100 * rate:>19.3f}%")
    print(
        f"{'naive per-path loop':<22}{naive_total_s:>10.1f}{1:>10.0f}{100 * naive_rate:>19.3f}%"
        f"   (measured on {args.naive_paths} paths, {1e3 * naive_per_path_s:.2f} ms/path, scaled)"
    )
    goal = rows[0][1] <= 1.5
    print(
        f"\ngoal ≤ 1.5 s for {args.samples} Gaussian paths: {'met' if goal else 'NOT met'} ({rows[0][1]:.3f} s)"
    )


if __name__ == "__main__":
    main()
