"""Vehicles, uploads and deliveries against emulated vehicles over real MAVLink sockets."""

from __future__ import annotations

import json
import os
import socket
import time
from pathlib import Path

import pytest

from sim import setup_from_scenario

from .conftest import API_KEY, LiveService


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _fleet_emulator(emulator_factory, scenario: dict, **kw):
    setup = setup_from_scenario(scenario)
    return emulator_factory(list(setup.vehicles), wind=setup.wind, origin=setup.origin, **kw)


def _register(c, emu, **extra) -> dict[str, dict]:
    out = {}
    for vid, (host, port) in emu.endpoints.items():
        sysid = emu.vehicle(vid).config.system_id
        r = c.post("/api/vehicles", json={"name": vid, "connection": f"udpout:{host}:{port}", "system_id": sysid, **extra})
        assert r.status_code == 201, r.text
        out[vid] = r.json()
    return out


def _wait(pred, timeout_s: float, what: str):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        got = pred()
        if got:
            return got
        time.sleep(0.1)
    raise AssertionError(f"timed out waiting for {what}")


def test_upload_fly_and_measure_deliveries(client, emulator_factory, two_uav_plan):
    emu = _fleet_emulator(emulator_factory, two_uav_plan["scenario"], speedup=25.0, navigation="dead-reckoning", seed=5)
    vehicles = _register(client, emu)
    for v in vehicles.values():
        _wait(lambda v=v: client.get(f"/api/vehicles/{v['id']}").json()["link"].get("alive"), 20, "heartbeats")
    pid = client.post("/api/plans", json=two_uav_plan).json()["id"]

    r = client.post("/api/uploads", json={"plan_id": pid, "start": True})
    assert r.status_code == 201, r.text
    up = r.json()
    assert up["verified"] and up["started"]
    assert {x["uav_id"] for x in up["results"]} == {"uav1", "uav2"}
    for x in up["results"]:
        assert x["status"] == "VERIFIED" and x["started"] and x["vehicle_id"] == vehicles[x["uav_id"]]["id"]
        held = emu.vehicle(x["uav_id"]).mission_items
        assert len(held) == x["items"]

    # telemetry stream: positions in the plan's local frame while flying
    with client.stream("GET", f"/api/vehicles/{vehicles['uav1']['id']}/telemetry", params={"rate_hz": 10}) as s:
        states = []
        for line in s.iter_lines():
            if line.startswith("data: ") and '"alive"' in line:
                states.append(json.loads(line[6:]))
                if len(states) >= 5:
                    break
    assert all(st["alive"] and st["uav_id"] == "uav1" and "x_m" in st for st in states)

    want = sum(len(v["sequence"]) for v in two_uav_plan["vehicles"])
    rows = _wait(
        lambda: (lambda d: d if len(d) == want and all(x["source"] == "release" for x in d) else None)(
            client.get("/api/deliveries", params={"upload_id": up["id"]}).json()
        ),
        90,
        "every delivery",
    )
    # the vehicle states the miss it believes, as an autopilot does (its flight log keeps the true one too)
    truth = {
        (vid, round(d["believed_miss_m"], 1)) for vid in ("uav1", "uav2") for d in emu.vehicle(vid).flight_log["deliveries"]
    }
    per_uav = {vid: [d for d in rows if d["uav_id"] == vid] for vid in ("uav1", "uav2")}
    for vp in two_uav_plan["vehicles"]:
        got = per_uav[vp["id"]]
        assert sorted(d["site_id"] for d in got) == sorted(vp["sequence"])
        arrivals = {a["site"]: a for a in vp["arrivals"]}
        for d in got:
            assert d["planned_time_s"] == pytest.approx(arrivals[d["site_id"]]["time_s"])
            assert d["margin_m"] == pytest.approx(arrivals[d["site_id"]]["margin_m"])
            assert d["radius_m"] == two_uav_plan["scenario"]["delivery_radius_m"]
            assert d["within_radius"] == (d["miss_distance_m"] <= d["radius_m"])
            assert d["reported_miss_m"] is not None
    assert {(d["uav_id"], round(d["reported_miss_m"], 1)) for d in rows} == truth
    one = client.get("/api/deliveries", params={"vehicle_id": vehicles["uav2"]["id"], "site_id": per_uav["uav2"][0]["site_id"]})
    assert len(one.json()) == 1


