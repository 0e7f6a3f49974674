"""Independent checks of a whole plan: every UAV's route re-flown against its limits and radii.

The planner's own result is not trusted here: a plan file may have been written by hand, so each
route goes through :func:`gcs_planner.trajectory.check_route` against the plan's scenario.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from gcs_planner.errors import GcsPlannerError
from gcs_planner.model import Problem, problem_from_scenario
from gcs_planner.plan import Plan, VehiclePlan
from gcs_planner.scenario import Scenario
from gcs_planner.trajectory import TrajectoryOptions, check_route, plan_route
from gcs_planner.trajectory.result import MarginBasis
from gcs_planner.trajectory.robust import margins_for, replay_margins
from gcs_planner.trajectory.route import nominal_arrival_times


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


# A margin is recomputed by the same function from the same numbers, so only float noise separates
# them; a time solved again may differ by the solver's tolerance (or another build's rounding):
# 0.1 % of T moves γ ∝ √T by 0.05 %, far below any edit that matters.
_MARGIN_REL_TOL = 1e-5
_STAGE1_REL_TOL, _STAGE1_ABS_TOL_S = 1e-3, 0.01
_MAX_MARGIN_SOLVES = 100  # rows of margin_times_s: one per solve that set the margins


def _margin_findings(plan: Plan, problem: Problem) -> list[str]:
    found: list[str] = []
    for k, v in enumerate(plan.vehicles):
        route = v.route
        if route.robust and route.delta != problem.delta:
            found.append(f"vehicles[{k}].delta: {v.vehicle_id} planned for δ = {route.delta:g}, the scenario's δ is {problem.delta:g}")
        bad = False
        for j, a in enumerate(route.arrivals):
            where = f"vehicles[{k}].arrivals[{j}].margin_m"
            if not math.isfinite(a.margin_m) or a.margin_m < 0:
                found.append(f"{where}: {v.vehicle_id}: site {a.site} has margin γ = {a.margin_m:g} m; a margin is never negative")
                bad = True
            elif not route.robust and a.margin_m != 0:
                found.append(f"{where}: {v.vehicle_id}: site {a.site} has margin {a.margin_m:g} m on a deterministic route")
                bad = True
        if route.robust and route.arrivals and not bad:
            found += _recomputed_margin_findings(k, v, problem)
    return found


def _margin_record(k: int, v: VehiclePlan) -> tuple[MarginBasis, np.ndarray] | str:
    """The route's margin rule and its solves × sites times, or why the file does not give them."""
    route = v.route
    basis = route.margin_basis
    rows = {len(a.margin_times_s) for a in route.arrivals}
    if basis is None or rows == {0}:
        return (
            f"vehicles[{k}].margin_basis: {v.vehicle_id}'s route does not record how its margins were computed "
            "(margin_basis and each arrival's margin_times_s; files written before they were recorded lack them), "
            "so its margins cannot be checked: plan it again"
        )
    if len(rows) != 1 or (basis.scheme == "single-pass" and rows != {1}) or max(rows) > _MAX_MARGIN_SOLVES:
        return (
            f"vehicles[{k}].arrivals[*].margin_times_s: {v.vehicle_id} records {sorted(rows)} time(s) per site; "
            f"the {basis.scheme} rule needs {'1' if basis.scheme == 'single-pass' else f'the same 1…{_MAX_MARGIN_SOLVES}'} at every site"
        )
    times = np.array([a.margin_times_s for a in route.arrivals], dtype=float).T
    if not np.all(np.isfinite(times)) or np.any(times < 0):
        return f"vehicles[{k}].arrivals[*].margin_times_s: {v.vehicle_id} records a negative or non-finite time"
    return basis, times


