"""The heuristic search reaches the proven optimum (within 0.5 %) of small random instances.

The optima in data/optima.json were proven offline by exhaustive search in our own model
(``python bench/optima.py``: the 5–7-site ones by solving every route whose valid lower bound is
below the planner's makespan, the 8–12-site ones by branch and bound over assignments, each
entry's ``proof`` saying how). Here the search runs with its
enumeration switched off, so it is the heuristic (seeds, coarse local search, destroy-and-repair,
default-K re-solve) that has to find them. ``python bench/optima.py --check`` runs every instance
on seeds 0–3; the suite runs the cheapest instances on two seeds and the cheapest of 8 sites or
more on one.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from gcs_planner.assignment import BilevelSettings, PlannerOptions, build_instance, plan_problem
from gcs_planner.assignment.constraints import assignment_problems
from gcs_planner.assignment.executor import solve_route
from gcs_planner.model import problem_from_scenario
from gcs_planner.scenario import parse_scenario

DATA = json.loads((Path(__file__).parent / "data" / "optima.json").read_text(encoding="utf-8"))["instances"]


def _cost(e: dict) -> tuple[int, int]:
    return (len(e["scenario"]["sites"]) * len(e["scenario"]["fleet"]), e["seed"])


# The suite's share: the instances with the fewest sites × UAVs (the search's cost grows with both).
CI_SUBSET = sorted(DATA, key=_cost)[:3]
LARGE = [e for e in DATA if len(e["scenario"]["sites"]) >= 8]
# Of those, the one the search finds cheapest: the 9-site instance stalls after 6–7 s of CPU (the
# others 10–20 s; the 8-site one ran to a 300 s wall budget under load, 23–32 s of CPU).
CI_LARGE = [e for e in LARGE if e["seed"] == 2002]


def test_the_stored_set_covers_what_it_claims():
    assert len(DATA) >= 20
    assert {len(e["scenario"]["sites"]) for e in LARGE} == {8, 9, 10, 11, 12}
    fleets = {len(e["scenario"]["fleet"]) for e in DATA}
    assert fleets == {2, 3}
    assert {e["scenario"]["terminal"] for e in DATA} == {"position", "state"}
    assert all(e["scenario"].get("min_demand") for e in DATA)
    assert len({tuple(e["scenario"]["disturbance"]["mean_m_s"]) for e in DATA}) == len(DATA)
    # capability limits: some site type some UAV cannot carry, in every instance
    for e in DATA:
        types = {s["type"] for s in e["scenario"]["sites"]}
        assert any(set(v["capacity"]) < types | set(v["capacity"]) for v in e["scenario"]["fleet"])
        # the planner's makespan, where it gave the proof its first bound, is never below the optimum
        assert e["optimum_makespan_s"] <= e.get("planner_makespan_s", math.inf) + 1e-9
        assert e.get("proof", {}).get("routes_solved", e["routes_solved"]) == e["routes_solved"]


@pytest.mark.parametrize(
    ("entry", "seed"),
    [(e, s) for e in CI_SUBSET for s in (0, 1)] + [(e, 0) for e in CI_LARGE],
    ids=lambda v: f"instance-{v['seed']}" if isinstance(v, dict) else f"seed-{v}",
)
def test_heuristic_search_is_within_half_a_percent_of_the_proven_optimum(entry, seed):
    sc = parse_scenario(entry["scenario"])
    pb = problem_from_scenario(sc)
    options = PlannerOptions(executor="inline", seed=seed, bilevel=BilevelSettings(exhaustive_limit=0))
    plan = plan_problem(pb, options, scenario=sc)
    assert plan.ok, plan.reason
    assert plan.search["stop_reason"] in ("stalled", "budget") and plan.search["stop_detail"]
    assert plan.makespan_s <= entry["optimum_makespan_s"] * 1.005, (plan.makespan_s, entry["optimum_makespan_s"])


@pytest.mark.parametrize("entry", CI_LARGE, ids=lambda e: f"instance-{e['seed']}")
def test_the_stored_optimal_routes_are_admissible_and_fly_the_optimum(entry):
    sc = parse_scenario(entry["scenario"])
    pb = problem_from_scenario(sc)
    inst = build_instance(pb)
    routes = tuple(tuple(entry["optimal_routes"][v]) for v in inst.vehicle_ids)
    assert not assignment_problems(inst, routes)
    times = []
    for vid, r in zip(inst.vehicle_ids, routes, strict=True):
        if r:
            res = solve_route(pb, vid, r, PlannerOptions().route_options())
            assert res.ok, res.reason
            times.append(res.total_time_s)
    assert max(times) == pytest.approx(entry["optimum_makespan_s"], rel=1e-4)
