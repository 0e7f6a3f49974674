"""The emulator's command-line options, once, for both commands that start it: ``python -m sim`` and
``gcs-plan emulate`` (which adds template names, wind presets and a signing-key file).

The option types carry their help; :func:`emulator_from_options` turns the raw values into an
:class:`~sim.emulator.Emulator`, so a new option is added here and in the two signatures only.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Annotated

import typer

from sim.config import NAVIGATIONS, parse_fault_spec
from sim.emulator import Emulator
from sim.errors import EmulatorConfigError
from sim.runner import build_emulator
from sim.scenario import EmulatorSetup

DEFAULT_LISTEN = "udp:127.0.0.1:14550"

ListenOpt = Annotated[str, typer.Option(help="first vehicle's port; the others take the next ones")]
GcsOpt = Annotated[str | None, typer.Option(help="also push every stream to udpout:HOST:PORT")]
SpeedupOpt = Annotated[float, typer.Option(help="simulated seconds per wall-clock second")]
SeedOpt = Annotated[int, typer.Option(help="seed of wind, noise and faults")]
NavigationOpt = Annotated[str, typer.Option(help="gnss or dead-reckoning")]
GnssNoiseOpt = Annotated[float, typer.Option(help="GNSS position noise, 1 sigma per axis (m)")]
FaultsOpt = Annotated[
    str | None, typer.Option(help="e.g. 'up:drop=0.05;down:drop=0.05,types=MISSION_ACK;nack=0.1'")
]
LogDirOpt = Annotated[Path | None, typer.Option(help="write each vehicle's flight log here as <id>.json on exit")]
InjectOpt = Annotated[
    list[str] | None,
    typer.Option(help="a scheduled event at mission seconds, repeatable: uav-loss:uav2@30, link-cut:uav1@12, wind-shift:mean=3,-2@20"),
]
DurationOpt = Annotated[float | None, typer.Option(help="stop after this many wall-clock seconds")]


def emulator_from_options(
    setup: EmulatorSetup,
    *,
    listen: str,
    gcs: str | None,
    speedup: float,
    seed: int,
    navigation: str,
    gnss_noise_m: float,
    faults: str | None,
    signing_key_hex: str | None,
    log_dir: Path | None,
    inject: Sequence[str] = (),
) -> Emulator:
    """The emulator the command-line values describe.

    Raises
    ------
    EmulatorConfigError
        An unknown navigation mode, a malformed fault spec, event, endpoint or signing key, a speed-up ≤ 0.
    """
    if navigation not in NAVIGATIONS:
        raise EmulatorConfigError(f"--navigation must be one of {', '.join(NAVIGATIONS)}, got {navigation!r}")
    return build_emulator(
        setup,
        listen=listen,
        gcs=gcs,
        speedup=speedup,
        seed=seed,
        navigation=navigation,  # type: ignore[arg-type]
        gnss_noise_m=gnss_noise_m,
        faults=parse_fault_spec(faults) if faults else None,
        signing_key_hex=signing_key_hex,
        log_dir=log_dir,
        inject=inject,
    )
