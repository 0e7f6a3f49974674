"""Live operations against the in-process emulator: each trigger, a refusal, an infeasible replan."""

from __future__ import annotations

import pytest
from ops_helpers import variant

from gcs_planner.link import download_mission
from gcs_planner.mission import first_mismatch
from gcs_planner.model import Disturbance, Site
from gcs_planner.operation import OperationOptions, ReplanOptions
from sim import FaultConfig, ScheduledEvent


def _sites_released_by(emu, uav):
    return [d.waypoint_seq for d in emu.vehicle(uav).deliveries]


# generic: under the ArduPlane and PX4 completion rules this small scenario's releases land beyond ε
# (a DELIVERY_MISSED, not the subject here); their in-flight replacement: tests/sim/test_inflight_replace.py
@pytest.mark.parametrize("autopilot", ["generic"])
def test_uav_loss_hands_its_sites_to_the_other_uav(small_plan, flight, autopilot):
    plan = variant(small_plan, autopilot=autopilot)
    lost = "uav2"
    f = flight(plan, events=[ScheduledEvent("uav-loss", 8.0, vehicle_id=lost)])
    f.op.start()
    assert f.op.wait(90), f.kinds()
    kinds = f.kinds()
    assert "UAV_LOST" in kinds and "REPLAN" in kinds, kinds
    lost_ev = next(e for e in f.op.events if e.kind.value == "UAV_LOST")
    assert "no heartbeat" in lost_ev.message
    replan = next(e for e in f.op.events if e.kind.value == "REPLAN")
    assert replan.data["status"] == "REPLANNED" and replan.data["latency_s"] > 0
    assert replan.data["makespan_after_s"] > replan.data["makespan_before_s"]  # one UAV does the work of two
    summary = f.op.snapshot()
    # what the lost UAV had not delivered, the other one did; nothing was released twice by it
    assert summary["missed"] == [], summary
    keeper = "uav1"
    released = [d for d in f.op.deliveries if d.uav_id == keeper]
    assert len({d.site_id for d in released}) == len(released)
    assert len(f.emu.vehicle(keeper).deliveries) == len(released)  # the vehicle's own count agrees


def test_a_vehicle_that_refuses_the_new_mission_keeps_its_old_one(small_plan, flight):
    plan = variant(small_plan, autopilot="ardupilot")
    f = flight(
        plan,
        speedup=5.0,  # room for two replans before uav1 is home
        events=[ScheduledEvent("uav-loss", 8.0, vehicle_id="uav2")],
        faults={"uav1": FaultConfig(refuse_in_flight=True)},
    )
    f.op.start()
    first = f.op.mission("uav1")
    assert f.wait_for(lambda: "INFEASIBLE" in f.kinds(), 60), [(e.kind.value, e.message) for e in f.op.events]
    up = next(e for e in f.op.events if e.kind.value == "UPLOAD")
    assert up.data["uav_id"] == "uav1" and up.data["status"] == "REJECTED", up.data
    assert "keeps its old one" in up.message
    # the second replan pins uav1 to its own mission; the lost UAV's sites have no one left
    infeasible = next(e for e in f.op.events if e.kind.value == "INFEASIBLE")
    assert "UPLOAD_REFUSED" in infeasible.data["reason"]
    assert "keep their missions" in infeasible.message
    host, port = f.emu.endpoints["uav1"]
    held = download_mission(f"udpout:{host}:{port}", 1, timeout_s=20)
    assert first_mismatch(list(first.items), held, home_at_seq0=True) is None


def test_infeasible_replan_leaves_the_missions_alone(small_plan, flight):
    # capacity 2 each: when uav2 is lost, uav1 cannot take its two sites
    plan = variant(small_plan, capacity=2)
    f = flight(plan, events=[ScheduledEvent("uav-loss", 8.0, vehicle_id="uav2")])
    f.op.start()
    first = f.op.mission("uav1")
    assert f.wait_for(lambda: "INFEASIBLE" in f.kinds(), 60), [(e.kind.value, e.message) for e in f.op.events]
    ev = next(e for e in f.op.events if e.kind.value == "INFEASIBLE")
    assert "capacity" in ev.data["why"], ev.data
    assert "UPLOAD" not in f.kinds()
    assert f.op.mission("uav1") is first
    host, port = f.emu.endpoints["uav1"]
    held = download_mission(f"udpout:{host}:{port}", 1, timeout_s=20)
    assert first_mismatch(list(first.items), held) is None


def test_operator_triggers_each_replan_with_its_reason(small_plan, flight):
    wind = Disturbance((0.5, 0.0), ((0.6, 0.0), (0.0, 0.6)), (-1.5, -2.0), (2.5, 2.0))
    f = flight(small_plan)
    f.op.start()
    f.op.add_site(Site("e", (-600.0, 700.0), "relief", 2.0))
    f.op.cancel_site("d")
    f.op.set_site_value("a", 5.0)
    f.op.set_wind(wind)
    f.op.request_replan("test asks")
    assert f.op.wait(120), f.kinds()
    triggers = [e.data["kind"] for e in f.op.events if e.kind.value == "TRIGGER"]
    for kind in ("SITE_ADDED", "SITE_CANCELLED", "SITE_VALUE_CHANGED", "WIND_CHANGED", "OPERATOR"):
        assert kind in triggers, triggers
    snap = f.op.snapshot()
    assert "e" in snap["delivered"], snap
    assert "d" not in snap["delivered"] and "d" not in snap["missed"]  # cancelled: neither
    replans = [r for r in f.op.replans if r["status"] == "REPLANNED"]
    assert replans and all(r["reason"] for r in replans)
    assert all("d" not in seq for r in replans[1:] for seq in r["sequences"].values())


