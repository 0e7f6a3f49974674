"""An operation's checkpoint and reattach without a flight: the round trip, the catch-up rule, no vehicle answering.

The reattach of a real flight (kill -9 and SIGTERM of the service mid-operation) is
tests/service/test_operations.py::test_an_operation_survives_a_stop_and_a_kill_of_the_service.
"""

from __future__ import annotations

import json
import socket
from dataclasses import replace

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs_planner.cli.operate import _table
from gcs_planner.errors import InputError
from gcs_planner.link import upload_mission
from gcs_planner.mission import build_mission
from gcs_planner.model import Site
from gcs_planner.operation import EventKind, Operation, OperationOptions, UavPhase, VehicleLink
from gcs_planner.operation.attach import VehicleFound, released_while_away
from gcs_planner.operation.state import Delivery


def _silent_port() -> int:
    """A loopback UDP port nobody answers on."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _operation(plan) -> Operation:
    links = [VehicleLink(u, f"udpout:127.0.0.1:{_silent_port()}", i) for i, u in enumerate(("uav1", "uav2"), start=1)]
    return Operation(plan, links, OperationOptions(heartbeat_timeout_s=0.5))


def test_a_checkpoint_restores_to_the_same_checkpoint(small_plan):
    op = _operation(small_plan)
    op.add_site(Site("e", (-600.0, 700.0), "relief", 2.0))
    op._tick()  # the operation's thread takes the site in (a SITE_ADDED trigger, pending: nothing flies)
    op.deliveries.append(Delivery("a", "uav1", 12.0, (-410.0, 290.0), 14.1, 50.0))
    op.replans.append({"reason": "OPERATOR: test", "status": "KEPT", "latency_s": 0.5})
    ckpt = json.loads(json.dumps(op.checkpoint()))
    again = Operation.restore(ckpt, events=op.events)
    assert again.snapshot()["replans"] == op.replans  # the records, not their count
    assert "replans 1" in _table(again, "").title  # the CLI's live table reads them
    assert again.checkpoint() == ckpt
    assert again.has_site("e") and again.problem.site("e").value == 2.0
    assert [t.kind.value for t in again._pending] == ["SITE_ADDED"]
    assert again.events == op.events and ckpt["seq"] == len(op.events) == 1
    with pytest.raises(InputError, match="version"):
        Operation.restore({**ckpt, "version": 99})
    with pytest.raises(InputError, match="not an operation checkpoint"):
        Operation.restore({"plan": ckpt["plan"]})


def test_no_vehicle_answering_leaves_it_detached_and_abort_still_ends_it(small_plan):
    ckpt = json.loads(json.dumps(_operation(small_plan).checkpoint()))
    op = Operation.restore(ckpt, options=OperationOptions(heartbeat_timeout_s=0.5))
    found = op.attach(timeout_s=0.5)
    assert not op.running and set(found) == {"uav1", "uav2"}
    assert all(not f.reached and "unreachable" in f.reason for f in found.values()), found
    err = op.events[-1]
    assert err.kind == EventKind.ERROR and "reattach failed" in err.message and "uav1" in err.message
    op.abort()
    assert op.wait(10)
    assert [e.kind for e in op.events][-2:] == [EventKind.ABORTED, EventKind.FINISHED]
    assert {op.uav(u).phase for u in ("uav1", "uav2")} == {UavPhase.LOST}
    assert "RTL not sent" in op.uav("uav1").phase_reason
    assert [e.seq for e in op.events] == list(range(len(op.events)))
    op.stop()
    # restored after its end (a service killed before it marked the row finished): it stays ended, logs nothing
    ended = Operation.restore(json.loads(json.dumps(op.checkpoint())), events=op.events)
    assert ended.attach(timeout_s=0.5) == {} and ended.finished.is_set() and not ended.running
    assert ended.events == op.events


@settings(max_examples=40)
@given(current=st.integers(-1, 60), complete=st.booleans(), done=st.sets(st.sampled_from("abcd")))
def test_released_while_away_is_what_the_progress_passed_and_the_log_lacks(small_plan, current, complete, done):
    mission = build_mission(small_plan, "uav1")
    found = VehicleFound("uav1", True, mission_current=current, mission_complete=complete, matched="current")
    got = [n.site for n in released_while_away(mission, done, found)]
    passed = [n.site for n in mission.deliveries if complete or 0 <= n.seq < current]
    assert got == [s for s in passed if s not in done]


def test_attach_follows_the_mission_being_uploaded_and_loses_a_vehicle_flying_another(small_plan, flight):
    """The truth is what each vehicle holds: uav2 the mission whose upload the stop cut short, uav1 a foreign one."""
    f = flight(small_plan, speedup=1.0)  # slow: nothing is delivered while the test swaps missions
    f.op.start()
    ckpt = json.loads(json.dumps(f.op.checkpoint()))
    f.op.stop()
    held = {u: f.op.mission(u) for u in ("uav1", "uav2")}
    # uav2: a new mission (its last waypoint moved) went up, and the checkpoint knew it was going
    new = replace(held["uav2"], items=tuple(replace(it, x=it.x + 900) if it.seq == len(held["uav2"].items) - 1 else it
                                            for it in held["uav2"].items))
    ckpt["uavs"]["uav2"]["switching"] = {"mission": new.to_dict(), "route": small_plan.vehicle("uav2").route.to_dict(),
                                         "origin_vehicle_s": 0.0, "deviation_time_s": 0.0}
    # uav1: someone else's mission (its first waypoint moved), which the operation never gave it
    foreign = replace(held["uav1"], items=tuple(replace(it, y=it.y + 900) if it.seq == 1 else it for it in held["uav1"].items))
    for uid, m in (("uav2", new), ("uav1", foreign)):
        host, port = f.emu.endpoints[uid]
        assert upload_mission(f"udpout:{host}:{port}", m, timeout_s=20).verified
    op = Operation.restore(ckpt, events=f.op.events, options=f.op.options)
    try:
        found = op.attach(timeout_s=5.0)
        assert found["uav2"].matched == "switching" and found["uav2"].followable, found["uav2"]
        assert not found["uav1"].followable and "another mission" in found["uav1"].reason, found["uav1"]
        assert "item 1" in (found["uav1"].mismatch or ""), found["uav1"]
        kinds = [e.kind for e in op.events]
        assert kinds[:3] == [EventKind.STARTED, EventKind.ATTACHED, EventKind.UAV_LOST], kinds
        assert op.mission("uav2") is not None and op.mission("uav2").items == new.items
        assert op.uav("uav1").phase == UavPhase.LOST and "another mission" in op.uav("uav1").phase_reason
        assert op.uav("uav2").phase == UavPhase.FLYING and op.running
    finally:
        op.stop()


def _windy_log(n: int = 240, hz: float = 2.0, seed: int = 2) -> dict:
    """Wind telemetry of a vehicle circling in (3, −2) m/s with white gusts: far outside the small plan's calm set."""
    import numpy as np

    rng = np.random.default_rng(seed)
    rows = []
    for k in range(n):
        psi = 8.0 * k / n
        wind = np.array([3.0, -2.0]) + 0.4 * rng.standard_normal(2)
        ground = 20.0 * np.array([np.sin(psi), np.cos(psi)]) + wind
        rows.append({"time_s": 100.0 + k / hz, "ground_velocity_en_m_s": [float(ground[0]), float(ground[1])],
                     "airspeed_m_s": 20.0, "heading_from_north_rad": float(psi)})
    return {"gnss_fix": True, "telemetry": rows}


