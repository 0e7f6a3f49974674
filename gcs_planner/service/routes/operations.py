"""Live operations: fly a stored plan with registered vehicles, replanning in flight (docs/operations.md).

The service runs each operation in its own process (:mod:`gcs_planner.service.operations`); the
operator's changes (sites, replans, abort) are queued to it and answered at once, and what they lead
to arrives on the event stream.
"""

from __future__ import annotations

import asyncio
from datetime import datetime
from typing import Annotated, Any, Literal

import anyio.to_thread
from fastapi import APIRouter, Depends, Query, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import StreamingResponse
from pydantic import BaseModel, ConfigDict, Field, model_validator
from sqlmodel import col, select

from gcs_planner.errors import ConflictError, InputError, NotFoundError
from gcs_planner.model import Site, disturbance_from_spec
from gcs_planner.operation import VehicleLink
from gcs_planner.plan import Plan
from gcs_planner.scenario.schema import DisturbanceSpec, Identifier
from gcs_planner.service import logs
from gcs_planner.service.crud import load_plan
from gcs_planner.service.db import (
    OperationEventRow,
    OperationRow,
    OperationState,
    Session,
    VehicleRow,
    new_id,
)
from gcs_planner.service.deps import FleetDep, KeyDep, SessionDep, SettingsDep
from gcs_planner.service.fleet import Fleet
from gcs_planner.service.http import ERRORS, EVENT_STREAM, sse
from gcs_planner.service.keys import resolve_signing_key
from gcs_planner.service.operations import (
    LiveOperation,
    OperationManager,
    event_dict,
    json_safe,
    operation_options,
)

router = APIRouter(tags=["operations"])


async def _operations(request: Request) -> OperationManager:
    return request.app.state.operations  # type: ignore[no-any-return]


OperationsDep = Annotated[OperationManager, Depends(_operations)]


class WindOptionsIn(BaseModel):
    """How the operation learns the wind from its vehicles (docs/wind.md, "The wind trigger")."""

    model_config = ConfigDict(extra="forbid")

    enabled: bool = Field(default=True, description="estimate the wind from the vehicles' telemetry and replan when it "
                          "lies outside the disturbance in force")
    window_s: float = Field(default=60.0, gt=0, le=3600, description="vehicle seconds of telemetry per estimate")
    min_window_s: float = Field(default=15.0, gt=0, le=3600,
                                description="shortest window tried when a longer one straddles a change of the wind")
    confidence: float = Field(default=0.95, ge=0.5, lt=1.0, description="1 − β of each estimate's ambiguity set")
    check_s: float = Field(default=5.0, gt=0, le=600, description="operation seconds between checks")
    confirm: int = Field(default=2, ge=1, le=10, description="OUTSIDE verdicts in a row before a WIND_ESTIMATE replan")
    tau_max_s: float | None = Field(default=None, gt=0, le=3600, description="an outside bound on the gusts' correlation time")

    @model_validator(mode="after")
    def _windows(self) -> WindOptionsIn:
        if self.min_window_s > self.window_s:
            raise ValueError(f"min_window_s ({self.min_window_s:g} s) must not exceed window_s ({self.window_s:g} s)")
        return self


class OperationOptionsIn(BaseModel):
    model_config = ConfigDict(extra="forbid")

    lost_after_s: float = Field(default=5.0, gt=0, le=600, description="heartbeat silence after which a UAV is lost, in "
                                "seconds of the vehicle's clock (at an emulator's speed-up, less wall time; never under 2.5 s of it)")
    navigation: Literal["gnss", "dead-reckoning"] = Field(
        default="gnss", description="gnss: margins restart at each replan; dead-reckoning: they carry the time flown")
    budget_s: float = Field(default=5.0, gt=0, le=600, description="replan search budget")
    replanning: bool = Field(default=True, description="false: triggers are logged only and the plan is flown as it is")
    wind: WindOptionsIn = Field(default_factory=lambda: WindOptionsIn())


class OperationIn(BaseModel):
    model_config = ConfigDict(extra="forbid")

    plan_id: str = Field(max_length=32, description="a stored plan")
    vehicles: dict[Identifier, str] | None = Field(
        default=None, description="{plan UAV id: registered vehicle name or id}; default: match by MAVLink system id")
    options: OperationOptionsIn = Field(default_factory=lambda: OperationOptionsIn())


