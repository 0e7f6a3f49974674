"""A margin model's proof assumptions hold on the route planned with it.

The ``independent`` margin is valid only when every step of the grid is at most its ``step_s``
(assumption A3 of gcs_planner.margins.independent); a route planned with it must keep its steps that
short or say why it cannot.
"""

from __future__ import annotations

import numpy as np

from gcs_planner.trajectory import TrajectoryOptions, plan_route

PAPER_SEQ = ["1", "2", "3", "4", "5"]


def _independent(k: int, step_s: float) -> TrajectoryOptions:
    return TrajectoryOptions(K=k, margin_method="independent", margin_options=(("step_s", step_s),))


def test_independent_margin_route_keeps_every_step_within_step_s(five_sites):
    # At K = 12 the unconstrained optimum has steps of about 4.1 s on this route; 4 s must bind.
    step_s = 4.0
    r = plan_route(five_sites, "uav1", PAPER_SEQ, _independent(12, step_s))
    assert r.ok, r.reason
    assert r.steps is not None
    assert float(np.max(np.diff(r.steps.node_t_s))) <= step_s * (1 + 1e-6)


def test_step_s_no_grid_can_meet_is_a_status_naming_it(five_sites):
    # K = 4 steps of at most 2 s give 8 s per segment: far too short for legs of ~50 s.
    r = plan_route(five_sites, "uav1", PAPER_SEQ, _independent(4, 2.0))
    assert not r.ok
    assert "step_s = 2" in r.reason and "raise K or step_s" in r.reason


def test_other_margin_methods_leave_the_step_free():
    assert TrajectoryOptions().max_step_s is None
    assert TrajectoryOptions(deterministic=True, margin_method="independent").max_step_s is None
    assert TrajectoryOptions(margin_method="independent").max_step_s == 5.0
