"""`gcs-plan export`, `gcs-plan upload`, `gcs-plan download`: from plan file to vehicle."""

from __future__ import annotations

import contextlib
import json
import sys
from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from gcs_planner.autopilots import FAMILIES
from gcs_planner.cli._app import EXIT_FAILED, app, cli_errors, err_console, print_json, say
from gcs_planner.errors import InputError
from gcs_planner.link import (
    BACKENDS,
    UploadStatus,
    UploadTarget,
    parse_connection,
    read_mission,
    read_signing_key,
    upload_plan,
)
from gcs_planner.link._connection import Connection
from gcs_planner.mission import Mission, MissionOptions, build_mission, to_qgc_plan, to_wpl
from gcs_planner.plan import Plan

FORMATS = ("qgc", "wpl", "json")
HEARTBEAT_WAIT_S = 10.0  # the link's default; a shorter --timeout shortens it too

PlanArg = Annotated[Path, typer.Argument(help="plan file written by `gcs-plan plan --out`")]
FormatOpt = Annotated[str, typer.Option("--format", help="qgc (QGroundControl .plan), wpl (QGC WPL 110) or json")]
OutOpt = Annotated[Path | None, typer.Option("--out", help="write here instead of stdout")]
SpacingOpt = Annotated[float, typer.Option("--spacing", help="metres of path between pass-through waypoints")]
ReleaseOpt = Annotated[str, typer.Option("--release", help="payload release: gripper or servo")]
EndOpt = Annotated[str, typer.Option("--end", help="after the return: loiter or rtl")]
KindOpt = Annotated[str, typer.Option("--vehicle-kind", help="plane or copter (decides how param2 is honoured)")]
AutopilotOpt = Annotated[
    str | None,
    typer.Option("--autopilot", help=f"build for this autopilot ({', '.join(FAMILIES)}); default: the scenario's for the UAV"),
]


def _options(spacing: float, release: str, end: str, kind: str, autopilot: str | None = None) -> MissionOptions:
    return MissionOptions(waypoint_spacing_m=spacing, release=release, end=end, vehicle_kind=kind, autopilot=autopilot)  # type: ignore[arg-type]


def _render(mission: Mission, fmt: str) -> str:
    if fmt == "qgc":
        return json.dumps(to_qgc_plan(mission), indent=2, allow_nan=False) + "\n"
    if fmt == "wpl":
        return to_wpl(mission)
    if fmt == "json":
        return json.dumps(mission.to_dict(), indent=2, allow_nan=False) + "\n"
    raise InputError(f"--format must be one of {', '.join(FORMATS)}, got {fmt!r}")


def _quiet_stdout() -> contextlib.AbstractContextManager[object]:
    """pymavlink prints connection retries on stdout; keep stdout for the command's own output
    (the --json document, a mission file) and send such chatter to stderr."""
    return contextlib.redirect_stdout(sys.stderr)


def _emit(text: str, out: Path | None) -> None:
    if out is None:
        typer.echo(text, nl=False)
        return
    try:
        out.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise InputError(f"cannot write {str(out)!r}: {exc.strerror}") from exc


@app.command()
def export(
    plan: PlanArg,
    vehicle: Annotated[str, typer.Option("--vehicle", help="UAV id")],
    fmt: FormatOpt = "qgc",
    out: OutOpt = None,
    spacing: SpacingOpt = 200.0,
    release: ReleaseOpt = "gripper",
    end: EndOpt = "loiter",
    vehicle_kind: KindOpt = "plane",
    autopilot: AutopilotOpt = None,
) -> None:
    """Write one UAV's mission as a file a ground station opens, built for one autopilot."""
    with cli_errors():
        if fmt not in FORMATS:
            raise InputError(f"--format must be one of {', '.join(FORMATS)}, got {fmt!r}")
        if autopilot is not None and autopilot not in FAMILIES:
            raise InputError(f"--autopilot must be one of {', '.join(FAMILIES)}, got {autopilot!r}")
        mission = build_mission(Plan.load(plan), vehicle, _options(spacing, release, end, vehicle_kind, autopilot))
        _emit(_render(mission, fmt), out)
    for w in mission.warnings:
        say(f"[yellow]warning:[/] {escape(str(w))}", err=True)
    if out is not None:
        say(escape(f"{len(mission.items)} items for {vehicle} written to {out}"), err=True)


