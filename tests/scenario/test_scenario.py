"""The scenario format: templates load, every kind of bad input is rejected with its field's path."""

from __future__ import annotations

import copy
import json
import math
from typing import Any

import pytest
import yaml
from typer.testing import CliRunner

from gcs_planner.cli import app
from gcs_planner.errors import ScenarioError
from gcs_planner.model import problem_from_scenario
from gcs_planner.scenario import (
    Scenario,
    disturbance_preset,
    load_scenario,
    parse_scenario,
    preset_names,
    template_names,
    templates_dir,
)

runner = CliRunner()


def _base() -> dict[str, Any]:
    return yaml.safe_load((templates_dir() / "paper-two-uav-12-sites.yaml").read_text())


def _problems(data: dict[str, Any]) -> list[tuple[str, str]]:
    with pytest.raises(ScenarioError) as info:
        parse_scenario(data)
    return [(p.path, p.message) for p in info.value.problems]


def _mutate(path: str, value: Any) -> dict[str, Any]:
    data = copy.deepcopy(_base())
    node: Any = data
    keys = path.split(".")
    for k in keys[:-1]:
        node = node[int(k)] if k.isdigit() else node[k]
    last = keys[-1]
    if value is _DELETE:
        del node[last]
    elif last.isdigit():
        node[int(last)] = value
    else:
        node[last] = value
    return data


_DELETE = object()


def test_every_template_loads_and_converts() -> None:
    names = template_names()
    assert {"paper-single-uav-5-sites", "paper-two-uav-12-sites", "paper-two-uav-12-sites-deterministic"} <= set(names)
    large = [n for n in names if not n.startswith("paper-")]
    assert large, "a larger realistic template must ship"
    for name in names:
        pb = problem_from_scenario(load_scenario(name))
        assert pb.sites and pb.vehicles


def test_large_template_is_large_and_windy() -> None:
    for name in template_names():
        sc = load_scenario(name)
        if name.startswith("paper-"):
            continue
        kinds = {(v.airspeed_m_s.min, v.airspeed_m_s.max, tuple(sorted(v.capacity))) for v in sc.fleet}
        assert len(sc.fleet) >= 6 and len(kinds) >= 2
        assert len(sc.sites) >= 40 and len({s.type for s in sc.sites}) >= 3
        assert sc.disturbance is not None and any(sc.disturbance.mean_m_s)
        xs = [s.x_m for s in sc.sites]
        assert max(xs) - min(xs) > 2000


def test_paper_two_uav_numbers() -> None:
    sc = load_scenario("paper-two-uav-12-sites")
    assert math.isclose(sc.required_demand(), 862.74, abs_tol=0.01)  # paper: threshold 862.74
    pb = problem_from_scenario(sc)
    assert pb.vehicle("uav2").success_rate_at("6") == pytest.approx(0.67)
    assert pb.vehicle("uav1").start_velocity_m_s[0] == pytest.approx(-10.0)
    assert pb.terminal == "state"
    det = load_scenario("paper-two-uav-12-sites-deterministic")
    assert det.disturbance is None and det.fleet[0].tangential_accel_m_s2.max == 5.0


def test_all_fifteen_paper_disturbances_are_named_and_valid() -> None:
    names = preset_names()
    assert len([n for n in names if n.startswith("paper-table4/")]) == 3
    assert len([n for n in names if n.startswith("paper-table7/")]) == 12
    for n in names:
        d = disturbance_preset(n)
        assert d.support_m_s.x.contains(d.mean_m_s[0])
    # Table 4 set 3 is Table 7 set 8 (the paper's Table 6 and Table 10 rows agree)
    assert disturbance_preset("paper-table4/3") == disturbance_preset("paper-table7/8")


def test_disturbance_can_be_swapped_by_name() -> None:
    sc = load_scenario("paper-single-uav-5-sites", disturbance="paper-table7/1")
    assert sc.disturbance is not None and sc.disturbance.mean_m_s == (0.0, 0.0)
    with pytest.raises(ScenarioError, match="unknown disturbance preset"):
        load_scenario("paper-single-uav-5-sites", disturbance="paper-table9/1")


