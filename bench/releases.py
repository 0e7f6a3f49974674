"""Where the payload is released, per autopilot flavour: against param2 (ε − γ_i as sent) and ε.

Flies the mission built for each profile on the emulator's own airframe and mission code
(``sim.flight.Flight``, no sockets, step 0.05 s) under the scenario's wind with its gusts, GNSS
navigation, one seed per flight, and counts the true release distances from each site.

    python bench/releases.py [--flights 20] [--scenario 5|12] [--budget 20]
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics

import numpy as np
from rich.console import Console
from rich.table import Table

from gcs_planner.autopilots import profile_for
from gcs_planner.mission import Mission, build_mission
from gcs_planner.model import problem_from_scenario
from gcs_planner.plan import Plan, PlanStatus, VehiclePlan
from gcs_planner.scenario import load_scenario
from sim import NavigationConfig, setup_from_scenario
from sim.flight import Flight
from sim.mission import MissionItem as SimItem
from sim.wind import GustProcess

STEP_S = 0.05


def _plan(sites: int, budget_s: float) -> Plan:
    if sites == 5:
        from gcs_planner.trajectory import plan_route

        sc = load_scenario("paper-single-uav-5-sites")
        route = plan_route(problem_from_scenario(sc), "uav1", ("1", "2", "3", "4", "5"))
        return Plan(PlanStatus.FEASIBLE, "", route.total_time_s, 5.0, 0.0, (VehiclePlan("uav1", 1, route),), sc.model_dump(mode="json"))
    from gcs_planner.assignment import PlannerOptions, plan_problem

    sc = load_scenario("paper-two-uav-12-sites")
    return plan_problem(problem_from_scenario(sc), PlannerOptions(budget_s=budget_s, seed=0), scenario=sc)


def _to_sim(mission: Mission) -> list[SimItem]:
    return [
        SimItem(it.seq, it.frame, it.command, it.current, it.autocontinue, it.param1, it.param2, it.param3, it.param4,
                it.x, it.y, it.z, it.mission_type)
        for it in mission.items
    ]


def fly(plan: Plan, uav: str, flavour: str, seed: int) -> list[tuple[float, float, float]]:
    """(true miss, param2, ε) per release of one flight."""
    setup = setup_from_scenario(plan.scenario)
    cfg = dataclasses.replace(next(v for v in setup.vehicles if v.id == uav), autopilot=flavour)
    mission = build_mission(plan, uav, profile=profile_for(flavour, "plane"))
    rng = np.random.default_rng(seed)
    flight = Flight(cfg, setup.origin, NavigationConfig("gnss"), setup.wind.mean_m_s, rng)
    flight.load_mission(_to_sim(mission))
    flight.arm()
    flight.set_mode("AUTO")
    gusts = GustProcess(setup.wind, STEP_S, rng)
    horizon = int(3.0 * plan.vehicle(uav).route.total_time_s / STEP_S)
    winds = gusts.winds(horizon)
    for k in range(horizon):
        flight.step(STEP_S, float(winds[k][0]), float(winds[k][1]))
        if flight.mission_complete:
            break
    eps = plan.problem().vehicle(uav).delivery_radius_m
    return [(d.miss_distance_m, d.acceptance_radius_m, eps) for d in flight.log.deliveries]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--flights", type=int, default=20)
    ap.add_argument("--scenario", type=int, choices=(5, 12), default=5)
    ap.add_argument("--budget", type=float, default=20.0, help="planning budget for the 12-site plan, s")
    args = ap.parse_args()
    plan = _plan(args.scenario, args.budget)
    uavs = [v.vehicle_id for v in plan.vehicles if v.route.ok]
    table = Table("flavour", "releases", "outside param2", "worst beyond param2 m", "outside ε", "median miss m", "planned per flight")
    for flavour in ("generic", "ardupilot", "px4"):
        rel = [r for seed in range(args.flights) for uav in uavs for r in fly(plan, uav, flavour, seed)]
        beyond = [miss - p2 for miss, p2, _e in rel]
        planned = sum(len(plan.vehicle(u).route.sequence) for u in uavs)
        table.add_row(
            flavour, str(len(rel)), str(sum(b > 0 for b in beyond)), f"{max(beyond):.1f}",
            str(sum(miss > e for miss, _p, e in rel)), f"{statistics.median(m for m, _p, _e in rel):.1f}", str(planned),
        )
    Console().print(f"{args.scenario}-site plan, {args.flights} GNSS flights per flavour under the scenario's gusts")
    Console().print(table)


if __name__ == "__main__":
    main()
