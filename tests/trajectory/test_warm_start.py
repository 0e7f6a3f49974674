"""Later stages start from the previous stage's multipliers: fewer iterations, the same route."""

from __future__ import annotations

import pytest

from gcs_planner.trajectory import TrajectoryOptions, plan_route


@pytest.mark.parametrize("refine", [False, True])
def test_warm_multipliers_reach_the_cold_route_in_fewer_iterations(fx, refine):
    pb = fx.template("paper-two-uav-12-sites")
    seq = ["1", "8", "9", "10", "5", "6"]
    warm = plan_route(pb, "uav1", seq, TrajectoryOptions(K=6, refine=refine))
    cold = plan_route(pb, "uav1", seq, TrajectoryOptions(K=6, refine=refine, warm_multipliers=False))
    assert warm.ok and cold.ok, (warm.reason, cold.reason)
    assert warm.total_time_s == pytest.approx(cold.total_time_s, rel=1e-4)
    # the nominal stage is cold in both; every later stage is the one the multipliers start
    assert warm.solver.iterations[0] == cold.solver.iterations[0]
    assert sum(warm.solver.iterations[1:]) < 0.8 * sum(cold.solver.iterations[1:])
