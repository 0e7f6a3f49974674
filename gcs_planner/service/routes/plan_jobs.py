"""Plan jobs: start planning in the background, follow it (poll or events), cancel, re-run."""

from __future__ import annotations

from typing import Annotated, Any

import anyio.to_thread
from fastapi import APIRouter, Query, Request
from fastapi.responses import StreamingResponse
from sqlmodel import col, select

from gcs_planner.errors import ConflictError, InputError
from gcs_planner.scenario import Scenario, load_scenario, parse_scenario, template_names
from gcs_planner.service import logs
from gcs_planner.service.crud import get_job_row, get_scenario_row, store_scenario
from gcs_planner.service.db import JobState, PlanJobRow, Session
from gcs_planner.service.deps import JobsDep, KeyDep, SessionDep
from gcs_planner.service.http import ERRORS, EVENT_STREAM, sse
from gcs_planner.service.jobs import JobManager
from gcs_planner.service.schemas import JobOut, PlanJobIn

router = APIRouter(tags=["plan jobs"])


def job_out(row: PlanJobRow, jobs: JobManager) -> JobOut:
    out = JobOut.model_validate(row, from_attributes=True)
    live = jobs.live(row.id)
    if live is not None and not JobState(row.state).finished:
        out = out.model_copy(update=live.snapshot())
    return out


def _check_sequences(sc: Scenario, sequences: dict[str, list[str]]) -> None:
    uavs = {v.id for v in sc.fleet}
    sites = {s.id for s in sc.sites}
    for uav, seq in sequences.items():
        if uav not in uavs:
            raise InputError(
                f"options.sequences names UAV {uav!r}, which the scenario's fleet lacks ({', '.join(sorted(uavs))})"
            )
        unknown = [s for s in seq if s not in sites]
        if unknown:
            raise InputError(f"options.sequences.{uav} names unknown sites {', '.join(unknown)}")


@router.post("/plan-jobs", status_code=202, dependencies=[KeyDep], responses=ERRORS)
def create_plan_job(body: PlanJobIn, db: SessionDep, jobs: JobsDep) -> JobOut:
    """Start planning in the background; answers at once with the job (poll it or stream its events)."""
    if body.scenario_id is not None:
        srow = get_scenario_row(db, body.scenario_id)
        sc = parse_scenario(srow.body, source=f"scenario {srow.id}")
    else:
        if body.template is not None:
            if body.template not in template_names():
                raise InputError(f"no template {body.template!r}; templates: {', '.join(template_names())}")
            sc = load_scenario(body.template)
        else:
            assert body.scenario is not None
            sc = parse_scenario(body.scenario, source="scenario")
        srow = store_scenario(db, sc)
    _check_sequences(sc, body.options.sequences)
    row = PlanJobRow(scenario_id=srow.id, options=body.options.model_dump(mode="json"))
    return _queue(db, jobs, row, "plan job queued", scenario_id=srow.id)


def _queue(db: SessionDep, jobs: JobManager, row: PlanJobRow, message: str, **fields: str) -> JobOut:
    """Commit the new job's row, then hand it to the job manager (a job never runs unstored)."""
    db.add(row)
    db.commit()
    db.refresh(row)
    with logs.log_ids(job_id=row.id):
        logs.info(message, **fields)
    jobs.submit(row.id)
    return job_out(row, jobs)


@router.get("/plan-jobs")
def list_plan_jobs(db: SessionDep, jobs: JobsDep, limit: Annotated[int, Query(ge=1, le=500)] = 100) -> list[JobOut]:
    rows = db.exec(select(PlanJobRow).order_by(col(PlanJobRow.created_at).desc()).limit(limit)).all()
    return [job_out(r, jobs) for r in rows]


@router.get("/plan-jobs/{job_id}", responses=ERRORS)
def get_plan_job(job_id: str, db: SessionDep, jobs: JobsDep) -> JobOut:
    return job_out(get_job_row(db, job_id), jobs)


@router.post("/plan-jobs/{job_id}/cancel", dependencies=[KeyDep], responses=ERRORS)
def cancel_plan_job(job_id: str, db: SessionDep, jobs: JobsDep) -> JobOut:
    row = get_job_row(db, job_id)
    if JobState(row.state).finished:
        raise ConflictError(f"plan job {job_id} is {row.state}; only queued or running jobs can be cancelled")
    jobs.cancel(job_id)
    db.refresh(row)
    return job_out(row, jobs)


@router.post("/plan-jobs/{job_id}/rerun", status_code=202, dependencies=[KeyDep], responses=ERRORS)
def rerun_plan_job(job_id: str, db: SessionDep, jobs: JobsDep) -> JobOut:
    """Start a finished (e.g. interrupted) job again, as a new job with the same scenario and options."""
    old = get_job_row(db, job_id)
    if not JobState(old.state).finished:
        raise ConflictError(f"plan job {job_id} is still {old.state}; cancel it first or wait for it")
    row = PlanJobRow(scenario_id=old.scenario_id, options=dict(old.options), rerun_of=old.id)
    return _queue(db, jobs, row, "plan job re-run", rerun_of=old.id)


@router.get("/plan-jobs/{job_id}/events", responses=EVENT_STREAM)
async def plan_job_events(job_id: str, request: Request, jobs: JobsDep) -> StreamingResponse:
    """Server-sent events: ``progress`` whenever the job's state changes, then one ``done``.

    The stream holds no database connection: it reads the row once before it starts and once at the
    end, each in a short session, and follows the job in memory between them.
    """
    engine = request.app.state.engine

    def current() -> dict[str, Any]:
        with Session(engine) as s:
            return job_out(get_job_row(s, job_id), jobs).model_dump(mode="json")

    first = await anyio.to_thread.run_sync(current)

    async def stream() -> Any:
        seen = -1
        yield sse("progress", first)
        while True:
            if await request.is_disconnected():
                return
            live = jobs.live(job_id)
            if live is None or live.state.finished:
                # the thread's final DB write happens before its last bump, so the row is final here
                yield sse("done", await anyio.to_thread.run_sync(current))
                return
            if live.version != seen:
                seen = live.version
                yield sse("progress", {**first, **live.snapshot()})
            # woken by the job's next report; once a second regardless, to notice a client gone
            await live.next_version(seen, timeout_s=1.0)

    return StreamingResponse(stream(), media_type="text/event-stream", headers={"Cache-Control": "no-store"})
