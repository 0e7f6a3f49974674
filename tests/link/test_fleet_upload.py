"""One call puts a plan on a fleet: built per vehicle for the autopilot its HEARTBEAT reports."""

from __future__ import annotations

import contextlib
import socket
from collections.abc import Iterator

import pytest
from link_helpers import as_tuples, held, make_plan, vehicle_config

from gcs_planner.autopilots import profile_for
from gcs_planner.cli import app
from gcs_planner.errors import InputError
from gcs_planner.link import UploadStatus, UploadTarget, read_mission, upload_plan
from gcs_planner.mission import build_mission
from gcs_planner.mission._items import CMD_NAV_WAYPOINT, FRAME_GLOBAL


@contextlib.contextmanager
def _silent_peer() -> Iterator[str]:
    """A UDP address where a socket takes every datagram and never answers: a vehicle that is not there.

    Held for the caller's block, so no other socket can get the port meanwhile (a port only found free
    and let go once heard a heartbeat in CI: the CLI's arm then waited for an acknowledgement instead).
    """
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        yield f"udpout:127.0.0.1:{s.getsockname()[1]}"


@pytest.mark.parametrize(("autopilot", "placement"), [("ardupilot", "release_point"), ("px4", "release_point")])
def test_a_copter_gets_the_copter_mission(emulator_factory, connect, autopilot, placement):
    """An emulated copter says MAV_TYPE_QUADROTOR: the mission is built for ArduCopter / PX4 MC."""
    import dataclasses

    plan = make_plan()
    emu = emulator_factory([dataclasses.replace(vehicle_config(autopilot), kind="copter")], speedup=50.0)
    [res] = upload_plan(plan, [UploadTarget("uav1", connect(emu))], timeout_s=20.0, heartbeat_timeout_s=5.0)
    assert res.status == UploadStatus.VERIFIED, res.reason
    profile = profile_for(autopilot, "copter")
    assert res.profile == profile.name and res.mission is not None
    assert {d.placement for d in res.mission.deliveries} == {placement}


@pytest.mark.parametrize("autopilot", ["ardupilot", "px4"])
def test_a_generic_plan_is_built_for_the_vehicle_that_answers(emulator_factory, connect, autopilot):
    plan = make_plan()  # the template's autopilot: generic
    emu = emulator_factory([vehicle_config(autopilot)], speedup=50.0)
    [res] = upload_plan(plan, [UploadTarget("uav1", connect(emu))], timeout_s=20.0, heartbeat_timeout_s=5.0)
    assert res.status == UploadStatus.VERIFIED, res.reason
    profile = profile_for(autopilot, "plane")
    assert res.profile == profile.name and res.mission is not None and res.mission.profile is profile
    assert held(emu)[1:] == as_tuples(build_mission(plan, "uav1", profile=profile))[1:]
    first = emu.vehicle("uav1").mission_items[0]
    assert (first["frame"] == FRAME_GLOBAL and first["command"] == CMD_NAV_WAYPOINT) == (autopilot == "ardupilot")
    if autopilot == "px4":
        assert any("lower bound" in w for w in res.warnings)  # PX4 fixed-wing raises param2
    back = read_mission(connect(emu), 1, heartbeat_timeout_s=5.0)
    assert back.profile is profile and len(back.items) == len(res.mission.items)


def test_an_unreachable_vehicle_is_a_link_error_and_the_others_go_on(emulator_factory, connect):
    emu = emulator_factory([vehicle_config("generic")], speedup=50.0)
    plan = make_plan()
    with _silent_peer() as silent:
        results = upload_plan(
            plan, [UploadTarget("uav1", silent), UploadTarget("uav1", connect(emu))], timeout_s=20.0, heartbeat_timeout_s=1.5
        )
    assert [r.status for r in results] == [UploadStatus.LINK_ERROR, UploadStatus.VERIFIED]
    assert "heartbeat" in results[0].reason and results[0].items_sent == 0 and results[0].mission is None
    assert results[0].to_dict()["status"] == "LINK_ERROR" and "mission" not in results[0].to_dict()


def test_bad_targets_are_refused_before_anything_is_sent():
    plan = make_plan()
    with pytest.raises(InputError, match="uav9"):
        upload_plan(plan, [UploadTarget("uav9", "udpout:127.0.0.1:9")])
    with pytest.raises(InputError, match="backend"):
        upload_plan(plan, [UploadTarget("uav1", "udpout:127.0.0.1:9", backend="carrier-pigeon")])  # type: ignore[arg-type]


def test_export_builds_for_the_autopilot_asked(tmp_path):
    from typer.testing import CliRunner

    plan_file = tmp_path / "plan.json"
    make_plan().save(plan_file)
    runner = CliRunner()
    out = tmp_path / "m.wpl"
    res = runner.invoke(app, ["export", str(plan_file), "--vehicle", "uav1", "--format", "wpl", "--autopilot", "ardupilot", "--out", str(out)])
    assert res.exit_code == 0, res.output
    line1 = out.read_text().splitlines()[1].split("\t")
    assert line1[:4] == ["0", "1", "0", "16"]
    assert "finish line" in res.output  # ArduPlane's warning
    bad = runner.invoke(app, ["export", str(plan_file), "--vehicle", "uav1", "--autopilot", "apm"])
    assert bad.exit_code == 2 and "--autopilot" in bad.output


def test_vehicle_commands_on_the_cli(emulator_factory, connect):
    from typer.testing import CliRunner

    emu = emulator_factory([vehicle_config("px4")], speedup=20.0)
    from link_helpers import mission_for

    from gcs_planner.link import upload_mission

    assert upload_mission(connect(emu), mission_for("px4", spacing_m=800.0)).verified
    runner = CliRunner()
    v = emu.vehicle("uav1")
    for args in (["arm"], ["start"], ["set-current", "--seq", "2"], ["rtl"], ["abort"]):
        res = runner.invoke(app, ["vehicle", *args, "--to", connect(emu), "--json"])
        assert res.exit_code == 0, res.output
        assert '"accepted": true' in res.stdout and '"profile": "px4-fixed-wing"' in res.stdout
    assert v.flight.mode == "LOITER" and v.flight.armed
    bad = runner.invoke(app, ["vehicle", "set-current", "--to", connect(emu)])
    assert bad.exit_code == 2 and "--seq" in bad.output
    assert runner.invoke(app, ["vehicle", "launch", "--to", connect(emu)]).exit_code == 2
    with _silent_peer() as nobody:
        silent = runner.invoke(app, ["vehicle", "arm", "--to", nobody, "--timeout", "1"])
    assert silent.exit_code == 1 and "heartbeat" in silent.output
