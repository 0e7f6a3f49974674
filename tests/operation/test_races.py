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


def _replan_held(flight, plan, held_replan):
    """A flight whose operation is inside a replan's compute, held there until ``release`` is set."""
    computing, _, _ = held_replan
    f = flight(plan, options=_options())
    f.op.start()
    f.op.request_replan("held on purpose")
    assert computing.wait(20.0), f.kinds()
    return f


def _after(op, seq, *kinds):
    return [e for e in op.events if e.seq > seq and e.kind.value in kinds]


@pytest.mark.parametrize("autopilot", ["generic"])
def test_stop_while_a_replan_computes_ends_the_loop_and_uploads_nothing(small_plan, flight, held_replan, autopilot):
    f = _replan_held(flight, small_plan, held_replan)
    _, release, returned = held_replan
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
    f = _replan_held(flight, small_plan, held_replan)
    _, release, returned = held_replan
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


@pytest.fixture
def held_search(monkeypatch):
    """Only the improve search's compute held (a quick repair runs as it is), until the test releases it."""
    from gcs_planner.operation import live

    searching, release = threading.Event(), threading.Event()
    real = live.replan

    def slow_search(inp, warm, options):
        if options.mode == "search":
            searching.set()
            release.wait(30.0)
        return real(inp, warm, options)

    monkeypatch.setattr(live, "replan", slow_search)
    yield searching, release
    release.set()


def _searching_options():
    return OperationOptions(lost_after_s=2.5, replan=ReplanOptions(budget_s=2.0), improve=True)


@pytest.mark.parametrize("autopilot", ["generic"])
def test_a_request_during_the_improve_search_is_repaired_first_and_the_search_dropped(small_plan, flight, held_search,
                                                                                      autopilot):
    searching, release = held_search
    f = flight(small_plan, options=_searching_options())
    f.op.start()
    f.op.request_replan("first")
    assert searching.wait(30.0), f.kinds()
    f.op.request_replan("second, during the search")
    # its repair runs while the search is still held (it used to wait for the search's whole budget)
    assert f.wait_for(lambda: any("second" in r["reason"] and r["mode"] != "search" for r in f.op.replans), 20.0), \
        f.op.replans
    assert not release.is_set()
    assert [r["mode"] for r in f.op.replans].count("search") == 0  # the stale search left no record and no switch


@pytest.mark.parametrize("autopilot", ["generic"])
def test_an_improve_search_that_ends_after_a_uav_went_silent_is_discarded(small_plan, flight, held_search, autopilot):
    searching, release = held_search
    f = flight(small_plan, options=_searching_options())
    f.op.start()
    f.op.request_replan("first")
    assert searching.wait(30.0), f.kinds()
    f.emu.vehicle("uav2").cut_link()
    assert f.wait_for(lambda: f.op.snapshot()["uavs"]["uav2"]["heartbeat_age_s"] > 3.0, 20.0)
    release.set()
    assert f.wait_for(lambda: any(r["mode"] == "search" for r in f.op.replans), 20.0), f.op.replans
    search = next(r for r in f.op.replans if r["mode"] == "search")
    assert search["status"] == "KEPT" and "uav2 went silent" in search["why"], search
    assert f.wait_for(lambda: "UAV_LOST" in f.kinds(), 20.0), f.kinds()


@pytest.mark.parametrize(("xy_m", "value", "field"), [((float("nan"), 0.0), 1.0, "x_m"), ((0.0, float("inf")), 1.0, "y_m"),
                                                      ((0.0, 0.0), -1.0, "value")])
def test_a_site_with_a_bad_number_is_refused_by_name_before_it_is_stored(small_plan, xy_m, value, field):
    """The library's add_site (the CLI's, any caller's besides the REST model): nothing stored, nothing queued."""
    from gcs_planner.errors import InputError
    from gcs_planner.model import Site
    from gcs_planner.operation import Operation, VehicleLink

    stored = []
    links = [VehicleLink(u, "udpout:127.0.0.1:9", i) for i, u in enumerate(("uav1", "uav2"), start=1)]
    op = Operation(small_plan, links, on_request=stored.append)  # never started: nothing connects
    with pytest.raises(InputError, match=field):
        op.add_site(Site("bad", xy_m, "relief", value))
    assert stored == [] and not op.has_site("bad") and op._commands.empty()
    op.add_site(Site("good", (-600.0, 700.0), "relief", 1.0))
    assert [r.id for r in stored] == [0]  # numbering not spent on the refused one
