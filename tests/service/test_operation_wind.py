"""An operation's wind over REST: 409 before any estimate, then the estimate, the set in force and the verdict."""

from __future__ import annotations

import time
from dataclasses import replace

from sim import Rates, setup_from_scenario

from .conftest import READ_KEY
from .test_fleet import _register, _wait
from .test_operations import _events, small_plan  # noqa: F401 (the module's plan fixture)


def test_operation_wind_over_rest(service, client, emulator_factory, small_plan):  # noqa: F811
    setup = setup_from_scenario(small_plan["scenario"])
    w = setup.wind  # the vehicles fly a steady 3.6 m/s more than the plan was made for
    shifted = replace(w, mean_m_s=(3.0, -2.0), support_lo_m_s=(w.support_lo_m_s[0] + 3, w.support_lo_m_s[1] - 2),
                      support_hi_m_s=(w.support_hi_m_s[0] + 3, w.support_hi_m_s[1] - 2))
    emu = emulator_factory(list(setup.vehicles), wind=shifted, origin=setup.origin, speedup=8.0, seed=2,
                           rates=Rates(position_hz=16.0))
    vehicles = _register(client, emu)
    for v in vehicles.values():
        _wait(lambda v=v: client.get(f"/api/vehicles/{v['id']}").json()["link"].get("alive"), 20, "heartbeats")
    r = client.post("/api/scenarios", json=small_plan["scenario"])
    r = client.post("/api/plans", json=small_plan, params={"scenario_id": r.json()["id"]})
    pid = r.json()["id"]
    bad = client.post("/api/operations", json={"plan_id": pid, "options": {"wind": {"window_s": 10, "min_window_s": 20}}})
    assert bad.status_code == 422 and "min_window_s" in bad.text, bad.text
    options = {"lost_after_s": 2.5, "budget_s": 3.0, "wind": {"window_s": 120, "confidence": 0.95}}
    r = client.post("/api/operations", json={"plan_id": pid, "options": options})
    assert r.status_code == 201, r.text
    oid = r.json()["id"]

    with service.client(key=READ_KEY) as reader:
        early = reader.get(f"/api/operations/{oid}/wind")  # on the ground: nothing to estimate yet
        assert early.status_code == 409 and "no wind estimate for operation" in early.json()["detail"], early.text
        with service.client(key=False) as anonymous:
            assert anonymous.get(f"/api/operations/{oid}/wind").status_code == 401
        assert reader.get("/api/operations/nope/wind").status_code == 404
        deadline = time.monotonic() + 40
        while (got := reader.get(f"/api/operations/{oid}/wind")).status_code == 409 and time.monotonic() < deadline:
            time.sleep(0.3)
        assert got.status_code == 200, got.text
        body = got.json()
    est = body["estimate"]
    assert {"mean_m_s", "tau_s", "samples", "confidence", "disturbance", "verdict", "checked_against"} <= set(est)
    assert est["samples"] >= 20 and est["confidence"] == 0.95 and est["vehicle_id"] in ("uav1", "uav2")
    assert body["status"] in ("INSIDE", "OUTSIDE", "NO_ESTIMATE") and body["reason"]
    assert est["verdict"]["status"] in ("INSIDE", "OUTSIDE") and est["verdict"]["reason"]

    # the shift replans once; the trigger on the stream carries the verdict
    seen = _events(service, oid, lambda n, d: n == "trigger" and d["data"]["kind"] == "WIND_ESTIMATE", 60)
    trig = seen[-1][1]["data"]
    assert trig["kind"] == "WIND_ESTIMATE" and trig["detail"]["status"] == "OUTSIDE", trig
    assert "mean wind" in trig["reason"] and trig["detail"]["planned"]["mean_m_s"] == [0.0, 0.0]
    done = _events(service, oid, lambda n, d: False, 90, after=seen[-1][1]["seq"])
    assert done[-1][0] == "done"
    # ended: answered from the stored state; the disturbance in force is the estimate's set
    after = client.get(f"/api/operations/{oid}/wind").json()
    assert after["planned"] == trig["detail"]["new"] and after["wind_triggers"] == 1, after
    assert any(n == "replan" and "WIND_ESTIMATE" in d["data"]["reason"] for n, d in done), [n for n, _ in done]
    snap = client.get(f"/api/operations/{oid}").json()
    assert snap["wind"]["planned"] == after["planned"] and snap["wind"]["estimate"] == after["estimate"]
