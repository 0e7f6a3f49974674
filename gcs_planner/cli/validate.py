"""`gcs-plan validate`, `gcs-plan tradeoff` and `gcs-plan report`: Monte Carlo, risk–time curve, HTML."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer
from rich.markup import escape
from rich.progress import Progress
from rich.table import Table

from gcs_planner.assignment import PlannerOptions
from gcs_planner.cli._app import (
    MarginMethodOpt,
    app,
    cli_errors,
    console,
    err_console,
    fraction_bar,
    margin_method_from,
    parse_float_list,
    parse_key_values,
    print_json,
    say,
)
from gcs_planner.errors import InputError
from gcs_planner.model import problem_from_scenario
from gcs_planner.plan import Plan
from gcs_planner.scenario import load_scenario, parse_scenario
from gcs_planner.trajectory import TrajectoryOptions
from gcs_planner.validation.montecarlo import NOISES, MonteCarloOptions, run_plan
from gcs_planner.validation.tradeoff import risk_time_tradeoff

NoiseOpt = Annotated[str, typer.Option("--noise", help=f"wind family: {' | '.join(NOISES)}")]
SeedOpt = Annotated[
    int, typer.Option("--seed", help="seed of the random generator (results are reproducible)")
]
DisturbanceOpt = Annotated[
    str | None,
    typer.Option("--disturbance", help="fly under another wind than planned, e.g. a preset paper-table7/8"),
]
TauOpt = Annotated[
    float | None,
    typer.Option(
        "--correlation-time", help="correlated noise: gust time constant τ in s (default: scenario's, else 5)"
    ),
]


def _mc_options(
    samples: int,
    noise: str,
    seed: int,
    disturbance: str | None,
    tau: float | None,
    plan: Plan,
) -> MonteCarloOptions:
    dist = None
    if disturbance is not None:
        # The plan's own scenario with the wind swapped, validated like any scenario file.
        data = dict(plan.scenario, disturbance=disturbance)
        dist = problem_from_scenario(
            parse_scenario(data, source=f"plan scenario with wind {disturbance}")
        ).disturbance
    return MonteCarloOptions(
        samples=samples, noise=noise, seed=seed, disturbance=dist, correlation_time_s=tau
    )


def _print_site_table(report: dict[str, Any]) -> None:
    table = Table(
        "UAV", "site", "success", "mean m", "std m", "max m", "margin m", "p5", "p50", "p95", "p99", "range m"
    )
    for s in report["sites"]:
        table.add_row(
            s["vehicle"],
            s["site"],
            f"{100 * s['success_rate']:.3f} %",
            *(
                f"{s[k]:.2f}"
                for k in (
                    "mean_m",
                    "std_m",
                    "max_m",
                    "margin_m",
                    "p5_m",
                    "p50_m",
                    "p95_m",
                    "p99_m",
                    "range_m",
                )
            ),
        )
    console.print(table)
    mx = report["max_distance"]
    say(
        f"all sites: [bold]{100 * report['overall_success_rate']:.3f} %[/] of {report['samples']} {report['noise']} paths; "
        f"max distance per path: mean {mx['mean_m']:.2f} m, std {mx['std_m']:.2f} m, "
        f"p90 {mx['p90_m']:.2f}, p95 {mx['p95_m']:.2f}, p98 {mx['p98_m']:.2f} m; "
        f"{report['all_sites']['violations']} single-site violations"
    )


@app.command()
def validate(
    plan: Annotated[Path, typer.Argument(help="plan file written by `gcs-plan plan --out`")],
    samples: Annotated[int, typer.Option("--samples", help="number of wind sample paths")] = 100_000,
    noise: NoiseOpt = "gaussian",
    seed: SeedOpt = 0,
    disturbance: DisturbanceOpt = None,
    correlation_time: TauOpt = None,
    plots: Annotated[
        Path | None, typer.Option("--plots", help="write figures (PNG and SVG) into this directory")
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="print the report as JSON")] = False,
) -> None:
    """Replay a plan's controls under sampled wind: per-site success and arrival-distance statistics."""
    with cli_errors():
        p = Plan.load(plan)
        opts = _mc_options(samples, noise, seed, disturbance, correlation_time, p)
        with fraction_bar("Monte Carlo", disable=as_json) as progress:
            result = run_plan(p, opts, progress=progress)
        report = result.report()
        if plots is not None:
            from gcs_planner.validation import figures  # matplotlib loads only when a plot is asked for

            problem = p.problem()
            routes = [v.route for v in p.vehicles]
            written = figures.save_figure(
                figures.distance_boxplots_figure(result), plots, "arrival_distances"
            )
            written += figures.save_figure(
                figures.trajectories_figure(routes, problem), plots, "trajectories"
            )
            written += figures.save_figure(figures.kinematics_figure(routes, problem), plots, "kinematics")
            report["plots"] = [str(w) for w in written]
    if as_json:
        print_json(report)
        return
    _print_site_table(report)
    if plots is not None:
        say(escape(f"figures written to {plots}"))


def _parse_sequences(items: list[str] | None) -> dict[str, list[str]]:
    out: dict[str, list[str]] = {}
    for item in items or []:
        vid, sep, rest = item.partition("=")
        if not sep or not vid or not rest:
            raise InputError(f"--sequence takes UAV=SITE,SITE,…, got {item!r}")
        out[vid] = [s for s in rest.split(",") if s]
    return out


