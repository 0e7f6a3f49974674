"""Scenario format (pydantic, the edge) and its conversion to the numerical core's problem."""

from gcs_planner.scenario.loader import (
    load_scenario,
    parse_scenario,
    parse_scenario_text,
    problems_from_validation,
    template_names,
    templates_dir,
)
from gcs_planner.scenario.presets import preset_names
from gcs_planner.scenario.schema import DisturbanceSpec, Scenario, SiteSpec, VehicleSpec, disturbance_preset

__all__ = [
    "DisturbanceSpec",
    "Scenario",
    "SiteSpec",
    "VehicleSpec",
    "disturbance_preset",
    "load_scenario",
    "parse_scenario",
    "parse_scenario_text",
    "preset_names",
    "problems_from_validation",
    "template_names",
    "templates_dir",
]
