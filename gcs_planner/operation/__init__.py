"""Live operations: fly a plan, watch every vehicle, replan and re-upload in flight when reality departs.

- :mod:`.state`: what the operation knows per UAV (telemetry, progress, deliveries, capacity, endurance);
- :mod:`.triggers`: why it replans (UAV lost, delivery missed, sites, wind, operator), each with a reason;
- :mod:`.replan`: the residual problem from the UAVs' current states, planned by the ordinary planner;
- :mod:`.requests`: the operator's requests as data (stored before they are answered, taken once);
- :mod:`.live`: the loop over real MAVLink links that ties them together.
"""

from gcs_planner.operation.events import EventKind, OperationEvent
from gcs_planner.operation.live import Operation, OperationOptions, VehicleLink
from gcs_planner.operation.replan import (
    ReplanOptions,
    ReplanResult,
    ReplanStatus,
    ResidualInput,
    UavStart,
    deviation_time_s,
    replan,
    residual_problem,
)
from gcs_planner.operation.requests import OperatorRequest, RequestKind
from gcs_planner.operation.state import (
    ActiveRoute,
    Delivery,
    ReleaseJudgement,
    UavPhase,
    UavState,
    judge_release,
)
from gcs_planner.operation.triggers import Trigger, TriggerKind, uav_lost_reason

__all__ = [
    "ActiveRoute",
    "Delivery",
    "EventKind",
    "Operation",
    "OperationEvent",
    "OperationOptions",
    "OperatorRequest",
    "ReleaseJudgement",
    "ReplanOptions",
    "ReplanResult",
    "ReplanStatus",
    "RequestKind",
    "ResidualInput",
    "Trigger",
    "TriggerKind",
    "UavPhase",
    "UavStart",
    "UavState",
    "VehicleLink",
    "deviation_time_s",
    "judge_release",
    "replan",
    "residual_problem",
    "uav_lost_reason",
]
