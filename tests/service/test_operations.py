"""A live operation over REST against emulated vehicles: start, deliveries, sites, a replan on the stream, abort."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import httpx
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from gcs_planner.service.operations import json_safe
from sim import setup_from_scenario

from .conftest import API_KEY, READ_KEY
from .test_fleet import _register, _wait
from .test_stopping import _alive, _descendants, _free_port, _wait_for

sys.path.insert(0, str(Path(__file__).parents[1] / "operation"))
from ops_helpers import small_scenario  # noqa: E402


@pytest.fixture(scope="module")
def small_plan() -> dict:
    from gcs_planner.assignment import PlannerOptions, plan_problem
    from gcs_planner.model import problem_from_scenario
    from gcs_planner.scenario import parse_scenario

    sc = parse_scenario(small_scenario())
    plan = plan_problem(problem_from_scenario(sc), PlannerOptions(budget_s=30, executor="inline"), scenario=sc)
    assert plan.ok, plan.reason
    return plan.to_dict()


def _events(svc: Any, op_id: str, until: Any, timeout_s: float, after: int = -1) -> list[tuple[str, dict]]:
    """Read the operation's event stream (with the read key) until ``until(name, data)`` or ``done``."""
    got: list[tuple[str, dict]] = []
    with svc.client(key=READ_KEY) as c, c.stream("GET", f"/api/operations/{op_id}/events", params={"after": after},
                                                   timeout=httpx.Timeout(timeout_s)) as r:
        assert r.status_code == 200, r.read()
        name = None
        deadline = time.monotonic() + timeout_s
        for line in r.iter_lines():
            if line.startswith("event: "):
                name = line[7:]
            elif line.startswith("data: "):
                data = json.loads(line[6:])
                got.append((name or "", data))
                if name == "done" or until(name, data):
                    return got
            assert time.monotonic() < deadline, f"no such event in {timeout_s} s: {[n for n, _ in got]}"
    return got


