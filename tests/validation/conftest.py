"""Shared problems for the validation tests: hand-made step grids and real plans from the lower level."""

from __future__ import annotations

import numpy as np
import pytest

from gcs_planner.model import problem_from_scenario
from gcs_planner.plan import Plan, PlanStatus, VehiclePlan
from gcs_planner.scenario import load_scenario
from gcs_planner.trajectory import RouteResult, RouteStatus, TrajectoryOptions, plan_route
from gcs_planner.trajectory.result import Arrival, StepGrid

PAPER_ORDER = ("1", "2", "3", "4", "5")


def hand_route(problem, node_t_s, arrival_node, offsets_m, vehicle_id="uav1") -> RouteResult:
    """A route whose i-th arrival sits ``offsets_m[i]`` from its site (test data, not a solver)."""
    sites = problem.sites[: len(arrival_node)]
    t = np.asarray(node_t_s, dtype=float)
    arrivals = tuple(
        Arrival(
            site=s.id,
            time_s=float(t[k] - t[0]),
            margin_m=0.0,
            distance_m=float(np.hypot(*off)),
            radius_m=100.0,
            nominal_xy_m=(s.xy_m[0] + off[0], s.xy_m[1] + off[1]),
        )
        for s, k, off in zip(sites, arrival_node, offsets_m, strict=True)
    )
    return RouteResult(
        RouteStatus.OPTIMAL,
        "",
        vehicle_id,
        tuple(s.id for s in sites),
        float(t[-1] - t[0]),
        arrivals=arrivals,
        steps=StepGrid(t, tuple(int(k) for k in arrival_node)),
    )


@pytest.fixture(scope="module")
def five_site_problem():
    return problem_from_scenario(load_scenario("paper-single-uav-5-sites"))


def plan_of(problem_name: str, *, deterministic: bool, disturbance: str | None = None, **traj) -> Plan:
    sc = load_scenario(problem_name, disturbance=disturbance)
    pb = problem_from_scenario(sc)
    r = plan_route(pb, "uav1", PAPER_ORDER, TrajectoryOptions(deterministic=deterministic, **traj))
    assert r.ok, r.reason
    return Plan(
        PlanStatus.FEASIBLE,
        "",
        r.total_time_s,
        5.0,
        0.0,
        (VehiclePlan("uav1", 1, r),),
        sc.model_dump(mode="json"),
    )


@pytest.fixture(scope="module")
def robust_plan() -> Plan:
    return plan_of("paper-single-uav-5-sites", deterministic=False)


@pytest.fixture(scope="module")
def deterministic_plan() -> Plan:
    return plan_of("paper-single-uav-5-sites", deterministic=True)


@pytest.fixture(scope="module")
def make_route():
    return hand_route
