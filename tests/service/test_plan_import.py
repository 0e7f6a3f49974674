"""POST /api/plans recomputes every summary figure and the status from the routes and the stored
scenario, and refuses a file that lies (each lie below was accepted before, and /check said ok)."""

from __future__ import annotations

import copy

import httpx
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from gcs_planner.scenario import Scenario, load_scenario, parse_scenario


def _lie(plan: dict, how: str) -> dict:
    p = copy.deepcopy(plan)
    if how == "makespan 1.0":
        p["makespan_s"] = 1.0
    elif how == "makespan -5":
        p["makespan_s"] = -5.0
    elif how == "demand 9999":
        p["demand_fulfilled"] = 9999.0
    elif how == "UAV deleted, still FEASIBLE":
        p["vehicles"] = [v for v in p["vehicles"] if v["id"] != "uav2"]
    elif how == "UAV deleted from the plan's scenario too":
        p["vehicles"] = [v for v in p["vehicles"] if v["id"] != "uav2"]
        p["scenario"]["fleet"] = [v for v in p["scenario"]["fleet"] if v["id"] != "uav2"]
    elif how == "INFEASIBLE route under a FEASIBLE plan":
        p["vehicles"][0]["status"] = "INFEASIBLE"
    elif how == "margin -50":
        a = p["vehicles"][0]["arrivals"][0]
        a["radius_m"] = a["radius_m"] + a["margin_m"] + 50.0
        a["margin_m"] = -50.0
    elif how == "limits edited in the plan's scenario":
        p["scenario"]["fleet"][0]["airspeed_m_s"] = [1.0, 150.0]
    else:  # pragma: no cover
        raise AssertionError(how)
    return p


LIES = {
    "makespan 1.0": "makespan_s is 1",
    "makespan -5": "makespan_s is -5",
    "demand 9999": "demand_fulfilled is 9999",
    "UAV deleted, still FEASIBLE": "no entry for UAV uav2",
    "UAV deleted from the plan's scenario too": "invalid scenario plan.scenario",  # refused even before the comparison
    "INFEASIBLE route under a FEASIBLE plan": "uav1's route is INFEASIBLE",
    "margin -50": "margin γ = -50",
    "limits edited in the plan's scenario": "fleet[0].airspeed_m_s",
}


@pytest.mark.parametrize("how", list(LIES))
def test_a_plan_whose_summary_lies_is_refused(client: httpx.Client, two_uav_plan: dict, how: str) -> None:
    before = len(client.get("/api/plans").json())
    r = client.post("/api/plans", json=_lie(two_uav_plan, how))
    assert r.status_code == 422, (how, r.text)
    assert r.json()["error"] == "invalid_input" and LIES[how] in r.json()["detail"], r.json()["detail"]
    assert len(client.get("/api/plans").json()) == before


def test_the_honest_plan_is_stored_against_its_scenario(client: httpx.Client, two_uav_plan: dict) -> None:
    r = client.post("/api/plans", json=two_uav_plan)
    assert r.status_code == 201, r.text
    pid, sid = r.json()["id"], r.json()["scenario_id"]
    assert client.get(f"/api/plans/{pid}/check").json()["ok"] is True
    # a second import finds the same stored scenario instead of storing another copy
    assert client.post("/api/plans", json=two_uav_plan).json()["scenario_id"] == sid
    # named explicitly, a different stored scenario is what the plan is held against
    other = client.post("/api/scenarios", json=_lie(two_uav_plan, "limits edited in the plan's scenario")["scenario"])
    r = client.post("/api/plans", params={"scenario_id": other.json()["id"]}, json=two_uav_plan)
    assert r.status_code == 422 and "differs from the stored one" in r.json()["detail"]
    # an unknown scenario (not stored, not shipped) must be stored first
    renamed = copy.deepcopy(two_uav_plan)
    renamed["scenario"]["name"] = "nowhere-stored"
    r = client.post("/api/plans", json=renamed)
    assert r.status_code == 422 and "POST /api/scenarios" in r.json()["detail"]


# --- the margins γ_i, computed again from each route's record and the stored scenario --------------


def _edit_margin(plan: dict, k: int, j: int, new_margin_m: float) -> dict:
    """The plan with one margin changed and its radius ε − γ kept consistent, as a careful forger would."""
    p = copy.deepcopy(plan)
    a = p["vehicles"][k]["arrivals"][j]
    eps = a["radius_m"] + a["margin_m"]
    a["margin_m"], a["radius_m"] = new_margin_m, max(eps - new_margin_m, 0.0)
    return p


def _margin_of_another_delta(plan: dict, k: int, j: int, delta: float) -> float:
    from gcs_planner.margins import margin
    from gcs_planner.model import problem_from_scenario

    problem = problem_from_scenario(parse_scenario(plan["scenario"]))
    [t_hat] = plan["vehicles"][k]["arrivals"][j]["margin_times_s"]
    return margin(t_hat, delta, problem.disturbance)


@pytest.mark.parametrize("how", ["up 3 %", "down 3 %", "the value of δ = 0.05"])
def test_a_margin_edited_is_refused_naming_it(client: httpx.Client, two_uav_plan: dict, how: str) -> None:
    k, j = 1, 2
    old = two_uav_plan["vehicles"][k]["arrivals"][j]["margin_m"]
    new = {"up 3 %": old * 1.03, "down 3 %": old * 0.97}.get(how) or _margin_of_another_delta(two_uav_plan, k, j, 0.05)
    assert abs(new - old) > 0.1, (how, new, old)
    r = client.post("/api/plans", json=_edit_margin(two_uav_plan, k, j, new))
    assert r.status_code == 422, (how, r.text)
    assert f"vehicles[{k}].arrivals[{j}].margin_m is {new:.4f} m" in r.json()["detail"], r.json()["detail"]
    assert f"gives {old:.4f} m" in r.json()["detail"]


