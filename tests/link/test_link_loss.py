"""A link cut mid-mission: the vehicle's GCS-loss failsafe per its setting, and the monitor catching up
on the MISSION_ITEM_REACHED it could not hear."""

from __future__ import annotations

import dataclasses
import queue
import time

import pytest
from link_helpers import mission_for, vehicle_config

from gcs_planner.link import VehicleMonitor, upload_mission


def _drain(mon: VehicleMonitor) -> list:
    out = []
    while True:
        try:
            out.append(mon.events.get_nowait())
        except queue.Empty:
            return out


@pytest.mark.parametrize("action", ["continue", "rtl"])
def test_gcs_loss_failsafe_follows_its_setting(emulator_factory, connect, action):
    cfg = dataclasses.replace(vehicle_config(), gcs_failsafe=action, gcs_failsafe_s=2.0)
    emu = emulator_factory([cfg], speedup=20.0)
    assert upload_mission(connect(emu), mission_for(spacing_m=800.0)).verified
    v = emu.vehicle("uav1")
    with VehicleMonitor(connect(emu), 1) as mon:
        mon.arm()
        mon.fly_mission()
        assert v.wait_until(lambda x: x.flight.current_seq >= 2, 10.0)
        v.cut_link(4.0)
        time.sleep(4.5)
        assert v.flight.mode == ("RTL" if action == "rtl" else "AUTO")
        assert any(e.kind == "failsafe" for e in v.flight.log.events) == (action == "rtl")


def test_the_monitor_catches_up_on_items_reached_while_the_link_was_down(emulator_factory, connect):
    emu = emulator_factory([vehicle_config()], speedup=40.0)
    mission = mission_for(spacing_m=800.0)
    assert upload_mission(connect(emu), mission).verified
    v = emu.vehicle("uav1")
    with VehicleMonitor(connect(emu), 1, lost_after_s=1.0) as mon:
        mon.arm()
        mon.fly_mission()
        assert v.wait_until(lambda x: x.flight.current_seq >= 2, 10.0)
        start = v.flight.current_seq
        v.cut_link()
        t_cut = v.flight.time_s
        assert v.wait_until(lambda x: x.flight.current_seq >= start + 4, 20.0)  # it flies on, unheard
        t_back = v.flight.time_s
        v.restore_link()
        assert v.wait_until(lambda x: x.flight.current_seq >= start + 5, 20.0)
        unheard = {seq for seq, t, _d in v.flight.log.reached if t_cut <= t <= t_back}
        # until the monitor has told all of it (it took up to 2 s), not for a fixed time
        events: list = []
        deadline = time.monotonic() + 15.0
        while time.monotonic() < deadline:
            events += _drain(mon)
            reached = {e.seq for e in events if e.kind == "reached"}
            if unheard <= reached and any(e.kind == "heartbeat_back" for e in events):
                break
            time.sleep(0.05)
        events += _drain(mon)
    reached = {e.seq for e in events if e.kind == "reached"}
    assert unheard and unheard <= reached, (sorted(unheard), sorted(reached))  # reported although never heard
    caught = [e for e in events if e.kind == "reached" and "caught up" in e.text]
    assert caught and all(start <= e.seq < start + 5 for e in caught)
    assert any(e.kind == "heartbeat_lost" for e in events) and any(e.kind == "heartbeat_back" for e in events)
