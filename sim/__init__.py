"""sim: a MAVLink vehicle emulator that flies uploaded missions in stochastic wind.

It stands alone (it never imports the planner) and speaks only MAVLink 2 over UDP::

    from sim import Emulator, VehicleConfig, WindConfig
    with Emulator([VehicleConfig("uav1", system_id=1)], wind=WindConfig(), speedup=50.0) as emu:
        host, port = emu.endpoints["uav1"]   # a client connects with udpout:host:port
        ...
        emu.vehicle("uav1").flight_log["deliveries"]
"""

from sim.config import (
    FaultConfig,
    LinkFaults,
    NavigationConfig,
    Origin,
    Rates,
    ScheduledEvent,
    VehicleConfig,
    WindConfig,
    parse_inject_spec,
)
from sim.emulator import Emulator
from sim.errors import EmulatorConfigError, EmulatorError, EmulatorStateError
from sim.flight import Delivery, FlightEvent, PositionSample
from sim.scenario import EmulatorSetup, setup_from_scenario, setup_from_scenario_file
from sim.sensors import SensorNoise
from sim.vehicle import EmulatedVehicle

__all__ = [
    "Delivery",
    "EmulatedVehicle",
    "Emulator",
    "EmulatorConfigError",
    "EmulatorError",
    "EmulatorSetup",
    "EmulatorStateError",
    "FaultConfig",
    "FlightEvent",
    "LinkFaults",
    "NavigationConfig",
    "Origin",
    "PositionSample",
    "Rates",
    "ScheduledEvent",
    "SensorNoise",
    "VehicleConfig",
    "WindConfig",
    "parse_inject_spec",
    "setup_from_scenario",
    "setup_from_scenario_file",
]