def _targets(plan: Plan, to: list[str], vehicle: str | None, all_: bool) -> list[tuple[str, Connection]]:
    """(vehicle id, connection) pairs from --to / --vehicle / --all."""
    ids = [v.vehicle_id for v in plan.vehicles if v.route.ok]
    # `gcs-plan emulate` gives every UAV of the scenario a port, in fleet order, whether or not it
    # has a route; a UAV without one must not shift the ports of those after it
    fleet = [v.id for v in plan.problem().vehicles]
    if not to:
        raise InputError("give --to CONNECTION (or --to ID=CONNECTION per UAV)")
    named = [t for t in to if "=" in t.split(":", 1)[0]]
    if named:
        if len(named) != len(to):
            raise InputError("either every --to names its UAV (ID=CONNECTION) or none does")
        pairs = []
        for t in to:
            vid, _, conn = t.partition("=")
            plan.vehicle(vid)  # names an unknown UAV clearly
            pairs.append((vid, parse_connection(conn)))
        if vehicle is not None:
            pairs = [p for p in pairs if p[0] == vehicle]
        return pairs
    if len(to) != 1:
        raise InputError("several --to need UAV ids: --to uav1=udpout:HOST:PORT --to uav2=…")
    base = parse_connection(to[0])
    if all_:
        if vehicle is not None:
            raise InputError("give --vehicle ID or --all, not both")
        if base.kind == "serial":
            raise InputError("--all with one --to needs a network connection (consecutive ports)")
        # One address, consecutive ports in the plan's UAV order (how `gcs-plan emulate` listens).
        return [(vid, Connection(base.kind, host=base.host, port=base.port + fleet.index(vid))) for vid in ids]
    if vehicle is None:
        if len(ids) != 1:
            raise InputError(f"the plan has {len(ids)} UAVs ({', '.join(ids)}): give --vehicle ID or --all")
        vehicle = ids[0]
    plan.vehicle(vehicle)
    return [(vehicle, base)]


