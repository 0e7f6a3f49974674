"""The CLI commands and the vehicle monitor, end to end against the emulator; MAVProxy as a peer."""

from __future__ import annotations

import json
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from link_helpers import as_tuples, held, vehicle_config
from typer.testing import CliRunner

sys.path.insert(0, str(Path(__file__).parents[1] / "mission"))
from plans import make_plan  # noqa: E402

from gcs_planner.cli import app  # noqa: E402
from gcs_planner.link import VehicleMonitor, download_mission, upload_mission  # noqa: E402
from gcs_planner.mission import MissionOptions, build_mission, first_mismatch, from_qgc_plan, from_wpl, to_wpl  # noqa: E402

runner = CliRunner()


@pytest.fixture
def plan_file(tmp_path):
    path = tmp_path / "plan.json"
    make_plan().save(path)
    return path


def test_export_formats(plan_file, tmp_path):
    for fmt in ("qgc", "wpl", "json"):
        out = tmp_path / f"m.{fmt}"
        res = runner.invoke(app, ["export", str(plan_file), "--vehicle", "uav1", "--format", fmt, "--out", str(out)])
        assert res.exit_code == 0, res.output
    expected = build_mission(make_plan(), "uav1")
    assert from_qgc_plan(out.with_suffix(".qgc").read_text()).items == expected.items
    assert from_wpl((tmp_path / "m.wpl").read_text()).items == expected.items


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["--vehicle", "uav9"], "uav9"),
        (["--vehicle", "uav1", "--format", "kml"], "--format"),
        (["--vehicle", "uav1", "--release", "drop"], "release"),
    ],
)
def test_export_bad_input_exits_2(plan_file, args, fragment):
    res = runner.invoke(app, ["export", str(plan_file), *args])
    assert res.exit_code == 2 and fragment in res.output


