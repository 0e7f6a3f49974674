"""Perturbations as tasks (BilevelSettings.parallel_kicks, at scale): several in flight,
taken in in the order started, so the plan is the same on any executor and any number of workers."""

from __future__ import annotations

import threading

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

from .conftest import IN_FLIGHT, assert_same_plan, eighteen_sites, in_flight_options


@pytest.mark.slow
def test_kicks_in_flight_give_the_inline_plan_on_a_pool_and_honour_every_constraint():
    sc, pb = eighteen_sites()
    inline = plan_problem(pb, in_flight_options(executor="inline"), scenario=sc)
    assert inline.ok, inline.reason
    assert inline.search["stop_reason"] == "stalled" and inline.search["perturbations"] >= IN_FLIGHT.kicks
    assert not assignment_problems(build_instance(pb), tuple(v.sequence for v in inline.vehicles))
    pool = new_local_pool(2)
    try:
        on_pool = plan_problem(pb, in_flight_options(executor=pool), scenario=sc)
    finally:
        stop_pool(pool)
    assert_same_plan(on_pool, inline)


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

    plan = plan_problem(pb, in_flight_options(executor="inline"), scenario=sc, progress=progress, cancel=cancel)
    assert cancel.is_set()
    # no default-K solution exists yet while the kicks run: the best so far is the coarse best, as solved
    assert plan.search["stop_reason"] == "cancelled", plan.search
    assert plan.status is PlanStatus.FEASIBLE and "coarse K = 6 (not yet re-solved at K = 12)" in plan.reason, plan.reason
    assert plan.search["plan_k"] == 6 and plan.search["exact_solves"] == 0
    assert plan.makespan_s == pytest.approx(plan.search["coarse_history"][-1]["makespan_s"])
    assert not assignment_problems(build_instance(pb), tuple(v.sequence for v in plan.vehicles))
    assert all(v.route.ok and v.route.trajectory is not None for v in plan.vehicles)
