"""`gcs-plan trajectory`: the lower level alone — one UAV, one site order."""

from __future__ import annotations

import math
from typing import Annotated

import typer
from rich.markup import escape
from rich.table import Table

from gcs_planner.cli._app import EXIT_FAILED, MarginMethodOpt, app, cli_errors, console, print_json, say
from gcs_planner.errors import InputError
from gcs_planner.model import problem_from_scenario
from gcs_planner.scenario import load_scenario
from gcs_planner.trajectory import RouteResult, TrajectoryOptions, plan_route


def _parse_sequence(text: str) -> list[str]:
    ids = [t.strip() for t in text.split(",")]
    if not text.strip() or any(not t for t in ids):
        raise InputError(f"--sequence must list site ids separated by commas (e.g. 1,2,3), got {text!r}")
    return ids


@app.command()
def trajectory(
    scenario: Annotated[str, typer.Argument(help="scenario file (YAML/JSON) or template name")],
    vehicle: Annotated[str, typer.Option("--vehicle", help="UAV id from the scenario's fleet")],
    sequence: Annotated[str, typer.Option("--sequence", help="site ids in visiting order, e.g. 1,2,3")],
    deterministic: Annotated[
        bool, typer.Option("--deterministic", help="γ = 0 (the mean wind is kept in the dynamics)")
    ] = False,
    refine: Annotated[
        bool, typer.Option("--refine", help="run the damped time–margin iteration (§4.3)")
    ] = False,
    k: Annotated[
        int | None, typer.Option("--K", help="control intervals per segment (default from the K study)")
    ] = None,
    margin_method: MarginMethodOpt = None,
    disturbance: Annotated[
        str | None, typer.Option("--disturbance", help="replace the wind with a preset, e.g. paper-table7/8")
    ] = None,
    transcription: Annotated[
        str,
        typer.Option(
            "--transcription",
            help="unicycle (limits hold everywhere) | paper-flat (the paper's node-only baseline)",
        ),
    ] = "unicycle",
    time_limit_s: Annotated[
        float | None,
        typer.Option("--time-limit", help="wall-time limit per IPOPT solve, s (status TIME_LIMIT)"),
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="print the result as JSON")] = False,
    with_trajectory: Annotated[
        bool,
        typer.Option("--with-trajectory", help="with --json: include the sampled trajectory and step grid"),
    ] = False,
) -> None:
    """Plan the minimum-time (robust) trajectory of one UAV through a fixed site order and back.

    Exit 0 when a route was found, 1 when the route is infeasible or the solver failed, 2 on bad input.
    """
    with cli_errors():
        seq = _parse_sequence(sequence)
        problem = problem_from_scenario(load_scenario(scenario, disturbance=disturbance))
        if time_limit_s is not None and not time_limit_s > 0:  # also NaN
            raise InputError(f"--time-limit must be a positive number of seconds, got {time_limit_s}")
        options = TrajectoryOptions(
            deterministic=deterministic,
            refine=refine,
            K=k,
            margin_method=margin_method or "exact",
            max_wall_time_s=time_limit_s,
            transcription=transcription,
        )
        result = plan_route(problem, vehicle, seq, options)
    if as_json:
        print_json(result.to_dict(include_trajectory=with_trajectory))
    else:
        _print_route(result)
    if not result.ok:
        raise typer.Exit(EXIT_FAILED)


def _print_route(result: RouteResult) -> None:
    """The arrivals table and one line of solver figures (findings and failures on their own lines)."""
    mode = "robust" if result.robust else "deterministic"
    title = f"{result.vehicle_id}: {' → '.join(result.sequence)} ({mode}, {result.transcription})"
    table = Table("site", "arrival s", "margin γ m", "radius ε−γ m", "distance m", "note", title=title)
    for a in result.arrivals:
        table.add_row(
            a.site,
            f"{a.time_s:.2f}",
            f"{a.margin_m:.2f}",
            f"{a.radius_m:.2f}",
            f"{a.distance_m:.2f}",
            a.fallback_reason,
        )
    if result.arrivals:
        console.print(table)
    st = result.solver
    total = f"{result.total_time_s:.2f} s" if math.isfinite(result.total_time_s) else "—"
    say(
        f"[bold]{result.status.value}[/] total time {total}; stages {', '.join(st.stages) or '—'}; "
        f"IPOPT iterations {list(st.iterations)}; wall {sum(st.wall_time_s):.3f} s; K = {st.segments_k}"
    )
    for v in result.violations:
        say(f"[yellow]between nodes:[/] {escape(str(v))}")
    if not result.ok:
        say(f"[bold red]{result.status.value}:[/] {escape(result.reason)}", err=True)
