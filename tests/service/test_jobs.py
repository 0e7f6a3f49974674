"""Plan jobs over real HTTP: asynchronous start, SSE progress, cancel, interruption and re-run."""

from __future__ import annotations

import asyncio
import json
import threading
import time

import httpx
import pytest

from gcs_planner.mission import from_wpl
from gcs_planner.plan import Plan
from gcs_planner.scenario import load_scenario
from gcs_planner.service.db import JobState, PlanJobRow, ScenarioRow, Session, make_engine
from gcs_planner.service.jobs import LiveJob

from .conftest import PAPER_TWO_UAV_SEQUENCES, start_service, wait_job

SINGLE = {"uav1": ["5", "4", "3", "2", "1"]}


def _events(c: httpx.Client, job_id: str) -> list[tuple[str, dict]]:
    out: list[tuple[str, dict]] = []
    with c.stream("GET", f"/api/plan-jobs/{job_id}/events", timeout=120) as r:
        assert r.headers["content-type"].startswith("text/event-stream")
        event = None
        for line in r.iter_lines():
            if line.startswith("event: "):
                event = line[7:]
            elif line.startswith("data: "):
                assert event is not None
                out.append((event, json.loads(line[6:])))
                if event == "done":
                    break
    return out


def test_a_job_answers_at_once_streams_progress_and_stores_its_plan(client):
    t0 = time.monotonic()
    r = client.post("/api/plan-jobs", json={"template": "paper-single-uav-5-sites", "options": {"sequences": SINGLE}})
    answered_s = time.monotonic() - t0
    assert r.status_code == 202, r.text
    job = r.json()
    assert job["state"] in ("queued", "running") and job["plan_id"] is None
    events = _events(client, job["id"])
    assert events[0][0] == "progress" and events[-1][0] == "done"
    done = events[-1][1]
    assert done["state"] == "succeeded" and done["progress"] == 1.0, done
    assert answered_s < 5  # not a timing assertion on speed: a job that blocked the request would take the solve
    plan_body = client.get(f"/api/plans/{done['plan_id']}").json()
    plan = Plan.from_dict({k: v for k, v in plan_body.items() if k not in ("id", "job_id")})
    assert plan.ok and plan.vehicles[0].sequence == tuple(SINGLE["uav1"])
    assert done["best_makespan_s"] == pytest.approx(plan.makespan_s)
    assert plan.scenario == load_scenario("paper-single-uav-5-sites").model_dump(mode="json")
    listed = client.get("/api/plans").json()
    assert done["plan_id"] in {p["id"] for p in listed}


def test_plan_sub_resources(client, two_uav_plan):
    pid = client.post("/api/plans", json=two_uav_plan).json()["id"]
    check = client.get(f"/api/plans/{pid}/check").json()
    assert check == {"ok": True, "vehicles": {"uav1": [], "uav2": []}}
    mc = client.get(f"/api/plans/{pid}/montecarlo", params={"samples": 2000, "seed": 3}).json()
    assert 0.0 <= mc["overall_success_rate"] <= 1.0
    again = client.get(f"/api/plans/{pid}/montecarlo", params={"samples": 2000, "seed": 3}).json()
    assert mc["overall_success_rate"] == again["overall_success_rate"] and mc["sites"] == again["sites"]
    for name in client.get(f"/api/plans/{pid}/figures").json():
        png = client.get(f"/api/plans/{pid}/figures/{name}", params={"samples": 500})
        assert png.status_code == 200 and png.headers["content-type"] == "image/png"
        assert png.content[:8] == b"\x89PNG\r\n\x1a\n"
    assert client.get(f"/api/plans/{pid}/figures/nope").status_code == 404
    for uav in ("uav1", "uav2"):
        js = client.get(f"/api/plans/{pid}/missions/{uav}").json()
        assert js["vehicle_id"] == uav and [d["site"] for d in js["deliveries"]] == PAPER_TWO_UAV_SEQUENCES[uav]
        qgc = client.get(f"/api/plans/{pid}/missions/{uav}", params={"format": "qgc"})
        assert qgc.json()["fileType"] == "Plan" and "attachment" in qgc.headers["content-disposition"]
        wpl = client.get(f"/api/plans/{pid}/missions/{uav}", params={"format": "wpl"}).text
        assert wpl.startswith("QGC WPL 110")
        # every WPL file starts with a home line; read back, the file holds the JSON's items
        assert [it.command for it in from_wpl(wpl).items] == [d["command"] for d in js["items"]]
    r = client.get(f"/api/plans/{pid}/missions/uav9")
    assert r.status_code == 422 and "uav9" in r.json()["detail"]
    r = client.get(f"/api/plans/{pid}/missions/uav1", params={"format": "kml"})
    assert r.status_code == 422 and r.json()["path"] == "query.format"