def test_operation_over_rest(service, client, emulator_factory, small_plan):
    setup = setup_from_scenario(small_plan["scenario"])
    emu = emulator_factory(list(setup.vehicles), wind=setup.wind, origin=setup.origin, speedup=8.0, seed=1)
    vehicles = _register(client, emu)
    for v in vehicles.values():
        _wait(lambda v=v: client.get(f"/api/vehicles/{v['id']}").json()["link"].get("alive"), 20, "heartbeats")
    r = client.post("/api/scenarios", json=small_plan["scenario"])
    assert r.status_code == 201, r.text
    r = client.post("/api/plans", json=small_plan, params={"scenario_id": r.json()["id"]})
    assert r.status_code == 201, r.text
    pid = r.json()["id"]
    options = {"lost_after_s": 2.5, "budget_s": 3.0}

    # refused before anything flies: an unknown UAV, an unknown vehicle, no change key, an unknown plan
    r = client.post("/api/operations", json={"plan_id": pid, "vehicles": {"uav9": "uav1"}})
    assert r.status_code == 422 and r.json()["path"] == "body.vehicles.uav9", r.text
    r = client.post("/api/operations", json={"plan_id": pid, "vehicles": {"uav1": "uav1", "uav2": "nobody"}})
    assert r.status_code == 422 and "nobody" in r.json()["detail"], r.text
    with service.client(key=READ_KEY) as reader:
        assert reader.post("/api/operations", json={"plan_id": pid}).status_code == 401
    assert client.post("/api/operations", json={"plan_id": "nope"}).status_code == 404
    assert client.get("/api/operations/nope").status_code == 404
    assert client.post("/api/operations/nope/abort").status_code == 404

    r = client.post("/api/operations", json={"plan_id": pid, "vehicles": {"uav1": "uav1", "uav2": "uav2"},
                                             "options": options})
    assert r.status_code == 201, r.text
    op = r.json()
    assert op["state"] in ("starting", "running") and set(op["vehicles"]) == {"uav1", "uav2"}
    oid = op["id"]
    with service.client(key=READ_KEY) as reader:
        first = _wait(lambda: (g := reader.get(f"/api/operations/{oid}").json())["deliveries"] and g, 40, "a delivery")
    assert first["state"] == "running" and first["uavs"]["uav1"]["phase"] == "FLYING", first
    assert set(first["sites_left"]) < {"a", "b", "c", "d"}
    assert first["deliveries"][0]["site_id"] in {"a", "b", "c", "d"}

    # operator changes: a good site, then a duplicate id and a type no UAV carries, each named
    # far out, so that the operation is still flying when the later steps (wind, abort) reach it under load
    site = {"id": "e", "x_m": -1800.0, "y_m": 700.0, "type": "relief", "value": 2.0}
    r = client.post(f"/api/operations/{oid}/sites", json=site)
    assert r.status_code == 201 and r.json()["id"] == "e", r.text
    r = client.post(f"/api/operations/{oid}/sites", json={**site, "id": "a"})
    assert r.status_code == 422 and r.json()["path"] == "body.id" and "already exists" in r.text, r.text
    r = client.post(f"/api/operations/{oid}/sites", json={**site, "id": "m", "type": "medical"})
    assert r.status_code == 422 and r.json()["path"] == "body.type" and "medical" in r.text, r.text
    assert client.delete(f"/api/operations/{oid}/sites/zz").status_code == 404
    with service.client(key=READ_KEY) as reader:
        assert reader.post(f"/api/operations/{oid}/sites", json=site).status_code == 401

    assert client.patch(f"/api/operations/{oid}/sites/zz", json={"value": 1}).status_code == 404
    assert client.patch(f"/api/operations/{oid}/sites/a", json={"value": -1}).status_code == 422
    bad_wind = {"disturbance": {"mean_m_s": [9, 0], "covariance_m2_s": [[0.6, 0], [0, 0.6]],
                                "support_m_s": {"x": [-2, 2], "y": [-2, 2]}}}
    r = client.post(f"/api/operations/{oid}/wind", json=bad_wind)
    assert r.status_code == 422 and "support" in r.text, r.text

    seen = _events(service, oid, lambda n, d: n == "replan" and "SITE_ADDED" in d["data"].get("reason", ""), 60)
    names = [n for n, _ in seen]
    assert names[0] == "started" and "delivery" in names, names
    replan = seen[-1][1]
    assert replan["kind"] == "REPLAN" and replan["data"]["status"] == "REPLANNED", replan
    assert replan["data"]["makespan_before_s"] > 0 and replan["data"]["latency_s"] > 0
    # the new routes' shapes ride on the event (for the page's map), not on every GET's replan record
    paths = replan["data"]["paths_xy_m"]
    assert set(paths) == set(replan["data"]["changed"]) and paths, replan["data"]
    for uid, path in paths.items():
        assert 2 <= len(path) <= 120 and all(len(p) == 2 and all(map(math.isfinite, p)) for p in path), (uid, path)
        home = small_plan["scenario"]["fleet"][int(uid[-1]) - 1]["start"]
        assert math.dist(path[-1], (home["x_m"], home["y_m"])) < 60, (uid, path[-1])  # it ends back at launch
    assert all("paths_xy_m" not in r for r in client.get(f"/api/operations/{oid}").json()["replans"])

    assert client.patch(f"/api/operations/{oid}/sites/a", json={"value": 5.0}).status_code == 202
    wind = {"disturbance": {"mean_m_s": [0.5, 0], "covariance_m2_s": [[0.6, 0], [0, 0.6]],
                            "support_m_s": {"x": [-1.5, 2.5], "y": [-2, 2]}}}
    assert client.post(f"/api/operations/{oid}/wind", json=wind).status_code == 202
    more = _events(service, oid, lambda n, d: n == "trigger" and d["data"].get("kind") == "WIND_CHANGED", 30,
                   after=replan["seq"])
    assert more[-1][0] == "trigger", [n for n, _ in more]
    r = client.post(f"/api/operations/{oid}/abort")
    assert r.status_code == 202, r.text
    tail = _events(service, oid, lambda n, d: False, 60, after=replan["seq"])
    assert [n for n, _ in tail][-1] == "done" and "aborted" in [n for n, _ in tail], tail
    assert tail[-1][1]["state"] == "finished"
    phases = {u: s["phase"] for u, s in client.get(f"/api/operations/{oid}").json()["uavs"].items()}
    assert set(phases.values()) <= {"ABORTED", "DONE"}, phases
    assert all(emu.vehicle(u).flight.mode == "RTL" for u in ("uav1", "uav2") if emu.vehicle(u).flight.armed)
    # the whole log again, now from the database: the same sequence numbers, in order, ending in done
    replay = _events(service, oid, lambda n, d: False, 20)
    seqs = [d["seq"] for n, d in replay if n != "done"]
    assert seqs == list(range(len(seqs))) and {"replan", "aborted", "finished"} <= {n for n, _ in replay}
    assert client.post(f"/api/operations/{oid}/replan").status_code == 409  # it has ended
    final = client.get(f"/api/operations/{oid}").json()
    assert final["state"] == "finished" and final["finished_at"] and final["replans"]
    assert final["deliveries"][: len(first["deliveries"])] == first["deliveries"]
    # each request it answered was stored before the answer, and is marked taken: none left for a restart
    reqs = _stored_requests(service.settings.database_url, oid)
    assert [r.kind for r in reqs] == ["add_site", "set_site_value", "set_wind", "abort"]
    assert all(r.taken_seq is not None for r in reqs), [(r.kind, r.taken_seq) for r in reqs]


