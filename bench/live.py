"""Live operations, closed loop (replanning) against the static plan under the same wind seeds.

The paper's two-UAV 12-site template, each UAV's capacity raised to all 12 sites and no demand floor,
so that one UAV *can* serve the other's sites: the question is whether the operation lets it. Each
flight starts fresh emulated vehicles (GNSS, the template's wind, seed = flight) and flies the plan
twice, closed loop and static (``OperationOptions(replanning=False)``: the same telemetry and
judging, the plan flown as it is), one of the issue's events scheduled:

- ``loss``: uav2 fails at ``--loss-at`` mission seconds. Counted: sites within ε of 12, flights where
  every site the fleet's capacity allows (here all 12) was delivered, and of the lost UAV's sites not
  served before the loss, how many the other UAV delivered.
- ``sites``: three urgent sites added at 20 s. Counted: urgent sites delivered; the makespan increase
  against the static flight of the same seed (which ignores them: the plan's own makespan).
- ``calm``: no event at all, the template's own wind flown: every wind trigger is a false alarm
  (counted per flight with its reason, in both modes; the rate per hour of flight).
- ``wind``: the true mean wind shifts to (3, −2) m/s at 20 s, outside the planned support; nobody
  tells the operation, whose wind trigger must find it in its vehicles' telemetry. Counted: sites
  within ε, flights with all 12, flights whose wind trigger fired (and when).

Over all closed-loop flights: every replan's latency, trigger → new missions verified and in effect
on every affected vehicle, split into the quick repair (the first answer) and the search that may
follow it; with the deliberate wait for each UAV's new start (see docs/operations.md) taken out and
left in. The emulator runs at ``--speedup``; the flight-seconds-per-wall-second column says how fast
it really ran (the machine is shared: wall-clock latencies are pessimistic).

    python bench/live.py --scenario loss --flights 20 [--speedup 8] [--seed0 0] [--json] [--out FILE]
    python bench/live.py --scenario calm --flights 10 [--gust-lower share]   # the wind trigger's false alarms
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
from gcs_planner.operation import Operation
from gcs_planner.operation.trial import TrialEvents, fly_trial, trial_record
from gcs_planner.plan import Plan
from gcs_planner.scenario import load_scenario, parse_scenario
from gcs_planner.wind.live import WindWatchOptions

SCENARIOS: dict[str, TrialEvents] = {
    "loss": TrialEvents(kinds=("uav-loss",), loss_at_s=30.0, lost_uav="uav2"),
    "sites": TrialEvents(kinds=("new-sites",), sites_at_s=20.0),
    "wind": TrialEvents(kinds=("wind-shift",), wind_at_s=20.0, wind_mean_m_s=(3.0, -2.0)),
    "calm": TrialEvents(kinds=()),
}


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


def _replans(op: Operation) -> list[dict[str, Any]]:
    out = []
    for r in op.replans:
        if r.get("status") != "REPLANNED":
            continue
        ups = [u for u in (r.get("uploads") or {}).values() if isinstance(u, dict)]
        waited = max((float(u.get("waited_wall_s") or 0.0) for u in ups), default=0.0)
        out.append({"reason": r["reason"].split(":")[0], "mode": r.get("mode"), "latency_s": r["latency_s"],
                    "ready_s": max(0.0, r["latency_s"] - waited),
                    "late_s": [u.get("late_s") for u in ups], "committed": [c for u in ups for c in u.get("committed", ())]})
    return out


def flight(plan: Plan, scenario: str, *, seed: int, closed_loop: bool, speedup: float,
           start_turn_reserve: float | None = None, gust_lower: str = "lag") -> dict[str, Any]:
    """One flight's record: deliveries, makespan, replans, triggers, the emulator's effective rate."""
    events = SCENARIOS[scenario]
    t0 = time.perf_counter()
    op = fly_trial(plan, events, seed=seed, closed_loop=closed_loop, speedup=speedup, start_turn_reserve=start_turn_reserve,
                   wind=WindWatchOptions(gust_lower=gust_lower))
    wall_s = time.perf_counter() - t0
    rec = trial_record(op)
    within = {d["site_id"] for d in rec["deliveries"] if d["within_eps"]}
    triggers = [e.data for e in op.events if e.kind.value == "TRIGGER"]
    lost = events.lost_uav or plan.vehicles[-1].vehicle_id
    lost_ev = next((e for e in op.events if e.kind.value == "UAV_LOST" and e.data.get("uav_id") == lost), None)
    orphans = list(lost_ev.data.get("open_sites", [])) if lost_ev is not None else []
    wind_trig = [t for t in triggers if t.get("kind") == "WIND_ESTIMATE"]
    return {
        "seed": seed,
        "delivered": len(within),
        "sites_total": rec["sites_total"],
        "urgent_delivered": sum(s.startswith("urgent") for s in within),
        "orphans": len(orphans),
        "orphans_delivered": sum(s in within for s in orphans),
        "missed_releases": sum(not d["within_eps"] for d in rec["deliveries"]),
        "makespan_s": rec["makespan_s"],
        "replans": _replans(op),
        "wind_trigger_s": wind_trig[0].get("time_s") if wind_trig else None,
        # each wind trigger's verdict: which window, which test, the estimate against the set in force
        "wind_triggers": [{"time_s": e.time_s, "message": e.message} for e in op.events
                          if e.kind.value == "TRIGGER" and e.data.get("kind") == "WIND_ESTIMATE"],
        "flight_s": op.time_s,
        "triggers": sorted({str(t.get("kind")) for t in triggers}),
        "flight_s_per_wall_s": op.time_s / wall_s if wall_s > 0 else None,
    }


def _med(xs: list[float]) -> float | None:
    return statistics.median(xs) if xs else None


def summary(rows: list[dict[str, Any]], scenario: str) -> dict[str, Any]:
    got = [r["delivered"] for r in rows]
    out: dict[str, Any] = {
        "flights": len(rows),
        "delivered_median": _med(got),
        "delivered_min": min(got) if got else None,
        "all_delivered": sum(r["delivered"] == r["sites_total"] for r in rows),
        "missed_releases": sum(r["missed_releases"] for r in rows),
        "makespan_median_s": _med([r["makespan_s"] for r in rows]),
        "replans_per_flight_median": _med([len(r["replans"]) for r in rows]),
        "flight_s_per_wall_s_median": _med([r["flight_s_per_wall_s"] for r in rows if r["flight_s_per_wall_s"]]),
    }
    if scenario == "loss":
        out["orphans"] = sum(r["orphans"] for r in rows)
        out["orphans_delivered"] = sum(r["orphans_delivered"] for r in rows)
    if scenario == "sites":
        out["urgent_delivered"] = sum(r["urgent_delivered"] for r in rows)
        out["urgent_total"] = 3 * len(rows)
    fired = [r["wind_trigger_s"] for r in rows if r["wind_trigger_s"] is not None]
    out["wind_trigger_flights"] = len(fired)
    out["wind_trigger_time_median_s"] = _med(fired)
    n_trig = sum(len(r.get("wind_triggers", ())) for r in rows)
    hours = sum(r.get("flight_s") or 0.0 for r in rows) / 3600.0
    out["wind_triggers"] = n_trig
    out["wind_triggers_per_flight_hour"] = n_trig / hours if hours > 0 else None
    return out


def latency_summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Replan latency over every closed-loop replan: quick repairs and the searches after them."""
    out: dict[str, Any] = {}
    for name, pick in (("repair", lambda r: r["mode"] != "search"), ("search", lambda r: r["mode"] == "search")):
        reps = [x for r in rows for x in r["replans"] if pick(x)]
        lat = [x["latency_s"] for x in reps]
        ready = [x["ready_s"] for x in reps]
        out[name] = {"replans": len(reps), "latency_median_s": _med(lat), "latency_max_s": max(lat, default=None),
                     "ready_median_s": _med(ready), "ready_max_s": max(ready, default=None)}
    return out


