"""Putting missions on vehicles: upload, download and verify over pymavlink or MAVSDK; telemetry.

Only :mod:`gcs_planner.link._pymavlink` imports pymavlink and only :mod:`gcs_planner.link._mavsdk`
imports mavsdk.
"""

from gcs_planner.link._api import (
    BACKENDS,
    UploadResult,
    UploadStatus,
    UploadTarget,
    download_mission,
    read_mission,
    upload_mission,
    upload_plan,
    vehicle_autopilot,
    vehicle_profile,
)
from gcs_planner.link._connection import Connection, parse_connection, read_signing_key
from gcs_planner.link._monitor import (
    VEHICLE_COMMANDS,
    CommandResult,
    VehicleEvent,
    VehicleMonitor,
    VehicleState,
    run_vehicle_command,
)
from gcs_planner.link._protocol import Timeouts
from gcs_planner.link._telemetry import record_wind_telemetry

__all__ = [
    "BACKENDS",
    "VEHICLE_COMMANDS",
    "CommandResult",
    "VehicleEvent",
    "VehicleMonitor",
    "VehicleState",
    "Connection",
    "Timeouts",
    "UploadResult",
    "UploadStatus",
    "UploadTarget",
    "download_mission",
    "read_mission",
    "record_wind_telemetry",
    "upload_plan",
    "vehicle_profile",
    "parse_connection",
    "read_signing_key",
    "run_vehicle_command",
    "upload_mission",
    "vehicle_autopilot",
]