def _planner_options(budget: float | None) -> Any:
    if budget is None:
        return None
    if not budget > 0:
        raise InputError(f"--budget must be a positive number of seconds, got {budget:g}")
    return PlannerOptions(budget_s=budget)


@app.command()
def tradeoff(
    scenario: Annotated[str, typer.Argument(help="scenario file (YAML/JSON) or template name")],
    deltas: Annotated[
        str, typer.Option("--deltas", help="violation probabilities δ, comma-separated")
    ] = "0.01,0.02,0.05,0.1,0.2",
    margin_method: MarginMethodOpt = None,
    margin_model: Annotated[
        str | None, typer.Option("--margin-model", hidden=True, help="old name of --margin-method")
    ] = None,
    margin_option: Annotated[
        list[str] | None,
        typer.Option(
            "--margin-option", help="KEY=VALUE option of the margin method (repeat), e.g. step_s=3.5"
        ),
    ] = None,
    sequence: Annotated[
        list[str] | None, typer.Option("--sequence", help="fix a UAV's order, UAV=1,2,3 (repeat per UAV)")
    ] = None,
    disturbance: Annotated[
        str | None, typer.Option("--disturbance", help="replace the wind with a preset, e.g. paper-table7/8")
    ] = None,
    samples: Annotated[int, typer.Option("--samples", help="Monte Carlo paths per δ")] = 20_000,
    noise: NoiseOpt = "gaussian",
    seed: SeedOpt = 0,
    budget: Annotated[
        float | None, typer.Option("--budget", help="multi-UAV: upper-level search budget per δ in s")
    ] = None,
    k: Annotated[
        int | None,
        typer.Option(
            "--K", min=2, help="control intervals per segment (e.g. more for the independent model's step_s bound)"
        ),
    ] = None,
    plot: Annotated[
        Path | None,
        typer.Option("--plot", help="write the trade-off figure (PNG and SVG) into this directory"),
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="print the rows as JSON")] = False,
) -> None:
    """Makespan and Monte Carlo success rate for each δ: the risk–time choice, as a table and a plot."""
    with cli_errors():
        margin_model = margin_method_from(margin_method, margin_model, "--margin-model")
        sc = load_scenario(scenario, disturbance=disturbance)
        ds = parse_float_list(deltas, "--deltas") or []
        mc = MonteCarloOptions(samples=samples, noise=noise, seed=seed)
        with Progress(console=err_console, transient=True, disable=as_json) as bar:
            task = bar.add_task("trade-off", total=1.0)
            out = risk_time_tradeoff(
                sc,
                ds,
                margin_method=margin_model,
                margin_options=parse_key_values(margin_option, "--margin-option"),
                sequences=_parse_sequences(sequence) or None,
                planner_options=_planner_options(budget),
                trajectory=TrajectoryOptions(K=k),
                monte_carlo=mc,
                progress=lambda f, msg: bar.update(task, completed=f, description=msg),
            )
        if plot is not None:
            from gcs_planner.validation import figures  # matplotlib loads only when a plot is asked for

            fig = figures.tradeoff_figure(
                out["rows"], title=f"{sc.name}: risk–time trade-off ({margin_model})"
            )
            out["plots"] = [str(p) for p in figures.save_figure(fig, plot, "tradeoff")]
    if as_json:
        print_json(out)
        return
    console.print(_tradeoff_table(out["rows"]))
    if plot is not None:
        say(escape(f"figure written to {plot}"))


def _tradeoff_table(rows: list[dict[str, Any]]) -> Table:
    table = Table("δ", "status", "makespan s", "all-sites success", "worst site", "fallbacks")
    for r in rows:
        table.add_row(
            "γ = 0" if r["deterministic"] else f"{r['delta']:g}",
            r["status"],
            "—" if r["makespan_s"] is None else f"{r['makespan_s']:.2f}",
            "—" if r["overall_success_rate"] is None else f"{100 * r['overall_success_rate']:.3f} %",
            "—" if r["min_site_success_rate"] is None else f"{100 * r['min_site_success_rate']:.3f} %",
            str(r["fallbacks"]),
        )
    return table


@app.command()
def report(
    plan: Annotated[Path, typer.Argument(help="plan file written by `gcs-plan plan --out`")],
    out: Annotated[Path, typer.Option("--out", help="directory for report.html")],
    samples: Annotated[
        int, typer.Option("--samples", help="Monte Carlo paths (0: no Monte Carlo section)")
    ] = 20_000,
    noise: NoiseOpt = "gaussian",
    seed: SeedOpt = 0,
) -> None:
    """Write one self-contained HTML page: plan summary, arrivals, Monte Carlo tables and figures."""
    from gcs_planner.validation.report import write_report  # matplotlib: not at CLI start-up

    with cli_errors():
        if samples < 0:
            raise InputError(f"--samples must be 0 or more, got {samples}")
        p = Plan.load(plan)
        mc = MonteCarloOptions(samples=samples, noise=noise, seed=seed) if samples else None
        path = write_report(p, out, monte_carlo=mc)
    say(escape(f"report written to {path}"))
