"""``python -m sim SCENARIO.yaml``: emulated vehicles for a scenario, without the planner."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from sim.config import NAVIGATIONS, parse_fault_spec
from sim.errors import EmulatorError
from sim.runner import build_emulator, run_until_stopped
from sim.scenario import setup_from_scenario_file

app = typer.Typer(add_completion=False, pretty_exceptions_enable=False)


@app.command()
def main(
    scenario: Annotated[Path, typer.Argument(help="scenario YAML/JSON with a written-out disturbance")],
    listen: Annotated[str, typer.Option(help="first vehicle's port; the others take the next ones")] = "udp:127.0.0.1:14550",
    gcs: Annotated[str | None, typer.Option(help="also push every stream to udpout:HOST:PORT")] = None,
    speedup: Annotated[float, typer.Option(help="simulated seconds per wall-clock second")] = 1.0,
    seed: Annotated[int, typer.Option(help="seed of wind, noise and faults")] = 0,
    navigation: Annotated[str, typer.Option(help="gnss or dead-reckoning")] = "gnss",
    gnss_noise_m: Annotated[float, typer.Option(help="GNSS position noise, 1 sigma per axis (m)")] = 0.0,
    faults: Annotated[str | None, typer.Option(help="e.g. 'up:drop=0.05;down:drop=0.05,types=MISSION_ACK;nack=0.1'")] = None,
    signing_key: Annotated[str | None, typer.Option(help="MAVLink 2 signing key, 64 hex digits; unsigned input is ignored")] = None,
    log_dir: Annotated[Path | None, typer.Option(help="write each vehicle's flight log here as <id>.json on exit")] = None,
    duration: Annotated[float | None, typer.Option(help="stop after this many wall-clock seconds")] = None,
) -> None:
    """Start one emulated vehicle per UAV of the scenario and print where each one listens."""
    try:
        if navigation not in NAVIGATIONS:
            raise typer.BadParameter(f"navigation must be one of {', '.join(NAVIGATIONS)}")
        setup = setup_from_scenario_file(scenario)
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
        run_until_stopped(emu, duration_s=duration, announce=lambda s: typer.echo(s, err=False))
    except EmulatorError as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(2) from None


if __name__ == "__main__":
    app()