class OperationOut(BaseModel):
    id: str
    plan_id: str
    state: str = Field(description="starting, running, attaching (reconnecting after a service restart), detached (its "
                       "vehicles did not answer at a restart: abort only), finished, failed or interrupted (the "
                       "service stopped while it was starting, or it could not be reattached)")
    error: str | None = None
    vehicles: dict[str, str] = Field(description="{plan UAV id: registered vehicle id}")
    created_at: datetime
    finished_at: datetime | None = None
    time_s: float | None = Field(default=None, description="operation time: the longest flight time among the UAVs")
    uavs: dict[str, dict[str, Any]] = Field(default_factory=dict, description="state per UAV: phase, mode, position, …")
    sites: list[dict[str, Any]] = Field(default_factory=list)
    deliveries: list[dict[str, Any]] = Field(default_factory=list)
    delivered: list[str] = Field(default_factory=list)
    sites_left: list[str] = Field(default_factory=list, description="sites not yet delivered within ε nor cancelled")
    replans: list[dict[str, Any]] = Field(default_factory=list, description="every replan so far: reason, status, latency, makespans")
    makespan_s: float | None = None
    wind: dict[str, Any] | None = Field(default=None, description="the disturbance in force, the vehicles' latest wind "
                                        "estimate and the last check's verdict (as GET …/wind, which explains the fields)")


class SiteIn(BaseModel):
    model_config = ConfigDict(extra="forbid")

    id: Identifier
    x_m: float = Field(allow_inf_nan=False, ge=-1e6, le=1e6, description="east of the plan's origin")
    y_m: float = Field(allow_inf_nan=False, ge=-1e6, le=1e6, description="north of the plan's origin")
    type: Identifier = Field(description="demand type; some UAV of the operation must carry it")
    value: float = Field(default=1.0, allow_inf_nan=False, ge=0)


class SiteValueIn(BaseModel):
    model_config = ConfigDict(extra="forbid")

    value: float = Field(allow_inf_nan=False, ge=0, description="the site's new value (the planner's objective weight)")


class WindIn(BaseModel):
    model_config = ConfigDict(extra="forbid")

    disturbance: DisturbanceSpec = Field(description="the wind now, as a scenario's disturbance block")
    reason: str = Field(default="the operator gave a new wind", min_length=1, max_length=200)


class ReplanIn(BaseModel):
    model_config = ConfigDict(extra="forbid")

    reason: str = Field(default="the operator asked", min_length=1, max_length=200)


class OperationWindOut(BaseModel):
    """An operation's wind: the disturbance in force, the vehicles' latest estimate and the check's verdict."""

    operation_id: str
    planned: dict[str, Any] = Field(description="the disturbance in force, as a scenario's disturbance block (after a "
                                    "WIND_ESTIMATE replan: the estimate's ambiguity set)")
    status: str = Field(description="the last check: INSIDE or OUTSIDE the set in force at the estimate's confidence, "
                        "or NO_ESTIMATE when no vehicle's window supported one then (see reason)")
    reason: str = Field(description="why, in words: the test that fired, the margin to spare, or what is missing")
    checked_at_s: float | None = Field(description="operation time of the last check")
    estimate: dict[str, Any] = Field(description="the latest estimate checked: vehicle_id, time_s, mean_m_s, "
                                     "covariance_m2_s (Σ̂c = 2Σ̂τ̂), wind_covariance_m2_s2, tau_s, tau_bounds_s, samples, "
                                     "effective_samples, confidence, disturbance (its ambiguity set, a disturbance "
                                     "block), verdict {status, reason, reasons, worst_spread_ratio} and "
                                     "checked_against (the block it was held against)")
    vehicles: dict[str, dict[str, Any]] = Field(description="the UAVs estimated at the last check (the one with the "
                                                "most telemetry, then the next while none can be): {estimate: summary "
                                                "or null, refusal: why there is none or null}")
    checks: int = Field(description="wind checks run so far")
    wind_triggers: int = Field(description="WIND_ESTIMATE triggers so far")
    enabled: bool
    options: dict[str, Any] = Field(description="the wind trigger's options (window_s, min_window_s, confidence, "
                                    "check_s, confirm, tau_max_s)")


