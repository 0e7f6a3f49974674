"""A plan: the assignment, each UAV's route result, makespan and demand — and its JSON file format.

The plan file carries the scenario it was made from, so every later stage (mission export, upload,
validation, the REST service) needs nothing but the file.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path
from typing import Any

import numpy as np

from gcs_planner.errors import InputError, ScenarioError
from gcs_planner.model import Problem, problem_from_scenario
from gcs_planner.scenario import Scenario, parse_scenario
from gcs_planner.trajectory.result import TRAJECTORY_FIELDS, RouteResult

PLAN_FORMAT = "gcs-planner/plan"
PLAN_VERSION = 1


class PlanStatus(StrEnum):
    OPTIMAL = "OPTIMAL"  # proven best under the model (exhaustive search)
    FEASIBLE = "FEASIBLE"  # meets every constraint; best found within the search's budget
    INFEASIBLE = "INFEASIBLE"  # no assignment found meets the constraints (reason says which)
    FAILED = "FAILED"  # the search broke (solver failures on every candidate)

    @property
    def ok(self) -> bool:
        return self in (PlanStatus.OPTIMAL, PlanStatus.FEASIBLE)


@dataclass(frozen=True, eq=False)
class VehiclePlan:
    vehicle_id: str
    system_id: int
    route: RouteResult

    @property
    def sequence(self) -> tuple[str, ...]:
        return self.route.sequence

    def to_dict(self, *, include_trajectory: bool = True) -> dict[str, Any]:
        d = self.route.to_dict(include_trajectory=include_trajectory)
        d.pop("vehicle", None)
        return {"id": self.vehicle_id, "system_id": self.system_id, **d}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> VehiclePlan:
        route = RouteResult.from_dict({**d, "vehicle": d["id"]})
        return cls(str(d["id"]), int(d["system_id"]), route)


@dataclass(frozen=True, eq=False)
class Plan:
    status: PlanStatus
    reason: str
    makespan_s: float
    demand_fulfilled: float
    demand_required: float
    vehicles: tuple[VehiclePlan, ...]
    scenario: dict[str, Any]  # the scenario as JSON (Scenario.model_dump(mode="json"))
    search: dict[str, Any] = field(default_factory=dict)  # method, exact_solves, stop_reason, wall_time_s, …
    options: dict[str, Any] = field(default_factory=dict)  # deterministic, refine, K, margin_method, …

    @property
    def ok(self) -> bool:
        return self.status.ok

    def vehicle(self, vehicle_id: str) -> VehiclePlan:
        for v in self.vehicles:
            if v.vehicle_id == vehicle_id:
                return v
        raise InputError(f"the plan has no UAV {vehicle_id!r}; it has {', '.join(v.vehicle_id for v in self.vehicles)}")

    def scenario_model(self) -> Scenario:
        return parse_scenario(self.scenario, source="plan.scenario")

    def problem(self) -> Problem:
        return problem_from_scenario(self.scenario_model())

    def to_dict(self, *, include_trajectory: bool = True) -> dict[str, Any]:
        return {
            "format": PLAN_FORMAT,
            "version": PLAN_VERSION,
            "status": self.status.value,
            "reason": self.reason,
            "makespan_s": self.makespan_s if math.isfinite(self.makespan_s) else None,
            "demand_fulfilled": self.demand_fulfilled,
            "demand_required": self.demand_required,
            "vehicles": [v.to_dict(include_trajectory=include_trajectory) for v in self.vehicles],
            "scenario": self.scenario,
            "search": self.search,
            "options": self.options,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Plan:
        if not isinstance(d, dict) or d.get("format") != PLAN_FORMAT:
            raise InputError(f"not a gcs-planner plan (expected \"format\": \"{PLAN_FORMAT}\")")
        if d.get("version") != PLAN_VERSION:
            raise InputError(f"plan version {d.get('version')!r} is not supported (this is version {PLAN_VERSION})")
        try:
            makespan = d.get("makespan_s")
            plan = cls(
                status=PlanStatus(d["status"]),
                reason=str(d.get("reason", "")),
                makespan_s=math.inf if makespan is None else float(makespan),
                demand_fulfilled=float(d["demand_fulfilled"]),
                demand_required=float(d["demand_required"]),
                vehicles=tuple(VehiclePlan.from_dict(v) for v in d["vehicles"]),
                scenario=dict(d["scenario"]),
                search=dict(d.get("search", {})),
                options=dict(d.get("options", {})),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"malformed plan file: {exc!r}") from exc
        problems = plan.consistency_problems()
        if problems:
            raise InputError("inconsistent plan file: " + "; ".join(problems))
        return plan

    def consistency_problems(self) -> list[str]:
        """What makes this plan disagree with its own scenario (a hand-edited file, say); [] if none.

        Structure only: ids, sequences and finite, equally long trajectory samples. Whether the routes
        keep the UAVs' limits is :func:`gcs_planner.trajectory.check_route`'s question.
        """
        try:
            problem = self.problem()
        except ScenarioError as exc:
            return [str(exc)]
        out: list[str] = []
        fleet = {v.id for v in problem.vehicles}
        sites = {s.id for s in problem.sites}
        seen: dict[str, str] = {}
        for v in self.vehicles:
            if v.vehicle_id not in fleet:
                out.append(f"UAV {v.vehicle_id!r} is not in the plan's scenario")
                continue
            for sid in v.sequence:
                if sid not in sites:
                    out.append(f"UAV {v.vehicle_id!r} serves unknown site {sid!r}")
                elif sid in seen:
                    out.append(f"site {sid!r} is served by both {seen[sid]!r} and {v.vehicle_id!r}")
                else:
                    seen[sid] = v.vehicle_id
            tr = v.route.trajectory
            if tr is not None:
                arrays = [np.asarray(getattr(tr, f), dtype=float) for f in TRAJECTORY_FIELDS]
                if len({a.size for a in arrays}) != 1:
                    out.append(f"UAV {v.vehicle_id!r}: trajectory arrays differ in length")
                elif not all(np.all(np.isfinite(a)) for a in arrays):
                    out.append(f"UAV {v.vehicle_id!r}: trajectory holds non-finite values")
        return out

    def save(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps(self.to_dict(), allow_nan=False) + "\n", encoding="utf-8")

    @classmethod
    def load(cls, path: str | Path) -> Plan:
        try:
            text = Path(path).read_text(encoding="utf-8")
        except OSError as exc:
            raise InputError(f"cannot read plan {str(path)!r}: {exc.strerror}") from exc
        except UnicodeDecodeError as exc:
            raise InputError(f"plan {str(path)!r} is not UTF-8 text (byte {exc.start}), so not a plan file") from exc
        try:
            return cls.from_dict(json.loads(text))
        except json.JSONDecodeError as exc:
            raise InputError(f"plan {str(path)!r} is not JSON: {exc}") from exc


def demand_fulfilled(problem: Problem, assignment: dict[str, tuple[str, ...]]) -> float:
    """Σ q_mn λ_mn V_n for an assignment {vehicle id: site ids} (paper eq. 16)."""
    total = 0.0
    for vid, seq in assignment.items():
        veh = problem.vehicle(vid)
        for sid in seq:
            total += veh.success_rate_at(sid) * problem.site(sid).value
    return total
