"""Missions: one UAV's MAVLink mission of a stored plan, in each export format."""

from __future__ import annotations

from typing import Literal

from fastapi import APIRouter
from fastapi.responses import JSONResponse, PlainTextResponse, Response

from gcs_planner.autopilots import PROFILES, ProfileName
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
def plan_mission(
    plan_id: str, uav_id: str, db: SessionDep, format: MissionFormat = "json", autopilot: ProfileName | None = None
) -> Response:
    """One UAV's MAVLink mission: ``json`` (items and metadata), ``qgc`` (.plan) or ``wpl`` (QGC WPL 110).

    ``autopilot`` names the flavour to build for (``arduplane``, ``arducopter``, ``px4-fixed-wing``,
    ``px4-multicopter``, ``generic``, ``generic-copter``): seq-0 home, radii and where each delivery's
    waypoint goes follow that autopilot's rules; without it, the scenario's autopilot for the UAV.
    """
    _, plan = load_plan(db, plan_id)
    profile = PROFILES[autopilot] if autopilot is not None else None
    mission = build_mission(plan, plan.vehicle(uav_id).vehicle_id, profile=profile)
    fname = f"{plan.scenario.get('name', 'plan')}-{uav_id}"
    if format == "wpl":
        return PlainTextResponse(
            to_wpl(mission), headers={"Content-Disposition": f'attachment; filename="{fname}.waypoints"'}
        )
    if format == "qgc":
        return JSONResponse(to_qgc_plan(mission), headers={"Content-Disposition": f'attachment; filename="{fname}.plan"'})
    return JSONResponse(mission.to_dict())
