"""The service under load and under a failing database (a small version of bench/service_load.py)."""

from __future__ import annotations

import asyncio
from collections import Counter

import httpx
import pytest
from sqlalchemy import text

from gcs_planner.service import Settings
from gcs_planner.service.db import make_engine

from .conftest import API_KEY, LiveService, start_service, wait_job

SINGLE = {"uav1": ["5", "4", "3", "2", "1"]}
READS = ("/api/health", "/api/scenarios", "/api/plan-jobs", "/api/plans", "/api/templates", "/api/vehicles")


async def _load(base: str, job_id: str, vehicle_id: str, streams: int, gets: int) -> Counter[str]:
    seen: Counter[str] = Counter()
    stop = asyncio.Event()
    limits = httpx.Limits(max_connections=streams + gets + 10, max_keepalive_connections=0)
    async with httpx.AsyncClient(base_url=base, headers={"X-API-Key": API_KEY}, timeout=120, limits=limits) as c:

        async def hold(path: str) -> None:
            async with c.stream("GET", path) as r:
                seen[f"stream {r.status_code}"] += 1
                async for _ in r.aiter_bytes():
                    if stop.is_set():
                        return

        async def get(path: str) -> None:
            try:
                seen[str((await c.get(path)).status_code)] += 1
            except httpx.HTTPError as exc:
                seen[type(exc).__name__] += 1

        paths = [f"/api/plan-jobs/{job_id}/events" if i % 2 else f"/api/vehicles/{vehicle_id}/telemetry"
                 for i in range(streams)]
        held = [asyncio.create_task(hold(p)) for p in paths]
        await asyncio.sleep(1.0)
        await asyncio.gather(*(get(READS[i % len(READS)]) for i in range(gets)))
        stop.set()
        for t in held:
            t.cancel()
        await asyncio.gather(*held, return_exceptions=True)
    return seen


def test_open_streams_and_a_burst_of_gets_beside_a_job_give_no_error(tmp_path) -> None:
    # more streams than the pool had connections (15) and more GETs than request threads
    settings = Settings(database_url=f"sqlite:///{tmp_path / 'load.db'}", api_keys=(API_KEY,), executor="inline",
                        worker_threads=8, log_level="WARNING")
    svc = start_service(settings)
    try:
        with svc.client() as c:
            vid = c.post("/api/vehicles", json={"name": "u1", "connection": "udpout:127.0.0.1:24901",
                                                "system_id": 1}).json()["id"]
            job = c.post("/api/plan-jobs", json={"template": "paper-two-uav-12-sites", "options": {"budget_s": 6}}).json()
            seen = asyncio.run(_load(svc.base_url, job["id"], vid, streams=30, gets=120))
            assert set(seen) == {"stream 200", "200"}, seen
            assert seen["200"] == 120 and seen["stream 200"] == 30
            done = wait_job(c, job["id"], timeout_s=180)
            assert done["state"] == "succeeded" and done["plan_id"], done
            assert c.get("/api/health").json()["status"] == "ok"
    finally:
        svc.stop()


def test_a_database_error_inside_a_job_fails_it_with_the_reason_and_rerun_works(service: LiveService) -> None:
    engine = make_engine(service.settings.database_url)
    with service.client() as c:
        with engine.begin() as conn:  # the job's plan cannot be stored: a real error from the real database
            conn.execute(text("ALTER TABLE plans RENAME TO plans_away"))
        try:
            job = c.post("/api/plan-jobs", json={"template": "paper-single-uav-5-sites",
                                                 "options": {"sequences": SINGLE}}).json()
            done = wait_job(c, job["id"], timeout_s=120)
        finally:
            with engine.begin() as conn:
                conn.execute(text("ALTER TABLE plans_away RENAME TO plans"))
        assert done["state"] == "failed", done
        assert "could not be stored" in done["error"] and "plans" in done["error"], done
        assert c.post(f"/api/plan-jobs/{job['id']}/cancel").status_code == 409  # finished, so nothing to cancel
        again = c.post(f"/api/plan-jobs/{job['id']}/rerun")
        assert again.status_code == 202, again.text
        assert wait_job(c, again.json()["id"])["state"] == "succeeded"
    engine.dispose()


@pytest.mark.parametrize("database_url", ["sqlite"], indirect=True)
def test_cancelling_a_queued_job_ends_it_at_once(tmp_path, database_url) -> None:
    settings = Settings(database_url=database_url, api_keys=(API_KEY,), executor="inline", max_concurrent_jobs=1)
    svc = start_service(settings)
    try:
        with svc.client() as c:
            first = c.post("/api/plan-jobs", json={"template": "paper-two-uav-12-sites", "options": {"budget_s": 600}}).json()
            second = c.post("/api/plan-jobs", json={"template": "paper-two-uav-12-sites", "options": {"budget_s": 600}}).json()
            assert c.get(f"/api/plan-jobs/{second['id']}").json()["state"] == "queued"
            r = c.post(f"/api/plan-jobs/{second['id']}/cancel")
            assert r.status_code == 200 and r.json()["state"] == "cancelled", r.text
            assert c.get(f"/api/plan-jobs/{second['id']}").json()["state"] == "cancelled"
            assert c.post(f"/api/plan-jobs/{first['id']}/cancel").status_code == 200
            assert wait_job(c, first["id"])["state"] == "cancelled"
    finally:
        svc.stop()
