"""pytest fixtures for flying against emulated vehicles in-process.

Enable in a conftest with ``pytest_plugins = ["sim.pytest_plugin"]``; then::

    def test_upload(emulator_factory):
        emu = emulator_factory([VehicleConfig("uav1", system_id=1)], speedup=50.0)
        host, port = emu.endpoints["uav1"]

Every emulator made by the factory is started on free ports and stopped at the end of the test.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from typing import Any

import pytest

from sim.config import Origin, VehicleConfig
from sim.emulator import Emulator

DEFAULT_ORIGIN = Origin(34.25, 108.95, 400.0)

EmulatorFactory = Callable[..., Emulator]


def default_vehicles(n: int = 1) -> list[VehicleConfig]:
    return [VehicleConfig(f"uav{i + 1}", system_id=i + 1, start_xy_m=(0.0, 200.0 * i)) for i in range(n)]


@pytest.fixture
def emulator_factory() -> Iterator[EmulatorFactory]:
    made: list[Emulator] = []

    def make(vehicles: Sequence[VehicleConfig] | int | None = None, **kwargs: Any) -> Emulator:
        if vehicles is None or isinstance(vehicles, int):
            vehicles = default_vehicles(vehicles or 1)
        kwargs.setdefault("origin", DEFAULT_ORIGIN)
        kwargs.setdefault("base_port", 0)
        emu = Emulator(list(vehicles), **kwargs)
        emu.start()
        made.append(emu)
        return emu

    yield make
    for emu in made:
        emu.stop()


@pytest.fixture
def emulator(emulator_factory: EmulatorFactory) -> Emulator:
    """One default vehicle (uav1, system id 1) at speed-up 50."""
    return emulator_factory(speedup=50.0)
