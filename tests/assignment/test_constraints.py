import math

import pytest

from gcs_planner.assignment import (
    PlannerOptions,
    assignment_problems,
    build_instance,
    demand_bound,
    plan_problem,
)
from gcs_planner.assignment.constraints import endurance_problems
from gcs_planner.assignment.search import key_better
from gcs_planner.errors import InputError

from .conftest import build, scenario_dict, vehicle


def test_admissible_and_each_violation_is_named(two_rows):
    _, pb = two_rows
    inst = build_instance(pb)
    assert assignment_problems(inst, (("b1", "b2"), ("a1", "a2"))) == []
    probs = assignment_problems(inst, (("b1",), ("a1", "a2", "a1")))
    assert "site b2 is not served" in probs and "site a1 is served 2 times" in probs


def test_capacity_per_type_and_capability():
    sc, pb = build(
        scenario_dict(
            [("1", 0, 500), ("2", 0, 900), ("3", 500, 0)],
            [vehicle("u", 1, 0, 0, capacity={"relief": 1, "food": 1}), vehicle("v", 2, 0, 0, capacity={"relief": 3})],
            demand_types=["relief", "food"],
        )
    )
    inst = build_instance(pb)
    probs = assignment_problems(inst, (("1", "2"), ("3",)))
    assert any("above its capacity 1" in p for p in probs)


def test_demand_bound_is_the_best_assignment_by_success_rate():
    sites = [("1", 0, 500), ("2", 0, 900)]
    fleet = [
        vehicle("u", 1, 0, 0, capacity={"relief": 1}, success_rate={"1": 0.9, "2": 0.5}),
        vehicle("v", 2, 0, 0, capacity={"relief": 1}, success_rate={"1": 0.8, "2": 0.7}),
    ]
    _, pb = build(scenario_dict(sites, fleet))
    bound = demand_bound(build_instance(pb))
    # u→1, v→2 gives 9 + 7 = 16; the other way 5 + 8 = 13
    assert bound.best_demand == pytest.approx(16.0)
    assert bound.owner == {"1": 0, "2": 1}


def test_fixed_sequences_are_validated(two_rows):
    _, pb = two_rows
    with pytest.raises(InputError, match="unknown UAV"):
        build_instance(pb, {"nobody": ("a1",)})
    with pytest.raises(InputError, match="in the sequences of"):
        build_instance(pb, {"north": ("a1",), "south": ("a1",)})
    with pytest.raises(InputError, match="unknown site"):
        build_instance(pb, {"north": ("zz",)})


def test_type_lacking_capacity_is_named_without_any_solve(two_rows):
    # Fixing north to one site leaves south (capacity 4) with 3: fine; with capacity 2 it lacks one.
    d = scenario_dict(
        [("a1", 600.0, 0.0), ("a2", 1200.0, 0.0), ("b1", 600.0, 5000.0), ("b2", 1200.0, 5000.0)],
        [vehicle("north", 2, 0.0, 5000.0, capacity={"relief": 2}), vehicle("south", 1, 0.0, 0.0, capacity={"relief": 2})],
    )
    _, pb = build(d)
    plan = plan_problem(pb, PlannerOptions(executor="inline", fixed_sequences={"north": ("b1",)}))
    assert plan.status.value == "INFEASIBLE"
    assert "type 'relief' lacks capacity: 3 site(s)" in plan.reason
    assert plan.search["exact_solves"] == 0


def test_demand_out_of_reach_names_best_and_required():
    sites = [("1", 0, 500), ("2", 0, 900)]
    fleet = [vehicle("u", 1, 0, 0, success_rate_default=0.5), vehicle("v", 2, 0, 0, success_rate_default=0.9)]
    _, pb = build(scenario_dict(sites, fleet, min_demand={"value": 17.0}))
    plan = plan_problem(pb, PlannerOptions(executor="inline", fixed_sequences={"u": ("1",)}))
    assert not plan.ok
    assert "best demand reachable under the capacities is 14.00, below V_min = 17.00" in plan.reason


def test_endurance_and_lexicographic_order(two_rows):
    _, pb = two_rows
    inst = build_instance(pb)
    assert endurance_problems(inst, [10.0, 20.0]) == []
    # the search's one comparator: (violation, makespan, Σ t_m)
    assert key_better((0.0, 10.0, 15.0), (0.0, 10.0, 18.0))
    assert not key_better((0.0, 10.0, 18.0), (0.0, 10.0, 15.0))
    assert key_better((0.0, 9.0, 30.0), (0.0, 10.0, 15.0))
    assert not key_better((0.0, math.inf, 0.0), (0.0, 10.0, 15.0))
    assert key_better((0.0, 99.0, 99.0), (1.0, 10.0, 15.0))  # admissible first
