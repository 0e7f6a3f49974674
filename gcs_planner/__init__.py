"""gcs-planner: distributionally robust multi-UAV relief delivery planning, put on vehicles over MAVLink."""

from gcs_planner.errors import GcsPlannerError, ScenarioError
from gcs_planner.model import Disturbance, Problem, Site, Vehicle, problem_from_scenario
from gcs_planner.scenario import load_scenario, parse_scenario

__version__ = "0.1.0"

__all__ = [
    "Disturbance",
    "GcsPlannerError",
    "Problem",
    "ScenarioError",
    "Site",
    "Vehicle",
    "load_scenario",
    "parse_scenario",
    "problem_from_scenario",
]
