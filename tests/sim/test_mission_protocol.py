"""Mission transfer, vehicle side: round trips, atomicity, retries under each fault, signing."""

import time

import pytest
from sim_missions import do, square_mission, wp

from sim import FaultConfig, LinkFaults, VehicleConfig

ACCEPTED, INVALID_SEQUENCE, UNSUPPORTED_FRAME, CANCELLED = 0, 13, 2, 15
FIELDS = ("seq", "frame", "command", "current", "autocontinue", "param1", "param2", "param3", "param4", "x", "y", "z", "mission_type")


def _items(n: int = 20) -> list[dict]:
    out = [wp(i, 100.0 * i, 50.0 * (i % 3), radius_m=5.0 + i) for i in range(n - 1)]
    out.append(do(n - 1, 211, 1, 0))
    return out



def _assert_equal(got, sent):
    assert len(got) == len(sent)
    for g, s in zip(got, sent, strict=True):
        gd = g if isinstance(g, dict) else {k: getattr(g, k) for k in FIELDS}
        for k in FIELDS:
            assert gd[k] == pytest.approx(s[k]), (k, gd, s)


def test_upload_then_download_round_trip(emulator_factory, gcs_for):
    emu = emulator_factory()
    g = gcs_for(emu)
    g.connect()
    items = _items()
    assert g.upload(items).result == ACCEPTED
    _assert_equal(emu.vehicle("uav1").mission_items, items)
    _assert_equal(g.download(), items)


def test_each_mission_type_is_kept_apart(emulator_factory, gcs_for):
    emu = emulator_factory()
    g = gcs_for(emu)
    g.connect()
    mission, fence = _items(5), [wp(i, 10.0 * i, 0.0, command=5001, mission_type=1) for i in range(3)]
    for it in fence:
        it["param1"] = 3.0
    assert g.upload(mission).result == ACCEPTED
    assert g.upload(fence, mission_type=1).result == ACCEPTED
    _assert_equal(g.download(), mission)
    _assert_equal(g.download(mission_type=1), fence)


def test_invalid_mission_is_refused_and_the_old_one_kept(emulator_factory, gcs_for):
    emu = emulator_factory()
    g = gcs_for(emu)
    g.connect()
    good = _items(6)
    assert g.upload(good).result == ACCEPTED
    bad = _items(6)
    bad[2] = {**bad[2], "frame": 1}  # a local frame for a geodetic waypoint
    assert g.upload(bad).result == UNSUPPORTED_FRAME
    _assert_equal(emu.vehicle("uav1").mission_items, good)


def test_abandoned_upload_leaves_the_old_mission(emulator_factory, gcs_for):
    emu = emulator_factory()
    v = emu.vehicle("uav1")
    g = gcs_for(emu)
    g.connect()
    good = _items(4)
    assert g.upload(good).result == ACCEPTED
    # announce 10 items, send none: the vehicle re-requests 5 times (1.5 s each) then cancels
    g.conn.mav.mission_count_send(target_system=1, target_component=1, count=10, mission_type=0)
    requests = []
    ack = None
    deadline = time.monotonic() + 12
    while time.monotonic() < deadline and ack is None:
        m = g.recv(["MISSION_REQUEST_INT", "MISSION_ACK"], 0.5)
        if m is not None and m.get_type() == "MISSION_REQUEST_INT":
            requests.append(m.seq)
        elif m is not None:
            ack = m
    assert requests == [0] * 6  # first request and 5 re-requests
    assert ack is not None and ack.type == CANCELLED
    _assert_equal(v.mission_items, good)
    assert not v.state["upload_in_progress"]


def test_count_zero_clears(emulator_factory, gcs_for):
    emu = emulator_factory()
    g = gcs_for(emu)
    g.connect()
    assert g.upload(_items(3)).result == ACCEPTED
    assert g.upload([]).result == ACCEPTED
    assert emu.vehicle("uav1").mission_items == []
    assert g.download() == []