def test_bad_operator_input_is_refused_by_name(small_plan, flight):
    f = flight(small_plan)
    with pytest.raises(ValueError, match="no UAV carries demand type 'medical'"):
        f.op.add_site(Site("m", (0.0, 0.0), "medical", 1.0))
    with pytest.raises(ValueError, match="already exists"):
        f.op.add_site(Site("a", (0.0, 0.0), "relief", 1.0))
    with pytest.raises(ValueError, match="unknown site 'zz'"):
        f.op.cancel_site("zz")
    # an added site counts at once, before the operation's thread takes it in (e.g. while it replans)
    f.op.add_site(Site("n", (0.0, 0.0), "relief", 1.0))
    assert f.op.has_site("n") and not any(s.id == "n" for s in f.op.problem.sites)
    with pytest.raises(ValueError, match="'n' already exists"):
        f.op.add_site(Site("n", (10.0, 0.0), "relief", 1.0))
    f.op.cancel_site("n")
    f.op.set_site_value("n", 2.0)
    with pytest.raises(ValueError, match="unknown UAV 'uav9'"):
        f.op.uav("uav9")
    with pytest.raises(ValueError, match="lost_after_s"):
        OperationOptions(lost_after_s=0)
    with pytest.raises(ValueError, match="budget_s"):
        OperationOptions(replan=ReplanOptions(budget_s=-1))


def test_live_demo_record_has_the_issue_shape(small_plan):
    from gcs_planner.operation.trial import TrialEvents, live_demo

    out = live_demo(small_plan, TrialEvents(kinds=("new-sites",), sites_at_s=5.0), flights=1, compare_static=False,
                    speedup=10.0)
    [f] = out["flights"]
    assert set(f) == {"seed", "closed_loop"}
    rec = f["closed_loop"]
    assert set(rec) == {"deliveries", "replans", "makespan_s", "sites_total"}
    assert rec["sites_total"] == 4 + 3  # the three urgent sites count
    assert all(set(d) == {"site_id", "uav_id", "within_eps", "miss_m"} for d in rec["deliveries"])
    assert rec["replans"] and all(
        set(r) == {"reason", "latency_s", "makespan_before_s", "makespan_after_s"} and "SITE_ADDED" in r["reason"]
        for r in rec["replans"][:1]
    )
    assert {d["site_id"] for d in rec["deliveries"] if d["within_eps"]} >= {"urgent1", "urgent2", "urgent3"}


def test_positions_advance_and_requests_answer_while_a_replan_computes(small_plan, flight, monkeypatch):
    """A replan held back on purpose: GET's positions keep moving, an operator's request does not wait for it."""
    import threading

    from gcs_planner.operation import live

    computing, release = threading.Event(), threading.Event()
    real = live.replan

    def slow_replan(*args, **kw):
        computing.set()
        release.wait(30.0)  # held until the test has seen what it came for
        return real(*args, **kw)

    monkeypatch.setattr(live, "replan", slow_replan)
    f = flight(small_plan, options=OperationOptions(lost_after_s=2.5, replan=ReplanOptions(budget_s=3.0), improve=False))
    f.op.start()
    try:
        f.op.request_replan("a slow one")
        assert computing.wait(20.0), f.kinds()
        seen = f.op.snapshot()["uavs"]["uav1"]
        # the vehicle flies on (8× speed-up): its position and clock in the snapshot must follow it
        assert f.wait_for(lambda: f.op.snapshot()["uavs"]["uav1"]["flight_time_s"] > seen["flight_time_s"] + 2.0, 20.0), seen
        now = f.op.snapshot()["uavs"]["uav1"]
        assert (now["x_m"], now["y_m"]) != (seen["x_m"], seen["y_m"])
        # an operator's request is answered while the replan still computes (it is released only after)
        added = threading.Thread(target=f.op.add_site, args=(Site("late", (-600.0, 700.0), "relief", 1.0),))
        added.start()
        added.join(20.0)
        assert not added.is_alive() and not release.is_set() and f.op.has_site("late")
    finally:
        release.set()
    assert f.wait_for(lambda: "REPLAN" in f.kinds(), 30.0), f.kinds()
    assert f.wait_for(lambda: any(e.data.get("kind") == "SITE_ADDED" for e in f.op.events), 30.0), f.kinds()


def test_a_replan_while_a_uav_flies_home_without_sites_plans_it_from_its_telemetry(small_plan, flight):
    # uav1's two sites cancelled: the replan leaves it no site, and its new mission flies it home. Its
    # route then has no trajectory; the next replan, asked while it is still on the way, once asserted
    # on that route's trajectory and the operation's thread died, every later request unanswered.
    f = flight(small_plan)
    mine = set(small_plan.vehicle("uav1").sequence)
    assert mine, small_plan.vehicle("uav1").sequence
    f.op.start()
    for s in sorted(mine):
        f.op.cancel_site(s)
    assert f.wait_for(lambda: any(r["status"] == "REPLANNED" and not r["sequences"].get("uav1") for r in f.op.replans), 60), f.kinds()
    emptied = len(f.op.replans)
    assert f.op.snapshot()["uavs"]["uav1"]["phase"] == "FLYING"  # on its way home
    f.op.request_replan("while uav1 flies home with no site")
    assert f.wait_for(lambda: len(f.op.replans) > emptied, 60), f.kinds()
    assert "ERROR" not in f.kinds(), [e.message for e in f.op.events if e.kind.value == "ERROR"]
    assert f.op.wait(120), f.kinds()
    assert f.kinds()[-1] == "FINISHED", f.kinds()
