"""Scenarios: store (JSON or YAML), validate without storing, list, read."""

from __future__ import annotations

import json
from functools import lru_cache
from typing import Annotated, Any

from fastapi import APIRouter, Query, Request
from sqlmodel import col, select

from gcs_planner.errors import ScenarioError
from gcs_planner.scenario import load_scenario, template_names
from gcs_planner.service import logs
from gcs_planner.service.crud import get_scenario_row, store_scenario
from gcs_planner.service.db import ScenarioRow
from gcs_planner.service.deps import KeyDep, SessionDep
from gcs_planner.service.http import ERRORS, read_scenario
from gcs_planner.service.schemas import ScenarioOut, ValidationOut

router = APIRouter(tags=["scenarios"])

_SCENARIO_BODY = {
    "requestBody": {
        "required": True,
        "description": "a scenario (the format of `gcs-plan schema`), as JSON or YAML",
        "content": {
            "application/json": {"schema": {"$ref": "#/components/schemas/Scenario"}},
            "application/yaml": {"schema": {"type": "string"}},
        },
    }
}


@lru_cache(maxsize=1)
def template_examples() -> dict[str, dict[str, Any]]:
    return {
        name: {"summary": name, "value": load_scenario(name).model_dump(mode="json")} for name in template_names()
    }


def _examples_extra() -> dict[str, Any]:
    body = json.loads(json.dumps(_SCENARIO_BODY))
    body["requestBody"]["content"]["application/json"]["examples"] = template_examples()
    return body


def scenario_out(row: ScenarioRow, *, body: bool) -> ScenarioOut:
    return ScenarioOut(
        id=row.id,
        name=row.name,
        created_at=row.created_at,
        sites=len(row.body.get("sites", [])),
        uavs=[str(v.get("id")) for v in row.body.get("fleet", [])],
        body=row.body if body else None,
    )


@router.post(
    "/scenarios", status_code=201, dependencies=[KeyDep], responses=ERRORS, openapi_extra=_examples_extra(),
)
async def create_scenario(request: Request, db: SessionDep) -> ScenarioOut:
    """Store a scenario (JSON or YAML body). Every problem in it is reported at once, by field path."""
    sc = await read_scenario(request)
    row = store_scenario(db, sc)
    logs.info("scenario stored", scenario_id=row.id, name=row.name)
    return scenario_out(row, body=True)


@router.post("/scenarios/validate", openapi_extra=_SCENARIO_BODY)
async def validate_scenario(request: Request) -> ValidationOut:
    """Check a scenario without storing it: 200 with ``valid`` and the problems found."""
    try:
        sc = await read_scenario(request)
    except ScenarioError as exc:
        return ValidationOut(valid=False, problems=[{"path": p.path, "message": p.message} for p in exc.problems])
    return ValidationOut(valid=True, name=sc.name)


@router.get("/scenarios")
def list_scenarios(db: SessionDep, limit: Annotated[int, Query(ge=1, le=500)] = 100) -> list[ScenarioOut]:
    rows = db.exec(select(ScenarioRow).order_by(col(ScenarioRow.created_at).desc()).limit(limit)).all()
    return [scenario_out(r, body=False) for r in rows]


@router.get("/scenarios/{scenario_id}", responses=ERRORS)
def get_scenario(scenario_id: str, db: SessionDep) -> ScenarioOut:
    return scenario_out(get_scenario_row(db, scenario_id), body=True)
