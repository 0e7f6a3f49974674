"""`gcs-plan upload` refuses to replace the mission of a vehicle flying AUTO unless told --in-flight."""

from __future__ import annotations

import json

from ops_helpers import variant
from typer.testing import CliRunner

from gcs_planner.cli import app
from gcs_planner.link import VehicleMonitor, download_mission
from sim import setup_from_scenario

runner = CliRunner()


def test_upload_in_flight_needs_the_flag_and_then_goes_on_from_the_current_item(small_plan, emulator_factory, tmp_path):
    plan = variant(small_plan, autopilot="ardupilot")
    path = tmp_path / "plan.json"
    plan.save(path)
    setup = setup_from_scenario(plan.scenario)
    emu = emulator_factory([v for v in setup.vehicles if v.id == "uav1"], origin=setup.origin, speedup=10.0)
    host, port = emu.endpoints["uav1"]
    to = f"udpout:{host}:{port}"
    args = ["upload", str(path), "--vehicle", "uav1", "--to", to, "--json"]
    first = runner.invoke(app, args)
    assert first.exit_code == 0, first.output
    v = emu.vehicle("uav1")
    with VehicleMonitor(to, 1) as mon:
        mon.arm()
        mon.set_mode_auto()
        mon.start_mission()
    assert v.wait_until(lambda x: x.state["current_seq"] >= 4, 30.0), v.state
    held = download_mission(to, 1, timeout_s=20)

    refused = runner.invoke(app, args)
    assert refused.exit_code != 0
    out = json.loads(refused.stdout)["uploads"][0]
    assert out["status"] == "IN_FLIGHT" and "--in-flight" in out["reason"]
    assert download_mission(to, 1, timeout_s=20) == held  # nothing was sent

    before = v.state["current_seq"]
    replaced = runner.invoke(app, [*args, "--in-flight"])
    assert replaced.exit_code == 0, replaced.output
    out = json.loads(replaced.stdout)["uploads"][0]
    assert out["status"] == "VERIFIED" and "in flight: going on at item" in out["reason"]
    # it went on where it was, not from item 1
    assert v.state["current_seq"] >= before
    assert not any("restarted" in e.message for e in v.events)
