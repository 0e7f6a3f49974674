"""A mission replaced while flying AUTO, per flavour, as the autopilots' sources do it (docs/operations.md)."""

from __future__ import annotations

import pytest
from sim_missions import wp

from sim import VehicleConfig


def _line(n: int, north_m: float, *, first: int = 0) -> list[dict]:
    """``n`` waypoints 600 m apart going east at ``north_m``; seq numbering from ``first``."""
    return [wp(first + i, 600.0 * (i + 1), north_m, radius_m=20.0) for i in range(n)]


def _home(items: list[dict]) -> list[dict]:
    return [{**wp(0, 0.0, 0.0), "frame": 0, "current": 1}, *items]


def _start(emulator_factory, gcs_for, autopilot):
    cfg = VehicleConfig("uav1", 1, start_speed_m_s=25.0, airspeed_m_s=(10.0, 30.0), autopilot=autopilot)
    emu = emulator_factory([cfg], speedup=40.0)
    v = emu.vehicle("uav1")
    g = gcs_for(emu)
    g.connect()
    first = 1 if autopilot == "ardupilot" else 0
    old = _line(6, 0.0, first=first)
    assert g.upload(_home(old) if first else old).result == 0
    assert g.command(400, 1) == 0
    assert g.command(300) == 0
    assert v.wait_until(lambda x: x.state["current_seq"] >= first + 3, 30.0), v.state
    return v, g, first


def _replace(g, items):
    assert g.upload(items).result == 0


def test_generic_restarts_the_new_mission_at_its_first_item(emulator_factory, gcs_for):
    v, g, first = _start(emulator_factory, gcs_for, "generic")
    _replace(g, _line(5, 2000.0))
    assert v.state["current_seq"] == 0
    assert any("restarted" in e.message for e in v.events if e.kind == "mission_replaced")


@pytest.mark.parametrize("marked", [None, 2])
def test_px4_takes_the_item_marked_current_else_keeps_the_index(emulator_factory, gcs_for, marked):
    v, g, first = _start(emulator_factory, gcs_for, "px4")
    before = v.state["current_seq"]
    new = _line(5, 2000.0)
    if marked is not None:
        new[marked]["current"] = 1
    _replace(g, new)
    want = marked if marked is not None else min(before, len(new) - 1)
    assert v.state["current_seq"] == want


def test_ardupilot_keeps_the_index_and_flies_its_cached_target_until_told(emulator_factory, gcs_for):
    v, g, first = _start(emulator_factory, gcs_for, "ardupilot")
    before = v.state["current_seq"]
    new = _home(_line(5, 2000.0, first=1))
    _replace(g, new)
    assert v.state["current_seq"] == before
    # the cached old target (on the line north 0) is the one reached next, at the old index
    reached_before = len(v.flight_log["reached"])
    assert v.wait_until(lambda x: len(x.flight_log["reached"]) > reached_before, 20.0)
    seq, _t, dist = v.flight.log.reached[reached_before]
    assert seq == before and dist <= 20.0 + 1e-6
    # DO_SET_MISSION_CURRENT restarts at an item of the new mission at once
    assert g.command(224, 2) == 0
    assert v.state["current_seq"] == 2
