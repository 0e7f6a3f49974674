"""Lower level: minimum-time robust trajectories for one UAV and one site sequence."""

from gcs_planner.trajectory._casadi import StopCondition, deadline_or_cancel, stop_solves_when
from gcs_planner.trajectory.check import check_route
from gcs_planner.trajectory.flat import limit_excess
from gcs_planner.trajectory.options import DEFAULT_K, TRANSCRIPTIONS, TrajectoryOptions
from gcs_planner.trajectory.result import Arrival, RouteResult, RouteStatus, SolverStats, StepGrid, Trajectory
from gcs_planner.trajectory.route import RoutePlanner, plan_route

__all__ = [
    "DEFAULT_K",
    "Arrival",
    "RoutePlanner",
    "RouteResult",
    "RouteStatus",
    "SolverStats",
    "StepGrid",
    "StopCondition",
    "TRANSCRIPTIONS",
    "Trajectory",
    "TrajectoryOptions",
    "check_route",
    "deadline_or_cancel",
    "limit_excess",
    "plan_route",
    "stop_solves_when",
]
