"""problem_from_scenario and its inverse scenario_dict_from_problem (model.py) undo each other."""

from __future__ import annotations

import dataclasses

import pytest

from gcs_planner.model import Disturbance, problem_from_scenario, scenario_dict_from_problem
from gcs_planner.scenario import load_scenario, parse_scenario, template_names


@pytest.mark.parametrize("name", template_names())
def test_every_template_survives_the_round_trip(name):
    problem = problem_from_scenario(load_scenario(name))
    assert problem_from_scenario(parse_scenario(scenario_dict_from_problem(problem))) == problem


def test_a_problem_made_in_code_gets_a_valid_scenario():
    base = problem_from_scenario(load_scenario("paper-single-uav-5-sites"))
    calm = dataclasses.replace(base, disturbance=Disturbance.calm(), _site_index={})
    d = scenario_dict_from_problem(calm)
    assert "disturbance" not in d  # calm is written as no disturbance
    assert problem_from_scenario(parse_scenario(d)) == calm
