"""Plan → MAVLink mission items per UAV, and the files ground stations open (QGC .plan, WPL)."""

from gcs_planner.mission._build import (
    DeliveryNote,
    Mission,
    MissionOptions,
    build_mission,
    check_mission,
    heading_from_north_deg,
)
from gcs_planner.mission._files import from_qgc_plan, from_wpl, to_qgc_plan, to_wpl
from gcs_planner.mission._items import MissionItem, first_mismatch

__all__ = [
    "DeliveryNote",
    "Mission",
    "MissionItem",
    "MissionOptions",
    "build_mission",
    "check_mission",
    "first_mismatch",
    "from_qgc_plan",
    "from_wpl",
    "heading_from_north_deg",
    "to_qgc_plan",
    "to_wpl",
]
