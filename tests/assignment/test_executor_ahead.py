"""Solves started ahead (speculation) never change what the search sees: an answer reaches the cache,
the solve counts and the statistics only when the search asks for it."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

from gcs_planner.assignment import PlannerOptions
from gcs_planner.assignment.context import coarse_options_for
from gcs_planner.assignment.executor import EvaluationStats, RouteEvaluator
from gcs_planner.model import problem_from_scenario
from gcs_planner.scenario import load_scenario

PROBLEM = problem_from_scenario(load_scenario("paper-single-uav-5-sites"))
OPTIONS = coarse_options_for(PlannerOptions(deterministic=True).route_options(), 4)
ASKED = ("uav1", ("1", "2"), OPTIONS)
LATER = ("uav1", ("3",), OPTIONS)


def test_an_answer_solved_ahead_enters_the_cache_only_when_asked_for() -> None:
    with ThreadPoolExecutor(2) as pool, RouteEvaluator(PROBLEM, pool) as ev:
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
    with ThreadPoolExecutor(2) as pool:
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


def test_the_span_of_a_batch_is_its_longest_worker() -> None:
    # each solve to the worker free first, in the order sent: 3 | 1+1+1 on two workers
    stats = EvaluationStats({}, batches=[(3.0, 1.0, 1.0, 1.0), (2.0,)])
    assert stats.span_s(1) == 8.0 and stats.span_s(2) == 5.0 and stats.span_s(4) == 5.0
    # one batch of equal solves halves on two workers; sent shortest first, its tail is longer
    assert EvaluationStats({}, batches=[(1.0, 1.0, 3.0)]).span_s(2) == 4.0


def test_only_the_workers_a_batch_leaves_idle_get_work_ahead() -> None:
    # one solve asked for: one worker of two idles (one solve ahead), none of one
    for workers, sent in ((2, 1), (1, 0)):
        with ThreadPoolExecutor(workers) as pool, RouteEvaluator(PROBLEM, pool) as ev:
            ev.evaluate([ASKED], ahead=[LATER, ("uav1", ("4",), OPTIONS)])
            assert ev.stats.prefetched == sent


class _Recording(ThreadPoolExecutor):
    """A real thread pool that notes the sequence of each solve sent to it."""

    def __init__(self) -> None:
        super().__init__(1)
        self.sent: list[tuple[str, ...]] = []

    def submit(self, fn, /, *args, **kwargs):  # type: ignore[no-untyped-def]
        self.sent.append(args[2])
        return super().submit(fn, *args, **kwargs)


def test_longest_routes_are_sent_first_and_stored_in_request_order() -> None:
    with _Recording() as pool, RouteEvaluator(PROBLEM, pool) as ev:
        ev.evaluate([LATER, ASKED])
        assert pool.sent == [("1", "2"), ("3",)]  # the two-site route first
        assert list(ev.cache) == [LATER, ASKED]


OTHER = ("uav1", ("4",), OPTIONS)


def test_a_worker_idle_behind_a_task_starts_what_the_search_asks_for_later_one_at_a_time() -> None:
    import threading

    gate, calls = threading.Event(), []

    def later() -> list:
        calls.append(len(calls))
        if len(calls) == 3:  # both started and solved: let the task end
            gate.set()
        return [LATER, OTHER]

    with ThreadPoolExecutor(2) as pool, RouteEvaluator(PROBLEM, pool) as ev:
        assert ev.task_result(ev.submit_task(gate.wait, 60.0), idle_work=later) is True
        # one worker was idle: it took LATER, then OTHER; neither is the search's until asked for
        assert len(calls) == 3 and ev.stats.prefetched == 2 and ev.cache == {} and ev.stats.solves == {}
        ev.evaluate([LATER, OTHER])
        assert ev.stats.ahead_used == 2 and ev.stats.solves == {4: 2} and list(ev.cache) == [LATER, OTHER]
    with ThreadPoolExecutor(1) as pool, RouteEvaluator(PROBLEM, pool) as ev:
        # the one worker runs the task (0.3 s): no worker is idle, nothing is started or even asked
        shut = threading.Event()
        assert ev.task_result(ev.submit_task(shut.wait, 0.3), idle_work=lambda: calls.append("no") or [LATER]) is False
        assert calls == [0, 1, 2] and ev.stats.prefetched == 0
