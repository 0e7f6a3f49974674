"""Live operations: a UAV lost mid-flight, closed loop (replanning) against the static plan.

The 12-site template of the paper (two UAVs), with each UAV's capacity raised to all 12 sites and no
demand floor, so that one UAV *can* serve the other's sites: the question is whether the operation
lets it. Each flight starts fresh emulated vehicles (GNSS, the template's wind, seed = flight), the
chosen UAV fails at ``--loss-at`` mission seconds, and the operation either replans (closed loop) or
only logs the loss (static: ``OperationOptions(replanning=False)``, the same telemetry and judging).
Reported per mode: sites delivered within ε of 12 (median, min), flights with every site delivered,
makespan, and the replan latency trigger → verified new missions in effect (median, max; the quick
repairs and any search that replaced them). One flight is :func:`gcs_planner.operation.trial.live_trial`,
the unit ``gcs-plan demo --live`` flies too. The
emulator runs at ``--speedup``; the machine is shared, so wall-clock latencies are pessimistic.

    python bench/live.py [--flights 20] [--speedup 8] [--loss-at 30] [--lost uav2] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.table import Table

from gcs_planner.assignment import PlannerOptions, plan_problem
from gcs_planner.model import problem_from_scenario
from gcs_planner.operation.trial import TrialEvents, live_trial
from gcs_planner.plan import Plan
from gcs_planner.scenario import load_scenario, parse_scenario


def spare_capacity_plan(budget_s: float, cache: Path | None) -> Plan:
    """The paper's two-UAV 12-site plan, each UAV able to carry all 12, no demand floor."""
    if cache is not None and cache.exists():
        return Plan.load(cache)
    sc = load_scenario("paper-two-uav-12-sites").model_dump(mode="json")
    sc.pop("min_demand", None)
    for v in sc["fleet"]:
        v["capacity"] = {"relief": 12}
    scenario = parse_scenario(sc)
    plan = plan_problem(problem_from_scenario(scenario), PlannerOptions(budget_s=budget_s, executor="inline"), scenario=scenario)
    if not plan.ok:
        raise SystemExit(f"the plan is {plan.status.value}: {plan.reason}")
    if cache is not None:
        plan.save(cache)
    return plan


def flight(plan: Plan, *, seed: int, closed_loop: bool, speedup: float, loss_at_s: float, lost: str) -> dict[str, Any]:
    rec = live_trial(plan, TrialEvents(kinds=("uav-loss",), loss_at_s=loss_at_s, lost_uav=lost), seed=seed,
                     closed_loop=closed_loop, speedup=speedup)
    return {
        "seed": seed,
        "delivered": len({d["site_id"] for d in rec["deliveries"] if d["within_eps"]}),
        "sites_total": rec["sites_total"],
        "makespan_s": rec["makespan_s"],
        "latencies_s": [r["latency_s"] for r in rec["replans"]],
    }


def summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    lat = [x for r in rows for x in r["latencies_s"]]
    got = [r["delivered"] for r in rows]
    return {
        "flights": len(rows),
        "delivered_median": statistics.median(got),
        "delivered_min": min(got),
        "all_delivered": sum(r["delivered"] == r["sites_total"] for r in rows),
        "makespan_median_s": statistics.median(r["makespan_s"] for r in rows),
        "replan_latency_median_s": statistics.median(lat) if lat else None,
        "replan_latency_max_s": max(lat) if lat else None,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--flights", type=int, default=20)
    ap.add_argument("--speedup", type=float, default=8.0)
    ap.add_argument("--loss-at", type=float, default=30.0, help="mission seconds at which the UAV fails")
    ap.add_argument("--lost", default="uav2")
    ap.add_argument("--budget", type=float, default=60.0, help="planning budget of the initial plan (s)")
    ap.add_argument("--plan-cache", type=Path, default=None, help="reuse (or write) the initial plan here")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    plan = spare_capacity_plan(a.budget, a.plan_cache)
    t0 = time.perf_counter()
    out: dict[str, Any] = {"template": "paper-two-uav-12-sites (capacity 12, no V_min)", "speedup": a.speedup,
                           "loss_at_s": a.loss_at, "lost": a.lost, "modes": {}}
    for mode in ("closed_loop", "static"):
        rows = [flight(plan, seed=s, closed_loop=mode == "closed_loop", speedup=a.speedup, loss_at_s=a.loss_at, lost=a.lost)
                for s in range(a.flights)]
        out["modes"][mode] = {"summary": summary(rows), "flights": rows}
    out["wall_time_s"] = time.perf_counter() - t0
    if a.json:
        print(json.dumps(out, indent=1))
        return 0
    table = Table(title=f"{a.lost} lost at {a.loss_at:g} s, {a.flights} flights, speed-up {a.speedup:g}")
    for col in ("mode", "delivered (median/min of 12)", "all 12", "makespan median s", "replan latency median/max s"):
        table.add_column(col)
    for mode, d in out["modes"].items():
        s = d["summary"]
        lat = "-" if s["replan_latency_median_s"] is None else f"{s['replan_latency_median_s']:.2f} / {s['replan_latency_max_s']:.2f}"
        table.add_row(mode, f"{s['delivered_median']:g} / {s['delivered_min']}", f"{s['all_delivered']}/{s['flights']}",
                      f"{s['makespan_median_s']:.1f}", lat)
    Console().print(table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
