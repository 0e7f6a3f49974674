"""The heuristic search reaches the proven optimum (within 0.5 %) of small random instances.

The optima in data/optima.json were proven offline by exhaustive search in our own model
(``python bench/optima.py``: every route whose valid lower bound is below the planner's makespan
solved at the default K, every admissible assignment scored). Here the search runs with its
enumeration switched off, so it is the heuristic (seeds, coarse local search, destroy-and-repair,
default-K re-solve) that has to find them. ``python bench/optima.py --check`` runs every instance
on seeds 0–3; the suite runs the cheapest instances on two seeds.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from gcs_planner.assignment import BilevelSettings, PlannerOptions, plan_problem
from gcs_planner.model import problem_from_scenario
from gcs_planner.scenario import parse_scenario

DATA = json.loads((Path(__file__).parent / "data" / "optima.json").read_text(encoding="utf-8"))["instances"]
# The suite's share: the instances with the fewest sites × UAVs (the search's cost grows with both).
CI_SUBSET = sorted(DATA, key=lambda e: (len(e["scenario"]["sites"]) * len(e["scenario"]["fleet"]), e["seed"]))[:3]


def test_the_stored_set_covers_what_it_claims():
    assert len(DATA) >= 20
    fleets = {len(e["scenario"]["fleet"]) for e in DATA}
    assert fleets == {2, 3}
    assert {e["scenario"]["terminal"] for e in DATA} == {"position", "state"}
    assert all(e["scenario"].get("min_demand") for e in DATA)
    assert len({tuple(e["scenario"]["disturbance"]["mean_m_s"]) for e in DATA}) == len(DATA)
    # capability limits: some site type some UAV cannot carry, in every instance
    for e in DATA:
        types = {s["type"] for s in e["scenario"]["sites"]}
        assert any(set(v["capacity"]) < types | set(v["capacity"]) for v in e["scenario"]["fleet"])
        assert e["optimum_makespan_s"] <= e["planner_makespan_s"] + 1e-9


@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("entry", CI_SUBSET, ids=lambda e: f"instance-{e['seed']}")
def test_heuristic_search_is_within_half_a_percent_of_the_proven_optimum(entry, seed):
    sc = parse_scenario(entry["scenario"])
    pb = problem_from_scenario(sc)
    options = PlannerOptions(executor="inline", seed=seed, bilevel=BilevelSettings(exhaustive_limit=0))
    plan = plan_problem(pb, options, scenario=sc)
    assert plan.ok, plan.reason
    assert plan.search["stop_reason"] in ("stalled", "budget") and plan.search["stop_detail"]
    assert plan.makespan_s <= entry["optimum_makespan_s"] * 1.005, (plan.makespan_s, entry["optimum_makespan_s"])