def _stored_requests(url: str, operation_id: str) -> list[Any]:
    """The operator requests the service stored for an operation, in their order."""
    from sqlmodel import Session, col, select

    from gcs_planner.service.db import OperationRequestRow, make_engine

    engine = make_engine(url)
    with Session(engine) as s:
        rows = s.exec(select(OperationRequestRow).where(OperationRequestRow.operation_id == operation_id)
                      .order_by(col(OperationRequestRow.request_id))).all()
    engine.dispose()
    return list(rows)


def _silent_link(uav: str, system_id: int) -> Any:
    """A link to a loopback UDP port nobody answers on."""
    import socket

    from gcs_planner.operation import VehicleLink

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return VehicleLink(uav, f"udpout:127.0.0.1:{sock.getsockname()[1]}", system_id)


def test_requests_answered_before_a_crash_are_taken_once_after_it(tmp_path, small_plan):
    """Accepted while the operation's thread could not take them (it never ran); a crash; a restart takes each once."""
    from sqlmodel import Session

    from gcs_planner.model import Disturbance, Site
    from gcs_planner.operation import OperationOptions
    from gcs_planner.plan import Plan
    from gcs_planner.service import Settings
    from gcs_planner.service.db import OperationRequestRow, OperationRow, PlanRow, init_db, make_engine
    from gcs_planner.service.operations import OperationManager

    url = f"sqlite:///{tmp_path / 'requests.db'}"
    engine = make_engine(url)
    init_db(engine)
    settings = Settings(database_url=url, api_keys=(API_KEY,))
    plan = Plan.from_dict(small_plan)
    with Session(engine) as s:
        s.add(PlanRow(id="p1", status=plan.status.value, body=small_plan))
        s.commit()
        s.add(OperationRow(id="op1", plan_id="p1", vehicles={}, state="running",
                           options={"lost_after_s": 2.5, "navigation": "gnss", "budget_s": 3.0, "replanning": True}))
        s.commit()
    managers = [OperationManager(engine, settings) for _ in range(3)]
    try:
        first = managers[0]
        live = first.prepare("op1", plan, [_silent_link("uav1", 1), _silent_link("uav2", 2)], OperationOptions())
        first._register(live, 0)
        first._store("op1")  # a running operation's checkpoint
        wind = Disturbance((0.5, 0.0), ((0.6, 0.0), (0.0, 0.6)), (-1.5, -2.0), (2.5, 2.0))
        op = live.operation  # what the routes call, answered 201/202 at once
        op.add_site(Site("e", (-600.0, 700.0), "relief", 2.0))
        op.cancel_site("d")
        op.set_site_value("a", 5.0)
        op.set_wind(wind, "the operator's new wind")
        op.request_replan("asked just before the crash")
        first._store("op1")  # a checkpoint written meanwhile does not count them taken
        # the crash: nothing more is stored; the next start restores the operation from the database
        with Session(engine) as s:
            row = s.get(OperationRow, "op1")
        again = managers[1]._restore(row)
        restored = again.operation
        assert restored.has_site("e") and all(s.id != "e" for s in restored.problem.sites)  # queued, not yet taken
        restored._tick()  # the loop's step takes them, in the order they were answered
        expected = ["SITE_ADDED", "SITE_CANCELLED", "SITE_VALUE_CHANGED", "WIND_CHANGED", "OPERATOR"]
        assert [t.kind.value for t in restored._pending] == expected
        assert restored.problem.site("e").value == 2.0 and restored.problem.site("a").value == 5.0
        assert restored.cancelled == {"d"} and restored.problem.disturbance == wind
        assert restored.requests_taken == 5
        managers[1]._register(again, restored._next_seq)
        managers[1]._store("op1")  # the checkpoint that holds their effects marks them taken
        rows = _stored_requests(url, "op1")
        assert [r.request_id for r in rows] == [0, 1, 2, 3, 4] and all(r.taken_seq is not None for r in rows)
        # another start: their effects come from the checkpoint, and none is taken a second time
        third = managers[2]._restore(row).operation
        third._tick()
        assert [t.kind.value for t in third._pending] == expected
        assert [s.id for s in third.problem.sites].count("e") == 1 and third.requests_taken == 5
        third.add_site(Site("f", (-700.0, 600.0), "relief", 1.0))  # numbered on from the stored ones
        with Session(engine) as s:
            assert s.get(OperationRequestRow, ("op1", 5)).body["id"] == "f"
    finally:
        for m in managers:
            m.shutdown()


