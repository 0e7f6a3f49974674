"""The first turn of a replanned route: the turn-rate reserve on a start in flight (no sockets).

The case is the live benchmark's: the paper's two-UAV template with spare capacity, uav2 lost, uav1
replanned at 55 s of its mission to take over sites 4, 5 and 12. Its new route starts on its way
home and turns at once; planned at the full 0.1 rad/s, the emulated vehicle (which joins it a
little off its planned heading) never catches up and releases all three beyond ε (61, 72, 94 m
without gusts). With the replanner's default reserve on the first segment it lands all three.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from gcs_planner.errors import InputError
from gcs_planner.model import problem_from_scenario
from gcs_planner.operation import ReplanOptions
from gcs_planner.operation.switch_trial import SwitchFlight, fly_switch
from gcs_planner.plan import Plan, PlanStatus, VehiclePlan
from gcs_planner.scenario import load_scenario, parse_scenario
from gcs_planner.trajectory import TrajectoryOptions, plan_route

OMEGA_MAX = 0.1  # the template's turn-rate limit, rad/s


@pytest.fixture(scope="module")
def uav1_plan() -> Plan:
    sc = load_scenario("paper-two-uav-12-sites").model_dump(mode="json")
    sc.pop("min_demand", None)
    for v in sc["fleet"]:
        v["capacity"] = {"relief": 12}
    scenario = parse_scenario(sc)
    route = plan_route(problem_from_scenario(scenario), "uav1", ("1", "2", "9", "10", "11", "6"))
    assert route.ok, route.reason
    return Plan(PlanStatus.FEASIBLE, "", route.total_time_s, 0.0, 0.0, (VehiclePlan("uav1", 1, route),),
                scenario.model_dump(mode="json"))


def _switch(plan: Plan, reserve: float) -> SwitchFlight:
    return fly_switch(plan, "uav1", orphans=("4", "5", "12"), trigger_s=55.0, gusts=False,
                      options=ReplanOptions(start_turn_reserve=reserve))


def _first_segment_turn_rate(flight: SwitchFlight) -> np.ndarray:
    route = flight.route
    tr = route.trajectory
    assert tr is not None
    t = np.asarray(tr.t_s, float)
    return np.abs(np.asarray(tr.turn_rate_rad_s, float)[t < route.arrivals[0].time_s])


def test_a_replanned_route_keeps_the_reserve_on_its_first_turn_and_lands_within_eps(uav1_plan):
    default = ReplanOptions().start_turn_reserve
    assert default > 0.0
    baseline, reserved = _switch(uav1_plan, 0.0), _switch(uav1_plan, default)
    # the premise: planned at the limit from its first second, the vehicle never catches the path
    assert _first_segment_turn_rate(baseline).max() == pytest.approx(OMEGA_MAX, rel=1e-3)
    assert baseline.beyond_eps >= 2, baseline.releases
    # with the reserve the first segment turns at (1 − r)·ω at most, later ones still at the limit
    assert _first_segment_turn_rate(reserved).max() <= (1.0 - default) * OMEGA_MAX * (1 + 1e-6)
    assert np.abs(np.asarray(reserved.route.trajectory.turn_rate_rad_s)).max() == pytest.approx(OMEGA_MAX, rel=1e-3)
    assert reserved.beyond_eps == 0, reserved.releases
    assert reserved.worst_cross_track_m(30.0) < 0.5 * baseline.worst_cross_track_m(30.0)


@pytest.mark.parametrize(
    ("field", "value", "transcription", "needle"),
    [
        ("start_turn_reserve", 1.0, "unicycle", "start_turn_reserve is a fraction"),
        ("turn_reserve", -0.1, "unicycle", "turn_reserve is a fraction"),
        ("turn_reserve", math.nan, "unicycle", "turn_reserve is a fraction"),
        ("start_turn_reserve", 0.2, "paper-flat", "needs the unicycle transcription"),
    ],
)
def test_a_reserve_out_of_range_is_refused_by_name(uav1_plan, field, value, transcription, needle):
    options = TrajectoryOptions(transcription=transcription, **{field: value})
    with pytest.raises(InputError, match=needle):
        plan_route(uav1_plan.problem(), "uav1", ("1",), options)
