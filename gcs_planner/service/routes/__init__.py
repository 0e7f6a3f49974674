"""The REST API's routers, one module per resource; :data:`api_router` gathers them under ``/api``.

A new resource is a new module here with its own ``router``, included below with one line. Every
route under it needs a key (a read key for GET and streams, a change key otherwise; see
:mod:`gcs_planner.service.security`) without saying so itself.
"""

from fastapi import APIRouter

from gcs_planner.service.deps import AccessDep
from gcs_planner.service.routes import (
    health,
    missions,
    operations,
    plan_jobs,
    plans,
    scenarios,
    templates,
    uploads,
    vehicle_commands,
    vehicles,
    wind,
)

api_router = APIRouter(prefix="/api", dependencies=[AccessDep])
api_router.include_router(health.router)
api_router.include_router(templates.router)
api_router.include_router(scenarios.router)
api_router.include_router(plan_jobs.router)
api_router.include_router(plans.router)
api_router.include_router(missions.router)
api_router.include_router(vehicles.router)
api_router.include_router(vehicle_commands.router)
api_router.include_router(uploads.router)
api_router.include_router(wind.router)
api_router.include_router(operations.router)

__all__ = ["api_router"]