def test_upload_and_download_commands(emulator_factory, connect, plan_file, tmp_path):
    emu = emulator_factory([vehicle_config()], speedup=50.0)
    res = runner.invoke(app, ["upload", str(plan_file), "--to", connect(emu), "--json"])
    assert res.exit_code == 0, res.output
    assert '"verified": true' in res.stdout
    assert held(emu) == as_tuples(build_mission(make_plan(), "uav1"))
    out = tmp_path / "back.wpl"
    res = runner.invoke(app, ["download", "--from", connect(emu), "--system-id", "1", "--format", "wpl", "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert [(it.seq, it.command, it.x, it.y, round(it.param2, 3)) for it in from_wpl(out.read_text()).items] == held(emu)


def test_upload_exit_codes(plan_file):
    assert runner.invoke(app, ["upload", str(plan_file), "--to", "udpout:nowhere"]).exit_code == 2
    assert runner.invoke(app, ["upload", str(plan_file), "--to", "udpout:127.0.0.1:9", "--backend", "mavsdk", "--signing-key-file", str(plan_file)]).exit_code == 2
    res = runner.invoke(app, ["upload", str(plan_file), "--to", "udpout:127.0.0.1:9", "--timeout", "0"])
    assert res.exit_code == 2


def test_upload_all_on_consecutive_ports(emulator_factory, tmp_path):
    sequences = {"uav1": ("1", "2", "3", "4", "5"), "uav2": ("8", "9", "10")}
    plan = make_plan("paper-two-uav-12-sites", sequences=sequences)
    path = tmp_path / "plan2.json"
    plan.save(path)
    pb = plan.problem()
    configs = [vehicle_config(system_id=pb.vehicle(v).system_id, vid=v) for v in sequences]
    import socket

    # find two consecutive free ports
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        base = s.getsockname()[1]
    emu = emulator_factory(configs, speedup=50.0, base_port=base)
    res = runner.invoke(app, ["upload", str(path), "--to", f"udpout:127.0.0.1:{base}", "--all", "--json"])
    assert res.exit_code == 0, res.output
    for vid in sequences:
        assert held(emu, vid) == as_tuples(build_mission(plan, vid))


def test_upload_all_goes_on_past_an_unreachable_vehicle(emulator_factory, tmp_path):
    sequences = {"uav1": ("1", "2", "3", "4", "5"), "uav2": ("8", "9", "10")}
    plan = make_plan("paper-two-uav-12-sites", sequences=sequences)
    path = tmp_path / "plan2.json"
    plan.save(path)
    pb = plan.problem()
    emu = emulator_factory([vehicle_config(system_id=pb.vehicle("uav2").system_id, vid="uav2")], speedup=50.0)
    host, port = emu.endpoints["uav2"]
    # uav1's address answers nobody: its upload fails, uav2 still gets its mission
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        silent = s.getsockname()[1]
        res = runner.invoke(
            app,
            ["upload", str(path), "--to", f"uav1=udpout:127.0.0.1:{silent}", "--to", f"uav2=udpout:{host}:{port}",
             "--all", "--timeout", "2", "--json"],
        )
    assert res.exit_code == 1, res.output
    out = json.loads(res.stdout)
    by_id = {u["vehicle_id"]: u for u in out["uploads"]}
    assert not out["verified"] and by_id["uav1"]["status"] == "LINK_ERROR" and "heartbeat" in by_id["uav1"]["reason"]
    assert by_id["uav2"]["verified"] and held(emu, "uav2") == as_tuples(build_mission(plan, "uav2"))


@pytest.mark.parametrize("autopilot", ["generic", "px4", "ardupilot"])
def test_monitor_flies_the_mission(emulator_factory, connect, autopilot):
    # each flavour has its own mode numbering and first mission item; the monitor speaks each one
    emu = emulator_factory([vehicle_config(autopilot)], speedup=200.0)
    mission = build_mission(make_plan(autopilot=autopilot), "uav1", MissionOptions(waypoint_spacing_m=800.0))
    assert upload_mission(connect(emu), mission).verified
    with VehicleMonitor(connect(emu), 1) as mon:
        mon.arm()
        mon.set_mode_auto()
        mon.start_mission()
        reached: set[int] = set()
        texts: list[str] = []
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline and mission.deliveries[-1].seq not in reached:
            try:
                ev = mon.events.get(timeout=0.5)
            except Exception:
                continue
            if ev.kind == "reached" and ev.seq is not None:
                reached.add(ev.seq)
            elif ev.kind == "statustext":
                texts.append(ev.text)
        state = mon.state()
    assert {d.seq for d in mission.deliveries} <= reached
    assert state.armed and state.connected and abs(state.relative_alt_m - 120.0) < 5.0
    deliveries = emu.vehicle("uav1").deliveries
    assert [d.waypoint_seq for d in deliveries] == [d.seq for d in mission.deliveries]


@pytest.mark.mavproxy
@pytest.mark.skipif(shutil.which("mavproxy.py") is None, reason="MAVProxy not installed")
def test_mavproxy_loads_and_lists_our_wpl(emulator_factory, connect, tmp_path):
    emu = emulator_factory([vehicle_config("ardupilot")], speedup=50.0)
    mission = build_mission(make_plan(autopilot="ardupilot"), "uav1", MissionOptions(waypoint_spacing_m=800.0))
    wpl = tmp_path / "mission.txt"
    wpl.write_text(to_wpl(mission))
    saved = tmp_path / "listed.txt"
    script = f"sleep 4; echo 'wp load {wpl}'; sleep 5; echo 'wp list'; sleep 4; echo 'wp save {saved}'; sleep 2; echo exit"
    proc = subprocess.run(
        f"({script}) | mavproxy.py --master={connect(emu)} --no-state --source-system=250",
        shell=True, capture_output=True, text=True, timeout=60, cwd=tmp_path,
    )
    assert saved.exists(), proc.stdout[-2000:] + proc.stderr[-2000:]
    # what MAVProxy put on the vehicle equals our file to the wire's tolerance (seq 0 is the vehicle's home)
    on_vehicle = download_mission(connect(emu), 1)
    assert first_mismatch(mission.items, on_vehicle, home_at_seq0=True) is None
    # what `wp list` fetched and `wp save` wrote: the same items, positions at the file's 1e-6°
    listed = from_wpl(saved.read_text(), autopilot="ardupilot").items
    assert [(it.seq, it.command, it.frame, round(it.param2, 3)) for it in listed] == [
        (it.seq, it.command, it.frame, round(it.param2, 3)) for it in mission.items
    ]
    worst = max(max(abs(a.x - b.x), abs(a.y - b.y)) for a, b in zip(listed[1:], mission.items[1:], strict=True))
    assert worst <= 10, worst  # 1e-6° written, plus the float32 MAVProxy keeps


def test_upload_all_keeps_each_uav_on_its_fleet_port_when_one_has_no_route():
    # The emulator listens on base + i for the scenario's i-th UAV; uav1 without a route must not
    # move uav2 onto uav1's port.
    from dataclasses import replace

    from gcs_planner.cli.mission import _targets
    from gcs_planner.trajectory.result import RouteStatus

    plan = make_plan("paper-two-uav-12-sites", sequences={"uav1": ("1", "2"), "uav2": ("8", "9")})
    failed = replace(plan.vehicles[0], route=replace(plan.vehicles[0].route, status=RouteStatus.INFEASIBLE))
    plan = replace(plan, vehicles=(failed, plan.vehicles[1]))
    assert [(vid, c.port) for vid, c in _targets(plan, ["udpout:127.0.0.1:14550"], None, True)] == [("uav2", 14551)]
