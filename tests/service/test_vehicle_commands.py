"""REST vehicle commands against an emulated vehicle over real MAVLink: each spelled for its autopilot."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from gcs_planner.link import upload_mission
from sim import VehicleConfig

from .test_fleet import _register, _wait

sys.path.insert(0, str(Path(__file__).parents[1] / "link"))
from link_helpers import mission_for  # noqa: E402


@pytest.mark.parametrize("autopilot", ["generic", "ardupilot"])
def test_arm_start_set_current_rtl_abort(client, emulator_factory, autopilot):
    cfg = VehicleConfig("uav1", 1, autopilot=autopilot, start_speed_m_s=10.0, airspeed_m_s=(10.0, 50.0),
                        turn_rate_rad_s=(-0.1, 0.1), cruise_alt_m=120.0)  # type: ignore[arg-type]
    emu = emulator_factory([cfg], speedup=20.0)
    host, port = emu.endpoints["uav1"]
    assert upload_mission(f"udpout:{host}:{port}", mission_for(autopilot, spacing_m=800.0)).verified
    [row] = _register(client, emu).values()
    _wait(lambda: client.get(f"/api/vehicles/{row['id']}").json()["link"].get("alive"), 20, "heartbeat")
    v = emu.vehicle("uav1")

    def send(**body):
        r = client.post(f"/api/vehicles/{row['id']}/commands", json=body)
        assert r.status_code == 200, r.text
        return r.json()

    assert send(command="arm")["result"] == "ACCEPTED" and v.flight.armed
    out = send(command="start")
    assert out["profile"] == ("arduplane" if autopilot == "ardupilot" else "generic") and v.flight.mode == "AUTO"
    assert send(command="set-current", seq=3)["result"] == "ACCEPTED"
    assert v.wait_until(lambda x: x.flight.current_seq >= 3, 5.0)
    send(command="rtl")
    assert v.flight.mode == "RTL"
    send(command="abort")
    assert v.flight.mode == "LOITER"


def test_bad_commands_are_named(client, service, emulator_factory):
    emu = emulator_factory([VehicleConfig("uav1", 1, start_speed_m_s=10.0, airspeed_m_s=(10.0, 50.0))], speedup=20.0)
    [row] = _register(client, emu).values()
    r = client.post(f"/api/vehicles/{row['id']}/commands", json={"command": "set-current"})
    assert r.status_code == 422 and "seq" in r.text
    r = client.post(f"/api/vehicles/{row['id']}/commands", json={"command": "self-destruct"})
    assert r.status_code == 422
    assert client.post("/api/vehicles/nope/commands", json={"command": "arm"}).status_code == 404
    # without a change key the command is refused before anything is sent
    with service.client(key=False) as bare:
        assert bare.post(f"/api/vehicles/{row['id']}/commands", json={"command": "arm"}).status_code in (401, 403)
    assert not emu.vehicle("uav1").flight.armed