def _scenario_record(scenario: str, rows: dict[str, list[dict[str, Any]]], seed0: int) -> dict[str, Any]:
    d: dict[str, Any] = {"flights": len(rows["closed_loop"]), "seed0": seed0}
    for mode, rs in rows.items():
        d[mode] = {"summary": summary(rs, scenario), "flights": rs}
    if scenario == "sites":
        d["makespan_increase_median_s"] = _med([c["makespan_s"] - s["makespan_s"]
                                                for c, s in zip(rows["closed_loop"], rows["static"], strict=True)])
    return d


def _fmt(v: Any, spec: str = ".1f") -> str:
    return "-" if v is None else format(v, spec)


def print_tables(out: dict[str, Any]) -> None:
    con = Console(width=170)
    for scenario, d in out["scenarios"].items():
        t = Table(title=f"{scenario}: {d['flights']} flights (seeds {d['seed0']}–{d['seed0'] + d['flights'] - 1}), "
                        f"speed-up {out['speedup']:g}")
        cols = ["mode", "within ε (median/min of 12+)", "all sites", "missed releases", "makespan median s", "replans/flight",
                "flight s per wall s"]
        extra = {"loss": "lost UAV's open sites delivered", "sites": "urgent delivered", "wind": "wind trigger fired (median s)",
                 "calm": "wind triggers (flights; per flight hour)"}[scenario]
        for c in [*cols, extra]:
            t.add_column(c)
        for mode in ("closed_loop", "static"):
            s = d[mode]["summary"]
            ex = {"loss": f"{s.get('orphans_delivered')}/{s.get('orphans')}",
                  "sites": f"{s.get('urgent_delivered')}/{s.get('urgent_total')}",
                  "wind": f"{s.get('wind_trigger_flights')} ({_fmt(s.get('wind_trigger_time_median_s'))})",
                  "calm": f"{s.get('wind_triggers')} ({s.get('wind_trigger_flights')}; {_fmt(s.get('wind_triggers_per_flight_hour'))})"}[scenario]
            t.add_row(mode, f"{_fmt(s['delivered_median'], 'g')} / {s['delivered_min']}", f"{s['all_delivered']}/{s['flights']}",
                      str(s["missed_releases"]), _fmt(s["makespan_median_s"]), _fmt(s["replans_per_flight_median"], "g"),
                      _fmt(s["flight_s_per_wall_s_median"]), ex)
        con.print(t)
        for r in d["closed_loop"]["flights"] + d["static"]["flights"]:
            for w in r.get("wind_triggers", ()) if scenario != "wind" else ():
                con.print(f"  seed {r['seed']} at {w['time_s']:.1f} s: {w['message']}")
        if scenario == "sites":
            con.print(f"makespan increase (closed − static, same seed): median {_fmt(d['makespan_increase_median_s'])} s")
    lt = Table(title="replan latency, trigger → new missions in effect (s), all closed-loop flights")
    for c in ("kind", "replans", "median", "max", "median without the wait for the start", "max without it"):
        lt.add_column(c)
    for kind, s in out["latency"].items():
        lt.add_row(kind, str(s["replans"]), _fmt(s["latency_median_s"], ".2f"), _fmt(s["latency_max_s"], ".2f"),
                   _fmt(s["ready_median_s"], ".2f"), _fmt(s["ready_max_s"], ".2f"))
    con.print(lt)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", choices=[*SCENARIOS, "all"], default="loss")
    ap.add_argument("--flights", type=int, default=20)
    ap.add_argument("--seed0", type=int, default=0, help="first wind seed")
    ap.add_argument("--speedup", type=float, default=8.0)
    ap.add_argument("--budget", type=float, default=60.0, help="planning budget of the initial plan (s)")
    ap.add_argument("--plan-cache", type=Path, default=None, help="reuse (or write) the initial plan here")
    ap.add_argument("--start-turn-reserve", type=float, default=None,
                    help="the replanner's turn-rate reserve on a new route's first segment (default: the replanner's; 0: the baseline)")
    ap.add_argument("--gust-lower", choices=("lag", "share"), default="lag",
                    help="the wind trigger's gust lower bound (share: the baseline that reads sensor noise as gusts)")
    ap.add_argument("--json", action="store_true", help="print the whole record as JSON instead of tables")
    ap.add_argument("--out", type=Path, default=None, help="also write the JSON record here (after every pair of flights)")
    ap.add_argument("--tables", type=Path, default=None, help="print the tables of a record written by --out, fly nothing")
    a = ap.parse_args(argv)
    if a.tables is not None:
        print_tables(json.loads(a.tables.read_text()))
        return 0
    if a.flights < 1 or a.speedup <= 0:
        ap.error("--flights must be ≥ 1 and --speedup positive")
    plan = spare_capacity_plan(a.budget, a.plan_cache)
    t0 = time.perf_counter()
    out: dict[str, Any] = {"template": "paper-two-uav-12-sites (capacity 12, no V_min)", "speedup": a.speedup,
                           "start_turn_reserve": a.start_turn_reserve,
                           "gust_lower": a.gust_lower, "scenarios": {}}
    closed_rows: list[dict[str, Any]] = []
    for scenario in SCENARIOS if a.scenario == "all" else [a.scenario]:
        rows: dict[str, list[dict[str, Any]]] = {"closed_loop": [], "static": []}
        for seed in range(a.seed0, a.seed0 + a.flights):
            for mode in rows:
                rows[mode].append(flight(plan, scenario, seed=seed, closed_loop=mode == "closed_loop", speedup=a.speedup,
                                         start_turn_reserve=a.start_turn_reserve, gust_lower=a.gust_lower))
            # the record so far, written after every pair of flights: a long run stopped early keeps its figures
            out["scenarios"][scenario] = _scenario_record(scenario, rows, a.seed0)
            out["latency"] = latency_summary(closed_rows + rows["closed_loop"])
            out["wall_time_s"] = time.perf_counter() - t0
            if a.out is not None:
                a.out.write_text(json.dumps(out, indent=1))
        closed_rows += rows["closed_loop"]
    if a.json:
        print(json.dumps(out, indent=1))
    else:
        print_tables(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
