"""`gcs-plan demo`: plan the paper's two-UAV case, fly it on emulated vehicles, print the deliveries."""

from __future__ import annotations

import time
from typing import Annotated, Any

import typer
from rich.markup import escape
from rich.table import Table

from gcs_planner.cli._app import app, cli_errors, console, print_json, say


@app.command()
def demo(
    backend: Annotated[str, typer.Option(help="MAVLink back end for the uploads: pymavlink or mavsdk")] = "pymavlink",
    flights: Annotated[int, typer.Option(help="fly this many times, each in fresh wind")] = 1,
    compare_deterministic: Annotated[
        bool, typer.Option("--compare-deterministic", help="also fly the margin-free plan in the same wind")
    ] = False,
    speedup: Annotated[float, typer.Option(help="simulated seconds per wall-clock second")] = 20.0,
    seed: Annotated[int, typer.Option(help="seed of the planner and of the wind")] = 0,
    budget_s: Annotated[float, typer.Option(help="planner search budget, seconds")] = 40.0,
    navigation: Annotated[str, typer.Option(help="dead-reckoning (no satellite fix) or gnss")] = "dead-reckoning",
    template: Annotated[str, typer.Option(help="scenario template")] = "paper-two-uav-12-sites",
    serve: Annotated[bool, typer.Option("--serve", help="fly through the REST service and keep its page up")] = False,
    port: Annotated[int, typer.Option(help="port of the service with --serve")] = 8000,
    wind_estimate: Annotated[
        bool, typer.Option("--wind-estimate", help="estimate the wind from each flight's telemetry beside the emulator's truth (needs --navigation gnss)")
    ] = False,
    as_json: Annotated[bool, typer.Option("--json", help="print the report as JSON")] = False,
    live: Annotated[bool, typer.Option("--live", help="fly as a live operation that replans in flight (docs/operations.md)")] = False,
    events: Annotated[str, typer.Option("--events", help="with --live: uav-loss,new-sites,wind-shift (the shift is found by the operation's own wind estimate, not told)")] = "uav-loss",
    compare_static: Annotated[bool, typer.Option("--compare-static", help="with --live: also fly the static plan in the same wind")] = False,
) -> None:
    """The whole chain on embedded defaults: plan, upload over MAVLink, fly in wind, report deliveries."""
    from gcs_planner.demo import DemoOptions, DemoService, run_demo

    if live:
        from gcs_planner.cli.demo_live import demo_live

        demo_live(template=template, flights=flights, seed=seed, budget_s=budget_s, speedup=speedup,
                  navigation=navigation, events=events, compare_static=compare_static, as_json=as_json)
        return

    announce = (lambda _msg: None) if as_json else (lambda msg: say(escape(msg)))
    service = None
    with cli_errors():
        options = DemoOptions(
            template=template, backend=backend, flights=flights,  # type: ignore[arg-type]
            compare_deterministic=compare_deterministic, speedup=speedup, seed=seed, budget_s=budget_s,
            navigation=navigation,  # type: ignore[arg-type]
            wind_estimate=wind_estimate,
        )
        if serve:
            service = DemoService(port=port)
            announce(f"service and page: {service.page_url()}")
        try:
            report = run_demo(options, say=announce, service=service)
        except BaseException:
            if service is not None:
                service.stop()
            raise
    if as_json:
        print_json(report)
    else:
        _print_report(report)
    if service is not None:
        say(escape(f"the page stays up at {service.page_url()} — Ctrl-C to stop"))
        try:
            while True:
                time.sleep(1.0)
        except KeyboardInterrupt:
            pass
        finally:
            service.stop()


def _print_report(report: dict[str, Any]) -> None:
    for kind, p in report["plans"].items():
        t = Table("UAV", "sequence", "total time s", title=f"{kind} plan: {p['status']}, makespan {p['makespan_s']:.2f} s, "
                  f"demand {p['demand_fulfilled']:.2f} ≥ {p['demand_required']:.2f}")
        for v in p["vehicles"]:
            t.add_row(v["uav"], " → ".join(v["sequence"]), f"{v['total_time_s']:.2f}")
        console.print(t)
    for kind, fs in report["flights"].items():
        last = fs[-1]
        t = Table("site", "UAV", "planned arrival s", "margin γ m", "true miss m", "within ε",
                  title=f"{kind} plan, flight {last['flight'] + 1}: deliveries ({report['navigation']}, wind seed {last['seed']})")
        for d in sorted(last["deliveries"], key=lambda d: (d["uav"], d["planned_arrival_s"])):
            miss = "no release" if d["true_miss_m"] is None else f"{d['true_miss_m']:.1f}"
            t.add_row(d["site"], d["uav"], f"{d['planned_arrival_s']:.1f}", f"{d['margin_m']:.1f}", miss,
                      "[green]yes[/]" if d["within_radius"] else "[red]no[/]")
        console.print(t)
    if report["success"]["robust"]["flights"] > 1 or len(report["success"]) > 1:
        kinds = list(report["success"])
        t = Table("site", *[f"{k} success" for k in kinds], "1 − δ",
                  title=f"success rates over {report['success']['robust']['flights']} flights")
        for site in report["success"]["robust"]["per_site"]:
            t.add_row(site, *[f"{report['success'][k]['per_site'].get(site, float('nan')):.2f}" for k in kinds],
                      f"{report['target_success_rate']:.2f}")
        t.add_row("all sites", *[f"{report['success'][k]['all_sites']:.2f}" for k in kinds], "")
        console.print(t)
