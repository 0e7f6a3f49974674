"""Perturbations as tasks (BilevelSettings.parallel_kicks, at scale): several in flight,
taken in in the order started, so the plan is the same on any executor and any number of workers."""

from __future__ import annotations

import math
import threading

import numpy as np
import pytest

from gcs_planner.assignment import (
    BilevelSettings,
    PlannerOptions,
    assignment_problems,
    build_instance,
    plan_problem,
)
from gcs_planner.assignment.executor import new_local_pool, stop_pool
from gcs_planner.plan import PlanStatus

from .conftest import build, scenario_dict, vehicle

# exhaustive search off; small batches and seed pool, so the iterated local search runs several kicks;
# in flight from 17 free sites (the default waits for 64)
SETTINGS = BilevelSettings(exhaustive_limit=0, batch_size=4, pool=3, kicks=4, parallel_kicks=3, parallel_kicks_sites=17)


def eighteen_sites():
    """18 sites on three rings around three depots' reach: a granular neighbourhood (> 16 free sites)."""
    rng = np.random.default_rng(7)
    angles = rng.uniform(0.0, 2.0 * math.pi, 18)
    radii = rng.uniform(600.0, 2200.0, 18)
    sites = [(f"s{i:02d}", float(r * math.cos(a)), float(r * math.sin(a))) for i, (a, r) in enumerate(zip(angles, radii, strict=True))]
    fleet = [
        vehicle("u1", 1, 0.0, 0.0, capacity={"relief": 7}),
        vehicle("u2", 2, 400.0, 0.0, heading=1.5707963, capacity={"relief": 7}),
        vehicle("u3", 3, 0.0, 400.0, heading=3.14159265, capacity={"relief": 7}),
    ]
    return build(scenario_dict(sites, fleet))


def _options(**extra) -> PlannerOptions:
    return PlannerOptions(deterministic=True, bilevel=SETTINGS, seed=1, budget_s=600, **extra)


def _same(a, b) -> None:
    assert [v.sequence for v in a.vehicles] == [v.sequence for v in b.vehicles]
    assert a.makespan_s == b.makespan_s
    for key in ("coarse_solves", "exact_solves", "perturbations", "rounds", "stop_reason"):
        assert a.search[key] == b.search[key], key


@pytest.mark.slow
def test_kicks_in_flight_give_the_inline_plan_on_a_pool_and_honour_every_constraint():
    sc, pb = eighteen_sites()
    inline = plan_problem(pb, _options(executor="inline"), scenario=sc)
    assert inline.ok, inline.reason
    assert inline.search["stop_reason"] == "stalled" and inline.search["perturbations"] >= SETTINGS.kicks
    assert not assignment_problems(build_instance(pb), tuple(v.sequence for v in inline.vehicles))
    pool = new_local_pool(2)
    try:
        on_pool = plan_problem(pb, _options(executor=pool), scenario=sc)
    finally:
        stop_pool(pool)
    _same(on_pool, inline)


@pytest.mark.slow
def test_one_kick_after_another_is_still_the_baseline_and_plans_within_the_constraints():
    sc, pb = eighteen_sites()
    one = plan_problem(pb, PlannerOptions(deterministic=True, bilevel=BilevelSettings(
        exhaustive_limit=0, batch_size=4, pool=3, kicks=4, parallel_kicks=1), seed=1, budget_s=600, executor="inline"), scenario=sc)
    assert one.ok and one.search["stop_reason"] == "stalled"
    assert not assignment_problems(build_instance(pb), tuple(v.sequence for v in one.vehicles))


def test_a_cancel_while_kicks_run_inline_ends_the_search():
    sc, pb = eighteen_sites()
    cancel = threading.Event()

    def progress(event) -> None:
        if event.message.startswith("perturbation"):
            cancel.set()  # the next kick's first solve sees it

    plan = plan_problem(pb, _options(executor="inline"), scenario=sc, progress=progress, cancel=cancel)
    assert cancel.is_set()
    # no default-K solution exists yet while the kicks run: nothing to hand back as the best so far
    assert plan.search["stop_reason"] == "cancelled", plan.search
    assert plan.status is PlanStatus.INFEASIBLE and plan.reason == "cancelled before an admissible plan was found"
