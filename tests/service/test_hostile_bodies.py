"""Hostile bodies on every route that takes one: deep nesting (JSON and YAML) and huge integers
are a 400 or 422 naming the problem (validate: 200 with ``valid: false``), never a 500."""

from __future__ import annotations

import httpx
import pytest

from .conftest import LiveService


def _bodies() -> dict[str, tuple[str, bytes]]:
    deep_list = "[" * 5000 + "]" * 5000
    deeper = "[" * 100_000 + "]" * 100_000
    deep_obj = '{"a":' * 5000 + "1" + "}" * 5000
    big_int = '{"name": "x", "value": ' + "7" * 5000 + "}"
    yaml_flow = "a: " + "[" * 5000 + "]" * 5000
    yaml_block = "".join("  " * i + "- \n" for i in range(3000))
    yaml_int = "name: x\nvalue: " + "9" * 5000 + "\n"
    j, y = "application/json", "application/yaml"
    return {
        "json list nested 5000": (j, deep_list.encode()),
        "json nested 100000": (j, deeper.encode()),
        "json object nested 5000": (j, deep_obj.encode()),
        "json 5000-digit integer": (j, big_int.encode()),
        "yaml flow nested 5000": (y, yaml_flow.encode()),
        "yaml block nested 3000": (y, yaml_block.encode()),
        "yaml 5000-digit integer": (y, yaml_int.encode()),
        "yaml alias bomb": (y, ("a: &a [x, x]\n" + "".join(f"{k}: &{k} [*{p}, *{p}, *{p}, *{p}]\n"
                                 for p, k in zip("abcdefgh", "bcdefghi", strict=True))).encode()),
    }


def _body_routes(service: LiveService) -> list[tuple[str, str]]:
    with service.client() as c:
        spec = c.get("/openapi.json").json()
    out = []
    for path, ops in spec["paths"].items():
        for method, op in ops.items():
            if method in ("post", "put", "patch") and ("requestBody" in op or path.startswith("/api/scenarios")):
                out.append((method.upper(), path.replace("{", "").replace("}", "")))
    return out


def test_hostile_bodies_are_refused_with_4xx_on_every_route(service: LiveService) -> None:
    routes = _body_routes(service)
    assert ("POST", "/api/plans") in routes and ("POST", "/api/scenarios/validate") in routes
    bad: list[str] = []
    with service.client() as c:
        for method, path in routes:
            for name, (ctype, body) in _bodies().items():
                if ctype.endswith("yaml") and not path.startswith("/api/scenarios"):
                    ctype = "application/json"  # the others read JSON only: the YAML text is then not JSON
                try:
                    r = c.request(method, path, content=body, headers={"content-type": ctype}, timeout=60)
                except httpx.HTTPError as exc:  # pragma: no cover - a dropped connection is a failure too
                    bad.append(f"{method} {path} {name}: {type(exc).__name__}")
                    continue
                if path == "/api/scenarios/validate" and r.status_code == 200 and r.json()["valid"] is False:
                    continue  # validate answers 200 with the problems found: that is its contract
                if r.status_code not in (400, 404, 413, 422) or r.json().get("error") in (None, "internal"):
                    bad.append(f"{method} {path} {name}: {r.status_code} {r.text[:120]}")
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("path", ["/api/scenarios/validate", "/api/scenarios"])
def test_a_deep_scenario_names_the_nesting(service: LiveService, path: str) -> None:
    with service.client() as c:
        r = c.post(path, content=b"[" * 5000 + b"]" * 5000, headers={"content-type": "application/json"})
    body = r.json()
    text = body.get("detail", "") + " ".join(p["message"] for p in body.get("problems", []))
    assert "nest" in text, body


def test_log_lines_are_strict_json_even_for_an_infinite_makespan() -> None:
    import json
    import logging

    from gcs_planner.service.logs import JsonFormatter

    record = logging.LogRecord("gcs_planner.service", logging.INFO, __file__, 1, "plan job finished", None, None)
    record.fields = {"makespan_s": float("inf"), "nested": {"best": [float("nan"), 1.0]}}

    def refuse(token: str) -> None:
        raise ValueError(f"not JSON: {token}")

    line = JsonFormatter().format(record)
    data = json.loads(line, parse_constant=refuse)
    assert data["makespan_s"] == "inf" and data["nested"]["best"] == ["nan", 1.0]
