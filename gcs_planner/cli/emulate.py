"""`gcs-plan emulate`: emulated vehicles for a scenario, as their own process."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape

from gcs_planner.cli._app import app, cli_errors, say
from gcs_planner.errors import InputError
from gcs_planner.link import read_signing_key
from gcs_planner.scenario import load_scenario


@app.command()
def emulate(
    scenario: Annotated[str, typer.Argument(help="scenario file (YAML/JSON) or template name")],
    listen: Annotated[str, typer.Option(help="first vehicle's port; the others take the next ones")] = "udp:127.0.0.1:14550",
    gcs: Annotated[str | None, typer.Option(help="also push every stream to udpout:HOST:PORT")] = None,
    speedup: Annotated[float, typer.Option(help="simulated seconds per wall-clock second")] = 1.0,
    seed: Annotated[int, typer.Option(help="seed of wind, noise and faults")] = 0,
    navigation: Annotated[str, typer.Option(help="gnss or dead-reckoning")] = "gnss",
    gnss_noise_m: Annotated[float, typer.Option(help="GNSS position noise, 1 sigma per axis (m)")] = 0.0,
    faults: Annotated[str | None, typer.Option(help="e.g. 'up:drop=0.05;down:drop=0.05,types=MISSION_ACK;nack=0.1'")] = None,
    signing_key: Annotated[
        str | None, typer.Option(help="MAVLink 2 signing key, 64 hex digits (visible in the process list: prefer --signing-key-file)")
    ] = None,
    signing_key_file: Annotated[
        Path | None, typer.Option(help="file holding the MAVLink 2 signing key (32 raw bytes or 64 hex digits)")
    ] = None,
    disturbance: Annotated[str | None, typer.Option(help="replace the wind with a preset, e.g. paper-table7/8")] = None,
    log_dir: Annotated[Path | None, typer.Option(help="write each vehicle's flight log here as <id>.json on exit")] = None,
    duration: Annotated[float | None, typer.Option(help="stop after this many wall-clock seconds")] = None,
) -> None:
    """Start one emulated vehicle per UAV (consecutive ports, own system ids) and fly what is uploaded."""
    from sim import EmulatorError
    from sim.config import NAVIGATIONS, parse_fault_spec
    from sim.runner import build_emulator, run_until_stopped
    from sim.scenario import setup_from_scenario

    with cli_errors():
        sc = load_scenario(scenario, disturbance=disturbance)
        if signing_key is not None and signing_key_file is not None:
            raise InputError("give --signing-key or --signing-key-file, not both")
        if signing_key_file is not None:
            signing_key = read_signing_key(signing_key_file).hex()
        if navigation not in NAVIGATIONS:
            raise InputError(f"--navigation must be one of {', '.join(NAVIGATIONS)}, got {navigation!r}")
        try:
            # the scenario is validated and its preset resolved here; sim gets plain data
            setup = setup_from_scenario(sc.model_dump(mode="json"))
            emu = build_emulator(
                setup,
                listen=listen,
                gcs=gcs,
                speedup=speedup,
                seed=seed,
                navigation=navigation,  # type: ignore[arg-type]
                gnss_noise_m=gnss_noise_m,
                faults=parse_fault_spec(faults) if faults else None,
                signing_key_hex=signing_key,
                log_dir=log_dir,
            )
        except EmulatorError as exc:
            raise InputError(str(exc)) from exc
    with cli_errors():
        try:
            run_until_stopped(
                emu, duration_s=duration, announce=lambda s: say(escape(s))
            )
        except EmulatorError as exc:
            # a vehicle could not bind its --listen port (taken, or not an address of this machine)
            raise InputError(f"{exc}; choose another --listen address or port") from exc
