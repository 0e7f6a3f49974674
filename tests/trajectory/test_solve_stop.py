"""A solve in progress stops when its thread's stop condition says so (IPOPT's intermediate callback)."""

from __future__ import annotations

import threading

from gcs_planner.trajectory import RouteStatus, TrajectoryOptions, plan_route, stop_solves_when

FIVE = ["1", "2", "3", "4", "5"]


class _StopAfter:
    """A stop condition that answers "stop" from its ``n``-th question on, counting the questions."""

    def __init__(self, n: int):
        self.n, self.asked = n, 0

    def __call__(self) -> str | None:
        self.asked += 1
        return "asked to stop" if self.asked >= self.n else None


def test_a_solve_stops_at_the_iteration_it_is_asked_to(fx) -> None:
    pb = fx.template("paper-single-uav-5-sites")
    opts = TrajectoryOptions(K=8)
    full = plan_route(pb, "uav1", FIVE, opts)
    assert full.ok and sum(full.solver.iterations) > 10, full.solver
    stop = _StopAfter(4)
    with stop_solves_when(stop):
        cut = plan_route(pb, "uav1", FIVE, opts)
    assert cut.status is RouteStatus.TIME_LIMIT and not cut.ok
    assert "nominal stage: stopped during the solve: User_Requested_Stop (asked to stop)" in cut.reason, cut.reason
    # asked once before the start, then once per iteration: stopped at the third, no other start tried
    assert cut.solver.iterations == (2,) and cut.solver.starts == 1, cut.solver
    assert stop.asked == 4
    # the condition is gone after the block
    assert plan_route(pb, "uav1", FIVE, opts).solver.iterations == full.solver.iterations


def test_a_stop_condition_belongs_to_its_own_thread(fx) -> None:
    pb = fx.template("paper-single-uav-5-sites")
    opts = TrajectoryOptions(K=8)
    other: list = []
    with stop_solves_when(lambda: "stop everything"):
        t = threading.Thread(target=lambda: other.append(plan_route(pb, "uav1", FIVE, opts)))
        t.start()
        t.join()
        mine = plan_route(pb, "uav1", FIVE, opts)
    assert other[0].ok, other[0].reason
    assert mine.status is RouteStatus.TIME_LIMIT and mine.solver.iterations == (0,) and mine.solver.starts == 0, mine.solver
