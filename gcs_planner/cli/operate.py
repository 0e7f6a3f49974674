"""`gcs-plan operate`: fly a plan as a live operation, replanning in flight (docs/operations.md)."""

from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.live import Live
from rich.markup import escape
from rich.table import Table

from gcs_planner.cli._app import EXIT_FAILED, app, cli_errors, console, say
from gcs_planner.cli.mission import _targets
from gcs_planner.errors import InputError
from gcs_planner.model import Site
from gcs_planner.operation import Operation, OperationEvent, OperationOptions, ReplanOptions, VehicleLink
from gcs_planner.plan import Plan
from gcs_planner.wind.live import WindWatchOptions


def parse_site_spec(text: str) -> tuple[Site, float]:
    """``ID:X,Y,TYPE,VALUE@SECONDS`` (local metres east/north, operation seconds) → (site, when)."""
    body, at, when = text.rpartition("@")
    sid, colon, rest = body.partition(":")
    parts = rest.split(",")
    if not (at and colon and sid and len(parts) == 4):
        raise InputError(f"--add-site {text!r}: expected ID:X,Y,TYPE,VALUE@SECONDS, e.g. n1:-600,700,relief,2@20")
    try:
        x, y, value, t = float(parts[0]), float(parts[1]), float(parts[3]), float(when)
    except ValueError:
        raise InputError(f"--add-site {text!r}: X, Y, VALUE and SECONDS must be numbers") from None
    if not all(math.isfinite(v) for v in (x, y, value, t)) or t < 0 or value < 0:
        raise InputError(f"--add-site {text!r}: numbers must be finite, the value and the time ≥ 0")
    return Site(sid, (x, y), parts[2], value), t


def _table(op: Operation, last: str) -> Table:
    snap = op.snapshot()
    t = Table(title=f"operation t = {snap['time_s']:.1f} s · delivered {len(snap['delivered'])}/{snap['sites_total']}"
                    f" · replans {len(snap['replans'])}", caption=last)
    for col in ("UAV", "phase", "mode", "x, y (m)", "open sites", "capacity left", "flight / endurance (s)"):
        t.add_column(col)
    for uid, u in snap["uavs"].items():
        xy = "-" if u["x_m"] is None else f"{u['x_m']:.0f}, {u['y_m']:.0f}"
        endurance = "∞" if u["endurance_s"] is None else f"{u['endurance_s']:.0f}"
        t.add_row(uid, u["phase"], u["mode"], xy, ",".join(u["open_sites"]) or "-",
                  ",".join(f"{k}:{v}" for k, v in u["capacity_left"].items()), f"{u['flight_time_s']:.0f} / {endurance}")
    return t


@app.command()
def operate(
    plan: Annotated[Path, typer.Argument(help="plan file written by `gcs-plan plan --out`")],
    to: Annotated[list[str], typer.Option("--to", help="one connection (UAV i on port + i, as `gcs-plan emulate` listens) or ID=CONNECTION per UAV")],
    add_site: Annotated[list[str] | None, typer.Option("--add-site", help="ID:X,Y,TYPE,VALUE@SECONDS, repeatable")] = None,
    lost_after: Annotated[float, typer.Option("--lost-after", help="heartbeat silence after which a UAV is lost, in s of the vehicle's clock (never under 2.5 s of wall time)")] = 5.0,
    navigation: Annotated[str, typer.Option(help="gnss (margins restart at each replan) or dead-reckoning (they carry on)")] = "gnss",
    budget: Annotated[float, typer.Option("--budget", help="replan search budget (s)")] = 5.0,
    timeout: Annotated[float, typer.Option("--timeout", help="give up after this many wall-clock seconds")] = 3600.0,
    as_json: Annotated[bool, typer.Option("--json", help="one JSON line per event instead of the live table")] = False,
    wind_estimate: Annotated[bool, typer.Option("--wind-estimate/--no-wind-estimate",
                                                help="learn the wind from the vehicles' telemetry and replan when it lies outside the plan's set")] = True,
    wind_window: Annotated[float, typer.Option("--wind-window", help="vehicle seconds of telemetry per wind estimate")] = 60.0,
    wind_confidence: Annotated[float, typer.Option("--wind-confidence", help="1 − β of each wind estimate's set")] = 0.95,
) -> None:
    """Upload, start and watch every UAV; replan and replace missions in flight when something changes."""
    with cli_errors():
        p = Plan.load(plan)
        scheduled = sorted((parse_site_spec(s) for s in add_site or []), key=lambda e: e[1])
        wind = WindWatchOptions(enabled=wind_estimate, window_s=wind_window, confidence=wind_confidence,
                                min_window_s=min(WindWatchOptions.min_window_s, wind_window))
        options = OperationOptions(lost_after_s=lost_after, navigation=navigation,  # type: ignore[arg-type]
                                   replan=ReplanOptions(budget_s=budget), wind=wind)
        if not (math.isfinite(timeout) and timeout > 0):
            raise InputError(f"--timeout must be a positive number of seconds, got {timeout:g}")
        links = [VehicleLink(vid, str(conn), p.problem().vehicle(vid).system_id)
                 for vid, conn in _targets(p, to, None, len(to) == 1)]
        last = {"line": ""}

        def on_event(ev: OperationEvent) -> None:
            if as_json:
                print(json.dumps(ev.to_dict(), allow_nan=False, default=str), flush=True)
            else:
                last["line"] = f"[{ev.time_s:.1f} s] {ev.kind.value}: {ev.message}"

        op = Operation(p, links, options, on_event=on_event)
        op.start()
        try:
            finished = _watch(op, scheduled, timeout, as_json, last)
        finally:
            op.stop()
    summary = op.snapshot()
    if not as_json:
        say(escape(f"delivered {len(summary['delivered'])}/{summary['sites_total']}, missed: "
                   f"{', '.join(summary['missed']) or 'none'}; {len(summary['replans'])} replans"))
    if not finished or summary["missed"]:
        raise typer.Exit(EXIT_FAILED)


def _watch(op: Operation, scheduled: list[tuple[Site, float]], timeout_s: float, as_json: bool, last: dict[str, Any]) -> bool:
    deadline = time.monotonic() + timeout_s
    pending = list(scheduled)
    with Live(_table(op, ""), console=console, refresh_per_second=4, transient=False) if not as_json else _Null() as live:
        while time.monotonic() < deadline:
            while pending and op.time_s >= pending[0][1]:
                op.add_site(pending.pop(0)[0])
            if op.wait(0.25):
                return True
            if live is not None:
                live.update(_table(op, escape(last["line"])))
    return False


class _Null:
    def __enter__(self) -> None:
        return None

    def __exit__(self, *exc: object) -> None:
        return None
