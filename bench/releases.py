"""Where the payload is released, per autopilot flavour: against ε − γ_i (the plan's delivery radius),
param2 as sent, and ε.

Flies the mission built for each profile on the emulator's own airframe and mission code
(``sim.flight.Flight``, no sockets, step 0.05 s) under the scenario's wind with its gusts, GNSS
navigation, one seed per flight, and measures each release's true distance from its site. Each flavour
is flown twice: with the delivery placed for its own completion rule (``delivery_placement="flavour"``)
and with the waypoint at the site for every flavour (``"site"``, the placement before, as the baseline).

    python bench/releases.py [--flights 20] [--scenario 5|12] [--budget 20] [--flavours arduplane,px4-fixed-wing]
        [--save-plan plan.json | --plan plan.json]

The 12-site plan comes from a budgeted search, so on a loaded machine it can differ between runs:
``--save-plan`` keeps the one flown, ``--plan`` flies a saved one again.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import statistics
import time

import numpy as np
from rich.console import Console
from rich.table import Table

from gcs_planner.autopilots import PROFILES, AutopilotProfile
from gcs_planner.mission import Mission, MissionOptions, build_mission
from gcs_planner.model import problem_from_scenario
from gcs_planner.plan import Plan, PlanStatus, VehiclePlan
from gcs_planner.scenario import load_scenario
from sim import NavigationConfig, setup_from_scenario
from sim.flight import Flight
from sim.mission import MissionItem as SimItem
from sim.wind import GustProcess

STEP_S = 0.05
FLAVOURS = ("generic", "arduplane", "arducopter", "px4-fixed-wing", "px4-multicopter")


@dataclasses.dataclass(frozen=True)
class Release:
    miss_m: float  # true distance of the release from the site
    planned_m: float  # ε − γ_i
    param2_m: float  # as sent
    eps_m: float


def _plan(sites: int, budget_s: float) -> Plan:
    if sites == 5:
        from gcs_planner.trajectory import plan_route

        sc = load_scenario("paper-single-uav-5-sites")
        route = plan_route(problem_from_scenario(sc), "uav1", ("1", "2", "3", "4", "5"))
        return Plan(PlanStatus.FEASIBLE, "", route.total_time_s, 5.0, 0.0, (VehiclePlan("uav1", 1, route),), sc.model_dump(mode="json"))
    from gcs_planner.assignment import PlannerOptions, plan_problem

    sc = load_scenario("paper-two-uav-12-sites")
    return plan_problem(problem_from_scenario(sc), PlannerOptions(budget_s=budget_s, seed=0), scenario=sc)


def _with_turn_reserve(plan: Plan, reserve: float) -> Plan:
    """The same site orders, each route planned again keeping ``reserve`` of its turn-rate limit."""
    from gcs_planner.trajectory import TrajectoryOptions, plan_route

    problem = plan.problem()
    vehicles = tuple(
        dataclasses.replace(v, route=plan_route(problem, v.vehicle_id, v.sequence, TrajectoryOptions(turn_reserve=reserve)))
        for v in plan.vehicles
    )
    bad = [v.vehicle_id for v in vehicles if not v.route.ok]
    if bad:
        raise SystemExit(f"with a turn reserve of {reserve:g}, no route for {', '.join(bad)}")
    return dataclasses.replace(plan, vehicles=vehicles, makespan_s=max(v.route.total_time_s for v in vehicles))


def _to_sim(mission: Mission) -> list[SimItem]:
    return [SimItem.copy_of(it) for it in mission.items]


def fly(plan: Plan, uav: str, profile: AutopilotProfile, placement: str, seed: int) -> list[Release]:
    """The releases of one flight, matched to their sites (a site never released counts as ε + 1 km)."""
    setup = setup_from_scenario(plan.scenario)
    cfg = dataclasses.replace(next(v for v in setup.vehicles if v.id == uav), autopilot=profile.family, kind=profile.kind)
    mission = build_mission(plan, uav, MissionOptions(delivery_placement=placement), profile=profile)  # type: ignore[arg-type]
    rng = np.random.default_rng(seed)
    flight = Flight(cfg, setup.origin, NavigationConfig("gnss"), setup.wind.mean_m_s, rng)
    flight.load_mission(_to_sim(mission))
    flight.arm()
    flight.set_mode("AUTO")
    horizon = int(3.0 * plan.vehicle(uav).route.total_time_s / STEP_S)
    winds = GustProcess(setup.wind, STEP_S, rng).winds(horizon)
    for k in range(horizon):
        flight.step(STEP_S, float(winds[k][0]), float(winds[k][1]))
        if flight.mission_complete:
            break
    problem = plan.problem()
    eps = problem.vehicle(uav).delivery_radius_m
    by_seq = {d.waypoint_seq: d for d in flight.log.deliveries}
    out = []
    for note in mission.deliveries:
        d = by_seq.get(note.seq)
        site = problem.site(note.site).xy_m
        miss = math.dist(d.true_xy_m, site) if d is not None else eps + 1000.0
        out.append(Release(miss, note.planned_radius_m, note.radius_m, eps))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--flights", type=int, default=20)
    ap.add_argument("--scenario", type=int, choices=(5, 12), default=5)
    ap.add_argument("--budget", type=float, default=20.0, help="planning budget for the 12-site plan, s")
    ap.add_argument("--flavours", default=",".join(FLAVOURS), help=f"comma-separated, of {', '.join(FLAVOURS)}")
    ap.add_argument("--placements", default="site,flavour", help="site (before), flavour (after), or both")
    ap.add_argument("--plan", default=None, help="fly this saved plan (gcs-plan plan --out) instead of planning")
    ap.add_argument("--save-plan", default=None, help="save the plan flown here")
    ap.add_argument("--turn-reserve", type=float, default=0.0,
                    help="re-plan every route of the plan (same site orders) keeping this fraction of the turn-rate "
                         "limit in reserve (TrajectoryOptions.turn_reserve; 0: the plan as it is)")
    args = ap.parse_args()
    flavours = [f.strip() for f in args.flavours.split(",") if f.strip()]
    bad = [f for f in flavours if f not in PROFILES]
    if bad:
        ap.error(f"--flavours: unknown {', '.join(bad)}; use {', '.join(FLAVOURS)}")
    placements = [p.strip() for p in args.placements.split(",") if p.strip()]
    if any(p not in ("site", "flavour") for p in placements):
        ap.error("--placements: use site, flavour or site,flavour")
    plan = Plan.load(args.plan) if args.plan else _plan(args.scenario, args.budget)
    if args.save_plan:
        plan.save(args.save_plan)
    if args.turn_reserve:
        plan = _with_turn_reserve(plan, args.turn_reserve)
    uavs = [v.vehicle_id for v in plan.vehicles if v.route.ok]
    if not uavs:
        raise SystemExit(f"the plan has no flyable route ({plan.status.value}: {plan.reason}); try a larger --budget")
    table = Table("flavour", "placement", "releases", "outside ε − γ_i", "worst beyond ε − γ_i m",
                  "outside param2", "outside ε", "median miss m", "s per flight")
    for flavour in flavours:
        for placement in placements:
            t0 = time.perf_counter()
            rel = [r for seed in range(args.flights) for uav in uavs for r in fly(plan, uav, PROFILES[flavour], placement, seed)]
            per_flight_s = (time.perf_counter() - t0) / args.flights
            beyond = [r.miss_m - r.planned_m for r in rel]
            table.add_row(
                flavour, "before (site)" if placement == "site" else "after (flavour)", str(len(rel)),
                str(sum(b > 0 for b in beyond)), f"{max(beyond):.1f}",
                str(sum(r.miss_m > r.param2_m for r in rel)) if placement == "site" else "—",
                str(sum(r.miss_m > r.eps_m for r in rel)), f"{statistics.median(r.miss_m for r in rel):.1f}", f"{per_flight_s:.1f}",
            )
    Console().print(f"{args.scenario}-site plan (makespan {plan.makespan_s:.2f} s, turn reserve {args.turn_reserve:g}), "
                    f"{args.flights} GNSS flights per flavour and placement under the scenario's gusts")
    Console().print(table)


if __name__ == "__main__":
    main()
