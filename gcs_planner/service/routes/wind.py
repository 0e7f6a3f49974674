"""Wind estimates: a vehicle's current one, from the telemetry its watched link has recorded."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Query

from gcs_planner.errors import ConflictError
from gcs_planner.service.crud import get_vehicle_row
from gcs_planner.service.deps import FleetDep, SessionDep
from gcs_planner.service.http import ERRORS

router = APIRouter(tags=["wind"])


@router.get("/vehicles/{vehicle_id}/wind", responses=ERRORS)
def vehicle_wind(
    vehicle_id: str,
    db: SessionDep,
    fleet: FleetDep,
    window_s: float = Query(60.0, gt=0, le=600, description="the last this many seconds of the vehicle's telemetry"),
    confidence: float = Query(0.95, ge=0.5, lt=1.0, description="1 − β of the ambiguity set"),
    tau_max_s: float | None = Query(None, gt=0, description="an outside bound on the gusts' correlation time"),
) -> dict[str, Any]:
    """The vehicle's current wind estimate: ``{"vehicle_id", "disturbance", "wind_estimate"}``.

    ``disturbance`` is the scenario block (the ambiguity set at ``confidence``), ``wind_estimate``
    the point estimate with n, τ and the confidence. 409 when the service has no live link to the
    vehicle or its recent telemetry cannot support an estimate yet (the reason says what is missing:
    samples, a GNSS fix, a vehicle flying).
    """
    # the estimator's SciPy statistics load with the first estimate, not with the routes
    from gcs_planner.wind.live import WindWatchOptions, estimate_from_source

    row = get_vehicle_row(db, vehicle_id)
    watcher = fleet.watcher(row.id)
    monitor = watcher.monitor if watcher is not None else None
    if monitor is None:
        raise ConflictError(f"vehicle {row.name} has no live link ({fleet.link_state(row.id).get('detail', 'no heartbeat')})")
    # one window, the one asked for (the operation's trigger also tries shorter ones after a change)
    got = estimate_from_source(monitor, WindWatchOptions(window_s=window_s, min_window_s=window_s, confidence=confidence,
                                                         tau_max_s=tau_max_s))
    if got.estimate is None:
        raise ConflictError(f"no wind estimate for vehicle {row.name} yet: {got.refusal}")
    est = got.estimate
    return {
        "vehicle_id": row.id,
        "disturbance": est.disturbance_block(),
        "wind_estimate": est.summary() | {"source": est.source, "notes": list(est.notes)},
    }