def test_a_restart_between_two_wind_checks_gives_the_verdict_it_would_have_given(small_plan):
    """The window of telemetry and the OUTSIDE count live in the checkpoint: the second check still fires."""
    from gcs_planner.link import VehicleMonitor

    def flying(op: Operation, log: dict | None) -> dict:
        sources = {}
        for uid, u in op._uavs.items():
            u.state.phase = UavPhase.FLYING
            mon = op._monitor_for(u) if log is None else VehicleMonitor(u.link.connection, u.link.system_id)
            if log is not None:
                mon.seed_wind_telemetry(log)
            u.monitor = sources[uid] = mon  # never started: the recorded telemetry is all it has
        return sources

    op = _operation(small_plan)
    sources = flying(op, _windy_log())
    first = op._wind_watch.read(sources, op.problem.disturbance)
    assert first.check is not None and first.check.outside and first.outside_in_row == 1 and not first.fire, first.reason
    ckpt = json.loads(json.dumps(op.checkpoint()))
    assert len(ckpt["uavs"]["uav1"]["wind_telemetry"]["rows"]) == 121  # one window (60 s at 2 Hz), not the whole log
    without = op._wind_watch.read(sources, op.problem.disturbance)  # no restart: the second OUTSIDE fires
    again = Operation.restore(ckpt, options=op.options)
    kept = again.checkpoint()  # restored, not yet attached (or detached): it keeps what it was given
    assert kept["wind"] == ckpt["wind"] and kept["uavs"]["uav1"]["wind_telemetry"] == ckpt["uavs"]["uav1"]["wind_telemetry"]
    restored = flying(again, None)  # the monitors a reattach would connect, holding the stored window
    assert restored["uav1"].wind_log(60.0)["telemetry"] == sources["uav1"].wind_log(60.0)["telemetry"]
    after = again._wind_watch.read(restored, again.problem.disturbance)
    assert after.fire and without.fire, (after.reason, without.reason)
    assert (after.reason, after.used, after.estimate.mean_m_s) == (without.reason, without.used, without.estimate.mean_m_s)
