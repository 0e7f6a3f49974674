"""Missions: one UAV's MAVLink mission of a stored plan, in each export format."""

from __future__ import annotations

from typing import Literal

from fastapi import APIRouter
from fastapi.responses import JSONResponse, PlainTextResponse, Response

from gcs_planner.mission import build_mission, to_qgc_plan, to_wpl
from gcs_planner.service.crud import load_plan
from gcs_planner.service.deps import SessionDep
from gcs_planner.service.http import ERRORS

router = APIRouter(tags=["missions"])

MissionFormat = Literal["json", "qgc", "wpl"]


@router.get(
    "/plans/{plan_id}/missions/{uav_id}", response_class=Response,
    responses={**ERRORS, 200: {"content": {"application/json": {}, "text/plain": {}}}},
)
def plan_mission(plan_id: str, uav_id: str, db: SessionDep, format: MissionFormat = "json") -> Response:
    """One UAV's MAVLink mission: ``json`` (items and metadata), ``qgc`` (.plan) or ``wpl`` (QGC WPL 110)."""
    _, plan = load_plan(db, plan_id)
    mission = build_mission(plan, plan.vehicle(uav_id).vehicle_id)
    fname = f"{plan.scenario.get('name', 'plan')}-{uav_id}"
    if format == "wpl":
        return PlainTextResponse(
            to_wpl(mission), headers={"Content-Disposition": f'attachment; filename="{fname}.waypoints"'}
        )
    if format == "qgc":
        return JSONResponse(to_qgc_plan(mission), headers={"Content-Disposition": f'attachment; filename="{fname}.plan"'})
    return JSONResponse(mission.to_dict())
