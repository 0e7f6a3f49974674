"""The budget is honoured whatever the input: a solve still running past budget + overrun is abandoned."""

from __future__ import annotations

from gcs_planner.assignment import PlannerOptions, plan_problem
from gcs_planner.assignment.executor import BudgetOverrun, Cancelled, RouteEvaluator
from gcs_planner.model import problem_from_scenario
from gcs_planner.scenario import load_scenario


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
