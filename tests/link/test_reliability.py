"""Uploads over bad links: every run ends verified or with a clean failure, and a failure keeps the old mission.

Faults are the emulator's, in both directions and on every message type (ACKs included). Timeouts are the
protocol's own (1.5 s / 0.25 s, 5 retries); missions are kept short so the suite stays quick: two sites,
13 items for the old mission and 16 for the new. A transfer's time is about its items times a round trip
(each item is asked for on its own), so the five-site missions (27 and 33 items) took twice as long and
tried the same rules.
"""

from __future__ import annotations

import pytest
from link_helpers import as_tuples, held, mission_for, vehicle_config

from gcs_planner.link import Timeouts, UploadStatus, upload_mission
from sim import FaultConfig, LinkFaults

OVERALL_S = 40.0


def _old_and_new():
    return mission_for(spacing_m=1500.0, sites=2), mission_for(spacing_m=800.0, sites=2)


def _assert_clean(emu, old, new, result) -> None:
    stored = held(emu)
    if result.verified:
        assert stored == as_tuples(new), "verified, but the vehicle holds something else"
        return
    assert result.status in (UploadStatus.TIMEOUT, UploadStatus.REJECTED), result
    assert result.reason
    # never a half-written list: the old mission, or (if only the read-back failed) the whole new one
    assert stored in (as_tuples(old), as_tuples(new))
    if result.upload_s < result.elapsed_s and "read-back" not in result.reason:
        assert stored == as_tuples(old)


@pytest.mark.parametrize("loss", [0.0, 0.05, 0.10, 0.20, 0.30])
def test_loss_both_ways(emulator_factory, connect, loss):
    emu = emulator_factory([vehicle_config()], speedup=50.0, seed=int(loss * 100), faults=FaultConfig.lossy(loss))
    old, new = _old_and_new()
    first = upload_mission(connect(emu), old, timeouts=Timeouts(overall_s=OVERALL_S))
    if not first.verified:
        # nothing stored before: now nothing, or all of it when only the read-back failed
        assert held(emu) in ([], as_tuples(old))
        return
    result = upload_mission(connect(emu), new, timeouts=Timeouts(overall_s=OVERALL_S))
    _assert_clean(emu, old, new, result)
    if loss == 0.0:
        assert result.verified and result.retries == 0
    assert result.upload_s <= OVERALL_S + 12.0  # the hard stop holds (heartbeat wait included)


@pytest.mark.parametrize(
    "faults",
    [
        pytest.param(FaultConfig(to_vehicle=(LinkFaults(duplicate_probability=0.3),), from_vehicle=(LinkFaults(duplicate_probability=0.3),)), id="duplicates"),
        pytest.param(FaultConfig(to_vehicle=(LinkFaults(delay_s=0.05, jitter_s=0.2),), from_vehicle=(LinkFaults(delay_s=0.05, jitter_s=0.2),)), id="late-and-reordered"),
        pytest.param(FaultConfig(nack_probability=0.2), id="ardupilot-nacks"),
        pytest.param(FaultConfig(from_vehicle=(LinkFaults(drop_probability=0.5, message_types=frozenset({"MISSION_ACK"})),)), id="acks-lost"),
        pytest.param(
            FaultConfig(
                to_vehicle=(LinkFaults(drop_probability=0.1, duplicate_probability=0.1, jitter_s=0.1),),
                from_vehicle=(LinkFaults(drop_probability=0.1, duplicate_probability=0.1, jitter_s=0.1),),
                nack_probability=0.1,
            ),
            id="everything",
        ),
    ],
)
def test_duplicates_late_items_and_nacks(emulator_factory, connect, faults):
    emu = emulator_factory([vehicle_config()], speedup=50.0, seed=3, faults=faults)
    old, new = _old_and_new()
    first = upload_mission(connect(emu), old, timeouts=Timeouts(overall_s=OVERALL_S))
    if not first.verified:
        assert held(emu) in ([], as_tuples(old))
        return
    result = upload_mission(connect(emu), new, timeouts=Timeouts(overall_s=OVERALL_S))
    _assert_clean(emu, old, new, result)


def test_upload_that_gives_up_leaves_the_old_mission(emulator_factory, connect):
    # every item the vehicle would receive is lost: the vehicle keeps asking, we give up and cancel
    faults = FaultConfig(to_vehicle=(LinkFaults(drop_probability=1.0, message_types=frozenset({"MISSION_ITEM_INT"})),))
    emu = emulator_factory([vehicle_config()], speedup=50.0, seed=5, faults=faults)
    old, new = _old_and_new()
    v = emu.vehicle("uav1")
    v.faults = FaultConfig()
    assert upload_mission(connect(emu), old).verified
    v.faults = faults
    # the protocol's 8 s without progress before giving up is not what is tested here: 2 s gives up sooner
    result = upload_mission(connect(emu), new, timeouts=Timeouts(overall_s=OVERALL_S, stall_s=2.0))
    assert result.status == UploadStatus.TIMEOUT and not result.verified
    assert v.wait_until(lambda veh: not veh.state["upload_in_progress"], 15.0)
    assert held(emu) == as_tuples(old)