@pytest.mark.parametrize(
    "faults",
    [
        pytest.param(FaultConfig.lossy(0.2, message_types={"MISSION_ITEM_INT"}), id="drop-items-up"),
        pytest.param(FaultConfig(from_vehicle=(LinkFaults(drop_probability=0.2, message_types=frozenset({"MISSION_REQUEST_INT"})),)), id="drop-requests-down"),
        pytest.param(FaultConfig(from_vehicle=(LinkFaults(drop_probability=0.5, message_types=frozenset({"MISSION_ACK"})),)), id="drop-acks-down"),
        pytest.param(FaultConfig(to_vehicle=(LinkFaults(drop_probability=0.3, message_types=frozenset({"MISSION_COUNT"})),)), id="drop-count-up"),
        pytest.param(FaultConfig(to_vehicle=(LinkFaults(duplicate_probability=0.3),), from_vehicle=(LinkFaults(duplicate_probability=0.3),)), id="duplicates"),
        pytest.param(FaultConfig(to_vehicle=(LinkFaults(delay_s=0.01, jitter_s=0.05),), from_vehicle=(LinkFaults(jitter_s=0.05),)), id="delay-reorder"),
        pytest.param(FaultConfig(nack_probability=0.2), id="ardupilot-nacks"),
        pytest.param(FaultConfig.lossy(0.05), id="lossy-5pc-both-ways"),
    ],
)
def test_upload_completes_and_matches_under_faults(emulator_factory, gcs_for, faults):
    emu = emulator_factory(faults=faults, seed=11)
    g = gcs_for(emu)
    g.connect()
    items = _items(20)
    res = g.upload(items, timeout_s=0.5, retries=10)
    v = emu.vehicle("uav1")
    # the final ACK may be dropped by the fault; the vehicle holds the whole list either way
    assert v.wait_until(lambda x: len(x.mission_items) == 20, 3.0)
    _assert_equal(v.mission_items, items)
    if faults.nack_probability:
        assert res.nacks > 0
    got = g.download(timeout_s=0.5, retries=20)
    assert got is not None
    _assert_equal(got, items)


@pytest.mark.parametrize("keep", [True, False])
def test_reboot_mid_transfer_keeps_or_loses_the_old_mission(emulator_factory, gcs_for, keep):
    emu = emulator_factory(faults=FaultConfig(reboot_after_items=3, reboot_keeps_mission=keep, reboot_duration_s=0.5))
    v = emu.vehicle("uav1")
    g = gcs_for(emu)
    g.connect()
    old = _items(2)
    # the first upload has only 2 items, so the reboot fires during the second one
    assert g.upload(old).result == ACCEPTED
    res = g.upload(_items(8), timeout_s=0.3, retries=2)
    assert res.result != ACCEPTED
    if keep:
        _assert_equal(v.mission_items, old)
    else:
        assert v.mission_items == []
    assert any(e.kind == "reboot" for e in v.events)
    time.sleep(0.6)
    assert g.upload(_items(8)).result == ACCEPTED  # back after the reboot


def test_link_cut_then_restored(emulator_factory, gcs_for):
    emu = emulator_factory()
    v = emu.vehicle("uav1")
    g = gcs_for(emu)
    g.connect()
    v.cut_link()
    assert g.upload(_items(3), timeout_s=0.2, retries=1).result == -1
    assert v.mission_items == []
    v.restore_link()
    assert g.upload(_items(3)).result == ACCEPTED


KEY = bytes(range(32))


def test_signed_link_accepts_the_right_key(emulator_factory, gcs_for):
    emu = emulator_factory(signing_key=KEY)
    g = gcs_for(emu, signing_key=KEY)
    g.connect()
    assert g.upload(_items(4)).result == ACCEPTED
    assert len(emu.vehicle("uav1").mission_items) == 4


@pytest.mark.parametrize("client_key", [None, bytes(32)], ids=["unsigned", "wrong-key"])
def test_signed_link_ignores_unsigned_and_wrongly_signed(emulator_factory, gcs_for, client_key):
    emu = emulator_factory(signing_key=KEY)
    v = emu.vehicle("uav1")
    g = gcs_for(emu, signing_key=client_key)
    g.conn.mav.mission_count_send(target_system=1, target_component=1, count=2, mission_type=0)
    assert g.command(400, 1, timeout_s=0.3, retries=1) is None
    time.sleep(0.2)
    assert v.state["rejected"] >= 2 and v.state["received"] == 0
    assert not v.state["armed"] and not v.state["upload_in_progress"]