@pytest.mark.parametrize(
    ("path", "value", "where", "says"),
    [
        ("fleet.0.airspeed_m_s", [0.0, 50.0], "fleet[0]", "must be positive"),
        ("fleet.0.airspeed_m_s", [60.0, 50.0], "fleet[0].airspeed_m_s", "below upper bound"),
        ("fleet.0.tangential_accel_m_s2", [1.0, 3.0], "fleet[0]", "min < 0 < max"),
        ("fleet.0.turn_rate_rad_s", [0.1, -0.1], "fleet[0].turn_rate_rad_s", "below upper bound"),
        ("fleet.0.start.speed_m_s", 60.0, "fleet[0]", "outside airspeed_m_s"),
        ("fleet.0.start.speed_m_s", -1.0, "fleet[0].start.speed_m_s", "greater than 0"),
        ("disturbance.covariance_m2_s", [[0.6, 0.4], [0.48, 0.6]], "disturbance", "symmetric"),
        ("disturbance.covariance_m2_s", [[0.6, 0.9], [0.9, 0.6]], "disturbance", "positive semi-definite"),
        ("disturbance.mean_m_s", [3.0, 0.0], "disturbance", "outside the support box"),
        ("violation_probability", 0.0, "violation_probability", "greater than 0"),
        ("violation_probability", 1.0, "violation_probability", "less than 1"),
        ("delivery_radius_m", 0.0, "delivery_radius_m", "greater than 0"),
        ("delivery_radius_m", float("nan"), "delivery_radius_m", "finite"),
        ("sites.3.x_m", float("inf"), "sites[3].x_m", "finite"),
        ("sites.3.type", "water", "sites[3].type", "unknown demand type"),
        ("fleet.1.capacity", {"relief": 6, "food": 2}, "fleet[1].capacity.food", "unknown demand type"),
        ("demand_types", _DELETE, "demand_types", "missing"),
        ("sites.4.id", "1", "sites", "site id '1'"),
        ("fleet.1.id", "uav1", "fleet", "UAV id 'uav1'"),
        ("fleet.1.system_id", 1, "fleet", "system_id 1"),
        ("fleet.1.capacity", {"relief": 5}, "fleet", "can serve 11 site(s) of type 'relief' but the scenario has 12"),
        ("min_demand", {"value": 1000.0}, "min_demand", "the most any assignment can fulfil"),
        ("min_demand", {"value": 1.0, "fraction": 0.5}, "min_demand", "exactly one"),
        ("fleet.0.success_rate", {"99": 0.5}, "fleet[0].success_rate.99", "no site"),
        ("fleet.0.success_rate", {"1": 1.5}, "fleet[0].success_rate.1", "less than or equal to 1"),
        ("terminal", "home", "terminal", "'position' or 'state'"),
        ("colour", "red", "colour", "unknown field"),
        ("fleet.0.start.altitude", 5, "fleet[0].start.altitude", "unknown field"),
    ],
)
def test_bad_input_names_the_field(path: str, value: Any, where: str, says: str) -> None:
    problems = _problems(_mutate(path, value))
    assert any(p.startswith(where) and says in m for p, m in problems), problems


def test_site_no_uav_can_serve() -> None:
    data = _base()
    data["demand_types"] = ["relief", "water"]
    data["sites"][0]["type"] = "water"
    problems = _problems(data)
    assert ("sites[0]", "no UAV can serve site '1' (type 'water')") in problems
    assert any("type 'water'" in m and "can serve 0" in m for _, m in problems)


def test_demand_bound_uses_best_uav_per_site() -> None:
    data = _base()
    sc = parse_scenario(data)
    best = sum(
        max(v.success_rate.get(s.id, v.success_rate_default) for v in sc.fleet) * s.value for s in sc.sites
    )
    data["min_demand"] = {"value": best - 1e-6}
    parse_scenario(data)  # the best assignment exactly reaches it: valid
    data["min_demand"] = {"value": best + 0.01}
    assert any(p == "min_demand" for p, _ in _problems(data))


def test_all_problems_are_reported_at_once() -> None:
    data = _base()
    data["sites"][0]["type"] = "water"
    data["fleet"][1]["capacity"] = {"relief": 6, "food": 1}
    paths = {p for p, _ in _problems(data)}
    assert {"sites[0].type", "fleet[1].capacity.food"} <= paths


def test_yaml_and_json_are_the_same_schema(tmp_path) -> None:
    sc = load_scenario("paper-two-uav-12-sites")
    path = tmp_path / "s.json"
    path.write_text(json.dumps(sc.model_dump(mode="json")))
    assert load_scenario(path) == sc
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(ScenarioError, match="not valid JSON"):
        load_scenario(bad)
    with pytest.raises(ScenarioError, match="no file"):
        load_scenario(tmp_path / "missing.yaml")


def test_cli_check_and_schema(tmp_path) -> None:
    ok = runner.invoke(app, ["check", "paper-two-uav-12-sites", "--json"])
    assert ok.exit_code == 0, ok.output
    summary = json.loads(ok.stdout)
    assert summary["valid"] and summary["sites"] == 12 and summary["uavs"] == ["uav1", "uav2"]
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(_mutate("fleet.0.airspeed_m_s", [60.0, 50.0])))
    res = runner.invoke(app, ["check", str(bad)])
    assert res.exit_code == 2
    assert "fleet[0].airspeed_m_s" in res.output
    schema = runner.invoke(app, ["schema"])
    assert schema.exit_code == 0
    js = json.loads(schema.stdout)
    assert js == Scenario.model_json_schema() and "fleet" in js["properties"]
