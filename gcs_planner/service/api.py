"""REST resources: templates, scenarios, plan jobs, plans and what is derived from a plan."""

from __future__ import annotations

import asyncio
import io
import json
import threading
from functools import lru_cache
from typing import Annotated, Any, Literal

from fastapi import APIRouter, Query, Request
from fastapi.responses import JSONResponse, PlainTextResponse, Response, StreamingResponse
from sqlmodel import col, select

from gcs_planner.errors import ConflictError, InputError, NotFoundError, ScenarioError
from gcs_planner.plan import Plan
from gcs_planner.scenario import Scenario, load_scenario, parse_scenario, parse_scenario_text, template_names
from gcs_planner.service import logs
from gcs_planner.service.db import JobState, PlanJobRow, PlanRow, ScenarioRow, Session
from gcs_planner.service.deps import JobsDep, KeyDep, SessionDep
from gcs_planner.service.schemas import (
    CheckOut,
    ErrorOut,
    JobOut,
    PlanJobIn,
    PlanSummary,
    ScenarioOut,
    ValidationOut,
)

router = APIRouter(prefix="/api")
MAX_BODY_BYTES = 4_000_000
_ERRORS: dict[int | str, dict[str, Any]] = {
    code: {"model": ErrorOut, "description": why}
    for code, why in (
        (401, "missing or unknown API key"),
        (404, "no such resource"),
        (409, "conflicts with the resource's state"),
        (422, "invalid input; `path` names the field"),
    )
}


@lru_cache(maxsize=1)
def template_examples() -> dict[str, dict[str, Any]]:
    return {
        name: {"summary": name, "value": load_scenario(name).model_dump(mode="json")} for name in template_names()
    }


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


def _examples_extra() -> dict[str, Any]:
    body = json.loads(json.dumps(_SCENARIO_BODY))
    body["requestBody"]["content"]["application/json"]["examples"] = template_examples()
    return body


async def _read_scenario(request: Request) -> Scenario:
    raw = await request.body()
    if len(raw) > MAX_BODY_BYTES:
        raise InputError(f"scenario body is {len(raw)} bytes; at most {MAX_BODY_BYTES} are accepted")
    ctype = request.headers.get("content-type", "").split(";")[0].strip().lower()
    if ctype and ctype not in (
        "application/json", "application/yaml", "application/x-yaml", "text/yaml", "text/x-yaml", "text/plain"
    ):
        raise InputError(f"scenario bodies are JSON or YAML; content type {ctype!r} is not")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError("the body is not UTF-8 text", source="request body") from exc
    if ctype == "application/json":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ScenarioError(f"not valid JSON: {exc}", source="request body") from exc
        return parse_scenario(data, source="request body")
    return parse_scenario_text(text, source="request body")


def _scenario_out(row: ScenarioRow, *, body: bool) -> ScenarioOut:
    return ScenarioOut(
        id=row.id,
        name=row.name,
        created_at=row.created_at,
        sites=len(row.body.get("sites", [])),
        uavs=[str(v.get("id")) for v in row.body.get("fleet", [])],
        body=row.body if body else None,
    )


def _store_scenario(db: SessionDep, sc: Scenario) -> ScenarioRow:
    row = ScenarioRow(name=sc.name, body=sc.model_dump(mode="json"))
    db.add(row)
    db.commit()
    db.refresh(row)
    return row


# -- templates and scenarios ------------------------------------------------------------------


@router.get("/health", tags=["service"])
def health(db: SessionDep) -> dict[str, str]:
    db.exec(select(ScenarioRow.id).limit(1)).first()
    return {"status": "ok"}


@router.get("/templates", tags=["scenarios"])
def list_templates() -> list[str]:
    """Names of the scenario templates shipped with gcs-planner."""
    return template_names()


@router.get("/templates/{name}", tags=["scenarios"], responses=_ERRORS)
def get_template(name: str) -> dict[str, Any]:
    if name not in template_names():
        raise NotFoundError(f"no template {name!r}; templates: {', '.join(template_names())}")
    return load_scenario(name).model_dump(mode="json")


@router.post(
    "/scenarios", status_code=201, tags=["scenarios"], dependencies=[KeyDep], responses=_ERRORS,
    openapi_extra=_examples_extra(),
)
async def create_scenario(request: Request, db: SessionDep) -> ScenarioOut:
    """Store a scenario (JSON or YAML body). Every problem in it is reported at once, by field path."""
    sc = await _read_scenario(request)
    row = _store_scenario(db, sc)
    logs.info("scenario stored", scenario_id=row.id, name=row.name)
    return _scenario_out(row, body=True)