def test_a_mission_is_built_for_the_named_autopilot(client, two_uav_plan):
    pid = client.post("/api/plans", json=two_uav_plan).json()["id"]
    plane = client.get(f"/api/plans/{pid}/missions/uav1", params={"autopilot": "arduplane"}).json()
    assert plane["autopilot"] == "ardupilot" and plane["items"][0]["frame"] == 0  # seq 0 is home
    assert {d["placement"] for d in plane["deliveries"]} == {"release_point"}
    px4 = client.get(f"/api/plans/{pid}/missions/uav1", params={"autopilot": "px4-fixed-wing"}).json()
    assert px4["autopilot"] == "px4" and {d["placement"] for d in px4["deliveries"]} == {"lead_point"}
    # the lead point lies param2 ahead of the release point: larger than any delivery radius
    assert all(d["radius_m"] > d["planned_radius_m"] for d in px4["deliveries"])
    copter = client.get(f"/api/plans/{pid}/missions/uav1", params={"autopilot": "arducopter", "format": "qgc"}).json()
    assert copter["mission"]["vehicleType"] == 2
    r = client.get(f"/api/plans/{pid}/missions/uav1", params={"autopilot": "apm"})
    assert r.status_code == 422 and r.json()["path"] == "query.autopilot" and "arduplane" in r.json()["detail"]


def test_bad_job_requests_are_named(client):
    r = client.post("/api/plan-jobs", json={"template": "paper-single-uav-5-sites", "options": {"sequences": {"uav7": ["1"]}}})
    assert r.status_code == 422 and "uav7" in r.json()["detail"]
    r = client.post("/api/plan-jobs", json={"template": "paper-single-uav-5-sites", "options": {"sequences": {"uav1": ["99"]}}})
    assert r.status_code == 422 and "99" in r.json()["detail"]
    r = client.post("/api/plan-jobs", json={"template": "nope"})
    assert r.status_code == 422 and "paper-two-uav-12-sites" in r.json()["detail"]
    r = client.post("/api/plan-jobs", json={"scenario_id": "missing"})
    assert r.status_code == 404
    r = client.post("/api/plan-jobs", json={"template": "paper-single-uav-5-sites", "options": {"budget_s": -1}})
    assert r.status_code == 422 and r.json()["path"] == "body.options.budget_s"
    r = client.post("/api/plan-jobs", json={"scenario": {"name": "x"}})
    assert r.status_code == 422 and r.json()["error"] == "invalid_scenario"
    assert client.post("/api/plans", json={"format": "other"}).status_code == 422


def test_cancel_a_running_job_then_conflicts(client):
    job = client.post("/api/plan-jobs", json={"template": "paper-two-uav-12-sites", "options": {"budget_s": 600}}).json()
    deadline = time.monotonic() + 60
    while client.get(f"/api/plan-jobs/{job['id']}").json()["state"] == "queued" and time.monotonic() < deadline:
        time.sleep(0.1)
    r = client.post(f"/api/plan-jobs/{job['id']}/cancel")
    assert r.status_code == 200, r.text
    done = wait_job(client, job["id"])
    assert done["state"] == "cancelled", done
    r = client.post(f"/api/plan-jobs/{job['id']}/cancel")
    assert r.status_code == 409 and r.json()["error"] == "conflict" and "cancelled" in r.json()["detail"]
    assert client.post("/api/plan-jobs/nope/cancel").status_code == 404


def test_a_job_cut_off_by_a_stop_is_interrupted_and_can_be_rerun(settings):
    # A crash leaves the row 'running' with no thread behind it; the next start must say so.
    engine = make_engine(settings.database_url)
    from sqlmodel import SQLModel

    SQLModel.metadata.create_all(engine)
    with Session(engine) as s:
        sc = ScenarioRow(name="paper-single-uav-5-sites", body=load_scenario("paper-single-uav-5-sites").model_dump(mode="json"))
        s.add(sc)
        s.commit()
        row = PlanJobRow(scenario_id=sc.id, state=JobState.RUNNING.value, options={"sequences": SINGLE}, progress=0.4)
        s.add(row)
        s.commit()
        crashed = row.id
    engine.dispose()

    svc = start_service(settings)
    try:
        with svc.client() as c:
            job = c.get(f"/api/plan-jobs/{crashed}").json()
            assert job["state"] == "interrupted" and job["progress"] == 0.4
            # a graceful stop while a job runs also leaves it interrupted
            long = c.post("/api/plan-jobs", json={"template": "paper-two-uav-12-sites", "options": {"budget_s": 600}}).json()
            while c.get(f"/api/plan-jobs/{long['id']}").json()["state"] == "queued":
                time.sleep(0.1)
    finally:
        svc.stop()
    svc = start_service(settings)
    try:
        with svc.client() as c:
            assert c.get(f"/api/plan-jobs/{long['id']}").json()["state"] == "interrupted"
            again = c.post(f"/api/plan-jobs/{crashed}/rerun")
            assert again.status_code == 202 and again.json()["rerun_of"] == crashed
            done = wait_job(c, again.json()["id"])
            assert done["state"] == "succeeded" and done["plan_id"]
            busy = c.post("/api/plan-jobs", json={"template": "paper-two-uav-12-sites", "options": {"budget_s": 600}}).json()
            r = c.post(f"/api/plan-jobs/{busy['id']}/rerun")
            assert r.status_code == 409
            c.post(f"/api/plan-jobs/{busy['id']}/cancel")
    finally:
        svc.stop()


def test_an_event_stream_wakes_when_its_job_reports_not_on_a_poll() -> None:
    live = LiveJob("j")

    async def follow() -> tuple[int, int]:
        # nothing reported: the wait ends at its timeout with the same version
        quiet = await live.next_version(0, timeout_s=0.05)
        threading.Timer(0.05, live.bump).start()  # the job's thread reports
        woken = await live.next_version(0, timeout_s=30.0)
        return quiet, woken

    assert asyncio.run(follow()) == (0, 1)
    assert live._listeners == []  # nothing left registered
