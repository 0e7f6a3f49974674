"""``python -m sim SCENARIO.yaml``: emulated vehicles for a scenario, without the planner."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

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
from sim.errors import EmulatorError
from sim.runner import run_until_stopped
from sim.scenario import setup_from_scenario_file

app = typer.Typer(add_completion=False, pretty_exceptions_enable=False)


@app.command()
def main(
    scenario: Annotated[Path, typer.Argument(help="scenario YAML/JSON with a written-out disturbance")],
    listen: ListenOpt = DEFAULT_LISTEN,
    gcs: GcsOpt = None,
    speedup: SpeedupOpt = 1.0,
    seed: SeedOpt = 0,
    navigation: NavigationOpt = "gnss",
    gnss_noise_m: GnssNoiseOpt = 0.0,
    faults: FaultsOpt = None,
    signing_key: Annotated[str | None, typer.Option(help="MAVLink 2 signing key, 64 hex digits; unsigned input is ignored")] = None,
    log_dir: LogDirOpt = None,
    inject: InjectOpt = None,
    duration: DurationOpt = None,
) -> None:
    """Start one emulated vehicle per UAV of the scenario and print where each one listens."""
    try:
        setup = setup_from_scenario_file(scenario)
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
        run_until_stopped(emu, duration_s=duration, announce=lambda s: typer.echo(s, err=False))
    except EmulatorError as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(2) from None


if __name__ == "__main__":
    app()
