"""Upload, download and verify against the emulator: both back ends, both flavours, bad links."""

from __future__ import annotations

import socket
import time

import pytest
from link_helpers import as_tuples, held, mission_for, vehicle_config

from gcs_planner.errors import InputError, LinkError, LinkTimeout, UploadError
from gcs_planner.link import Timeouts, UploadStatus, download_mission, upload_mission
from gcs_planner.mission import first_mismatch


@pytest.mark.parametrize("backend", ["pymavlink", "mavsdk"])
@pytest.mark.parametrize("autopilot", ["generic", "ardupilot"])
def test_upload_is_verified_and_the_vehicle_holds_the_mission(emulator_factory, connect, backend, autopilot):
    emu = emulator_factory([vehicle_config(autopilot)], speedup=50.0)
    mission = mission_for(autopilot, spacing_m=400.0)
    steps: list[tuple[str, int, int]] = []
    result = upload_mission(connect(emu), mission, backend=backend, progress=lambda *a: steps.append(a))
    assert result.status == UploadStatus.VERIFIED, result.reason
    assert result.verified and result.mismatch is None and result.items == len(mission.items)
    stored = held(emu)
    expected = as_tuples(mission)
    if autopilot == "ardupilot":
        stored, expected = stored[1:], expected[1:]  # seq 0 is the vehicle's own home
    assert stored == expected
    assert steps and steps[-1][0] == "verify"
    back = download_mission(connect(emu), 1, backend=backend)
    assert first_mismatch(mission.items, back, home_at_seq0=autopilot == "ardupilot") is None


def test_a_new_upload_replaces_the_old_mission(emulator_factory, connect):
    emu = emulator_factory([vehicle_config()], speedup=50.0)
    a, b = mission_for(spacing_m=800.0), mission_for(spacing_m=300.0, speed_m_s=30.0)
    assert upload_mission(connect(emu), a).verified
    assert held(emu) == as_tuples(a)
    assert upload_mission(connect(emu), b).verified
    assert held(emu) == as_tuples(b)


def test_wrong_system_id_is_named(emulator_factory, connect):
    emu = emulator_factory([vehicle_config(system_id=7)], speedup=50.0)
    with pytest.raises(LinkError, match="expected system 1, heard system 7"):
        upload_mission(connect(emu), mission_for(), heartbeat_timeout_s=3.0)


@pytest.mark.parametrize("backend", ["pymavlink", "mavsdk"])
def test_no_vehicle_is_a_heartbeat_timeout(backend):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))  # a port that holds no vehicle; nobody will answer
        port = s.getsockname()[1]
        with pytest.raises(LinkTimeout, match="no .*heartbeat"):
            upload_mission(f"udpout:127.0.0.1:{port}", mission_for(), backend=backend, heartbeat_timeout_s=1.5)


@pytest.mark.parametrize(("mission_flavour", "vehicle_flavour"), [("ardupilot", "generic"), ("generic", "ardupilot"), ("px4", "ardupilot")])
def test_wrong_autopilot_flavour_is_refused_before_sending(emulator_factory, connect, mission_flavour, vehicle_flavour):
    emu = emulator_factory([vehicle_config(vehicle_flavour)], speedup=50.0)
    with pytest.raises(UploadError, match="rebuild it for that autopilot"):
        upload_mission(connect(emu), mission_for(mission_flavour))
    assert emu.vehicle("uav1").state["uploads_accepted"] == 0


def test_a_mission_for_another_profile_with_the_same_layout_goes_with_a_warning(emulator_factory, connect):
    emu = emulator_factory([vehicle_config("px4")], speedup=50.0)
    res = upload_mission(connect(emu), mission_for("generic"))
    assert res.verified
    assert any("built for generic autopilot but the vehicle reports PX4 fixed-wing" in w for w in res.warnings)
    assert any("lower bound" in w for w in res.warnings)


def test_mavsdk_refuses_a_signing_key():
    with pytest.raises(InputError, match="MAVSDK cannot sign"):
        upload_mission("udpout:127.0.0.1:9", mission_for(), backend="mavsdk", signing_key=bytes(32))


@pytest.mark.parametrize("text", ["udp-out:127.0.0.1:5760", "udpout:127.0.0.1", "udpout:host:99999", "serial:/dev/ttyUSB0"])
def test_bad_connection_strings_are_named(text):
    with pytest.raises(InputError, match="connection"):
        upload_mission(text, mission_for())


