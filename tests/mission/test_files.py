"""Ground-station files: export → import gives the same items; malformed files are named."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
from plans import make_plan  # noqa: E402

from gcs_planner.errors import InputError  # noqa: E402
from gcs_planner.mission import (  # noqa: E402
    Mission,
    MissionOptions,
    build_mission,
    first_mismatch,
    from_qgc_plan,
    from_wpl,
    to_qgc_plan,
    to_wpl,
)


@pytest.fixture(params=["generic", "px4", "ardupilot"])
def mission(request) -> Mission:
    return build_mission(make_plan(autopilot=request.param), "uav1", MissionOptions(release="servo"))


def test_qgc_round_trip(mission):
    doc = json.loads(json.dumps(to_qgc_plan(mission), allow_nan=False))
    back = from_qgc_plan(doc)
    assert first_mismatch(mission.items, back.items) is None
    assert back.items == mission.items
    assert back.autopilot == mission.autopilot and back.home == mission.home
    assert back.deliveries == mission.deliveries


def test_qgc_document_shape(mission):
    doc = to_qgc_plan(mission)
    assert doc["fileType"] == "Plan" and doc["version"] == 1 and doc["mission"]["version"] == 2
    assert doc["mission"]["plannedHomePosition"] == list(mission.home)
    items = doc["mission"]["items"]
    assert all(len(it["params"]) == 7 for it in items)
    # NaN yaw is null in the file; ArduPilot's home lives in plannedHomePosition, not in items
    assert any(it["params"][3] is None for it in items)
    assert len(items) == len(mission.items) - (1 if mission.autopilot == "ardupilot" else 0)


def test_wpl_round_trip(mission):
    text = to_wpl(mission)
    assert text.splitlines()[0] == "QGC WPL 110"
    back = from_wpl(text, autopilot=mission.autopilot, vehicle_kind=mission.vehicle_kind)
    assert back.items == mission.items
    assert back.autopilot == mission.autopilot
    assert back.home == pytest.approx(mission.home)


def test_every_wpl_file_starts_with_a_home_line(mission):
    """QGroundControl takes line 0 as home whatever the firmware; a first DO_CHANGE_SPEED there
    would put home at 0°, 0° and drop the command."""
    lines = to_wpl(mission).splitlines()
    seq, current, frame, command, *_, lat, lon, alt, _auto = lines[1].split("\t")
    assert (seq, frame, command) == ("0", "0", "16")
    assert (float(lat), float(lon), float(alt)) == pytest.approx(mission.home, abs=1e-7)
    # the mission's own items follow, every one of them
    assert len(lines) - 1 == len(mission.items) + (0 if mission.has_home_item else 1)


def test_a_wpl_file_from_before_home_lines_reads_as_it_stands():
    m = build_mission(make_plan(), "uav1")
    legacy = "QGC WPL 110\n" + "\n".join(to_wpl(m).splitlines()[2:])
    renumbered = legacy.splitlines()
    fixed = ["QGC WPL 110"]
    for i, line in enumerate(renumbered[1:]):
        parts = line.split("\t")
        fixed.append("\t".join([str(i), "1" if i == 0 else "0", *parts[2:]]))
    assert from_wpl("\n".join(fixed) + "\n").items == m.items


def test_json_round_trip(mission):
    back = Mission.from_dict(json.loads(json.dumps(mission.to_dict(), allow_nan=False)))
    assert back.items == mission.items and back.deliveries == mission.deliveries


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("", "QGC WPL 110"),
        ("QGC WPL 110\n0\t1\t0\t16\n", "12 fields"),
        ("QGC WPL 110\n1\t0\t3\t16\t0\t0\t0\t0\t1\t2\t3\t1\n", "out of order"),
        ("QGC WPL 110\n0\t0\t3\t16\t0\tx\t0\t0\t1\t2\t3\t1\n", "line 2"),
    ],
)
def test_bad_wpl_is_named(text, fragment):
    with pytest.raises(InputError, match=fragment):
        from_wpl(text)


def test_bad_qgc_is_named():
    with pytest.raises(InputError, match="fileType"):
        from_qgc_plan({"fileType": "Nope"})
    with pytest.raises(InputError, match="not JSON"):
        from_qgc_plan("{")
    doc = to_qgc_plan(build_mission(make_plan(), "uav1"))
    doc["mission"]["items"][0]["params"] = [0, 1]
    with pytest.raises(InputError, match=r"items\[0\].params"):
        from_qgc_plan(doc)


def test_first_mismatch_names_the_field():
    m = build_mission(make_plan(), "uav1")
    items = list(m.items)
    assert first_mismatch(items, items) is None
    from dataclasses import replace

    off_by_one_unit = [replace(it, x=it.x + 1) if it.seq == 3 else it for it in items]
    assert first_mismatch(items, off_by_one_unit) is None  # within the wire's 1e-7°
    moved = [replace(it, x=it.x + 2) if it.seq == 3 else it for it in items]
    assert "item 3" in first_mismatch(items, moved)
    radius = [replace(it, param2=it.param2 + 1) if it.seq == m.deliveries[0].seq else it for it in items]
    assert f"item {m.deliveries[0].seq}" in first_mismatch(items, radius) and "param2" in first_mismatch(items, radius)
    assert "count" in first_mismatch(items, items[:-1])
    nan_yaw = [replace(it, param4=0.0) if it.seq == m.deliveries[0].seq else it for it in items]
    assert "param4" in first_mismatch(items, nan_yaw)
    assert math.isnan(items[m.deliveries[0].seq].param4)


def test_first_mismatch_compares_param5_to_7_of_commands_without_a_position():
    # A DO command's x, y, z are its param5..7: a vehicle that stores other values there holds a
    # different mission, so the read-back must not be reported verified.
    from dataclasses import replace

    m = build_mission(make_plan(), "uav1")
    items = list(m.items)
    release = next(it for it in items if it.seq == m.deliveries[0].release_seq)
    assert not release.has_position
    for field, value in (("x", release.x + 1234), ("y", release.y - 50), ("z", release.z + 2.5)):
        changed = [replace(it, **{field: value}) if it.seq == release.seq else it for it in items]
        problem = first_mismatch(items, changed)
        assert problem is not None and f"item {release.seq}" in problem, field


def test_qgc_items_are_numbered_from_one_as_qgc_numbers_them(mission):
    # QGC's home is its item 0 for every firmware, so the first mission item is doJumpId 1 also when
    # ArduPilot's home (seq 0) is left out of the list.
    items = to_qgc_plan(mission)["mission"]["items"]
    assert [it["doJumpId"] for it in items] == list(range(1, len(items) + 1))