@router.post("/scenarios/validate", tags=["scenarios"], openapi_extra=_SCENARIO_BODY)
async def validate_scenario(request: Request) -> ValidationOut:
    """Check a scenario without storing it: 200 with ``valid`` and the problems found."""
    try:
        sc = await _read_scenario(request)
    except ScenarioError as exc:
        return ValidationOut(valid=False, problems=[{"path": p.path, "message": p.message} for p in exc.problems])
    return ValidationOut(valid=True, name=sc.name)


@router.get("/scenarios", tags=["scenarios"])
def list_scenarios(
    db: SessionDep, limit: Annotated[int, Query(ge=1, le=500)] = 100
) -> list[ScenarioOut]:
    rows = db.exec(select(ScenarioRow).order_by(col(ScenarioRow.created_at).desc()).limit(limit)).all()
    return [_scenario_out(r, body=False) for r in rows]


@router.get("/scenarios/{scenario_id}", tags=["scenarios"], responses=_ERRORS)
def get_scenario(scenario_id: str, db: SessionDep) -> ScenarioOut:
    row = db.get(ScenarioRow, scenario_id)
    if row is None:
        raise NotFoundError(f"no scenario {scenario_id!r}")
    return _scenario_out(row, body=True)


# -- plan jobs --------------------------------------------------------------------------------


def _job_out(row: PlanJobRow, jobs: JobsDep) -> JobOut:
    out = JobOut.model_validate(row, from_attributes=True)
    live = jobs.live(row.id)
    if live is not None and not JobState(row.state).finished:
        out = out.model_copy(update=live.snapshot())
    return out


def _get_job(db: SessionDep, job_id: str) -> PlanJobRow:
    row = db.get(PlanJobRow, job_id)
    if row is None:
        raise NotFoundError(f"no plan job {job_id!r}")
    return row


@router.post("/plan-jobs", status_code=202, tags=["plan jobs"], dependencies=[KeyDep], responses=_ERRORS)
def create_plan_job(body: PlanJobIn, db: SessionDep, jobs: JobsDep) -> JobOut:
    """Start planning in the background; answers at once with the job (poll it or stream its events)."""
    if body.scenario_id is not None:
        srow = db.get(ScenarioRow, body.scenario_id)
        if srow is None:
            raise NotFoundError(f"no scenario {body.scenario_id!r}")
        sc = parse_scenario(srow.body, source=f"scenario {srow.id}")
    else:
        if body.template is not None:
            if body.template not in template_names():
                raise InputError(f"no template {body.template!r}; templates: {', '.join(template_names())}")
            sc = load_scenario(body.template)
        else:
            assert body.scenario is not None
            sc = parse_scenario(body.scenario, source="scenario")
        srow = _store_scenario(db, sc)
    _check_sequences(sc, body.options.sequences)
    row = PlanJobRow(scenario_id=srow.id, options=body.options.model_dump(mode="json"))
    db.add(row)
    db.commit()
    db.refresh(row)
    with logs.log_ids(job_id=row.id):
        logs.info("plan job queued", scenario_id=srow.id)
    jobs.submit(row.id)
    return _job_out(row, jobs)


def _check_sequences(sc: Scenario, sequences: dict[str, list[str]]) -> None:
    uavs = {v.id for v in sc.fleet}
    sites = {s.id for s in sc.sites}
    for uav, seq in sequences.items():
        if uav not in uavs:
            raise InputError(f"options.sequences names UAV {uav!r}, which the scenario's fleet lacks ({', '.join(sorted(uavs))})")
        unknown = [s for s in seq if s not in sites]
        if unknown:
            raise InputError(f"options.sequences.{uav} names unknown sites {', '.join(unknown)}")


@router.get("/plan-jobs", tags=["plan jobs"])
def list_plan_jobs(
    db: SessionDep, jobs: JobsDep, limit: Annotated[int, Query(ge=1, le=500)] = 100
) -> list[JobOut]:
    rows = db.exec(select(PlanJobRow).order_by(col(PlanJobRow.created_at).desc()).limit(limit)).all()
    return [_job_out(r, jobs) for r in rows]


@router.get("/plan-jobs/{job_id}", tags=["plan jobs"], responses=_ERRORS)
def get_plan_job(job_id: str, db: SessionDep, jobs: JobsDep) -> JobOut:
    return _job_out(_get_job(db, job_id), jobs)


@router.post("/plan-jobs/{job_id}/cancel", tags=["plan jobs"], dependencies=[KeyDep], responses=_ERRORS)
def cancel_plan_job(job_id: str, db: SessionDep, jobs: JobsDep) -> JobOut:
    row = _get_job(db, job_id)
    if JobState(row.state).finished:
        raise ConflictError(f"plan job {job_id} is {row.state}; only queued or running jobs can be cancelled")
    jobs.cancel(job_id)
    db.refresh(row)
    return _job_out(row, jobs)


