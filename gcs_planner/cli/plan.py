"""`gcs-plan plan`: the bi-level plan (which UAV serves which sites, in what order, on what trajectory)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from gcs_planner.assignment import METHODS, PlannerOptions, ProgressEvent, plan_problem
from gcs_planner.cli._app import EXIT_FAILED, app, cli_errors, console, err_console, print_json, say
from gcs_planner.errors import InputError
from gcs_planner.model import problem_from_scenario
from gcs_planner.plan import Plan
from gcs_planner.scenario import load_scenario


def parse_fixed_sequences(items: list[str] | None) -> dict[str, tuple[str, ...]]:
    """``["uav1=1,2,3", …]`` → {"uav1": ("1", "2", "3")}; repeated UAVs and empty lists are errors."""
    out: dict[str, tuple[str, ...]] = {}
    for item in items or []:
        vid, sep, sites = item.partition("=")
        ids = tuple(t.strip() for t in sites.split(","))
        if not sep or not vid.strip() or not sites.strip() or any(not t for t in ids):
            raise InputError(f"--sequence must look like UAV=SITE,SITE,… (e.g. uav1=1,2,3), got {item!r}")
        if vid.strip() in out:
            raise InputError(f"--sequence given twice for {vid.strip()}")
        out[vid.strip()] = ids
    return out


@app.command()
def plan(
    scenario: Annotated[str, typer.Argument(help="scenario file (YAML/JSON) or template name")],
    deterministic: Annotated[bool, typer.Option("--deterministic", help="plan with γ = 0 (no margins)")] = False,
    refine: Annotated[bool, typer.Option("--refine", help="damped time–margin iteration (§4.3) on every route")] = False,
    method: Annotated[str, typer.Option("--method", help="bilevel | euclidean | ga | ortools (OR-Tools routing on straight-line times, flown by our lower level)")] = "bilevel",
    budget_s: Annotated[float, typer.Option("--budget", help="search time budget, s")] = 300.0,
    executor: Annotated[
        str | None, typer.Option("--executor", help="local | inline | dask://HOST:PORT (default: inline up to 12 sites, else local)")
    ] = None,
    sequence: Annotated[
        list[str] | None,
        typer.Option("--sequence", help="fix a UAV's sites and order, e.g. uav1=1,2,3 (repeatable)"),
    ] = None,
    seed: Annotated[int, typer.Option("--seed", help="seed of the search's random starts")] = 0,
    disturbance: Annotated[
        str | None, typer.Option("--disturbance", help="replace the wind with a preset, e.g. paper-table7/8")
    ] = None,
    out: Annotated[str | None, typer.Option("--out", help="write the plan file (JSON) here")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="print the plan as JSON")] = False,
) -> None:
    """Plan which UAV serves which sites, in what order, minimising the makespan (exit 1 if infeasible)."""
    with cli_errors():
        if method not in METHODS:
            raise InputError(f"--method must be one of {', '.join(METHODS)}, got {method!r}")
        if out is not None and not Path(out).resolve().parent.is_dir():
            # refuse before the search, not after it: the plan would be lost
            raise InputError(f"cannot write the plan to {out!r}: its folder does not exist")
        sc = load_scenario(scenario, disturbance=disturbance)
        problem = problem_from_scenario(sc)
        options = PlannerOptions(
            method=method,  # type: ignore[arg-type]
            deterministic=deterministic,
            refine=refine,
            budget_s=budget_s,
            executor=executor,
            fixed_sequences=parse_fixed_sequences(sequence),
            seed=seed,
        )
        progress = Progress(
            TextColumn("[bold]planning[/]"),
            BarColumn(),
            TextColumn("best {task.fields[best]}"),
            TextColumn("exact solves {task.fields[solves]}"),
            TextColumn("{task.fields[message]}"),
            TimeElapsedColumn(),
            console=err_console,
            transient=True,
            disable=as_json and not err_console.is_terminal,
        )
        with progress:
            task = progress.add_task("plan", total=1.0, best="—", solves=0, message="")

            def report(ev: ProgressEvent) -> None:
                best = "—" if ev.best_makespan_s is None else f"{ev.best_makespan_s:.2f} s"
                progress.update(task, completed=ev.fraction, best=best, solves=ev.exact_solves, message=ev.message)

            result = plan_problem(problem, options, scenario=sc, progress=report)
        if out is not None:
            try:
                result.save(out)
            except OSError as exc:
                raise InputError(f"cannot write the plan to {out!r}: {exc.strerror}") from exc
    if as_json:
        print_json(result.to_dict())
    else:
        _print_plan(result, sc.name, out)
    if not result.ok:
        raise typer.Exit(EXIT_FAILED)


def _print_plan(result: Plan, scenario_name: str, out: str | None) -> None:
    """Status line, one row per UAV, and the search figures."""
    colour = "green" if result.ok else "red"
    say(f"[bold {colour}]{result.status.value}[/] {escape(f'{scenario_name}: {result.reason}')}")
    table = Table("UAV", "sequence", "time s", "status")
    for v in result.vehicles:
        t = v.route.total_time_s
        table.add_row(v.vehicle_id, ",".join(v.sequence) or "(idle)", f"{t:.2f}" if math.isfinite(t) else "—", v.route.status.value)
    console.print(table)
    s = result.search
    mk = f"{result.makespan_s:.2f} s" if math.isfinite(result.makespan_s) else "—"
    say(
        f"makespan {mk}; demand {result.demand_fulfilled:.2f} ≥ {result.demand_required:.2f} required; "
        f"{s.get('exact_solves', 0)} exact solves, {s.get('coarse_solves', 0)} coarse, "
        f"stop: {s.get('stop_reason')}, {s.get('wall_time_s', 0.0):.1f} s"
    )
    for vid, why in (s.get("idle") or {}).items():
        say(escape(f"{vid}: {why}"))
    if out is not None:
        say(escape(f"plan written to {out}"))