@app.command()
def upload(
    plan: PlanArg,
    to: Annotated[list[str], typer.Option("--to", help="udpout:HOST:PORT, udpin:…, tcp:…, serial:DEV:BAUD, or ID=CONNECTION per UAV")],
    vehicle: Annotated[str | None, typer.Option("--vehicle", help="UAV id")] = None,
    all_: Annotated[bool, typer.Option("--all", help="every UAV; with one --to, UAV i is on port + i")] = False,
    backend: Annotated[
        str,
        typer.Option("--backend", help="pymavlink, or mavsdk (not for lossy links: MAVSDK's fixed 0.5 s × 5 retries verify no upload at 20 % loss)"),
    ] = "pymavlink",
    signing_key_file: Annotated[Path | None, typer.Option("--signing-key-file", help="MAVLink 2 signing key (32 bytes or 64 hex digits)")] = None,
    timeout: Annotated[float, typer.Option("--timeout", help="seconds per transfer; also caps the wait for a heartbeat (10 s)")] = 60.0,
    in_flight: Annotated[
        bool, typer.Option("--in-flight", help="replace the mission of a vehicle flying AUTO and go on from its current item")
    ] = False,
    as_json: Annotated[bool, typer.Option("--json")] = False,
    spacing: SpacingOpt = 200.0,
    release: ReleaseOpt = "gripper",
    end: EndOpt = "loiter",
    vehicle_kind: KindOpt = "plane",
) -> None:
    """Upload each UAV's mission, built for the autopilot its heartbeat reports, read it back and compare.

    Exit 0 all verified, 1 any not verified (LINK_ERROR for a vehicle that could not be reached), 2 bad input.
    --vehicle-kind is only a default: the vehicle's heartbeat decides.
    """
    with cli_errors():
        if backend not in BACKENDS:
            raise InputError(f"--backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
        if not timeout > 0:
            raise InputError(f"--timeout must be positive, got {timeout}")
        key = read_signing_key(signing_key_file) if signing_key_file is not None else None
        if key is not None and backend == "mavsdk":
            raise InputError("MAVSDK cannot sign MAVLink 2 messages; use --backend pymavlink with --signing-key-file")
        p = Plan.load(plan)
        options = _options(spacing, release, end, vehicle_kind)
        targets = [UploadTarget(vid, conn, backend=backend, signing_key=key) for vid, conn in _targets(p, to, vehicle, all_)]  # type: ignore[arg-type]
        with Progress(
            TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
            console=err_console, transient=as_json,
        ) as bar:
            tasks = {t.uav_id: bar.add_task(f"{t.uav_id} → {t.connection} connect", total=None) for t in targets}

            def progress(uav: str, phase: str, done: int, total: int) -> None:
                bar.update(tasks[uav], description=f"{uav} {phase}", completed=done + (1 if phase == "upload" else 0), total=total)

            with _quiet_stdout():
                results = upload_plan(p, targets, options=options, timeout_s=timeout,
                                      heartbeat_timeout_s=min(HEARTBEAT_WAIT_S, timeout), progress=progress,
                                      in_flight=in_flight)
    for r in results:
        for w in r.warnings:
            say(f"[yellow]warning:[/] {escape(str(w))}", err=True)
        if r.status == UploadStatus.LINK_ERROR:
            # one unreachable vehicle does not keep the others from getting their missions
            say(f"[bold red]link error:[/] {escape(f'{r.uav_id}: {r.reason}')}", err=True)
        elif not as_json:
            colour = "green" if r.verified else "red"
            say(
                f"[bold {colour}]{r.status.value}[/] "
                + escape(
                    f"{r.uav_id} (system {r.system_id}, {r.profile}) at {r.connection}: "
                    f"{r.items} items, {r.retries} retries, {r.elapsed_s:.2f} s — {r.reason}"
                )
            )
    if as_json:
        print_json({"verified": all(r.verified for r in results), "uploads": [{"vehicle_id": r.uav_id, **r.to_dict()} for r in results]})
    if not all(r.verified for r in results):
        raise typer.Exit(EXIT_FAILED)


@app.command()
def download(
    from_: Annotated[str, typer.Option("--from", help="udpout:HOST:PORT, udpin:…, tcp:…, serial:DEV:BAUD")],
    system_id: Annotated[int, typer.Option("--system-id", help="the vehicle's MAVLink system id")],
    fmt: FormatOpt = "json",
    out: OutOpt = None,
    backend: Annotated[str, typer.Option("--backend", help="pymavlink or mavsdk")] = "pymavlink",
    signing_key_file: Annotated[Path | None, typer.Option("--signing-key-file")] = None,
    timeout: Annotated[float, typer.Option("--timeout", help="seconds for the transfer; also caps the wait for a heartbeat (10 s)")] = 60.0,
) -> None:
    """Read back the mission a vehicle holds."""
    with cli_errors():
        if fmt not in FORMATS:
            raise InputError(f"--format must be one of {', '.join(FORMATS)}, got {fmt!r}")
        if not 1 <= system_id <= 255:
            raise InputError(f"--system-id must be 1..255, got {system_id}")
        if not timeout > 0:
            raise InputError(f"--timeout must be positive, got {timeout}")
        key = read_signing_key(signing_key_file) if signing_key_file is not None else None
        with _quiet_stdout():
            # the vehicle's heartbeat says its autopilot, so the file is written for it (home line, seq 0)
            mission = read_mission(
                from_, system_id, backend=backend, signing_key=key, timeout_s=timeout,  # type: ignore[arg-type]
                heartbeat_timeout_s=min(HEARTBEAT_WAIT_S, timeout),
            )
        if not mission.items:
            say(f"system {system_id} holds no mission", err=True)
        _emit(_render(mission, fmt), out)