@router.post("/plan-jobs/{job_id}/rerun", status_code=202, tags=["plan jobs"], dependencies=[KeyDep], responses=_ERRORS)
def rerun_plan_job(job_id: str, db: SessionDep, jobs: JobsDep) -> JobOut:
    """Start a finished (e.g. interrupted) job again, as a new job with the same scenario and options."""
    old = _get_job(db, job_id)
    if not JobState(old.state).finished:
        raise ConflictError(f"plan job {job_id} is still {old.state}; cancel it first or wait for it")
    row = PlanJobRow(scenario_id=old.scenario_id, options=dict(old.options), rerun_of=old.id)
    db.add(row)
    db.commit()
    db.refresh(row)
    with logs.log_ids(job_id=row.id):
        logs.info("plan job re-run", rerun_of=old.id)
    jobs.submit(row.id)
    return _job_out(row, jobs)


@router.get(
    "/plan-jobs/{job_id}/events", tags=["plan jobs"], responses={**_ERRORS, 200: {"content": {"text/event-stream": {}}}}
)
async def plan_job_events(job_id: str, request: Request, db: SessionDep, jobs: JobsDep) -> StreamingResponse:
    """Server-sent events: ``progress`` whenever the job's state changes, then one ``done``."""
    row = _get_job(db, job_id)
    engine = request.app.state.engine

    def current() -> dict[str, Any]:

        with Session(engine) as s:
            r = s.get(PlanJobRow, job_id)
            assert r is not None
            return _job_out(r, jobs).model_dump(mode="json")

    async def stream() -> Any:
        seen = -1
        first = _job_out(row, jobs).model_dump(mode="json")
        yield _sse("progress", first)
        while True:
            if await request.is_disconnected():
                return
            live = jobs.live(job_id)
            if live is None or live.state.finished:
                # the thread's final DB write happens before its last bump, so the row is final here
                yield _sse("done", await asyncio.to_thread(current))
                return
            if live.version != seen:
                seen = live.version
                yield _sse("progress", {**first, **live.snapshot()})
            await asyncio.sleep(0.2)

    return StreamingResponse(stream(), media_type="text/event-stream", headers={"Cache-Control": "no-cache"})


def _sse(event: str, data: dict[str, Any]) -> str:
    return f"event: {event}\ndata: {json.dumps(data, default=str)}\n\n"


# -- plans ------------------------------------------------------------------------------------


def load_plan(db: SessionDep, plan_id: str) -> tuple[PlanRow, Plan]:
    row = db.get(PlanRow, plan_id)
    if row is None:
        raise NotFoundError(f"no plan {plan_id!r}")
    return row, Plan.from_dict(row.body)


def _plan_summary(row: PlanRow) -> PlanSummary:
    b = row.body
    return PlanSummary(
        id=row.id,
        job_id=row.job_id,
        scenario_id=row.scenario_id,
        scenario_name=str(b.get("scenario", {}).get("name", "")),
        status=row.status,
        makespan_s=row.makespan_s,
        created_at=row.created_at,
        vehicles=[
            {"id": v["id"], "sequence": v.get("sequence", []), "total_time_s": v.get("total_time_s"), "status": v.get("status")}
            for v in b.get("vehicles", [])
        ],
    )


@router.post("/plans", status_code=201, tags=["plans"], dependencies=[KeyDep], responses=_ERRORS)
def import_plan(body: dict[str, Any], db: SessionDep) -> PlanSummary:
    """Store a plan file made elsewhere (``gcs-plan plan --out``); it carries its scenario.

    Every flyable route must pass the independent constraint check against that scenario, as the
    planner's own plans do: a file edited by hand must not become a mission.
    """
    plan = Plan.from_dict(body)
    sc = plan.scenario_model()
    found = _imported_route_problems(plan)
    if found:
        raise InputError("the plan fails the independent check of its routes: " + "; ".join(found[:5]))
    srow = _store_scenario(db, sc)
    row = PlanRow(
        scenario_id=srow.id, status=plan.status.value, makespan_s=plan.makespan_s if plan.ok else None, body=plan.to_dict()
    )
    db.add(row)
    db.commit()
    db.refresh(row)
    with logs.log_ids(plan_id=row.id):
        logs.info("plan imported", status=row.status)
    return _plan_summary(row)


def _imported_route_problems(plan: Plan) -> list[str]:
    import dataclasses

    import numpy as np

    from gcs_planner.trajectory import check_route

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


@router.get("/plans", tags=["plans"])
def list_plans(db: SessionDep, limit: Annotated[int, Query(ge=1, le=500)] = 100) -> list[PlanSummary]:
    rows = db.exec(select(PlanRow).order_by(col(PlanRow.created_at).desc()).limit(limit)).all()
    return [_plan_summary(r) for r in rows]