def test_commands_are_acknowledged_with_refusals_where_they_do_not_apply(emulator_factory, gcs_for):
    emu = emulator_factory()
    g = gcs_for(emu)
    g.connect()
    assert g.command(300) == 2  # MISSION_START with no mission: denied
    assert g.command(31000) == 3  # unknown command: unsupported
    assert g.command(512, 148) == 0  # REQUEST_MESSAGE AUTOPILOT_VERSION
    assert g.recv("AUTOPILOT_VERSION", 2.0) is not None
    assert g.upload(square_mission()).result == ACCEPTED
    assert g.command(400, 1) == 0
    assert g.command(300) == 0
    assert g.command(400, 0) == 2  # disarm during a mission: denied unless forced
    assert g.command(400, 0, 21196) == 0


def test_ardupilot_reports_home_at_seq_zero(emulator_factory, gcs_for):
    emu = emulator_factory([VehicleConfig("uav1", 1, autopilot="ardupilot")])
    g = gcs_for(emu)
    g.connect()
    items = [wp(0, 0.0, 0.0), *[{**it, "seq": it["seq"] + 1} for it in _items(4)]]
    assert g.upload(items).result == ACCEPTED
    got = g.download()
    assert len(got) == 5 and got[0].frame == 0 and got[0].z == pytest.approx(400.0)
    _assert_equal(got[1:], items[1:])


@pytest.mark.parametrize(
    ("autopilot", "param1", "param2", "param3", "mode"),
    [
        ("px4", 1, 4, 4, "AUTO"),  # PX4: main mode AUTO, sub mode MISSION
        ("px4", 1, 4, 5, "RTL"),
        ("px4", 1, (4 << 16) | (3 << 24), 0, "LOITER"),  # the packed heartbeat form is accepted too
        ("px4", 1, 10, 0, None),
        ("px4", 1, 4, 99, None),
        ("px4", 0, 4, 4, None),  # no custom-mode flag: not a PX4 mode change
        ("ardupilot", 1, 10, 0, "AUTO"),
        ("ardupilot", 1, 11, 0, "RTL"),
        # a generic autopilot has no custom modes: base-mode flags only, neither PX4's nor ArduPlane's numbers
        ("generic", 4, 0, 0, "AUTO"),
        ("generic", 92, 0, 0, "AUTO"),  # MAV_MODE_AUTO_DISARMED
        ("generic", 64, 0, 0, "MANUAL"),
        ("generic", 1, 10, 0, None),
        ("generic", 1, 4, 4, None),
    ],
)
def test_set_mode_is_read_as_each_autopilot_reads_it(autopilot, param1, param2, param3, mode) -> None:
    from sim.autopilot import decode_set_mode

    assert decode_set_mode(autopilot, float(param1), float(param2), float(param3)) == mode


@pytest.mark.parametrize("autopilot", ["generic", "px4", "ardupilot"])
@pytest.mark.parametrize("mode", ["AUTO", "MANUAL"])
def test_the_heartbeat_says_a_mode_the_same_flavour_can_set(autopilot, mode) -> None:
    from sim.autopilot import decode_custom_mode, heartbeat_mode

    base, custom = heartbeat_mode(autopilot, mode, armed=True)
    assert decode_custom_mode(autopilot, custom, base & ~128) == mode
    if autopilot == "generic":
        assert custom == 0  # never PX4's packed numbers


def test_a_forged_signature_does_not_lock_out_the_real_ground_station(emulator_factory, gcs_for):
    # A packet signed with the wrong key but a far-future timestamp, on the ground station's own
    # stream (link 0, system 255, component 190): it must be ignored without moving the replay
    # timestamp, or every genuine packet after it would be refused as old.
    import socket

    from sim._mavlink import Codec

    emu = emulator_factory(signing_key=KEY)
    v = emu.vehicle("uav1")
    forger = Codec(255, 190)
    forger.setup_signing(bytes(32), required=True)
    forger.mav.signing.timestamp = 1 << 47
    _, frame = forger.encode("heartbeat", type=6, autopilot=8, base_mode=0, custom_mode=0, system_status=0, mavlink_version=3)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.sendto(frame, emu.endpoints["uav1"])
    assert v.wait_until(lambda x: x.state["rejected"] >= 1, 2.0)
    g = gcs_for(emu, signing_key=KEY)
    g.connect()
    assert g.upload(_items(4)).result == ACCEPTED
    assert len(v.mission_items) == 4
