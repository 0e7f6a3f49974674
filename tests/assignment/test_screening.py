"""The screened search: neighbours scored from the routes they change, and solved only when promising."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs_planner.assignment import BilevelSettings, PlannerOptions, build_instance, plan_problem
from gcs_planner.assignment.constraints import assignment_problems
from gcs_planner.assignment.search import (
    Neighbourhood,
    random_assignment,
    scored_changes,
    solution_key,
    with_changes,
)
from gcs_planner.assignment.surrogate import RouteEstimator
from gcs_planner.model import problem_from_scenario
from gcs_planner.scenario import parse_scenario
from gcs_planner.trajectory.unicycle import SUBSTEP_RUNGS, _substep_rung

DATA = json.loads((Path(__file__).parent / "data" / "optima.json").read_text(encoding="utf-8"))["instances"]


@settings(max_examples=12, deadline=None)
@given(st.sampled_from(DATA), st.integers(0, 10_000))
def test_a_neighbour_scored_from_its_changed_routes_equals_the_whole_solution_score(entry, seed):
    # the stored instances: capacities, capability limits and demand rules that bind
    pb = problem_from_scenario(parse_scenario(entry["scenario"]))
    inst = build_instance(pb)
    est = RouteEstimator(pb)

    def cost(m: int, seq: tuple[str, ...]) -> float:
        return est.estimate(inst.vehicle_ids[m], seq)

    routes = random_assignment(inst, np.random.default_rng(seed))
    nb = Neighbourhood(inst)
    seen = 0
    for key, admissible, change in scored_changes(inst, routes, cost, nb):
        move = with_changes(routes, change)
        whole = solution_key(inst, move, cost)
        assert key[0] == whole[0] or abs(key[0] - whole[0]) < 1e-9
        assert abs(key[1] - whole[1]) <= 1e-9 * max(1.0, whole[1]) and abs(key[2] - whole[2]) <= 1e-6 * max(1.0, whole[2])
        assert admissible == (not assignment_problems(inst, move)), move
        seen += 1
    assert seen == sum(1 for _ in nb.moves(routes))
    # only the makespan UAV's moves can shorten the makespan: those are what critical_only keeps
    times = [cost(m, r) for m, r in enumerate(routes)]
    critical = max(range(len(routes)), key=lambda m: times[m])
    kept = [with_changes(routes, change) for _, _, change in scored_changes(inst, routes, cost, nb, critical_only=True)]
    assert all(move[critical] != routes[critical] for move in kept)
    assert len(kept) == sum(1 for move in nb.moves(routes) if move[critical] != routes[critical])


@given(st.integers(-5, 40))
def test_substeps_take_the_least_rung_that_is_enough(needed):
    rung = _substep_rung(needed)
    assert rung in SUBSTEP_RUNGS
    assert rung >= min(max(needed, 1), SUBSTEP_RUNGS[-1])
    assert all(r < needed for r in SUBSTEP_RUNGS if r < rung)


def test_screening_solves_fewer_routes_and_finds_the_same_optimum():
    # the cheapest stored instance with a proven optimum: the screened search must not lose it
    entry = min(DATA, key=lambda e: (len(e["scenario"]["sites"]) * len(e["scenario"]["fleet"]), e["seed"]))
    sc = parse_scenario(entry["scenario"])
    pb = problem_from_scenario(sc)
    plans = {}
    for name, bl in (
        ("unscreened", BilevelSettings(exhaustive_limit=0, screen_tol=None, first_screen_tol=None, final_gap=None, redraws=0)),
        ("screened", BilevelSettings(exhaustive_limit=0)),
    ):
        plans[name] = plan_problem(pb, PlannerOptions(executor="inline", bilevel=bl), scenario=sc)
    for plan in plans.values():
        assert plan.ok, plan.reason
        assert plan.makespan_s <= entry["optimum_makespan_s"] * 1.005
    solves = {k: p.search["coarse_solves"] + p.search["exact_solves"] for k, p in plans.items()}
    assert solves["screened"] < solves["unscreened"], solves


def test_seeding_without_random_starts_solves_fewer_routes_and_finds_the_same_optimum():
    # the cheapest stored instance: the baseline's three random starts add seeds the coarse K solves
    # (9 coarse solves against 6), and dropping them must not lose the proven optimum
    entry = min(DATA, key=lambda e: (len(e["scenario"]["sites"]) * len(e["scenario"]["fleet"]), e["seed"]))
    sc = parse_scenario(entry["scenario"])
    pb = problem_from_scenario(sc)
    plans = {
        restarts: plan_problem(pb, PlannerOptions(executor="inline", bilevel=BilevelSettings(exhaustive_limit=0, restarts=restarts)), scenario=sc)
        for restarts in (3, BilevelSettings().restarts)
    }
    for plan in plans.values():
        assert plan.ok, plan.reason
        assert plan.makespan_s <= entry["optimum_makespan_s"] * 1.005
    assert BilevelSettings().restarts == 0
    assert plans[0].search["coarse_solves"] < plans[3].search["coarse_solves"], {k: p.search for k, p in plans.items()}
