"""GET /api/vehicles/{id}/wind: a watched vehicle's current wind estimate from its live telemetry."""

from __future__ import annotations

import time

from gcs_planner.scenario.schema import DisturbanceSpec
from sim import Rates, setup_from_scenario


def _wait(pred, timeout_s: float, what: str):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if pred():
            return
        time.sleep(0.1)
    raise AssertionError(f"timed out waiting for {what}")


def test_a_flying_vehicle_has_a_wind_estimate_and_a_parked_one_says_why_not(client, emulator_factory, two_uav_plan):
    setup = setup_from_scenario(two_uav_plan["scenario"])
    emu = emulator_factory(list(setup.vehicles), wind=setup.wind, origin=setup.origin, speedup=25.0, navigation="gnss",
                           seed=3, rates=Rates(position_hz=25.0))
    for uav, (host, port) in emu.endpoints.items():
        r = client.post("/api/vehicles", json={"name": uav, "connection": f"udpout:{host}:{port}",
                                               "system_id": emu.vehicle(uav).config.system_id})
        assert r.status_code == 201, r.text
        if uav == "uav1":
            vid = r.json()["id"]
    _wait(lambda: client.get(f"/api/vehicles/{vid}").json()["link"].get("alive"), 20, "heartbeats")
    parked = client.get(f"/api/vehicles/{vid}/wind")
    assert parked.status_code == 409, parked.text
    assert "no wind estimate for vehicle uav1 yet" in parked.json()["detail"]

    pid = client.post("/api/plans", json=two_uav_plan).json()["id"]
    assert client.post("/api/uploads", json={"plan_id": pid, "start": True}).status_code == 201
    params = {"window_s": 120, "confidence": 0.9, "tau_max_s": 30}
    time.sleep(4.0)  # about 100 simulated seconds of flight, more on a loaded machine: poll until it is enough
    deadline = time.monotonic() + 30.0
    while (r := client.get(f"/api/vehicles/{vid}/wind", params=params)).status_code == 409 and time.monotonic() < deadline:
        time.sleep(1.0)
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["vehicle_id"] == vid
    DisturbanceSpec.model_validate(body["disturbance"])
    est = body["wind_estimate"]
    assert est["samples"] >= 40 and est["confidence"] == 0.9
    mean = two_uav_plan["scenario"]["disturbance"]["mean_m_s"]
    assert abs(est["mean_m_s"][0] - mean[0]) < 1.0 and abs(est["mean_m_s"][1] - mean[1]) < 1.0

    # the same flying vehicle, asked for a window too short to hold an estimate: 409 naming what is missing
    short = client.get(f"/api/vehicles/{vid}/wind", params={"window_s": 5})
    assert short.status_code == 409, short.text
    assert "too few wind samples" in short.json()["detail"] and "at least 20 are needed" in short.json()["detail"]
    assert client.get(f"/api/vehicles/{vid}/wind", params={"confidence": 1.5}).status_code == 422
    assert client.get("/api/vehicles/nope/wind").status_code == 404
