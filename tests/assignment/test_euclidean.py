import numpy as np
import pytest

from gcs_planner.assignment import build_instance
from gcs_planner.assignment.euclidean import EuclideanCost, euclidean_assignment
from gcs_planner.model import problem_from_scenario
from gcs_planner.scenario import load_scenario, parse_scenario


def _paper_without_demand_rule():
    sc = load_scenario("paper-two-uav-12-sites-deterministic")
    d = sc.model_dump(mode="json")
    d.pop("min_demand")
    return problem_from_scenario(parse_scenario(d))


def test_euclidean_baseline_finds_the_papers_split_and_lengths():
    # Table 13: [1..6] / [7..12], straight-line lengths 2633.65 m and 2617.07 m (§5.2.1 has no demand rule)
    inst = build_instance(_paper_without_demand_rule())
    routes = euclidean_assignment(inst, np.random.default_rng(0))
    assert [sorted(r, key=int) for r in routes] == [list("123456"), ["7", "8", "9", "10", "11", "12"]]
    cost = EuclideanCost(inst)
    assert sorted(cost.length_m(m, r) for m, r in enumerate(routes)) == pytest.approx([2617.07, 2633.65], abs=0.01)


def test_euclidean_baseline_respects_the_demand_rule_when_present():
    pb = problem_from_scenario(load_scenario("paper-two-uav-12-sites"))
    inst = build_instance(pb)
    routes = euclidean_assignment(inst, np.random.default_rng(0))
    from gcs_planner.assignment import assignment_problems

    assert assignment_problems(inst, routes) == []
