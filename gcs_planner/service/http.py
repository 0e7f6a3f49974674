"""What every route module shares about HTTP: the error responses it documents, server-sent events,
and reading a scenario body (JSON or YAML) the same way on every route that takes one."""

from __future__ import annotations

import json
from typing import Any

from fastapi import Request

from gcs_planner.errors import InputError, ScenarioError
from gcs_planner.scenario import Scenario, parse_scenario
from gcs_planner.scenario.loader import parse_document
from gcs_planner.service.schemas import ErrorOut

ERRORS: dict[int | str, dict[str, Any]] = {
    code: {"model": ErrorOut, "description": why}
    for code, why in (
        (401, "missing or unknown API key"),
        (404, "no such resource"),
        (409, "conflicts with the resource's state"),
        (422, "invalid input; `path` names the field"),
    )
}
"""The ``responses=`` of a route: the error answers it can give, each as :class:`ErrorOut`."""

EVENT_STREAM: dict[int | str, dict[str, Any]] = {**ERRORS, 200: {"content": {"text/event-stream": {}}}}

SCENARIO_CONTENT_TYPES = (
    "application/json", "application/yaml", "application/x-yaml", "text/yaml", "text/x-yaml", "text/plain"
)


def sse(event: str, data: dict[str, Any]) -> str:
    """One server-sent event, ``data`` as one JSON line."""
    return f"event: {event}\ndata: {json.dumps(data, default=str)}\n\n"


async def read_scenario(request: Request) -> Scenario:
    """The request's body as a scenario: JSON or YAML by content type, every problem by field path."""
    raw = await request.body()
    ctype = request.headers.get("content-type", "").split(";")[0].strip().lower()
    if ctype and ctype not in SCENARIO_CONTENT_TYPES:
        raise InputError(f"scenario bodies are JSON or YAML; content type {ctype!r} is not")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError("the body is not UTF-8 text", source="request body") from exc
    data = parse_document(text, "json" if ctype == "application/json" else "yaml", source="request body")
    return parse_scenario(data, source="request body")
