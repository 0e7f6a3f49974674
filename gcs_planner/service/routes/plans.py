"""Plans: import a plan file, list, read, check, Monte Carlo, figures."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Query
from fastapi.responses import JSONResponse, Response
from sqlmodel import col, select

from gcs_planner.errors import ConflictError, InputError, NotFoundError
from gcs_planner.plan import Plan
from gcs_planner.scenario import Scenario, load_scenario, parse_scenario, template_names
from gcs_planner.service import logs
from gcs_planner.service.crud import get_scenario_row, load_plan, store_scenario
from gcs_planner.service.db import PlanRow, ScenarioRow
from gcs_planner.service.deps import KeyDep, SessionDep
from gcs_planner.service.http import ERRORS
from gcs_planner.service.schemas import CheckOut, PlanSummary
from gcs_planner.validation import MonteCarloOptions, monte_carlo
from gcs_planner.validation.audit import route_findings, summary_lies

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
def import_plan(
    body: dict[str, Any],
    db: SessionDep,
    scenario_id: Annotated[str | None, Query(max_length=32, description="the stored scenario the plan is for")] = None,
) -> PlanSummary:
    """Store a plan file made elsewhere (``gcs-plan plan --out``), held against a stored scenario.

    The scenario is ``scenario_id``, or else a stored (or shipped) scenario equal to the one the file
    carries. Every figure is recomputed from the routes and that scenario — each route's independent
    check and margins, makespan, demand, status — and a file that disagrees is refused (422), so a
    plan edited by hand never becomes a mission.
    """
    plan = Plan.from_dict(body)
    srow, sc = _scenario_for(db, plan, scenario_id)
    lies = summary_lies(plan, sc)
    if lies:
        raise InputError("the plan disagrees with its routes and the stored scenario: " + "; ".join(lies[:6]))
    if srow is None:
        srow = store_scenario(db, sc)
    row = PlanRow(
        scenario_id=srow.id, status=plan.status.value, makespan_s=plan.makespan_s if plan.ok else None, body=plan.to_dict()
    )
    db.add(row)
    db.commit()
    db.refresh(row)
    with logs.log_ids(plan_id=row.id):
        logs.info("plan imported", status=row.status, scenario_id=srow.id)
    return plan_summary(row)


def _scenario_for(db: SessionDep, plan: Plan, scenario_id: str | None) -> tuple[ScenarioRow | None, Scenario]:
    """The scenario to hold ``plan`` against: its row (None: a shipped template not stored yet) and model."""
    if scenario_id is not None:
        row = get_scenario_row(db, scenario_id)
        return row, parse_scenario(row.body, source=f"scenario {row.id}")
    name = str(plan.scenario.get("name", ""))
    same_name = db.exec(select(ScenarioRow).where(ScenarioRow.name == name).order_by(col(ScenarioRow.created_at))).all()
    for row in same_name:
        if row.body == plan.scenario:
            return row, parse_scenario(row.body, source=f"scenario {row.id}")
    if name in template_names():
        shipped = load_scenario(name)
        if shipped.model_dump(mode="json") == plan.scenario or not same_name:
            return None, shipped  # an edited copy of a template is compared with the template
    if same_name:
        row = same_name[-1]
        return row, parse_scenario(row.body, source=f"scenario {row.id}")
    raise InputError(
        f"the plan's scenario {name!r} is not one the service holds: store it first (POST /api/scenarios) "
        "and import the plan with ?scenario_id=<its id>"
    )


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
    _, plan = load_plan(db, plan_id)
    report: dict[str, Any] = monte_carlo(plan, MonteCarloOptions(samples=samples, seed=seed))
    return report


@router.get("/plans/{plan_id}/figures", responses=ERRORS)
def plan_figure_names(plan_id: str, db: SessionDep) -> list[str]:
    """Names of the figures ``GET /api/plans/{id}/figures/{name}`` renders."""
    # matplotlib only when a figure is asked for, not with the routes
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
    # matplotlib only when a figure is asked for, not with the routes
    from gcs_planner.validation import figures

    stem = name.removesuffix(".png")
    if stem not in figures.PLAN_FIGURES:
        raise NotFoundError(f"no figure {name!r}; figures: {', '.join(figures.PLAN_FIGURES)}")
    _, plan = load_plan(db, plan_id)
    if not any(v.route.ok for v in plan.vehicles):
        raise ConflictError(f"plan {plan_id} ({plan.status.value}) has no flyable route to draw")
    fig = figures.plan_figure(plan, stem, samples=samples, seed=seed)
    return Response(figures.figure_png(fig), media_type="image/png")
