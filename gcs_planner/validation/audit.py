"""Independent checks of a whole plan: every UAV's route re-flown against its limits and radii.

The planner's own result is not trusted here: a plan file may have been written by hand, so each
route goes through :func:`gcs_planner.trajectory.check_route` against the plan's scenario.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from gcs_planner.plan import Plan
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