def test_a_margin_edited_with_its_time_is_caught_by_the_stage1_solve(client: httpx.Client, two_uav_plan: dict) -> None:
    # the record made to agree with the forged margin: γ ∝ √T, so T̂ scaled by 0.9² gives 0.9 γ
    k, j = 0, 3
    p = _edit_margin(two_uav_plan, k, j, 0.9 * two_uav_plan["vehicles"][k]["arrivals"][j]["margin_m"])
    a = p["vehicles"][k]["arrivals"][j]
    a["margin_times_s"] = [0.81 * t for t in a["margin_times_s"]]
    r = client.post("/api/plans", json=p)
    assert r.status_code == 422, r.text
    assert f"vehicles[{k}].arrivals[{j}].margin_times_s[0] is" in r.json()["detail"], r.json()["detail"]


def test_a_file_without_the_margin_record_loads_but_is_not_imported(client: httpx.Client, two_uav_plan: dict) -> None:
    from gcs_planner.plan import Plan

    old = copy.deepcopy(two_uav_plan)
    for v in old["vehicles"]:
        del v["margin_basis"]
        for a in v["arrivals"]:
            del a["margin_times_s"]
    assert Plan.from_dict(old).ok  # an old file still loads (export, check, validate read it)
    r = client.post("/api/plans", json=old)
    assert r.status_code == 422 and "vehicles[0].margin_basis" in r.json()["detail"], r.text
    assert "plan it again" in r.json()["detail"]


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(k=st.integers(0, 1), j=st.integers(0, 5), factor=st.floats(0.2, 3.0), keep_radius=st.booleans())
def test_any_margin_edit_is_found(two_uav_plan: dict, k: int, j: int, factor: float, keep_radius: bool) -> None:
    from gcs_planner.plan import Plan
    from gcs_planner.validation.audit import summary_lies

    old = two_uav_plan["vehicles"][k]["arrivals"][j]["margin_m"]
    assume(abs(factor - 1.0) > 1e-4)
    edited = copy.deepcopy(two_uav_plan) if keep_radius else _edit_margin(two_uav_plan, k, j, old * factor)
    if keep_radius:
        edited["vehicles"][k]["arrivals"][j]["margin_m"] = old * factor
    lies = summary_lies(Plan.from_dict(edited), _scenario(two_uav_plan))
    assert any(f"vehicles[{k}].arrivals[{j}].margin_m" in x for x in lies), lies


def _scenario(plan: dict) -> Scenario:
    return parse_scenario(plan["scenario"])


def test_the_untouched_plan_passes_the_margin_checks(two_uav_plan: dict) -> None:
    from gcs_planner.plan import Plan
    from gcs_planner.validation.audit import summary_lies

    plan = Plan.from_dict(two_uav_plan)
    assert all(len(a.margin_times_s) == 1 for v in plan.vehicles for a in v.route.arrivals)
    assert summary_lies(plan, _scenario(two_uav_plan)) == []


@pytest.fixture(scope="module")
def refined_plan() -> dict:
    """The two-UAV plan with the §4.3 refinement (its margins come from several solves each)."""
    from gcs_planner.assignment import PlannerOptions, plan_problem
    from gcs_planner.model import problem_from_scenario

    from .conftest import PAPER_TWO_UAV_SEQUENCES

    sc = load_scenario("paper-two-uav-12-sites")
    seqs = {k: tuple(v) for k, v in PAPER_TWO_UAV_SEQUENCES.items()}
    options = PlannerOptions(executor="inline", fixed_sequences=seqs, refine=True)
    plan = plan_problem(problem_from_scenario(sc), options, scenario=sc)
    assert plan.ok, plan.reason
    return plan.to_dict()


def test_a_refined_margin_forged_with_a_later_solve_time_is_caught(refined_plan: dict) -> None:
    import numpy as np

    from gcs_planner.model import problem_from_scenario
    from gcs_planner.plan import Plan
    from gcs_planner.trajectory.robust import margins_for, replay_margins
    from gcs_planner.validation.audit import summary_lies

    sc = _scenario(refined_plan)
    assert summary_lies(Plan.from_dict(refined_plan), sc) == []
    k, j = 0, 3
    route = Plan.from_dict(refined_plan).vehicles[k].route
    assert route.margin_basis is not None and route.margin_basis.scheme == "refine"
    rows = np.array([a.margin_times_s for a in route.arrivals]).T
    assert rows.shape[0] >= 2  # the refinement's later solves are in the record
    rows[-1, j] *= 0.8  # the last solve made to look earlier at one site, the margin made to agree
    problem = problem_from_scenario(sc)
    vehicle = problem.vehicle(route.vehicle_id)
    gammas, _ = replay_margins(
        route.margin_basis, vehicle.delivery_radius_m, rows, np.array([a.time_s for a in route.arrivals]),
        lambda t: margins_for(problem, vehicle, route.margin_method, route.margin_basis.method_options, t),
    )
    forged = _edit_margin(refined_plan, k, j, float(gammas[j]))
    forged["vehicles"][k]["arrivals"][j]["margin_times_s"] = rows[:, j].tolist()
    lies = summary_lies(Plan.from_dict(forged), sc)
    assert any(f"vehicles[{k}].arrivals[{j}].margin_times_s[{rows.shape[0] - 1}] is" in x for x in lies), lies
