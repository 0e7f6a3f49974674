"""Solves started ahead (speculation) never change what the search sees: an answer reaches the cache,
the solve counts and the statistics only when the search asks for it."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

from gcs_planner.assignment import PlannerOptions
from gcs_planner.assignment.context import coarse_options_for
from gcs_planner.assignment.executor import RouteEvaluator
from gcs_planner.model import problem_from_scenario
from gcs_planner.scenario import load_scenario

PROBLEM = problem_from_scenario(load_scenario("paper-single-uav-5-sites"))
OPTIONS = coarse_options_for(PlannerOptions(deterministic=True).route_options(), 4)
ASKED = ("uav1", ("1", "2"), OPTIONS)
LATER = ("uav1", ("3",), OPTIONS)


def test_an_answer_solved_ahead_enters_the_cache_only_when_asked_for() -> None:
    with ThreadPoolExecutor(1) as pool, RouteEvaluator(PROBLEM, pool) as ev:
        [first] = ev.evaluate([ASKED], ahead=[LATER, ASKED])
        assert list(ev.cache) == [ASKED] and ev.stats.solves == {4: 1}
        assert ev.stats.prefetched == 1 and len(ev.stats.batches) == 1  # ASKED was not sent twice
        [later] = ev.evaluate([LATER])
        assert ev.stats.ahead_used == 1 and ev.stats.solves == {4: 2} and list(ev.cache) == [ASKED, LATER]
    inline = RouteEvaluator(PROBLEM, None)
    again = inline.evaluate([ASKED, LATER])  # the same answers as solved in order, in this thread
    assert [(r.total_time_s, r.arrivals) for r in again] == [(r.total_time_s, r.arrivals) for r in (first, later)]
    inline.evaluate([ASKED], ahead=[LATER])
    assert inline.stats.prefetched == 0  # inline, nothing runs ahead


def test_what_the_search_did_not_ask_for_is_never_counted() -> None:
    with ThreadPoolExecutor(1) as pool:
        with RouteEvaluator(PROBLEM, pool) as ev:
            ev.evaluate([ASKED], ahead=[LATER])
        assert list(ev.cache) == [ASKED] and ev.stats.solves == {4: 1} and ev.stats.ahead_used == 0
        assert ev.stats.task_cpu_s == sum(ev.stats.batches[0]) > 0


def test_a_prefetched_route_is_solved_once_and_counted_when_asked_for() -> None:
    with ThreadPoolExecutor(1) as pool, RouteEvaluator(PROBLEM, pool) as ev:
        ev.prefetch([LATER, LATER])
        assert ev.cache == {} and ev.stats.solves == {} and ev.stats.prefetched == 1
        ev.evaluate([ASKED, LATER])
        assert ev.stats.ahead_used == 1 and ev.stats.solves == {4: 2} and list(ev.cache) == [ASKED, LATER]