def _serve(db_url: str, port: int) -> subprocess.Popen:
    """`gcs-plan serve` as its own process (a real stop: SIGTERM runs the shutdown, SIGKILL nothing)."""
    env = {**os.environ, "GCS_API_KEYS": API_KEY, "GCS_DATABASE_URL": db_url, "GCS_EXECUTOR": "inline",
           "GCS_HOST": "127.0.0.1", "GCS_PORT": str(port), "GCS_LOG_LEVEL": "WARNING", "GCS_ATTACH_TIMEOUT_S": "5"}
    return subprocess.Popen([sys.executable, "-c", "from gcs_planner.cli import main; main()", "serve"], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)


def _up(base: str) -> bool:
    try:
        return httpx.get(f"{base}/api/health", timeout=2).status_code == 200
    except httpx.HTTPError:
        return False


def _wait_state(c: httpx.Client, oid: str, states: tuple[str, ...], timeout_s: float) -> dict:
    """The operation once in one of ``states`` (a bound: a start and an attach on a loaded machine); else what it was."""
    deadline = time.monotonic() + timeout_s
    while True:
        got = c.get(f"/api/operations/{oid}").json()
        if got["state"] in states:
            return got
        assert time.monotonic() < deadline, f"not {states} in {timeout_s} s: {got['state']}, {got['error']}, {got['uavs']}"
        time.sleep(0.1)


