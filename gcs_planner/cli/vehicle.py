"""`gcs-plan vehicle COMMAND`: arm, start, set the current item, RTL or abort one vehicle."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape

from gcs_planner.cli._app import EXIT_FAILED, app, cli_errors, print_json, say
from gcs_planner.errors import InputError, LinkError
from gcs_planner.link import (
    VEHICLE_COMMANDS,
    VehicleMonitor,
    parse_connection,
    read_signing_key,
    run_vehicle_command,
)

HEARTBEAT_WAIT_S = 10.0


@app.command()
def vehicle(
    command: Annotated[str, typer.Argument(help=f"one of {', '.join(VEHICLE_COMMANDS)}")],
    to: Annotated[str, typer.Option("--to", help="udpout:HOST:PORT, udpin:…, tcp:…, serial:DEV:BAUD")],
    system_id: Annotated[int, typer.Option("--system-id", help="the vehicle's MAVLink system id")] = 1,
    seq: Annotated[int | None, typer.Option("--seq", help="mission item for set-current")] = None,
    signing_key_file: Annotated[Path | None, typer.Option("--signing-key-file", help="MAVLink 2 signing key")] = None,
    timeout: Annotated[float, typer.Option("--timeout", help="seconds to wait for the vehicle's heartbeat")] = HEARTBEAT_WAIT_S,
    as_json: Annotated[bool, typer.Option("--json")] = False,
) -> None:
    """Command one vehicle, in its own autopilot's terms (exit 0 accepted, 1 refused or no link, 2 bad input).

    start = AUTO + MISSION_START from the first item (arm first); abort = hold where it is (LOITER);
    rtl = MAV_CMD_NAV_RETURN_TO_LAUNCH.
    """
    with cli_errors():
        if command not in VEHICLE_COMMANDS:
            raise InputError(f"COMMAND must be one of {', '.join(VEHICLE_COMMANDS)}, got {command!r}")
        if command == "set-current" and seq is None:
            raise InputError("set-current needs --seq N")
        if not 1 <= system_id <= 255:
            raise InputError(f"--system-id must be 1..255, got {system_id}")
        if not timeout > 0:
            raise InputError(f"--timeout must be positive, got {timeout}")
        conn = parse_connection(to)
        key = read_signing_key(signing_key_file) if signing_key_file is not None else None
    outcome: dict[str, object] = {"command": command, "connection": str(conn), "system_id": system_id}
    try:
        with VehicleMonitor(conn, system_id, signing_key=key, heartbeat_timeout_s=timeout) as mon:
            result = run_vehicle_command(mon, command, seq)
            outcome.update(accepted=True, result=result.name, profile=mon.profile.name, mode=mon.mode_name())
    except LinkError as exc:  # refused (the vehicle's COMMAND_ACK), or no heartbeat
        outcome.update(accepted=False, reason=str(exc))
    if as_json:
        print_json(outcome)
    elif outcome["accepted"]:
        what = f"{command} on system {system_id} at {conn} ({outcome['profile']}, now {outcome['mode']})"
        say(f"[bold green]ACCEPTED[/] {escape(what)}")
    else:
        what = f"{command} on system {system_id} at {conn}: {outcome['reason']}"
        say(f"[bold red]FAILED[/] {escape(what)}", err=True)
    if not outcome["accepted"]:
        raise typer.Exit(EXIT_FAILED)
