"""Independent checks of a whole plan: every UAV's route re-flown against its limits and radii.

The planner's own result is not trusted here: a plan file may have been written by hand, so each
route goes through :func:`gcs_planner.trajectory.check_route` against the plan's scenario.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from gcs_planner.model import Problem, problem_from_scenario
from gcs_planner.plan import Plan
from gcs_planner.scenario import Scenario
from gcs_planner.trajectory import check_route


def route_findings(plan: Plan) -> dict[str, list[str]]:
    """Per UAV of ``plan``: what its route violates ([] when sound), infeasible routes included."""
    problem = plan.problem()
    return {v.vehicle_id: list(check_route(problem, v.vehicle_id, v.route)) for v in plan.vehicles}


def flyable_route_problems(plan: Plan) -> list[str]:
    """What the flyable routes of ``plan`` violate, each prefixed with its UAV; [] when all are sound."""
    problem = plan.problem()
    found: list[str] = []
    for v in plan.vehicles:
        if not v.route.ok:
            continue
        traj = v.route.trajectory
        if traj is not None:
            # the checker's comparisons are all False on NaN, so a null in the file would pass them
            bad = [f.name for f in dataclasses.fields(traj) if not np.all(np.isfinite(getattr(traj, f.name)))]
            if bad:
                found.append(f"{v.vehicle_id}: trajectory {', '.join(bad)} holds null or non-finite values")
                continue
        found.extend(f"{v.vehicle_id}: {p}" for p in check_route(problem, v.vehicle_id, v.route))
    return found


def _diff_paths(a: Any, b: Any, path: str = "", out: list[str] | None = None, limit: int = 5) -> list[str]:
    """Where two JSON documents differ (field paths, at most ``limit``)."""
    out = [] if out is None else out
    if len(out) >= limit:
        return out
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b), key=str):
            _diff_paths(a.get(k), b.get(k), f"{path}.{k}" if path else str(k), out, limit)
    elif isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _diff_paths(x, y, f"{path}[{i}]", out, limit)
    elif a != b:
        out.append(path or "(the whole scenario)")
    return out


def scenario_differences(plan: Plan, scenario: Scenario) -> list[str]:
    """Field paths where the scenario the plan carries differs from ``scenario`` ([] when equal)."""
    return _diff_paths(plan.scenario, scenario.model_dump(mode="json"))


def _close(a: float, b: float) -> bool:
    if math.isinf(a) or math.isinf(b):
        return a == b
    return abs(a - b) <= 1e-6 * max(1.0, abs(a), abs(b))


def _margin_findings(plan: Plan, problem: Problem) -> list[str]:
    found: list[str] = []
    for v in plan.vehicles:
        route = v.route
        if route.robust and route.delta != problem.delta:
            found.append(f"{v.vehicle_id}: planned for δ = {route.delta:g}, the scenario's δ is {problem.delta:g}")
        for a in route.arrivals:
            if not math.isfinite(a.margin_m) or a.margin_m < 0:
                found.append(f"{v.vehicle_id}: site {a.site} has margin γ = {a.margin_m:g} m; a margin is never negative")
            elif not route.robust and a.margin_m != 0:
                found.append(f"{v.vehicle_id}: site {a.site} has margin {a.margin_m:g} m on a deterministic route")
    return found


def summary_lies(plan: Plan, scenario: Scenario) -> list[str]:
    """Every figure of ``plan`` that its routes do not give under ``scenario``; [] when it is honest.

    Recomputed from the routes alone, against ``scenario`` (the one the service holds, not the
    copy inside the file): each flyable route's independent check and its margins, the makespan, the
    demand fulfilled and required, and the status — a plan stated OPTIMAL or FEASIBLE must have every
    route flyable, every site served once within capacity, every UAV within its endurance and the
    demand rule met.

    Parameters
    ----------
    plan : Plan
        The plan as read from its file.
    scenario : Scenario
        The scenario to hold it against.

    Returns
    -------
    list of str
        One sentence per disagreement, naming the figure, the stated and the recomputed value.
    """
    from gcs_planner.assignment.constraints import (
        assignment_problems,
        build_instance,
        demand,
        endurance_problems,
    )

    diff = scenario_differences(plan, scenario)
    if diff:
        return [f"the plan's scenario differs from the stored one at {', '.join(diff)}"]
    problem = problem_from_scenario(scenario)
    inst = build_instance(problem)
    by_id = {v.vehicle_id: v for v in plan.vehicles}
    found = [f"the plan has no entry for UAV {vid}" for vid in inst.vehicle_ids if vid not in by_id]
    found += [f"{v.vehicle_id}: system id {v.system_id}, the scenario's is {problem.vehicle(v.vehicle_id).system_id}"
              for v in plan.vehicles if v.vehicle_id in inst.vehicle_ids
              and v.system_id != problem.vehicle(v.vehicle_id).system_id]
    found += [f"the independent check of the routes finds {p}" for p in flyable_route_problems(plan)]
    found += _margin_findings(plan, problem)
    routes = tuple(by_id[vid].sequence if vid in by_id else () for vid in inst.vehicle_ids)
    times = [by_id[vid].route.total_time_s if vid in by_id else 0.0 for vid in inst.vehicle_ids]
    served = [by_id[vid].route for vid in inst.vehicle_ids if vid in by_id and by_id[vid].sequence]
    makespan = max((r.total_time_s for r in served), default=0.0)
    if plan.ok and not _close(plan.makespan_s, makespan):
        found.append(f"makespan_s is {plan.makespan_s:g}; the routes give {makespan:.4f} s")
    for name, stated, true in (
        ("demand_fulfilled", plan.demand_fulfilled, demand(inst, routes)),
        ("demand_required", plan.demand_required, inst.required_demand),
    ):
        if not _close(stated, true):
            found.append(f"{name} is {stated:g}; the routes and the scenario give {true:.4f}")
    if plan.ok:
        why = [f"{r.vehicle_id}'s route is {r.status.value}" for r in served if not r.ok]
        why += assignment_problems(inst, routes) + endurance_problems(inst, times)
        if why:
            found.append(f"status {plan.status.value}, but: " + "; ".join(why[:4]))
    return found
