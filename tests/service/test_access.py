"""Keys for reads, the open read-only mode, security headers and the body limit (issue: hostile input)."""

from __future__ import annotations

import httpx
import pytest

from gcs_planner.service import Settings

from .conftest import API_KEY, READ_KEY, LiveService, start_service

READS = [
    "/api/scenarios", "/api/templates", "/api/plan-jobs", "/api/plans", "/api/vehicles", "/api/uploads",
    "/api/deliveries", "/api/plans/nope", "/api/plan-jobs/nope/events", "/api/vehicles/nope/telemetry",
]


def test_validate_is_a_read(service: LiveService) -> None:
    with service.client(key=READ_KEY) as reader, service.client(key=False) as anon:
        assert reader.post("/api/scenarios/validate", json={}).json()["valid"] is False
        assert anon.post("/api/scenarios/validate", json={}).status_code == 401


def test_every_read_and_stream_needs_a_key(service: LiveService) -> None:
    with service.client(key=False) as anon, service.client(key="not-a-key") as wrong:
        for path in READS:
            for c in (anon, wrong):
                r = c.get(path)
                assert r.status_code == 401, (path, r.text)
                assert r.json()["error"] == "unauthorized"
        health = anon.get("/api/health")  # what a load balancer polls: no key, and nothing stored in it
        assert health.status_code == 200
        assert health.json()["status"] == "ok" and health.json()["reads"] == "key"
        assert anon.get("/").status_code == 200 and anon.get("/openapi.json").status_code == 200


def test_a_read_key_reads_and_changes_nothing(service: LiveService) -> None:
    with service.client(key=READ_KEY) as reader:
        for path in ("/api/scenarios", "/api/plans", "/api/vehicles"):
            assert reader.get(path).status_code == 200, path
        r = reader.post("/api/plan-jobs", json={"template": "paper-single-uav-5-sites"})
        assert r.status_code == 401 and "may only read" in r.json()["detail"]
        assert reader.get("/api/plan-jobs").json() == []


def test_open_read_mode_is_explicit_and_changes_still_need_the_key(tmp_path) -> None:
    svc = start_service(Settings(database_url=f"sqlite:///{tmp_path / 'o.db'}", api_keys=(API_KEY,), open_reads=True))
    try:
        with svc.client(key=False) as anon:
            assert anon.get("/api/health").json()["reads"] == "open"
            assert anon.get("/api/scenarios").status_code == 200
            assert anon.get("/api/templates").status_code == 200
            r = anon.post("/api/plan-jobs", json={"template": "paper-single-uav-5-sites"})
            assert r.status_code == 401
    finally:
        svc.stop()


def test_a_service_without_keys_refuses_reads_unless_opened(tmp_path) -> None:
    svc = start_service(Settings(database_url=f"sqlite:///{tmp_path / 'n.db'}"))
    try:
        with svc.client(key=False) as anon:
            r = anon.get("/api/plans")
            assert r.status_code == 401 and "GCS_API_KEYS" in r.json()["detail"]
    finally:
        svc.stop()


def test_security_headers_on_every_answer(service: LiveService) -> None:
    with service.client() as c:
        for path, api in (("/", False), ("/static/app.js", False), ("/api/scenarios", True), ("/api/nope", True),
                          ("/docs", False)):
            r = c.get(path)
            csp = r.headers["Content-Security-Policy"]
            assert "default-src 'self'" in csp and "frame-ancestors 'none'" in csp, path
            assert r.headers["X-Frame-Options"] == "DENY" and r.headers["X-Content-Type-Options"] == "nosniff"
            assert (r.headers.get("Cache-Control") == "no-store") is api, (path, r.headers.get("Cache-Control"))
        assert "'unsafe-inline'" not in c.get("/").headers["Content-Security-Policy"].split("script-src")[1].split(";")[0]
        with c.stream("GET", "/api/vehicles/nope/telemetry") as r:  # 404, but through the same layer
            assert r.headers["Cache-Control"] == "no-store"


@pytest.mark.parametrize("key", [None, API_KEY])
def test_a_body_over_the_limit_is_refused_before_it_is_read_or_the_key_checked(service: LiveService, key) -> None:
    limit = service.settings.max_body_bytes
    headers = {"X-API-Key": key} if key else {}
    with httpx.Client(base_url=service.base_url, timeout=30) as c:
        for path in ("/api/plans", "/api/scenarios", "/api/scenarios/validate", "/api/plan-jobs", "/api/nope"):
            r = c.post(path, content=b"{" + b" " * limit + b"}", headers={**headers, "content-type": "application/json"})
            assert r.status_code == 413, (path, r.status_code, r.text[:200])
            assert r.json()["error"] == "too_large" and str(limit) in r.json()["detail"]

        def chunks():  # no Content-Length: counted while read (without a key it is refused unread, 401)
            for _ in range(limit // 65536 + 2):
                yield b" " * 65536

        r = c.post("/api/scenarios/validate", content=chunks(), headers={**headers, "content-type": "application/json"})
        assert r.status_code == (413 if key else 401), r.text[:200]