def _recomputed_margin_findings(k: int, v: VehiclePlan, problem: Problem) -> list[str]:
    """γ_i and the fallback flags computed again from the route's record and the stored scenario."""
    record = _margin_record(k, v)
    if isinstance(record, str):
        return [record]
    basis, times = record
    route, vehicle = v.route, problem.vehicle(v.vehicle_id)
    eps = vehicle.delivery_radius_m
    final = np.array([a.time_s for a in route.arrivals], dtype=float)
    try:
        gammas, fallback = replay_margins(
            basis, eps, times, final,
            lambda t: margins_for(problem, vehicle, route.margin_method, basis.method_options, t),
        )
    except GcsPlannerError as exc:
        return [f"vehicles[{k}].margin_method: {v.vehicle_id}'s margins cannot be computed again: {exc}"]
    found: list[str] = []
    for j, a in enumerate(route.arrivals):
        if abs(a.margin_m - gammas[j]) > _MARGIN_REL_TOL * max(1.0, gammas[j]):
            found.append(
                f"vehicles[{k}].arrivals[{j}].margin_m is {a.margin_m:.4f} m; {route.margin_method} γ(T = "
                f"{times[-1, j] + vehicle.deviation_time_s:.2f} s, δ = {problem.delta:g}) by the {basis.scheme} "
                f"rule gives {gammas[j]:.4f} m ({v.vehicle_id}, site {a.site})"
            )
        elif a.fallback != bool(fallback[j]):
            found.append(f"vehicles[{k}].arrivals[{j}].fallback is {a.fallback}; the margin rule gives {bool(fallback[j])}")
    if not found and route.ok:
        found += _margin_times_findings(k, v, problem, basis, times)
    return found


def _margin_times_findings(k: int, v: VehiclePlan, problem: Problem, basis: MarginBasis, times: np.ndarray) -> list[str]:
    """The recorded margin times against the solves done again: stage 1 alone for the single pass
    (0.1–0.3 s a route), the whole refinement for §4.3 (its solves warm-start each other, so only
    repeating them gives their times; about a second a route)."""
    route = v.route
    options = TrajectoryOptions(
        refine=basis.scheme == "refine",
        K=route.solver.segments_k or None,
        margin_method=route.margin_method,
        margin_options=basis.method_options,
        kappa=basis.kappa,
        caps=basis.caps,
        refine_tol_margin_m=basis.tol_margin_m,
        refine_tol_time_s=basis.tol_time_s,
        refine_max_iterations=basis.max_iterations,
        transcription=route.transcription,
        integration=route.integration,
    )
    what = "the refinement" if options.refine else "the stage-1 solve"
    try:
        if options.refine:
            again = plan_route(problem, v.vehicle_id, route.sequence, options)
            solved = np.array([a.margin_times_s for a in again.arrivals], dtype=float).T if again.ok else None
        else:
            t_hat = nominal_arrival_times(problem, v.vehicle_id, route.sequence, options)
            solved = None if t_hat is None else t_hat[np.newaxis, :]
    except GcsPlannerError as exc:
        return [f"vehicles[{k}]: {v.vehicle_id}'s margins cannot be checked: {what} cannot be repeated: {exc}"]
    if solved is None:
        return [f"vehicles[{k}]: {what} of {v.vehicle_id}'s route, repeated, finds no route, so its margin times are unfounded"]
    if solved.shape != times.shape:
        return [
            f"vehicles[{k}].arrivals[*].margin_times_s: {v.vehicle_id} records {times.shape[0]} solve(s) per site; "
            f"{what} repeated takes {solved.shape[0]}"
        ]
    off = np.argwhere(np.abs(times - solved) > _STAGE1_ABS_TOL_S + _STAGE1_REL_TOL * solved)
    return [
        f"vehicles[{k}].arrivals[{j}].margin_times_s[{i}] is {times[i, j]:.3f} s; {what} repeated "
        f"reaches site {route.sequence[j]} at {solved[i, j]:.3f} s"
        for i, j in off[:3]
    ]


def summary_lies(plan: Plan, scenario: Scenario) -> list[str]:
    """Every figure of ``plan`` that its routes do not give under ``scenario``; [] when it is honest.

    Recomputed from the routes alone, against ``scenario`` (the one the service holds, not the
    copy inside the file): each flyable route's independent check; its margins γ_i, from the times
    the route records they were computed at and the scenario's disturbance and δ by the route's
    margin method and rule, with those times solved again (stage 1, or the whole refinement); the
    makespan, the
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
