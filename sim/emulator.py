"""Several emulated vehicles at once, each on its own UDP port with its own system id."""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path

import numpy as np

from sim.config import (
    FaultConfig,
    Navigation,
    NavigationConfig,
    Origin,
    Rates,
    ScheduledEvent,
    VehicleConfig,
    WindConfig,
)
from sim.errors import EmulatorConfigError, EmulatorStateError
from sim.sensors import SensorNoise
from sim.vehicle import EmulatedVehicle


class Emulator:
    """Start, reach and stop a fleet of emulated vehicles.

    ``base_port`` 0 gives every vehicle a free port; otherwise vehicle *i* listens on ``base_port + i``.
    ``seed`` makes every wind, noise and fault draw reproducible (one independent stream per vehicle).
    ``faults`` is one :class:`FaultConfig` for all vehicles or a mapping vehicle id → config.
    ``log_dir``: where each vehicle's flight log is written as ``<id>.json`` on :meth:`stop`.
    ``events``: scheduled events (:class:`ScheduledEvent`), each at its vehicle's mission time; one
    without a vehicle (a wind shift) happens to every vehicle.
    """

    def __init__(
        self,
        vehicles: Sequence[VehicleConfig],
        *,
        wind: WindConfig | None = None,
        origin: Origin | None = None,
        listen_host: str = "127.0.0.1",
        base_port: int = 0,
        gcs: tuple[str, int] | None = None,
        speedup: float = 1.0,
        step_s: float = 0.05,
        seed: int = 0,
        navigation: Navigation | NavigationConfig = "gnss",
        faults: FaultConfig | Mapping[str, FaultConfig] | None = None,
        signing_key: bytes | None = None,
        signing_required: bool = True,
        rates: Rates | None = None,
        log_dir: str | Path | None = None,
        events: Sequence[ScheduledEvent] = (),
        sensor_noise: SensorNoise | None = None,
    ):
        if not vehicles:
            raise EmulatorConfigError("an emulator needs at least one vehicle")
        ids = [v.id for v in vehicles]
        sysids = [str(v.system_id) for v in vehicles]
        for what, values in (("id", ids), ("system_id", sysids)):
            dup = sorted({x for x in values if values.count(x) > 1})
            if dup:
                raise EmulatorConfigError(f"vehicle {what}s must be unique; repeated: {', '.join(dup)}")
        if not 0 <= base_port <= 65535 - len(vehicles):
            raise EmulatorConfigError(f"base_port must be 0 (free ports) or 1..{65535 - len(vehicles)}, got {base_port}")
        nav = navigation if isinstance(navigation, NavigationConfig) else NavigationConfig(mode=navigation)
        if isinstance(faults, Mapping):
            unknown = sorted(set(faults) - set(ids))
            if unknown:
                raise EmulatorConfigError(f"faults name unknown vehicles: {', '.join(unknown)}")
        seeds = np.random.SeedSequence(seed).spawn(len(vehicles))
        self._vehicles: dict[str, EmulatedVehicle] = {}
        for i, (cfg, ss) in enumerate(zip(vehicles, seeds, strict=True)):
            f = faults.get(cfg.id) if isinstance(faults, Mapping) else faults
            self._vehicles[cfg.id] = EmulatedVehicle(
                cfg,
                origin=origin if origin is not None else Origin(0.0, 0.0, 0.0),
                wind=wind,
                navigation=nav,
                faults=f,
                listen=(listen_host, base_port + i if base_port else 0),
                gcs=gcs,
                speedup=speedup,
                step_s=step_s,
                seed=ss,
                signing_key=signing_key,
                signing_required=signing_required,
                rates=rates,
                log_path=Path(log_dir) / f"{cfg.id}.json" if log_dir is not None else None,
                sensor_noise=sensor_noise,
            )
        self._started = False
        self.inject(*events)

    def inject(self, *events: ScheduledEvent) -> None:
        """Schedule events (mission time of each vehicle); raises for a vehicle the emulator lacks."""
        for ev in events:
            if ev.vehicle_id is not None and ev.vehicle_id not in self._vehicles:
                raise EmulatorConfigError(
                    f"event {ev.kind} names vehicle {ev.vehicle_id!r}; vehicles: {', '.join(self._vehicles)}"
                )
            for vid, v in self._vehicles.items():
                if ev.vehicle_id in (None, vid):
                    v.schedule([ev])

    def start(self) -> Emulator:
        started: list[EmulatedVehicle] = []
        try:
            for v in self._vehicles.values():
                v.start()
                started.append(v)
        except Exception:
            for v in started:
                v.stop()
            raise
        self._started = True
        return self

    def stop(self) -> None:
        for v in self._vehicles.values():
            v.stop()
        self._started = False

    def __enter__(self) -> Emulator:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    @property
    def endpoints(self) -> dict[str, tuple[str, int]]:
        if not self._started:
            raise EmulatorStateError("the emulator is not started")
        return {vid: v.endpoint for vid, v in self._vehicles.items()}

    def vehicle(self, vehicle_id: str) -> EmulatedVehicle:
        try:
            return self._vehicles[str(vehicle_id)]
        except KeyError:
            raise EmulatorStateError(
                f"no emulated vehicle {vehicle_id!r}; vehicles: {', '.join(self._vehicles)}"
            ) from None

    @property
    def vehicles(self) -> list[EmulatedVehicle]:
        return list(self._vehicles.values())

    def __iter__(self) -> Iterator[EmulatedVehicle]:
        return iter(self._vehicles.values())
