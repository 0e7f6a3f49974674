"""Run emulated vehicles as their own process (shared by ``python -m sim`` and ``gcs-plan emulate``)."""

from __future__ import annotations

import signal
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from sim.config import FaultConfig, Navigation, NavigationConfig, parse_inject_spec
from sim.emulator import Emulator
from sim.errors import EmulatorConfigError
from sim.scenario import EmulatorSetup


def parse_endpoint(text: str, *, prefixes: tuple[str, ...]) -> tuple[str, int]:
    """``udp:HOST:PORT`` / ``udpout:HOST:PORT`` → (host, port)."""
    scheme, _, rest = text.partition(":")
    host, _, port = rest.rpartition(":")
    if scheme not in prefixes or not host or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise EmulatorConfigError(f"expected {'|'.join(prefixes)}:HOST:PORT, got {text!r}")
    return host, int(port)


def build_emulator(
    setup: EmulatorSetup,
    *,
    listen: str = "udp:127.0.0.1:14550",
    gcs: str | None = None,
    speedup: float = 1.0,
    seed: int = 0,
    navigation: Navigation = "gnss",
    gnss_noise_m: float = 0.0,
    faults: FaultConfig | None = None,
    signing_key_hex: str | None = None,
    log_dir: Path | None = None,
    inject: Sequence[str] = (),
) -> Emulator:
    host, port = parse_endpoint(listen, prefixes=("udp", "udpin"))
    key = None
    if signing_key_hex is not None:
        try:
            key = bytes.fromhex(signing_key_hex)
        except ValueError:
            raise EmulatorConfigError("the signing key must be 64 hexadecimal digits (32 bytes)") from None
        if len(key) != 32:
            raise EmulatorConfigError(f"the signing key must be 32 bytes (64 hex digits), got {len(key)} bytes")
    if not speedup > 0:
        raise EmulatorConfigError(f"speedup must be positive, got {speedup}")
    return Emulator(
        list(setup.vehicles),
        wind=setup.wind,
        origin=setup.origin,
        listen_host=host,
        base_port=port,
        gcs=parse_endpoint(gcs, prefixes=("udpout", "udp")) if gcs else None,
        speedup=speedup,
        seed=seed,
        navigation=NavigationConfig(mode=navigation, gnss_noise_m=gnss_noise_m),
        faults=faults,
        signing_key=key,
        log_dir=log_dir,
        events=[parse_inject_spec(e) for e in inject],
    )


def run_until_stopped(emu: Emulator, *, duration_s: float | None, announce: Callable[[str], None]) -> None:
    """Start, print where each vehicle listens, run until Ctrl-C / SIGTERM or ``duration_s`` (wall clock)."""
    stop = threading.Event()

    def _on_signal(signum: int, frame: object) -> None:
        stop.set()

    old = {s: signal.signal(s, _on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    emu.start()
    try:
        for v in emu.vehicles:
            host, port = v.endpoint
            announce(f"{v.id}: system id {v.system_id}, {v.config.autopilot}, listening on udp:{host}:{port} "
                     f"(connect with udpout:{host}:{port})")
        deadline = None if duration_s is None else time.monotonic() + duration_s
        while not stop.is_set() and (deadline is None or time.monotonic() < deadline):
            stop.wait(0.2)
    finally:
        emu.stop()
        for s, h in old.items():
            signal.signal(s, h)
    for v in emu.vehicles:
        done = v.deliveries
        announce(f"{v.id}: {len(done)} deliveries" + "".join(
            f"\n  item {x.release_seq}: miss {x.miss_distance_m:.1f} m (radius {x.acceptance_radius_m:.1f} m)" for x in done
        ))
