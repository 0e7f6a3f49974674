"""POST /api/plans recomputes every summary figure and the status from the routes and the stored
scenario, and refuses a file that lies (each lie below was accepted before, and /check said ok)."""

from __future__ import annotations

import copy

import httpx
import pytest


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
