"""What an operator can send that the service once answered with a 500 or took without checking."""

from __future__ import annotations

import copy

import httpx
import pytest

from gcs_planner.service import Settings

from .conftest import API_KEY, LiveService


@pytest.mark.parametrize("key", ["wrongé", "ключ", API_KEY + "é"])
def test_a_non_ascii_api_key_is_refused_with_401(service: LiveService, key: str) -> None:
    with service.client(key=False) as c:
        r = c.post("/api/scenarios", headers={"X-API-Key": key.encode("utf-8")}, json={})
    assert r.status_code == 401, r.text
    body = r.json()
    assert body["error"] == "unauthorized" and body["path"] == "/api/scenarios"
    assert API_KEY not in r.text


def test_key_accepted_compares_any_text() -> None:
    s = Settings(api_keys=("clé-ascii-free",), database_url="sqlite://")
    assert s.key_accepted("clé-ascii-free")
    assert not s.key_accepted("cle-ascii-free")
    assert not s.key_accepted("é")


def _tampered(plan: dict, how: str) -> dict:
    p = copy.deepcopy(plan)
    v = p["vehicles"][0]
    if how == "null-in-trajectory":
        v["trajectory"]["x_m"][5] = None
    elif how == "truncated-trajectory":
        v["trajectory"] = {k: xs[:3] for k, xs in v["trajectory"].items()}
    elif how == "moved-site":
        p["scenario"]["sites"][0]["x_m"] += 5000.0
    return p


def test_an_untouched_plan_imports_and_gives_missions(client: httpx.Client, two_uav_plan: dict) -> None:
    r = client.post("/api/plans", json=two_uav_plan)
    assert r.status_code == 201, r.text
    assert client.get(f"/api/plans/{r.json()['id']}/missions/uav1?format=wpl").status_code == 200


@pytest.mark.parametrize(
    ("how", "says"),
    [
        # a value that is no number is refused when the file is read, before any route check
        ("null-in-trajectory", "non-finite"),
        ("truncated-trajectory", "independent check"),
        # the file's own scenario is not the one the service holds (the template): the edit is named
        ("moved-site", "differs from the stored one at sites[0].x_m"),
    ],
)
def test_a_plan_file_edited_by_hand_is_refused_at_import(
    client: httpx.Client, two_uav_plan: dict, how: str, says: str
) -> None:
    before = len(client.get("/api/plans").json())
    r = client.post("/api/plans", json=_tampered(two_uav_plan, how))
    assert r.status_code == 422, r.text
    body = r.json()
    assert body["error"] == "invalid_input" and body["path"] == "/api/plans"
    assert ("uav1" in body["detail"] or how == "moved-site") and says in body["detail"], body["detail"]
    assert len(client.get("/api/plans").json()) == before  # nothing stored


def test_an_unexpected_error_is_a_json_500_naming_its_request_id(tmp_path) -> None:
    import socket
    import threading
    import time

    import uvicorn

    from gcs_planner.service import create_app

    app = create_app(Settings(database_url=f"sqlite:///{tmp_path / 'gcs.db'}", api_keys=(API_KEY,), executor="inline"))

    def broken() -> None:
        raise ZeroDivisionError("a bug, not an input")

    app.add_api_route("/api/broken", broken)
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    server = uvicorn.Server(uvicorn.Config(app, log_level="critical"))
    thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True)
    thread.start()
    try:
        while not server.started:
            assert thread.is_alive(), "the service did not start"
            time.sleep(0.02)
        r = httpx.get(f"http://127.0.0.1:{sock.getsockname()[1]}/api/broken", headers={"X-API-Key": API_KEY}, timeout=30)
    finally:
        server.should_exit = True
        thread.join(timeout=30)
    assert r.status_code == 500
    body = r.json()
    assert body["error"] == "internal" and body["path"] == "/api/broken"
    rid = r.headers["X-Request-Id"]
    assert f"request {rid}" in body["detail"]
    assert "ZeroDivisionError" not in r.text
