"""Uploads against vehicles with real autopilots' protocol timings, over lossy links.

The emulator's ``spec`` peer re-requests an item only after 1.5 s, ignores duplicates and never repeats
a lost final ACK; ``ardupilot`` NACKs duplicates and re-requests after 1 s. The result must say what
the vehicle really holds: a lost ACK is settled by a read-back. (Success rates over 20 trials per loss
rate are bench/upload.py's; these runs check the mechanisms.)
"""

from __future__ import annotations

import time

import pytest
from link_helpers import as_tuples, held, mission_for, vehicle_config

from gcs_planner.link import Timeouts, UploadStatus, upload_mission
from sim import FaultConfig, LinkFaults


def _lossy(loss: float, peer: str) -> FaultConfig:
    rule = (LinkFaults(drop_probability=loss),)
    return FaultConfig(to_vehicle=rule, from_vehicle=rule, mission_peer=peer)


@pytest.mark.parametrize(("peer", "loss", "seed"), [("spec", 0.2, 1)])
def test_a_lossy_upload_to_a_spec_timed_vehicle_is_verified(emulator_factory, connect, peer, loss, seed):
    emu = emulator_factory([vehicle_config()], speedup=50.0, seed=seed, faults=_lossy(loss, peer))
    mission = mission_for(spacing_m=1500.0)
    res = upload_mission(connect(emu), mission, timeouts=Timeouts(overall_s=60.0))
    assert res.status == UploadStatus.VERIFIED, res.reason
    assert held(emu) == as_tuples(mission)
    assert res.retries > 0  # the loss was real


@pytest.mark.parametrize("backend", ["pymavlink", "mavsdk"])
def test_every_final_ack_lost_the_read_back_decides(emulator_factory, connect, backend):
    acks_lost = FaultConfig(from_vehicle=(LinkFaults(drop_probability=1.0, message_types=frozenset({"MISSION_ACK"})),), mission_peer="spec")
    emu = emulator_factory([vehicle_config()], speedup=50.0, seed=4, faults=acks_lost)
    mission = mission_for(spacing_m=1500.0)
    # a short wait for the final ACK: the read-back, not the wait, is what is tested
    res = upload_mission(connect(emu), mission, backend=backend, timeouts=Timeouts(answer_s=0.5, overall_s=30.0))
    assert held(emu) == as_tuples(mission)  # the vehicle took it …
    assert res.status == UploadStatus.VERIFIED, res.reason  # … and the result says so
    assert "without the vehicle's ACK" in res.reason


def test_an_upload_the_vehicle_never_completes_is_not_verified_and_says_why(emulator_factory, connect):
    # the last item never reaches the vehicle: it keeps its old list, and the result must not claim otherwise
    emu = emulator_factory([vehicle_config()], speedup=50.0, seed=5, faults=FaultConfig(mission_peer="spec"))
    old = mission_for(spacing_m=1500.0)
    assert upload_mission(connect(emu), old).verified
    new = mission_for(spacing_m=800.0)
    v = emu.vehicle("uav1")
    v.faults = FaultConfig(to_vehicle=(LinkFaults(drop_probability=1.0, message_types=frozenset({"MISSION_ITEM_INT"})),), mission_peer="spec")
    res = upload_mission(connect(emu), new, timeouts=Timeouts(overall_s=30.0, stall_s=3.0))
    assert res.status == UploadStatus.TIMEOUT and not res.verified
    assert held(emu) == as_tuples(old)


def test_mavsdk_is_held_to_the_timeout(emulator_factory, connect):
    # MAVSDK keeps re-trying at its own pace; the call is cancelled from outside at the timeout
    items_lost = FaultConfig(to_vehicle=(LinkFaults(drop_probability=1.0, message_types=frozenset({"MISSION_ITEM_INT"})),))
    emu = emulator_factory([vehicle_config()], speedup=50.0, seed=6, faults=items_lost)
    t0 = time.monotonic()
    res = upload_mission(connect(emu), mission_for(spacing_m=800.0), backend="mavsdk", timeouts=Timeouts(overall_s=4.0))
    assert res.status in (UploadStatus.TIMEOUT, UploadStatus.FAILED) and not res.verified, res
    assert time.monotonic() - t0 < 4 * 4.0 + 10.0  # upload and read-back each cut at 4 s (heartbeat wait besides)
    assert held(emu) == []