class AcceptedOut(BaseModel):
    operation_id: str
    queued: str = Field(description="what was queued to the operation; its outcome arrives on the event stream")


def _operation_out(row: OperationRow, live: LiveOperation | None) -> OperationOut:
    base: dict[str, Any] = {"id": row.id, "plan_id": row.plan_id, "vehicles": dict(row.vehicles), "created_at": row.created_at,
            "finished_at": row.finished_at, "state": row.state, "error": row.error}
    snap: dict[str, Any] | None = row.snapshot
    if live is not None:
        base.update(state=live.state.value, error=live.error)
        snap = live.snapshot()
    if snap:
        base.update({k: snap[k] for k in ("time_s", "uavs", "sites", "deliveries", "delivered", "replans", "makespan_s")})
        base["wind"] = snap.get("wind")
        base["sites_left"] = snap["missed"]  # while it flies: not delivered within ε yet, and not cancelled
    return OperationOut.model_validate(base)


def _get_row(db: Session, operation_id: str) -> OperationRow:
    row = db.get(OperationRow, operation_id)
    if row is None:
        raise NotFoundError(f"no operation {operation_id!r}")
    return row


def _live(db: Session, ops: OperationManager, operation_id: str, *, detached_too: bool = False) -> LiveOperation:
    """The running operation; 409 for one that has ended, or is detached (which only an abort may change)."""
    row = _get_row(db, operation_id)
    live = ops.live(row.id)
    if live is None or not live.state.live:
        raise ConflictError(f"operation {row.id} is {live.state.value if live else row.state}; only a running one takes changes")
    if live.state == OperationState.DETACHED and not detached_too:
        raise ConflictError(f"operation {row.id} is detached ({live.error}); it can only be aborted")
    return live


def _field_error(field: str, message: str) -> RequestValidationError:
    """422 with ``path`` naming the body field, like pydantic's own answers."""
    return RequestValidationError([{"loc": ("body", field), "msg": message, "type": "value_error"}])


def _resolve_vehicles(db: Session, fleet: Fleet, plan: Plan, mapping: dict[str, str] | None) -> dict[str, VehicleRow]:
    """{UAV: vehicle row}; the mapping's values are registered vehicle names or ids."""
    uavs = {v.vehicle_id for v in plan.vehicles}
    if mapping is None:
        return fleet.assign(db, plan, None)
    rows = db.exec(select(VehicleRow)).all()
    ids: dict[str, str] = {}
    for uav, ref in mapping.items():
        if uav not in uavs:
            raise _field_error(f"vehicles.{uav}", f"the plan has no UAV {uav!r} (its UAVs: {', '.join(sorted(uavs))})")
        by_name = [r for r in rows if r.name == ref]
        if any(r.id == ref for r in rows):
            ids[uav] = ref
        elif len(by_name) == 1:
            ids[uav] = by_name[0].id
        else:
            why = "several registered vehicles have that name; give its id" if by_name else "no registered vehicle has that name or id"
            raise _field_error(f"vehicles.{uav}", f"{ref!r}: {why}")
    return fleet.assign(db, plan, ids)


@router.post("/operations", status_code=201, dependencies=[KeyDep], responses=ERRORS)
def create_operation(body: OperationIn, db: SessionDep, fleet: FleetDep, ops: OperationsDep,
                     settings: SettingsDep) -> OperationOut:
    """Start an operation: upload, verify, arm and start every UAV's mission, then watch and replan.

    Answers as soon as the operation is stored and its thread started (state ``starting``); follow
    it with GET or the event stream. 409 when the plan has nothing safe to fly.
    """
    prow, plan = load_plan(db, body.plan_id)
    if not plan.ok:
        raise ConflictError(f"plan {prow.id} is {plan.status.value}: {plan.reason}; there is nothing safe to fly")
    assigned = _resolve_vehicles(db, fleet, plan, body.vehicles)
    links = [VehicleLink(uav, row.connection, row.system_id, resolve_signing_key(row.signing_key_ref, settings))
             for uav, row in assigned.items()]
    stored_options = body.options.model_dump(mode="json")
    live = ops.prepare(new_id(), plan, links, operation_options(stored_options, settings))
    row = OperationRow(id=live.id, plan_id=prow.id, vehicles={u: r.id for u, r in assigned.items()},
                       options=stored_options)
    db.add(row)
    db.commit()
    db.refresh(row)
    with logs.log_ids(operation_id=row.id, plan_id=prow.id):
        logs.info("operation created", uavs=sorted(assigned))
    return _operation_out(row, ops.start(live))


