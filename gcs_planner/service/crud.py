"""Reading and writing rows the routes share: a resource by id (404 when absent), a stored scenario."""

from __future__ import annotations

from gcs_planner.errors import NotFoundError
from gcs_planner.plan import Plan
from gcs_planner.scenario import Scenario
from gcs_planner.service.db import PlanJobRow, PlanRow, ScenarioRow, Session, VehicleRow


def store_scenario(db: Session, sc: Scenario) -> ScenarioRow:
    """Store ``sc`` as a new scenario row, committed."""
    row = ScenarioRow(name=sc.name, body=sc.model_dump(mode="json"))
    db.add(row)
    db.commit()
    db.refresh(row)
    return row


def get_scenario_row(db: Session, scenario_id: str) -> ScenarioRow:
    row = db.get(ScenarioRow, scenario_id)
    if row is None:
        raise NotFoundError(f"no scenario {scenario_id!r}")
    return row


def get_job_row(db: Session, job_id: str) -> PlanJobRow:
    row = db.get(PlanJobRow, job_id)
    if row is None:
        raise NotFoundError(f"no plan job {job_id!r}")
    return row


def load_plan(db: Session, plan_id: str) -> tuple[PlanRow, Plan]:
    """The stored plan row and the plan it holds."""
    row = db.get(PlanRow, plan_id)
    if row is None:
        raise NotFoundError(f"no plan {plan_id!r}")
    return row, Plan.from_dict(row.body)


def get_vehicle_row(db: Session, vehicle_id: str) -> VehicleRow:
    row = db.get(VehicleRow, vehicle_id)
    if row is None:
        raise NotFoundError(f"no vehicle {vehicle_id!r}")
    return row
