"""The budget is honoured whatever the input: a solve still running past budget + overrun is abandoned."""

from __future__ import annotations

import dataclasses
import threading
import time
import warnings

import pytest

from gcs_planner.assignment import PlannerOptions, plan_problem
from gcs_planner.assignment.constraints import build_instance
from gcs_planner.assignment.context import SearchContext, coarse_options_for
from gcs_planner.assignment.executor import BudgetOverrun, Cancelled, RouteEvaluator
from gcs_planner.assignment.surrogate import RouteEstimator
from gcs_planner.model import Problem, problem_from_scenario
from gcs_planner.scenario import load_scenario, parse_scenario
from gcs_planner.trajectory import TrajectoryOptions


def test_past_the_hard_deadline_no_solve_is_started_or_waited_for() -> None:
    sc = load_scenario("paper-two-uav-12-sites")
    plan = plan_problem(problem_from_scenario(sc), PlannerOptions(budget_s=1e-6, overrun_s=0.0, executor="inline"),
                        scenario=sc)
    assert plan.search["stop_reason"] == "budget"
    assert "abandoned" in plan.reason and plan.search["exact_solves"] == 0
    assert not plan.ok  # nothing was solved, so nothing is claimed


def test_an_overrun_is_a_kind_of_cancel_for_the_search() -> None:
    # the search's cancel handling (best plan so far from what was solved) covers an overrun too
    assert issubclass(BudgetOverrun, Cancelled)
    ev = RouteEvaluator(problem_from_scenario(load_scenario("paper-single-uav-5-sites")), None, hard_deadline=0.0)
    try:
        ev.evaluate([("uav1", ("1",), PlannerOptions().route_options())])
    except BudgetOverrun:
        pass
    else:  # pragma: no cover
        raise AssertionError("a solve was started past the hard deadline")
    assert ev.stats.solves == {}


class _CancelAfterPolls(threading.Event):
    """A cancel that reads as set from its ``n``-th poll on: the search polls it between solves and
    the solver once per IPOPT iteration, so a small ``n`` lands inside the first solve, on any machine."""

    def __init__(self, n: int):
        super().__init__()
        self.n, self.polls = n, 0

    def is_set(self) -> bool:
        self.polls += 1
        return self.polls >= self.n


def _one_long_route() -> tuple[Problem, PlannerOptions]:
    """One UAV through all 12 sites at K = 40: a single solve of several seconds."""
    d = load_scenario("paper-two-uav-12-sites").model_dump(mode="json")
    d["fleet"] = d["fleet"][:1]
    d["fleet"][0]["capacity"]["relief"] = 12
    d["min_demand"] = {"value": None, "fraction": 0.5}
    seq = tuple(str(i) for i in range(1, 13))
    return problem_from_scenario(parse_scenario(d)), PlannerOptions(
        executor="inline", fixed_sequences={"uav1": seq}, trajectory=TrajectoryOptions(K=40), budget_s=600
    )


def test_inline_a_cancel_stops_the_solve_in_progress() -> None:
    problem, options = _one_long_route()
    cancel = _CancelAfterPolls(6)
    plan = plan_problem(problem, options, cancel=cancel)
    assert plan.search["stop_reason"] == "cancelled" and not plan.ok, plan.reason
    assert plan.reason == "cancelled before an admissible plan was found"
    assert plan.search["exact_solves"] == 0  # the stopped solve is no answer, so it is not counted or cached
    # polled a handful of times: the solve stopped within its first iterations, not after its ~100
    assert cancel.polls <= 8, cancel.polls


def test_inline_the_hard_deadline_stops_a_solve_whatever_the_input() -> None:
    # a site at 1e308 m (the schema refuses it; a Problem built in code does not): before, the guess
    # and the solve ran without end; now the hard deadline stops them and the search says why
    sc = load_scenario("paper-two-uav-12-sites")
    problem = problem_from_scenario(sc)
    far = dataclasses.replace(problem.sites[0], xy_m=(1e308, 0.0))
    problem = dataclasses.replace(problem, sites=(far, *problem.sites[1:]))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # the surrogate's overflow on 1e308
        plan = plan_problem(problem, PlannerOptions(budget_s=0.5, overrun_s=0.5, executor="inline"))
    assert plan.search["stop_reason"] == "budget" and not plan.ok
    assert "overran the time budget by 0.5 s and was abandoned" in plan.reason, plan.reason


def test_the_search_stops_early_enough_to_leave_its_default_k_resolve_inside_the_budget() -> None:
    pb = problem_from_scenario(load_scenario("paper-two-uav-12-sites"))
    final = PlannerOptions().route_options()
    assert final.k == 12
    ev = RouteEvaluator(pb, None)
    now = time.perf_counter()
    ctx = SearchContext(
        inst=build_instance(pb), evaluator=ev, estimator=RouteEstimator(pb), final_options=final,
        coarse_options=coarse_options_for(final, 6), deadline=now + 100.0, started=now - 100.0,
    )
    # nothing solved yet: nothing to go by, the whole budget is the search's
    assert ctx.finish_reserve_s() == 0.0 and ctx.search_deadline == ctx.deadline
    ev.stats.solves[6] = 10
    ev.stats.task_cpu_s, ev.stats.wait_s = 1.0, 2.0
    ev.stats.batches = [(0.2,) * 5, (0.2,) * 5]
    # 0.1 s a coarse route x (12 / 6)² for 2 UAVs' routes and 2 more per other solution (3 in all),
    # inline (one worker), plus a batch's mean wait of 1 s
    assert ctx.finish_reserve_s() == pytest.approx(0.4 * 6 + 1.0)
    ctx.deadline = time.perf_counter() + 2.0
    assert ctx.out_of_budget  # 2 s left is less than the 3.4 s the finish needs
    ctx.deadline = time.perf_counter() + 60.0
    assert not ctx.out_of_budget
    # a short budget still searches: at most a quarter of it is kept back
    ctx.started = ctx.deadline - 2.0
    assert ctx.finish_reserve_s() == pytest.approx(0.5)
    # a search with no re-solve to follow (the GA's solves are at the default K) keeps back a batch only
    ctx.started, ctx.final_solutions = ctx.deadline - 100.0, 0
    assert ctx.finish_reserve_s() == pytest.approx(1.0)