@router.get("/operations")
def list_operations(db: SessionDep, ops: OperationsDep, limit: Annotated[int, Query(ge=1, le=500)] = 100) -> list[OperationOut]:
    rows = db.exec(select(OperationRow).order_by(col(OperationRow.created_at).desc()).limit(limit)).all()
    return [_operation_out(r, ops.live(r.id)) for r in rows]


@router.get("/operations/{operation_id}", responses=ERRORS)
def get_operation(operation_id: str, db: SessionDep, ops: OperationsDep) -> OperationOut:
    """The operation's state per UAV, its deliveries, the sites left and the replans so far."""
    row = _get_row(db, operation_id)
    return _operation_out(row, ops.live(row.id))


@router.get("/operations/{operation_id}/wind", responses=ERRORS)
def operation_wind(operation_id: str, db: SessionDep, ops: OperationsDep) -> OperationWindOut:
    """The operation's current wind estimate, the disturbance in force and the last check's verdict.

    The operation estimates the wind from its own vehicles' telemetry every ``options.wind.check_s``
    and replans (a ``WIND_ESTIMATE`` trigger, carrying this verdict) when the estimate lies outside
    the disturbance in force twice in a row. 409 with the reason while no estimate has been
    possible yet (vehicles not flying long enough, no GNSS fix, estimation off); an ended
    operation answers from its stored state.
    """
    row = _get_row(db, operation_id)
    live = ops.live(row.id)
    report = json_safe(live.operation.wind_report()) if live is not None else (row.snapshot or {}).get("wind")
    if report is None:
        raise ConflictError(f"operation {row.id} is {row.state} and has no stored wind record")
    if report.get("estimate") is None:
        raise ConflictError(f"no wind estimate for operation {row.id} yet: {report['reason']}")
    return OperationWindOut.model_validate({"operation_id": row.id, **report})


@router.post("/operations/{operation_id}/sites", status_code=201, dependencies=[KeyDep], responses=ERRORS)
def add_site(operation_id: str, body: SiteIn, db: SessionDep, ops: OperationsDep) -> SiteIn:
    """A new site for the running operation; it replans with it (the REPLAN event follows on the stream)."""
    live = _live(db, ops, operation_id)
    op = live.operation
    try:
        op.add_site(Site(body.id, (body.x_m, body.y_m), body.type, body.value))
    except InputError as exc:  # the id taken, or the demand type no UAV carries
        raise _field_error("id" if op.has_site(body.id) else "type", str(exc)) from None
    return body


@router.delete("/operations/{operation_id}/sites/{site_id}", status_code=202, dependencies=[KeyDep], responses=ERRORS)
def cancel_site(operation_id: str, site_id: str, db: SessionDep, ops: OperationsDep) -> AcceptedOut:
    """Cancel a site: nobody goes there any more (it counts neither delivered nor missed)."""
    op = _live(db, ops, operation_id).operation
    if not op.has_site(site_id):
        raise NotFoundError(f"operation {operation_id} has no site {site_id!r}")
    op.cancel_site(site_id)
    return AcceptedOut(operation_id=operation_id, queued=f"cancel site {site_id}")


@router.patch("/operations/{operation_id}/sites/{site_id}", status_code=202, dependencies=[KeyDep], responses=ERRORS)
def set_site_value(operation_id: str, site_id: str, body: SiteValueIn, db: SessionDep, ops: OperationsDep) -> AcceptedOut:
    """Change a site's value; the operation replans with it."""
    op = _live(db, ops, operation_id).operation
    if not op.has_site(site_id):
        raise NotFoundError(f"operation {operation_id} has no site {site_id!r}")
    op.set_site_value(site_id, body.value)
    return AcceptedOut(operation_id=operation_id, queued=f"site {site_id} value {body.value:g}")