def test_link_failure_is_502_and_the_upload_is_kept(client, two_uav_plan):
    for uav, sysid in (("uav1", 1), ("uav2", 2)):
        r = client.post(
            "/api/vehicles",
            json={"name": f"dead-{uav}", "connection": f"udpout:127.0.0.1:{_free_udp_port()}", "system_id": sysid},
        )
        assert r.status_code == 201
    pid = client.post("/api/plans", json=two_uav_plan).json()["id"]
    r = client.post("/api/uploads", json={"plan_id": pid})
    assert r.status_code == 502, r.text
    body = r.json()
    assert body["error"] in ("link_timeout", "link_failed", "upload_failed") and "uav1" in body["detail"]
    assert {x["uav_id"] for x in body["results"]} == {"uav1", "uav2"}
    assert all(not x["verified"] and x["error"] for x in body["results"])
    stored = client.get(f"/api/uploads/{body['upload_id']}").json()
    assert stored["verified"] is False and stored["plan_id"] == pid


def test_vehicle_requests_are_checked_and_keys_never_shown(client, service: LiveService, tmp_path, two_uav_plan):
    assert service.settings.signing_key_dir is not None
    key_file = Path(service.settings.signing_key_dir) / "link"
    secret = os.urandom(32)
    key_file.write_bytes(secret.hex().encode())
    r = client.post(
        "/api/vehicles",
        json={"name": "signed", "connection": "udpout:127.0.0.1:9", "system_id": 9, "signing_key_ref": "key:link"},
    )
    assert r.status_code == 201
    v = r.json()
    assert v["signed"] is True and str(key_file) not in r.text and secret.hex() not in r.text
    listed = client.get("/api/vehicles").text
    assert str(key_file) not in listed and secret.hex() not in listed
    for bad, field in [
        ({"name": "x", "connection": "carrier-pigeon", "system_id": 1}, "body.connection"),
        ({"name": "x", "connection": "udpout:h:1", "system_id": 0}, "body.system_id"),
        ({"name": "x", "connection": "udpout:h:1", "system_id": 1, "signing_key_ref": "the-key-itself"}, "body.signing_key_ref"),
        ({"name": "x", "connection": "udpout:h:1", "system_id": 1, "backend": "mavros"}, "body.backend"),
    ]:
        r = client.post("/api/vehicles", json=bad)
        assert r.status_code == 422 and r.json()["path"] == field, r.text
    for bad_ref in ("key:missing", "secret:GCS_TEST_NO_SUCH_VARIABLE"):
        r = client.post("/api/vehicles", json={"name": "x", "connection": "udpout:h:1", "system_id": 1, "signing_key_ref": bad_ref})
        assert r.status_code == 422 and bad_ref in r.json()["detail"], r.text
    pid = client.post("/api/plans", json=two_uav_plan).json()["id"]
    r = client.post("/api/uploads", json={"plan_id": pid})
    assert r.status_code == 422 and "system id 1" in r.json()["detail"]
    r = client.post("/api/uploads", json={"plan_id": pid, "vehicles": {"uav1": "nope", "uav2": "nope"}})
    assert r.status_code == 422 and "nope" in r.json()["detail"]
    assert client.post("/api/uploads", json={"plan_id": "missing"}).status_code == 404
    assert client.delete(f"/api/vehicles/{v['id']}").status_code == 204
    assert client.get(f"/api/vehicles/{v['id']}").status_code == 404
    with service.client(key=False) as anon:
        assert anon.delete(f"/api/vehicles/{v['id']}").status_code == 401
    assert API_KEY not in listed
