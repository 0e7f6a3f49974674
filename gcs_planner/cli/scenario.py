"""`gcs-plan check` and `gcs-plan schema`."""

from __future__ import annotations

import json
from typing import Annotated

import typer
from rich.markup import escape
from rich.table import Table

from gcs_planner.cli._app import app, cli_errors, console, print_json, say
from gcs_planner.model import problem_from_scenario
from gcs_planner.scenario import Scenario, load_scenario

ScenarioArg = Annotated[str, typer.Argument(help="scenario file (YAML/JSON) or template name")]
DisturbanceOpt = Annotated[
    str | None, typer.Option("--disturbance", help="replace the wind with a preset, e.g. paper-table7/8")
]


@app.command()
def check(scenario: ScenarioArg, disturbance: DisturbanceOpt = None, as_json: Annotated[bool, typer.Option("--json")] = False) -> None:
    """Validate a scenario and print a summary (exit 2 with every problem found)."""
    with cli_errors():
        sc = load_scenario(scenario, disturbance=disturbance)
    pb = problem_from_scenario(sc)
    summary = {
        "name": sc.name,
        "sites": len(sc.sites),
        "demand_types": {k: sum(1 for s in sc.sites if s.type == k) for k in sc.demand_types},
        "uavs": [v.id for v in sc.fleet],
        "delivery_radius_m": sc.delivery_radius_m,
        "violation_probability": sc.violation_probability,
        "demand_required": round(sc.required_demand(), 6),
        "demand_total": round(sc.site_value_total(), 6),
        "disturbance": None if sc.disturbance is None else sc.disturbance.model_dump(),
        "terminal": sc.terminal,
    }
    if as_json:
        print_json({"valid": True, **summary})
        return
    say(f"[bold green]valid[/] scenario [bold]{escape(sc.name)}[/]: {len(sc.sites)} sites, {len(sc.fleet)} UAVs")
    table = Table("UAV", "sysid", "airspeed m/s", "accel m/s²", "turn rad/s", "capacity", "ε m")
    for v, vv in zip(sc.fleet, pb.vehicles, strict=True):
        table.add_row(
            v.id,
            str(v.system_id),
            f"[{v.airspeed_m_s.min:g}, {v.airspeed_m_s.max:g}]",
            f"[{v.tangential_accel_m_s2.min:g}, {v.tangential_accel_m_s2.max:g}]",
            f"[{v.turn_rate_rad_s.min:g}, {v.turn_rate_rad_s.max:g}]",
            ", ".join(f"{k}:{n}" for k, n in v.capacity.items()),
            f"{vv.delivery_radius_m:g}",
        )
    console.print(table)
    say(
        f"δ = {sc.violation_probability:g}; demand required {summary['demand_required']:.2f} of "
        f"{summary['demand_total']:.2f}; wind: {'calm' if sc.disturbance is None else sc.disturbance.mean_m_s}"
    )


@app.command()
def schema() -> None:
    """Print the scenario JSON Schema (the same the REST API takes)."""
    typer.echo(json.dumps(Scenario.model_json_schema(), indent=2))