def test_an_operation_survives_a_stop_and_a_kill_of_the_service(tmp_path, emulator_factory, small_plan):
    """kill -9, then SIGTERM, mid-flight: each restart reattaches, catches up and flies the operation to its end."""
    port, db_url = _free_port(), f"sqlite:///{tmp_path / 'ops.db'}"
    base = f"http://127.0.0.1:{port}"
    c = httpx.Client(base_url=base, headers={"X-API-Key": API_KEY}, timeout=30)
    svc = SimpleNamespace(client=lambda key=True: httpx.Client(base_url=base, headers={"X-API-Key": API_KEY}))
    procs: list[tuple[subprocess.Popen, list[int]]] = []
    emu: Any = None

    def released() -> int:  # the truth: the releases the vehicles made
        return sum(len(emu.vehicle(u).deliveries) for u in ("uav1", "uav2"))

    def start() -> subprocess.Popen:
        proc = _serve(db_url, port)
        procs.append((proc, []))
        _wait_for(lambda: _up(base), 60, "the service did not answer")
        return proc

    def stop(proc: subprocess.Popen, how: signal.Signals) -> None:
        tree = [proc.pid, *_descendants(proc.pid)]
        procs[-1] = (proc, tree)
        proc.send_signal(how)
        proc.wait(timeout=30)
        _wait_for(lambda: not _alive(tree) or None, 20, f"processes {_alive(tree)} of the service outlived it")

    try:
        t0 = time.monotonic()
        proc = start()
        # The flight (58 s of mission time) must outlast two restarts: the speed-up comes from how long
        # this start took (3 where a start takes ~4 s; less on a loaded machine, never a flaky race)
        speedup = max(1.0, min(3.0, 32.0 / (2.0 * (time.monotonic() - t0) + 3.0)))
        setup = setup_from_scenario(small_plan["scenario"])
        emu = emulator_factory(list(setup.vehicles), wind=setup.wind, origin=setup.origin, speedup=speedup, seed=2)
        _register(c, emu)
        sid = c.post("/api/scenarios", json=small_plan["scenario"]).json()["id"]
        pid = c.post("/api/plans", json=small_plan, params={"scenario_id": sid}).json()["id"]
        r = c.post("/api/operations", json={"plan_id": pid, "options": {"lost_after_s": 2.5, "budget_s": 3.0}})
        assert r.status_code == 201, r.text
        oid = r.json()["id"]
        seen = _wait(lambda: (g := c.get(f"/api/operations/{oid}").json())["state"] == "running" and g["deliveries"]
                     and len(g["deliveries"]), 40, "a delivery")
        # kill -9 first, right after a delivery (mid-flight for sure); then a stop once it has reattached
        for how in (signal.SIGKILL, signal.SIGTERM):
            assert not all(emu.vehicle(u).flight.mission_complete for u in ("uav1", "uav2")), f"not mid-flight at {how!r}: {released()} released"
            stop(proc, how)
            if how == signal.SIGKILL or seen < 5:  # a release while nobody listens (the vehicles fly on)
                _wait(lambda n=seen: released() > n, 30, "a release while the service was down")
            proc = start()
            # (after the second stop, on a loaded machine the vehicles may have finished meanwhile: the
            # reattach then finds their missions complete, catches up and ends the operation)
            op = _wait_state(c, oid, ("running",) if how == signal.SIGKILL else ("running", "finished"), 60)
            assert op["error"] is None, op
            seen = len(op["deliveries"])
            if how == signal.SIGKILL:  # it replans after a reattach: a site near uav1's way home
                r = c.post(f"/api/operations/{oid}/sites", json={"id": "e", "x_m": -400.0, "y_m": -80.0,
                                                                  "type": "relief", "value": 1.0})
                assert r.status_code == 201, r.text
                _events(svc, oid, lambda n, d: n == "replan" and "SITE_ADDED" in d["data"].get("reason", ""), 30)
        done = _wait(lambda: (g := c.get(f"/api/operations/{oid}").json())["state"] == "finished" and g, 60, "the end")
        log = _events(svc, oid, lambda n, d: False, 20)
        stop(proc, signal.SIGTERM)
    finally:
        c.close()
        for p, tree in procs:  # never leave them, whatever failed above
            for pid_ in _alive([p.pid, *tree]):
                os.kill(pid_, signal.SIGKILL)
            p.wait(timeout=10)
    names = [n for n, _ in log]
    seqs = [d["seq"] for n, d in log if n != "done"]
    assert seqs == list(range(len(seqs))), seqs  # complete and in order across both restarts
    assert names[0] == "started" and names.count("attached") == 2 and names[-2:] == ["finished", "done"], names
    attached = [d for n, d in log if n == "attached"]
    assert all(u["matched"] == "current" and u["armed"] for d in attached for u in d["data"]["uavs"].values()), attached
    # every site delivered once, each release the vehicles made is in the log, and those made while
    # the service was down say that their position was not seen
    assert sorted(done["delivered"]) == ["a", "b", "c", "d", "e"] and done["sites_left"] == [], done
    assert len(done["deliveries"]) == released() == 5, (done["deliveries"], released())
    unseen = [d for d in done["deliveries"] if not d["position_known"]]
    assert unseen and all("down" in d["note"] and d["miss_m"] is None for d in unseen), done["deliveries"]
    assert {d["data"]["site_id"] for n, d in log if n == "delivery"} == {"a", "b", "c", "d", "e"}
    assert names.index("attached") < names.index("replan")
    assert {u["phase"] for u in done["uavs"].values()} == {"DONE"}, done["uavs"]


@given(st.recursive(
    st.floats() | st.integers(-10**6, 10**6) | st.text(max_size=5) | st.none()
    | st.floats(width=32).map(np.float32) | st.integers(-100, 100).map(np.int64),
    lambda kids: st.lists(kids, max_size=4) | st.dictionaries(st.text(max_size=4), kids, max_size=4),
    max_leaves=20,
))
def test_json_safe_gives_strict_json_and_keeps_finite_numbers(value):
    out = json_safe(value)
    text = json.dumps(out, allow_nan=False)  # raises on NaN, infinity or a NumPy scalar left over
    if isinstance(value, float) and math.isfinite(value):
        assert json.loads(text) == value