def test_signed_link(emulator_factory, connect):
    key = bytes(range(32))
    emu = emulator_factory([vehicle_config()], speedup=50.0, signing_key=key)
    mission = mission_for(spacing_m=800.0)
    assert upload_mission(connect(emu), mission, signing_key=key).verified
    assert held(emu) == as_tuples(mission)
    # unsigned: the vehicle ignores us, so the transfer times out and the mission stays
    quick = Timeouts(answer_s=0.3, item_s=0.1, retries=2, stall_s=1.0, overall_s=5.0)  # (stall_s: 8 s by default)
    other = mission_for(spacing_m=300.0)
    unsigned = upload_mission(connect(emu), other, timeouts=quick)
    assert unsigned.status == UploadStatus.TIMEOUT and not unsigned.verified
    assert held(emu) == as_tuples(mission)
    # a wrong key: the vehicle's packets fail our signature check, so we never hear it
    with pytest.raises(LinkTimeout):
        upload_mission(connect(emu), other, signing_key=bytes(32), heartbeat_timeout_s=1.5)


def test_link_cut_mid_transfer_fails_cleanly_and_keeps_the_old_mission(emulator_factory, connect):
    emu = emulator_factory([vehicle_config()], speedup=50.0)
    old, new = mission_for(spacing_m=800.0), mission_for(spacing_m=300.0)
    assert upload_mission(connect(emu), old).verified

    def cut(phase: str, done: int, total: int) -> None:
        if phase == "upload" and done == 5:
            emu.vehicle("uav1").cut_link()

    # giving up after 2 s without progress, not the protocol's 8 s: the giving up is what is tested
    result = upload_mission(connect(emu), new, timeouts=Timeouts(overall_s=20.0, stall_s=2.0), progress=cut)
    assert result.status == UploadStatus.TIMEOUT and "re-sends" in result.reason
    emu.vehicle("uav1").restore_link()
    assert emu.vehicle("uav1").wait_until(lambda v: not v.state["upload_in_progress"], 5.0)
    assert held(emu) == as_tuples(old)


def test_a_forged_signature_does_not_silence_the_vehicle(emulator_factory):
    # One packet "from" the vehicle's stream (link 0, system 1, component 1), signed with a wrong key
    # and a far-future timestamp, must not move that stream's replay timestamp: otherwise every
    # genuine packet after it is refused as old and the vehicle goes silent.
    from gcs_planner.link import parse_connection
    from gcs_planner.link._pymavlink import MavLink
    from sim._mavlink import Codec

    key = bytes(range(32))
    emu = emulator_factory([vehicle_config()], speedup=50.0, signing_key=key)
    host, port = emu.endpoints["uav1"]
    forger = Codec(1, 1)
    forger.setup_signing(bytes(32), required=True)
    forger.mav.signing.timestamp = 1 << 47
    _, frame = forger.encode("heartbeat", type=1, autopilot=0, base_mode=0, custom_mode=0, system_status=3, mavlink_version=3)
    with MavLink(parse_connection(f"udpout:{host}:{port}"), signing_key=key, heartbeat_hz=0) as link:
        assert link.wait_heartbeat(system_id=1, timeout_s=3.0).system_id == 1
        local_port = link._conn.port.getsockname()[1]
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.sendto(frame, ("127.0.0.1", local_port))
        # positions stream at 4 Hz: two seconds bring several, not just the one or two already queued
        got = 0
        deadline = time.monotonic() + 2.0
        while (left := deadline - time.monotonic()) > 0:
            m = link.recv({"GLOBAL_POSITION_INT"}, left)
            got += m is not None and m.src_system == 1
    assert got >= 5


def test_a_short_signing_key_is_refused_without_leaking_the_socket():
    import os

    from gcs_planner.link import parse_connection
    from gcs_planner.link._pymavlink import MavLink

    before = len(os.listdir("/proc/self/fd"))
    for _ in range(20):
        with pytest.raises(InputError, match="32 bytes"):
            MavLink(parse_connection("udpout:127.0.0.1:9"), signing_key=b"short", heartbeat_hz=0)
    assert len(os.listdir("/proc/self/fd")) - before < 5
