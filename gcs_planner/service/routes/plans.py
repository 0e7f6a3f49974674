"""Plans: import a plan file, list, read, check, Monte Carlo, figures."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Query
from fastapi.responses import JSONResponse, Response
from sqlmodel import col, select

from gcs_planner.errors import ConflictError, InputError, NotFoundError
from gcs_planner.plan import Plan
from gcs_planner.service import logs
from gcs_planner.service.crud import load_plan, store_scenario
from gcs_planner.service.db import PlanRow
from gcs_planner.service.deps import KeyDep, SessionDep
from gcs_planner.service.http import ERRORS
from gcs_planner.service.schemas import CheckOut, PlanSummary

router = APIRouter(tags=["plans"])


def plan_summary(row: PlanRow) -> PlanSummary:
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


@router.post("/plans", status_code=201, dependencies=[KeyDep], responses=ERRORS)
def import_plan(body: dict[str, Any], db: SessionDep) -> PlanSummary:
    """Store a plan file made elsewhere (``gcs-plan plan --out``); it carries its scenario.

    Every flyable route must pass the independent constraint check against that scenario, as the
    planner's own plans do: a file edited by hand must not become a mission.
    """
    from gcs_planner.validation.audit import flyable_route_problems

    plan = Plan.from_dict(body)
    sc = plan.scenario_model()
    found = flyable_route_problems(plan)
    if found:
        raise InputError("the plan fails the independent check of its routes: " + "; ".join(found[:5]))
    srow = store_scenario(db, sc)
    row = PlanRow(
        scenario_id=srow.id, status=plan.status.value, makespan_s=plan.makespan_s if plan.ok else None, body=plan.to_dict()
    )
    db.add(row)
    db.commit()
    db.refresh(row)
    with logs.log_ids(plan_id=row.id):
        logs.info("plan imported", status=row.status)
    return plan_summary(row)


@router.get("/plans")
def list_plans(db: SessionDep, limit: Annotated[int, Query(ge=1, le=500)] = 100) -> list[PlanSummary]:
    rows = db.exec(select(PlanRow).order_by(col(PlanRow.created_at).desc()).limit(limit)).all()
    return [plan_summary(r) for r in rows]


@router.get("/plans/{plan_id}", responses=ERRORS)
def get_plan(plan_id: str, db: SessionDep, trajectory: bool = True) -> JSONResponse:
    """The plan file (``Plan.to_dict()``), with its id; ``trajectory=false`` leaves the sampled paths out."""
    row, plan = load_plan(db, plan_id)
    body = row.body if trajectory else plan.to_dict(include_trajectory=False)
    return JSONResponse({"id": row.id, "job_id": row.job_id, **body})


@router.get("/plans/{plan_id}/check", responses=ERRORS)
def check_plan(plan_id: str, db: SessionDep) -> CheckOut:
    """Independent dense check of every UAV's trajectory against its limits and delivery radii."""
    from gcs_planner.validation.audit import route_findings

    _, plan = load_plan(db, plan_id)
    found = route_findings(plan)
    return CheckOut(ok=all(not p for p in found.values()), vehicles=found)


@router.get("/plans/{plan_id}/montecarlo", responses=ERRORS)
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


@router.get("/plans/{plan_id}/figures", responses=ERRORS)
def plan_figure_names(plan_id: str, db: SessionDep) -> list[str]:
    """Names of the figures ``GET /api/plans/{id}/figures/{name}`` renders."""
    from gcs_planner.validation.figures import PLAN_FIGURES

    load_plan(db, plan_id)
    return list(PLAN_FIGURES)


@router.get(
    "/plans/{plan_id}/figures/{name}", responses={**ERRORS, 200: {"content": {"image/png": {}}}},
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
    from gcs_planner.validation import figures

    stem = name.removesuffix(".png")
    if stem not in figures.PLAN_FIGURES:
        raise NotFoundError(f"no figure {name!r}; figures: {', '.join(figures.PLAN_FIGURES)}")
    _, plan = load_plan(db, plan_id)
    if not any(v.route.ok for v in plan.vehicles):
        raise ConflictError(f"plan {plan_id} ({plan.status.value}) has no flyable route to draw")
    fig = figures.plan_figure(plan, stem, samples=samples, seed=seed)
    return Response(figures.figure_png(fig), media_type="image/png")
