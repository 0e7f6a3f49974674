"""Scenarios over real HTTP: JSON and YAML bodies, field-named errors, API keys, persistence."""

from __future__ import annotations

import json
import logging

import pytest
import yaml

from gcs_planner.scenario import load_scenario, templates_dir

from .conftest import API_KEY, LiveService, start_service


def _template_yaml(name: str = "paper-single-uav-5-sites") -> str:
    return (templates_dir() / f"{name}.yaml").read_text(encoding="utf-8")


def test_yaml_and_json_bodies_store_the_same_scenario(client):
    a = client.post("/api/scenarios", content=_template_yaml(), headers={"content-type": "application/yaml"})
    assert a.status_code == 201, a.text
    as_json = load_scenario("paper-single-uav-5-sites").model_dump(mode="json")
    b = client.post("/api/scenarios", json=as_json)
    assert b.status_code == 201, b.text
    assert a.json()["id"] != b.json()["id"]
    assert a.json()["body"] == b.json()["body"] == as_json
    listed = client.get("/api/scenarios").json()
    assert {a.json()["id"], b.json()["id"]} <= {s["id"] for s in listed}
    got = client.get(f"/api/scenarios/{a.json()['id']}").json()
    assert got["sites"] == 5 and got["uavs"] == [v["id"] for v in as_json["fleet"]]


@pytest.mark.parametrize(
    ("mutate", "field"),
    [
        (lambda d: d["fleet"][0].update(airspeed_m_s=[30, 10]), "fleet[0].airspeed_m_s"),
        (lambda d: d["sites"][1].update(x_m="east"), "sites[1].x_m"),
        (lambda d: d.update(violation_probability=1.5), "violation_probability"),
        (lambda d: d["sites"][0].update(type="water"), "sites[0].type"),
        (lambda d: d.update(colour="red"), "colour"),
    ],
)
def test_bad_scenario_is_422_naming_the_field(client, mutate, field):
    data = load_scenario("paper-single-uav-5-sites").model_dump(mode="json")
    mutate(data)
    r = client.post("/api/scenarios", json=data)
    assert r.status_code == 422
    body = r.json()
    assert body["error"] == "invalid_scenario"
    assert field in [p["path"] for p in body["problems"]], body
    assert field in body["detail"]
    assert "Traceback" not in r.text
    v = client.post("/api/scenarios/validate", json=data)
    assert v.status_code == 200 and v.json()["valid"] is False
    assert field in [p["path"] for p in v.json()["problems"]]


def test_malformed_bodies_are_named(client):
    r = client.post("/api/scenarios", content=b"{not json", headers={"content-type": "application/json"})
    assert r.status_code == 422 and "not valid JSON" in r.json()["detail"]
    r = client.post("/api/scenarios", content=b"sites: [1, 2", headers={"content-type": "application/yaml"})
    assert r.status_code == 422 and "YAML" in r.json()["detail"]
    r = client.post("/api/scenarios", content=b"- 1\n- 2\n", headers={"content-type": "application/yaml"})
    assert r.status_code == 422 and "mapping" in r.json()["detail"]
    r = client.post("/api/scenarios", content=b"\xff\xfe", headers={"content-type": "text/plain"})
    assert r.status_code == 422 and "UTF-8" in r.json()["detail"]
    r = client.post("/api/scenarios", content=b"<xml/>", headers={"content-type": "application/xml"})
    assert r.status_code == 422 and "application/xml" in r.json()["detail"]


def test_validate_accepts_a_good_scenario_without_storing_it(client):
    before = len(client.get("/api/scenarios").json())
    r = client.post("/api/scenarios/validate", content=_template_yaml(), headers={"content-type": "text/yaml"})
    assert r.json() == {"valid": True, "name": "paper-single-uav-5-sites", "problems": []}
    assert len(client.get("/api/scenarios").json()) == before


def test_templates_are_served_and_valid(client):
    names = client.get("/api/templates").json()
    assert "paper-two-uav-12-sites" in names
    body = client.get("/api/templates/paper-two-uav-12-sites").json()
    assert body == load_scenario("paper-two-uav-12-sites").model_dump(mode="json")
    r = client.get("/api/templates/no-such-template")
    assert r.status_code == 404 and "paper-two-uav-12-sites" in r.json()["detail"]


def test_openapi_carries_template_examples(client):
    spec = client.get("/openapi.json").json()
    content = spec["paths"]["/api/scenarios"]["post"]["requestBody"]["content"]["application/json"]
    assert content["schema"] == {"$ref": "#/components/schemas/Scenario"}
    assert set(content["examples"]) == set(client.get("/api/templates").json())
    assert "Scenario" in spec["components"]["schemas"]
    assert spec["components"]["securitySchemes"]["APIKeyHeader"]["name"] == "X-API-Key"


@pytest.mark.parametrize("key", [None, "", "wrong-key"])
def test_every_change_needs_a_valid_key(service: LiveService, key):
    headers = {} if key is None else {"X-API-Key": key}
    with service.client(key=False) as c:
        for method, path, kw in [
            ("POST", "/api/scenarios", {"content": _template_yaml()}),
            ("POST", "/api/plan-jobs", {"json": {"template": "paper-single-uav-5-sites"}}),
            ("POST", "/api/plans", {"json": {}}),
            ("POST", "/api/vehicles", {"json": {"name": "a", "connection": "udpout:127.0.0.1:1", "system_id": 1}}),
            ("POST", "/api/uploads", {"json": {"plan_id": "x"}}),
        ]:
            r = c.request(method, path, headers=headers, **kw)
            assert r.status_code == 401, (path, r.text)
            assert r.json()["error"] == "unauthorized"
        assert c.get("/api/scenarios", headers=headers).status_code == 401  # reading needs a key too


def test_stored_scenarios_survive_a_restart(settings):
    svc = start_service(settings)
    with svc.client() as c:
        sid = c.post("/api/scenarios", content=_template_yaml()).json()["id"]
    svc.stop()
    svc = start_service(settings)
    try:
        with svc.client() as c:
            assert c.get(f"/api/scenarios/{sid}").json()["name"] == "paper-single-uav-5-sites"
    finally:
        svc.stop()


def test_logs_are_json_with_request_ids_and_never_the_key(client, service):
    records: list[str] = []

    class Grab(logging.Handler):
        def emit(self, record: logging.LogRecord) -> None:
            records.append(self.format(record))

    from gcs_planner.service.logs import JsonFormatter, log

    grab = Grab()
    grab.setFormatter(JsonFormatter())
    for h in log.handlers:  # reuse the id filter of the installed handler
        for f in h.filters:
            grab.addFilter(f)
    log.addHandler(grab)
    try:
        r = client.post("/api/scenarios", content=_template_yaml())
        sid = r.json()["id"]
    finally:
        log.removeHandler(grab)
    lines = [json.loads(x) for x in records]
    stored = [x for x in lines if x["msg"] == "scenario stored"]
    assert stored and stored[0]["scenario_id"] == sid and stored[0]["request_id"] == r.headers["X-Request-Id"]
    assert all(API_KEY not in x for x in records)
    assert yaml.safe_load(_template_yaml())["name"] == stored[0]["name"]
