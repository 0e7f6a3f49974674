"""A stop or an abort while a replan computes: it wins at once, nothing is uploaded after it, no thread is left."""

from __future__ import annotations

import threading

import pytest

from gcs_planner.operation import OperationOptions, ReplanOptions


@pytest.fixture
def held_replan(monkeypatch):
    """The replan's compute held until the test releases it (set at teardown at the latest)."""
    from gcs_planner.operation import live

    computing, release, returned = threading.Event(), threading.Event(), threading.Event()
    real = live.replan

    def slow_replan(*args, **kw):
        computing.set()
        release.wait(30.0)
        try:
            return real(*args, **kw)
        finally:
            returned.set()

    monkeypatch.setattr(live, "replan", slow_replan)
    yield computing, release, returned
    release.set()


def _options():
    return OperationOptions(lost_after_s=2.5, replan=ReplanOptions(budget_s=2.0), improve=False)


def _after(op, seq, *kinds):
    return [e for e in op.events if e.seq > seq and e.kind.value in kinds]


@pytest.mark.parametrize("autopilot", ["generic"])
def test_stop_while_a_replan_computes_ends_the_loop_and_uploads_nothing(small_plan, flight, held_replan, autopilot):
    computing, release, returned = held_replan
    f = flight(small_plan, options=_options())
    f.op.start()
    f.op.request_replan("held on purpose")
    assert computing.wait(20.0), f.kinds()
    last = f.op.events[-1].seq
    stopper = threading.Thread(target=f.op.stop)
    stopper.start()
    # the loop ends while the compute is still held (it used to wait for it, then upload its plan)
    assert f.wait_for(lambda: not f.op.running, 10.0)
    assert not returned.is_set()
    release.set()
    stopper.join(20.0)
    assert not stopper.is_alive() and returned.is_set()
    assert _after(f.op, last, "REPLAN", "UPLOAD") == []
    assert f.op.replans == []
    assert not [t for t in threading.enumerate() if t.name.startswith(("replan", "wind"))]
    # the trigger the stopped replan had taken is still owed: a restart replans for it
    assert [t["kind"] for t in f.op.checkpoint()["pending"]] == ["OPERATOR"]


@pytest.mark.parametrize("autopilot", ["generic"])
def test_abort_while_a_replan_computes_wins_and_no_mission_follows_the_rtl(small_plan, flight, held_replan, autopilot):
    computing, release, returned = held_replan
    f = flight(small_plan, options=_options())
    f.op.start()
    f.op.request_replan("held on purpose")
    assert computing.wait(20.0), f.kinds()
    f.op.abort("the operator aborted mid-replan")
    # the abort is taken while the compute is still held (it used to wait out the whole replan)
    assert f.wait_for(lambda: "ABORTED" in f.kinds(), 10.0), f.kinds()
    assert not returned.is_set()
    aborted = next(e.seq for e in f.op.events if e.kind.value == "ABORTED")
    release.set()
    assert returned.wait(20.0)
    f.op.stop()
    assert _after(f.op, aborted, "REPLAN", "UPLOAD") == []
    assert all(u["phase"] == "ABORTED" for u in f.op.snapshot()["uavs"].values()), f.op.snapshot()["uavs"]
