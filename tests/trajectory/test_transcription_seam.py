"""The transcription seam: every named transcription implements one interface the two-stage method uses."""

from __future__ import annotations

import numpy as np
import pytest

from gcs_planner.trajectory import TRANSCRIPTIONS, RouteStatus, TrajectoryOptions, plan_route
from gcs_planner.trajectory.robust import Solved, StageLog, solve_route
from gcs_planner.trajectory.route import TRANSCRIPTION_CLASSES, route_spec, step_limit_finding
from gcs_planner.trajectory.transcription import Transcription


def test_every_transcription_name_has_one_implementation():
    assert tuple(TRANSCRIPTION_CLASSES) == TRANSCRIPTIONS
    for name, cls in TRANSCRIPTION_CLASSES.items():
        assert issubclass(cls, Transcription) and cls.name == name


@pytest.mark.parametrize("transcription", TRANSCRIPTIONS)
def test_the_two_stage_method_reads_arrival_times_the_result_reports(fx, transcription):
    pb = fx.make_problem([(1500.0, 0.0), (1500.0, 1500.0)], disturbance=fx.paper_wind())
    opts = TrajectoryOptions(K=6, transcription=transcription)
    tr = TRANSCRIPTION_CLASSES[transcription](route_spec(pb, "uav1", ["1", "2"], opts))
    log = StageLog()
    solved = solve_route(tr, log)
    assert isinstance(solved, Solved), solved
    assert log.stages == ["nominal", "robust"] and log.starts >= 2
    result = tr.result(
        solved.w,
        solved.gammas_m,
        solved.fallback,
        solved.notes,
        {"vehicle_id": "uav1", "sequence": ("1", "2")},
        log.stats(6),
    )
    assert result.ok, result.reason
    times = tr.arrival_times(solved.w)
    assert np.allclose(times, [a.time_s for a in result.arrivals])
    # robust radii: ε − γ(T̂) with γ growing along the route
    assert all(a.radius_m < pb.vehicles[0].delivery_radius_m for a in result.arrivals)
    assert result.arrivals[0].margin_m < result.arrivals[1].margin_m
    assert np.isclose(result.total_time_s, float(np.sum(tr.segment_times(solved.w))))


def test_a_solution_the_checker_refuses_is_check_failed_not_solver_failed(fx):
    # a check tolerance of 1e-9 flags the bounds IPOPT meets only to its own tolerance
    pb = fx.template("paper-single-uav-5-sites")
    r = plan_route(pb, "uav1", ["1", "2"], TrajectoryOptions(deterministic=True, K=6, check_rel_tol=1e-9))
    assert r.status == RouteStatus.CHECK_FAILED and not r.ok
    assert r.reason.startswith("solution failed the independent check: ") and r.solver.iterations


def test_a_grid_longer_than_the_margin_step_is_named_step_bound_exceeded():
    opts = TrajectoryOptions(margin_method="independent", margin_options=(("step_s", 2.0),))
    assert step_limit_finding(opts, np.array([0.0, 1.0, 3.0])) == ""
    found = step_limit_finding(opts, np.array([0.0, 1.0, 3.5]))
    assert "longest step is 2.500 s" in found and "step_s = 2 s" in found
    assert step_limit_finding(TrajectoryOptions(), np.array([0.0, 100.0])) == ""
    assert RouteStatus.STEP_BOUND_EXCEEDED.ok is False and RouteStatus.CHECK_FAILED.ok is False
