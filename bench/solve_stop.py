"""What stopping a solve in progress costs and gives (the inline executor's cancel and hard deadline).

    python bench/solve_stop.py [--repeats 7]

1. The price of the stop check: the paper's two-UAV routes solved with the compiled solvers as the
   planner builds them (an IPOPT intermediate callback asking the thread's stop condition at every
   iteration) against the same NLPs built without the callback, in the same run; medians.
2. What a stop gives: one long solve (one UAV through the 12 sites, K = 40) run to the end, then
   cancelled 1 s in, then under a 1 s budget with 0.5 s of overrun; seconds until plan_problem returns.

Absolute times depend on the machine's load (printed with ``os.getloadavg``); compare the ratios.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import threading
import time
from typing import Any

import casadi as ca
from rich.console import Console
from rich.table import Table

from gcs_planner.assignment import PlannerOptions, plan_problem
from gcs_planner.model import problem_from_scenario
from gcs_planner.scenario import load_scenario, parse_scenario
from gcs_planner.trajectory import TrajectoryOptions, _casadi, _nlp, plan_route

console = Console()
SEQUENCES = {"uav1": ["1", "8", "9", "10", "11", "6"], "uav2": ["7", "2", "3", "4", "5", "12"]}


def _without_callback(name: str, nlp: dict[str, Any], solver_options: tuple[tuple[str, Any], ...]) -> Any:
    return ca.nlpsol(name, "ipopt", nlp, _casadi.quiet_options(solver_options))


def check_cost(repeats: int) -> Table:
    problem = problem_from_scenario(load_scenario("paper-two-uav-12-sites"))
    opts = TrajectoryOptions()

    def both() -> None:
        for vid, seq in SEQUENCES.items():
            assert plan_route(problem, vid, seq, opts).ok

    builders = {"with the stop check": _casadi.build_nlpsol, "without (baseline)": _without_callback}
    built = {}
    for label, build in builders.items():
        _nlp.build_nlpsol = build  # the module's own name, so its cache builds with this one
        _nlp.SOLVERS.clear()
        both()  # build once, outside the timing
        built[label] = dict(_nlp.SOLVERS._built)
    times: dict[str, list[float]] = {label: [] for label in builders}
    for _ in range(repeats):  # interleaved, so a change of the machine's load hits both alike
        for label in builders:
            _nlp.SOLVERS._built = dict(built[label])
            t0 = time.perf_counter()
            both()
            times[label].append(time.perf_counter() - t0)
    _nlp.build_nlpsol = _casadi.build_nlpsol
    _nlp.SOLVERS.clear()
    base = statistics.median(times["without (baseline)"])
    table = Table(title=f"two robust routes of paper-two-uav-12-sites, median of {repeats}, interleaved")
    for col in ("solvers", "wall s", "ratio"):
        table.add_column(col)
    for label, ts in times.items():
        table.add_row(label, f"{statistics.median(ts):.3f}", f"{statistics.median(ts) / base:.3f}")
    return table


def stop_effect() -> Table:
    d = load_scenario("paper-two-uav-12-sites").model_dump(mode="json")
    d["fleet"] = d["fleet"][:1]
    d["fleet"][0]["capacity"]["relief"] = 12
    d["min_demand"] = {"value": None, "fraction": 0.5}
    problem = problem_from_scenario(parse_scenario(d))
    base = PlannerOptions(
        executor="inline", fixed_sequences={"uav1": tuple(str(i) for i in range(1, 13))},
        trajectory=TrajectoryOptions(K=40), budget_s=600,
    )
    table = Table(title="one UAV through 12 sites, K = 40, inline executor")
    for col in ("run", "returned after s", "status", "stop reason"):
        table.add_column(col)
    plan_problem(problem, base)  # build the solvers, so every run below times solving alone
    runs: list[tuple[str, PlannerOptions, float | None]] = [
        ("to the end", base, None),
        ("cancelled at 1 s", base, 1.0),
        ("budget 1 s + overrun 0.5 s", dataclasses.replace(base, budget_s=1.0, overrun_s=0.5), None),
    ]
    for label, options, cancel_at in runs:
        cancel = threading.Event()
        timer = threading.Timer(cancel_at, cancel.set) if cancel_at is not None else None
        if timer is not None:
            timer.start()
        t0 = time.perf_counter()
        plan = plan_problem(problem, options, cancel=cancel)
        table.add_row(label, f"{time.perf_counter() - t0:.2f}", plan.status.value, str(plan.search.get("stop_reason")))
    return table


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    console.print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    console.print(check_cost(args.repeats))
    console.print(stop_effect())


if __name__ == "__main__":
    main()