@router.post("/operations/{operation_id}/wind", status_code=202, dependencies=[KeyDep], responses=ERRORS)
def set_wind(operation_id: str, body: WindIn, db: SessionDep, ops: OperationsDep) -> AcceptedOut:
    """A new disturbance description from the operator; the operation replans under it."""
    _live(db, ops, operation_id).operation.set_wind(disturbance_from_spec(body.disturbance), body.reason)
    return AcceptedOut(operation_id=operation_id, queued=f"wind: {body.reason}")


@router.post("/operations/{operation_id}/replan", status_code=202, dependencies=[KeyDep], responses=ERRORS)
def request_replan(operation_id: str, db: SessionDep, ops: OperationsDep, body: ReplanIn | None = None) -> AcceptedOut:
    reason = body.reason if body is not None else ReplanIn().reason
    _live(db, ops, operation_id).operation.request_replan(reason)
    return AcceptedOut(operation_id=operation_id, queued=f"replan: {reason}")


@router.post("/operations/{operation_id}/abort", status_code=202, dependencies=[KeyDep], responses=ERRORS)
def abort_operation(operation_id: str, db: SessionDep, ops: OperationsDep) -> AcceptedOut:
    """Every UAV returns to launch (RTL) and the operation ends."""
    _live(db, ops, operation_id, detached_too=True).operation.abort()
    with logs.log_ids(operation_id=operation_id):
        logs.warning("operation aborted by the operator")
    return AcceptedOut(operation_id=operation_id, queued="abort: RTL for every UAV")


@router.get("/operations/{operation_id}/events", responses=EVENT_STREAM)
async def operation_events(
    operation_id: str, request: Request, ops: OperationsDep,
    after: Annotated[int, Query(ge=-1, description="only events with a higher seq (resume a stream)")] = -1,
) -> StreamingResponse:
    """Server-sent events, one per log entry (event name: its kind in lower case), then one ``done``.

    The stored log is read once, in a short session, before the stream starts; a running
    operation's later events come from memory, so the stream holds no database connection. ``done``
    carries the operation's final state once it has ended.
    """
    engine = request.app.state.engine

    def stored() -> tuple[str, list[dict[str, Any]]]:
        with Session(engine) as s:
            row_id = _get_row(s, operation_id).id
        return row_id, _stored_after(engine, row_id, after)

    def final() -> dict[str, Any]:
        with Session(engine) as s:
            return _operation_out(_get_row(s, operation_id), None).model_dump(mode="json", include={"id", "state", "error"})

    live = ops.live(operation_id)  # taken before the read: an operation ending meanwhile still has its log here
    row_id, backlog = await anyio.to_thread.run_sync(stored)

    async def stream() -> Any:
        seen = after
        for d in backlog:
            seen = d["seq"]
            yield sse(d["kind"].lower(), d)
        if live is not None:
            while True:
                ended = not live.state.live or ops.live(row_id) is None
                for ev in live.events_after(seen):  # the whole log is in memory, stored or not yet
                    seen = ev.seq
                    yield sse(ev.kind.value.lower(), json_safe(ev.to_dict()))
                if ended:
                    break
                if await request.is_disconnected():
                    return
                await asyncio.sleep(0.2)
            while ops.live(row_id) is not None:  # its row's final write comes after the last event
                await asyncio.sleep(0.1)
        yield sse("done", await anyio.to_thread.run_sync(final))

    return StreamingResponse(stream(), media_type="text/event-stream", headers={"Cache-Control": "no-store"})


def _stored_after(engine: Any, operation_id: str, seq: int) -> list[dict[str, Any]]:
    with Session(engine) as s:
        evs = s.exec(select(OperationEventRow).where(OperationEventRow.operation_id == operation_id,
                                                     col(OperationEventRow.seq) > seq)
                     .order_by(col(OperationEventRow.seq))).all()
        return [event_dict(e) for e in evs]

