"""The risk–time trade-off the paper leaves open: makespan and Monte Carlo success for each δ.

For each δ the scenario is re-planned (a smaller δ means larger margins, so tighter turns at each site
and a longer route) and the plan replayed under sampled wind with the same seed — common random
numbers, so the success curve is not blurred by sampling noise between δ values.

Which plan: with a fixed sequence for every UAV (or a single UAV, then its sites in scenario order
unless given) the lower level is called directly; otherwise the upper level
(``gcs_planner.assignment.plan_problem``) chooses the assignment for each δ.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace
from typing import Any

from gcs_planner.assignment import PlannerOptions, plan_problem
from gcs_planner.errors import InputError
from gcs_planner.model import Problem, problem_from_scenario
from gcs_planner.scenario import Scenario
from gcs_planner.trajectory import RouteResult, TrajectoryOptions, plan_route
from gcs_planner.validation.montecarlo import MonteCarloOptions, run_monte_carlo


def _check_deltas(deltas: Sequence[float]) -> tuple[float, ...]:
    out = tuple(float(d) for d in deltas)
    if not out:
        raise InputError("the trade-off needs at least one δ (e.g. --deltas 0.01,0.05,0.1)")
    for d in out:
        if not (0.0 < d < 1.0):
            raise InputError(f"every δ must lie strictly between 0 and 1, got {d:g}")
    if len(set(out)) != len(out):
        raise InputError(f"δ values must be distinct, got {', '.join(f'{d:g}' for d in out)}")
    return tuple(sorted(out))


def _fixed_sequences(
    problem: Problem, sequences: Mapping[str, Sequence[str]] | None
) -> dict[str, tuple[str, ...]] | None:
    seqs = {str(k): tuple(str(s) for s in v) for k, v in (sequences or {}).items()}
    for vid in seqs:
        problem.vehicle(vid)  # names an unknown UAV
    if len(problem.vehicles) == 1 and not seqs:
        veh = problem.vehicles[0]
        return {veh.id: tuple(s.id for s in problem.sites if veh.can_serve(s))}
    if all(v.id in seqs for v in problem.vehicles):
        return seqs
    if seqs:
        missing = [v.id for v in problem.vehicles if v.id not in seqs]
        raise InputError(f"give a sequence for every UAV or none; missing: {', '.join(missing)}")
    return None


def _plan_routes(
    problem: Problem,
    scenario: Scenario,
    sequences: dict[str, tuple[str, ...]] | None,
    trajectory: TrajectoryOptions,
    planner_options: Any,
) -> tuple[list[RouteResult], str, str]:
    if sequences is not None:
        routes = [plan_route(problem, vid, seq, trajectory) for vid, seq in sequences.items() if seq]
        bad = [r for r in routes if not r.ok]
        status = "FEASIBLE" if not bad else "INFEASIBLE"
        reason = "; ".join(f"{r.vehicle_id}: {r.status.value} ({r.reason})" for r in bad)
        return routes, status, reason
    opts = (
        PlannerOptions(trajectory=trajectory)
        if planner_options is None
        else replace(planner_options, trajectory=trajectory)
    )
    plan = plan_problem(problem, opts, scenario=scenario)
    return [v.route for v in plan.vehicles], plan.status.value, plan.reason


def risk_time_tradeoff(
    scenario: Scenario,
    deltas: Sequence[float] = (0.01, 0.02, 0.05, 0.1, 0.2),
    *,
    margin_method: str = "exact",
    margin_options: Mapping[str, Any] | None = None,
    sequences: Mapping[str, Sequence[str]] | None = None,
    trajectory: TrajectoryOptions | None = None,
    planner_options: Any = None,
    monte_carlo: MonteCarloOptions = MonteCarloOptions(samples=20_000),
    include_deterministic: bool = True,
    progress: Callable[[float, str], None] | None = None,
) -> dict[str, Any]:
    """One row per δ (plus the deterministic γ = 0 plan): status, makespan, route times, MC success."""
    ds = _check_deltas(deltas)
    base = problem_from_scenario(scenario)
    if base.disturbance.is_calm and monte_carlo.disturbance is None:
        raise InputError(f"scenario {scenario.name!r} has no wind; a trade-off needs a disturbance")
    fixed = _fixed_sequences(base, sequences)
    traj = trajectory if trajectory is not None else TrajectoryOptions()
    traj = replace(
        traj, margin_method=margin_method, margin_options=tuple(sorted((margin_options or {}).items()))
    )
    cases: list[tuple[float | None, TrajectoryOptions]] = [(d, traj) for d in ds]
    if include_deterministic:
        cases.insert(0, (None, replace(traj, deterministic=True)))
    rows = []
    for k, (delta, opts) in enumerate(cases):
        if progress is not None:
            progress(k / len(cases), "deterministic" if delta is None else f"δ = {delta:g}")
        problem = base if delta is None else replace(base, delta=delta, _site_index={})
        started = time.perf_counter()
        routes, status, reason = _plan_routes(problem, scenario, fixed, opts, planner_options)
        plan_s = time.perf_counter() - started
        row: dict[str, Any] = {
            "delta": delta,
            "deterministic": delta is None,
            "status": status,
            "reason": reason,
            "plan_wall_time_s": plan_s,
            "routes": {r.vehicle_id: (r.total_time_s if r.ok else None) for r in routes},
            "sequences": {r.vehicle_id: list(r.sequence) for r in routes},
            "fallbacks": sum(a.fallback for r in routes for a in r.arrivals),
        }
        if routes and all(r.ok for r in routes):
            mc = run_monte_carlo(routes, problem, monte_carlo).report()
            row["makespan_s"] = max(r.total_time_s for r in routes)
            row["overall_success_rate"] = mc["overall_success_rate"]
            row["min_site_success_rate"] = min((s["success_rate"] for s in mc["sites"]), default=math.nan)
        else:
            row["makespan_s"] = None
            row["overall_success_rate"] = None
            row["min_site_success_rate"] = None
        rows.append(row)
    if progress is not None:
        progress(1.0, "done")
    return {
        "scenario": scenario.name,
        "margin_method": margin_method,
        "margin_options": dict(margin_options or {}),
        "monte_carlo": monte_carlo.to_dict(),
        "rows": rows,
    }
