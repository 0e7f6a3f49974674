"""`gcs-plan margins`: the safety-margin table γ(T, δ) for a scenario's wind."""

from __future__ import annotations

from typing import Annotated

import numpy as np
import typer
from rich.markup import escape
from rich.progress import Progress
from rich.table import Table

from gcs_planner.cli._app import (
    MarginMethodOpt,
    app,
    cli_errors,
    console,
    err_console,
    margin_method_from,
    parse_float_list,
    parse_key_values,
    print_json,
    say,
)
from gcs_planner.errors import InputError
from gcs_planner.margins import MarginTable, method_info
from gcs_planner.model import problem_from_scenario
from gcs_planner.scenario import load_scenario

_DEFAULT_TIMES_S = tuple(float(t) for t in range(10, 301, 10))


@app.command()
def margins(
    scenario: Annotated[str, typer.Argument(help="scenario file (YAML/JSON) or template name")],
    delta: Annotated[
        list[float] | None,
        typer.Option("--delta", help="violation probability δ (repeat for several); default: the scenario's"),
    ] = None,
    times: Annotated[
        str | None, typer.Option("--times", help="accumulated times in s, comma-separated; default 10,20,…,300")
    ] = None,
    margin_method: MarginMethodOpt = None,
    method_alias: Annotated[str | None, typer.Option("--method", hidden=True, help="old name of --margin-method")] = None,
    n_grid: Annotated[int | None, typer.Option("--n-grid", help="grid-sdp: number of grid points N_dis")] = None,
    margin_option: Annotated[
        list[str] | None,
        typer.Option("--margin-option", help="KEY=VALUE option of the method (repeat), e.g. step_s=3.5 for independent"),
    ] = None,
    disturbance: Annotated[
        str | None, typer.Option("--disturbance", help="replace the wind with a preset, e.g. paper-table7/8")
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="print a JSON list of {time_s, delta, margin_m, method}")] = False,
) -> None:
    """Print the worst-case safety margin γ (m) over accumulated time for one or more δ."""
    with cli_errors():
        method = margin_method_from(margin_method, method_alias, "--method")
        sc = load_scenario(scenario, disturbance=disturbance)
        problem = problem_from_scenario(sc)
        info = method_info(method)
        deltas = tuple(delta) if delta else (problem.delta,)
        times_s = parse_float_list(times, "--times")
        times_s = list(_DEFAULT_TIMES_S) if times_s is None else times_s
        if not times_s:
            raise InputError("--times needs at least one time in seconds")
        if any(t < 0 for t in times_s):
            raise InputError(f"--times must be non-negative seconds, got {times}")
        times_s = sorted(set(times_s))
        options: dict[str, object] = parse_key_values(margin_option, "--margin-option")
        if n_grid is not None:
            if "n_grid" not in info.options and not info.takes_any_option:
                raise InputError(f"--n-grid applies to grid-sdp, not to method {method!r}")
            options["n_grid"] = n_grid
        with Progress(console=err_console, transient=True, disable=as_json or method in ("exact", "chebyshev")) as bar:
            bar.add_task(f"{method} margins", total=None)
            table = MarginTable.build(problem.disturbance, deltas, np.array(times_s), method, **options)
    if as_json:
        print_json(table.rows())
        return
    wind = "calm (all margins 0)" if problem.disturbance.is_calm else f"Σc = {problem.disturbance.covariance_m2_s}"
    say(f"[bold]{escape(sc.name)}[/]: " + escape(f"margins γ in metres, method {method}; {wind}"))
    out = Table("T s", *(f"δ = {d:g}" for d in deltas))
    for j, t in enumerate(table.times_s):
        out.add_row(f"{t:g}", *(f"{table.margins_m[i, j]:.3f}" for i in range(len(deltas))))
    console.print(out)
