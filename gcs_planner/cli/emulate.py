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
from sim import EmulatorError
from sim.cli import (
    DEFAULT_LISTEN,
    DurationOpt,
    FaultsOpt,
    GcsOpt,
    GnssNoiseOpt,
    InjectOpt,
    ListenOpt,
    LogDirOpt,
    NavigationOpt,
    SeedOpt,
    SpeedupOpt,
    emulator_from_options,
)
from sim.runner import run_until_stopped
from sim.scenario import setup_from_scenario


@app.command()
def emulate(
    scenario: Annotated[str, typer.Argument(help="scenario file (YAML/JSON) or template name")],
    listen: ListenOpt = DEFAULT_LISTEN,
    gcs: GcsOpt = None,
    speedup: SpeedupOpt = 1.0,
    seed: SeedOpt = 0,
    navigation: NavigationOpt = "gnss",
    gnss_noise_m: GnssNoiseOpt = 0.0,
    faults: FaultsOpt = None,
    signing_key: Annotated[
        str | None, typer.Option(help="MAVLink 2 signing key, 64 hex digits (visible in the process list: prefer --signing-key-file)")
    ] = None,
    signing_key_file: Annotated[
        Path | None, typer.Option(help="file holding the MAVLink 2 signing key (32 raw bytes or 64 hex digits)")
    ] = None,
    disturbance: Annotated[str | None, typer.Option(help="replace the wind with a preset, e.g. paper-table7/8")] = None,
    log_dir: LogDirOpt = None,
    inject: InjectOpt = None,
    duration: DurationOpt = None,
) -> None:
    """Start one emulated vehicle per UAV (consecutive ports, own system ids) and fly what is uploaded."""
    with cli_errors():
        sc = load_scenario(scenario, disturbance=disturbance)
        if signing_key is not None and signing_key_file is not None:
            raise InputError("give --signing-key or --signing-key-file, not both")
        if signing_key_file is not None:
            signing_key = read_signing_key(signing_key_file).hex()
        try:
            # the scenario is validated and its preset resolved here; sim gets plain data
            setup = setup_from_scenario(sc.model_dump(mode="json"))
            emu = emulator_from_options(
                setup,
                listen=listen,
                gcs=gcs,
                speedup=speedup,
                seed=seed,
                navigation=navigation,
                gnss_noise_m=gnss_noise_m,
                faults=faults,
                signing_key_hex=signing_key,
                log_dir=log_dir,
                inject=inject or (),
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
