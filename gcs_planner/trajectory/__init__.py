"""Lower level: minimum-time robust trajectories for one UAV and one site sequence."""

from gcs_planner.trajectory.result import Arrival, RouteResult, RouteStatus, SolverStats, StepGrid, Trajectory

__all__ = ["Arrival", "RouteResult", "RouteStatus", "SolverStats", "StepGrid", "Trajectory"]
