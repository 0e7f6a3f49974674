"""Physical bounds of the scenario schema: a value past any UAV is refused, naming its field."""

from __future__ import annotations

import copy

import pytest

from gcs_planner.errors import ScenarioError
from gcs_planner.scenario import load_scenario, parse_scenario

BASE = load_scenario("paper-two-uav-12-sites").model_dump(mode="json")


def _set(path: list, value):
    def edit(d: dict) -> None:
        node = d
        for p in path[:-1]:
            node = node[p]
        node[path[-1]] = value
    return edit


CASES = [
    (["sites", 0, "x_m"], 1e308, "sites[0].x_m"),
    (["sites", 3, "y_m"], -600_000.0, "sites[3].y_m"),
    (["sites", 0, "value"], 1e12, "sites[0].value"),
    (["fleet", 0, "start", "x_m"], 1e9, "fleet[0].start.x_m"),
    (["fleet", 0, "start", "speed_m_s"], 1e6, "fleet[0].start.speed_m_s"),
    (["fleet", 0, "start", "heading_rad"], 1e6, "fleet[0].start.heading_rad"),
    (["fleet", 1, "airspeed_m_s"], [10.0, 1e6], "fleet[1].airspeed_m_s"),
    (["fleet", 0, "tangential_accel_m_s2"], [-1e4, 3.0], "fleet[0].tangential_accel_m_s2"),
    (["fleet", 0, "turn_rate_rad_s"], [-100.0, 100.0], "fleet[0].turn_rate_rad_s"),
    (["fleet", 0, "max_duration_s"], 1e12, "fleet[0].max_duration_s"),
    (["fleet", 0, "cruise_alt_m"], 1e7, "fleet[0].cruise_alt_m"),
    (["delivery_radius_m"], 1e9, "delivery_radius_m"),
    (["disturbance", "mean_m_s"], [500.0, 0.0], "disturbance.mean_m_s[0]"),
    (["disturbance", "support_m_s", "x"], [-1e6, 1e6], "disturbance.support_m_s.x"),
    (["disturbance", "covariance_m2_s"], [[1e9, 0.0], [0.0, 1.0]], "disturbance.covariance_m2_s[0][0]"),
    (["disturbance", "correlation_time_s"], 1e9, "disturbance.correlation_time_s"),
]


@pytest.mark.parametrize(("path", "value", "field"), CASES, ids=[c[2] for c in CASES])
def test_a_value_past_the_physical_bound_is_refused_naming_the_field(path, value, field) -> None:
    d = copy.deepcopy(BASE)
    _set(path, value)(d)
    with pytest.raises(ScenarioError) as info:
        parse_scenario(d)
    paths = [p.path for p in info.value.problems]
    assert field in paths, paths


def test_a_huge_capacity_is_refused() -> None:
    d = copy.deepcopy(BASE)
    kind = next(iter(d["fleet"][0]["capacity"]))
    d["fleet"][0]["capacity"][kind] = 10**40
    with pytest.raises(ScenarioError) as info:
        parse_scenario(d)
    assert f"fleet[0].capacity.{kind}" in [p.path for p in info.value.problems]


def test_every_shipped_template_is_within_the_bounds() -> None:
    from gcs_planner.scenario import template_names

    for name in template_names():
        load_scenario(name)