@router.get("/plans/{plan_id}", tags=["plans"], responses=_ERRORS)
def get_plan(plan_id: str, db: SessionDep, trajectory: bool = True) -> JSONResponse:
    """The plan file (``Plan.to_dict()``), with its id; ``trajectory=false`` leaves the sampled paths out."""
    row, plan = load_plan(db, plan_id)
    body = row.body if trajectory else plan.to_dict(include_trajectory=False)
    return JSONResponse({"id": row.id, "job_id": row.job_id, **body})


@router.get("/plans/{plan_id}/check", tags=["plans"], responses=_ERRORS)
def check_plan(plan_id: str, db: SessionDep) -> CheckOut:
    """Independent dense check of every UAV's trajectory against its limits and delivery radii."""
    from gcs_planner.trajectory import check_route

    _, plan = load_plan(db, plan_id)
    problem = plan.problem()
    found = {v.vehicle_id: list(check_route(problem, v.vehicle_id, v.route)) for v in plan.vehicles}
    return CheckOut(ok=all(not p for p in found.values()), vehicles=found)


@router.get("/plans/{plan_id}/montecarlo", tags=["plans"], responses=_ERRORS)
def plan_montecarlo(
    plan_id: str,
    db: SessionDep,
    samples: Annotated[int, Query(ge=100, le=200_000)] = 10_000,
    seed: Annotated[int, Query(ge=0, le=2**31 - 1)] = 0,
) -> dict[str, Any]:
    """Monte Carlo of the plan under its scenario's wind: per-site and overall success rates."""
    from gcs_planner.validation import MonteCarloOptions, monte_carlo

    _, plan = load_plan(db, plan_id)
    report: dict[str, Any] = monte_carlo(plan, MonteCarloOptions(samples=samples, seed=seed))
    return report


FIGURES = ("trajectories", "kinematics", "distances")
_figure_lock = threading.Lock()  # pyplot keeps global state; one figure at a time


def _render_figure(plan: Plan, name: str, samples: int, seed: int) -> bytes:
    from matplotlib import pyplot as plt

    from gcs_planner.validation import MonteCarloOptions, figures, run_plan

    routes = [v.route for v in plan.vehicles]
    problem = plan.problem()
    with _figure_lock:
        if name == "trajectories":
            fig = figures.trajectories_figure(routes, problem, title=f"{problem.name}: {plan.status.value}")
        elif name == "kinematics":
            fig = figures.kinematics_figure([r for r in routes if r.ok], problem)
        else:
            result = run_plan(plan, MonteCarloOptions(samples=samples, seed=seed))
            fig = figures.distance_boxplots_figure(result, title=f"{problem.name}: miss distances, {samples} samples")
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
        plt.close(fig)
    return buf.getvalue()


@router.get("/plans/{plan_id}/figures", tags=["plans"], responses=_ERRORS)
def plan_figure_names(plan_id: str, db: SessionDep) -> list[str]:
    """Names of the figures ``GET /api/plans/{id}/figures/{name}`` renders."""
    load_plan(db, plan_id)
    return list(FIGURES)


@router.get(
    "/plans/{plan_id}/figures/{name}", tags=["plans"], responses={**_ERRORS, 200: {"content": {"image/png": {}}}},
    response_class=Response,
)
def plan_figure(
    plan_id: str,
    name: str,
    db: SessionDep,
    samples: Annotated[int, Query(ge=100, le=100_000)] = 5_000,
    seed: Annotated[int, Query(ge=0, le=2**31 - 1)] = 0,
) -> Response:
    """A figure of the plan as PNG: its trajectories, kinematics, or Monte Carlo miss distances."""
    stem = name.removesuffix(".png")
    if stem not in FIGURES:
        raise NotFoundError(f"no figure {name!r}; figures: {', '.join(FIGURES)}")
    _, plan = load_plan(db, plan_id)
    if not any(v.route.ok for v in plan.vehicles):
        raise ConflictError(f"plan {plan_id} ({plan.status.value}) has no flyable route to draw")
    return Response(_render_figure(plan, stem, samples, seed), media_type="image/png")


MissionFormat = Literal["json", "qgc", "wpl"]


@router.get(
    "/plans/{plan_id}/missions/{uav_id}", tags=["missions"], response_class=Response,
    responses={**_ERRORS, 200: {"content": {"application/json": {}, "text/plain": {}}}},
)
def plan_mission(plan_id: str, uav_id: str, db: SessionDep, format: MissionFormat = "json") -> Response:
    """One UAV's MAVLink mission: ``json`` (items and metadata), ``qgc`` (.plan) or ``wpl`` (QGC WPL 110)."""
    from gcs_planner.mission import build_mission, to_qgc_plan, to_wpl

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
