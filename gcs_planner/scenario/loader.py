"""Read scenarios from YAML/JSON files, strings, dicts or template names; every error is a ScenarioError."""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError

from gcs_planner.errors import FieldProblem, ScenarioError
from gcs_planner.scenario.schema import Scenario

_PACKAGE = Path(__file__).resolve().parents[1]


def templates_dir() -> Path:
    """The shipped templates: the repository's ``mission_templates/`` or the copy inside the wheel."""
    for candidate in (_PACKAGE.parent / "mission_templates", _PACKAGE / "_templates"):
        if candidate.is_dir():
            return candidate
    raise FileNotFoundError("mission templates are not installed")  # pragma: no cover


def template_names() -> list[str]:
    """The names ``load_scenario`` accepts besides a path (``paper-single-uav-5-sites``, …), sorted."""
    return sorted(p.stem for p in templates_dir().glob("*.yaml"))


def _loc(loc: tuple[Any, ...]) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out


def problems_from_validation(exc: ValidationError) -> list[FieldProblem]:
    """Turn pydantic's errors into one located sentence each (unpacking the cross-field rules).

    Parameters
    ----------
    exc : pydantic.ValidationError
        From validating a :class:`Scenario`.

    Returns
    -------
    list of FieldProblem
        One per problem: the field's path and what is wrong with it.
    """
    problems: list[FieldProblem] = []
    for err in exc.errors(include_url=False):
        ctx = err.get("ctx") or {}
        if err["type"] == "scenario_rules" and "problems" in ctx:
            problems.extend(FieldProblem(p, m) for p, m in ctx["problems"])
            continue
        # tagged-union and "before" validator noise: drop the model-class parts of the location
        loc = tuple(p for p in err["loc"] if not (isinstance(p, str) and p[:1].isupper()))
        msg = err["msg"]
        if err["type"] == "extra_forbidden":
            msg = "unknown field (check its spelling against `gcs-plan schema`)"
        elif err["type"] == "missing":
            msg = "required field is missing"
        elif msg.startswith("Value error, "):
            msg = msg[len("Value error, ") :]
        elif err["type"] == "finite_number":
            msg = "must be a finite number (NaN and infinity are not allowed)"
        problems.append(FieldProblem(_loc(loc), msg))
    return problems


def parse_scenario(data: Mapping[str, Any], *, source: str | None = None) -> Scenario:
    """A validated scenario from parsed YAML/JSON data.

    Parameters
    ----------
    data : mapping
        The scenario's fields (as ``yaml.safe_load`` or ``json.loads`` give them).
    source : str, optional
        Where the data came from, for the error message (a path, "request body", …).

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        Every problem found, each naming its field (``sites[2].x_m``, ``fleet[0].capacity.water``).
    """
    if not isinstance(data, Mapping):
        raise ScenarioError(f"a scenario must be a mapping of fields, got {type(data).__name__}", source=source)
    try:
        return Scenario.model_validate(dict(data))
    except ValidationError as exc:
        raise ScenarioError(problems_from_validation(exc), source=source) from exc


def parse_scenario_text(text: str, *, source: str | None = None) -> Scenario:
    """YAML (a superset of JSON) text to a scenario.

    Parameters
    ----------
    text : str
        The file's text.
    source : str, optional
        Where it came from, for the error message.

    Raises
    ------
    ScenarioError
        Not YAML/JSON, or a scenario with problems (see :func:`parse_scenario`).
    """
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ScenarioError(f"not valid YAML/JSON: {exc}", source=source) from exc
    return parse_scenario(data, source=source)


def load_scenario(ref: str | Path, *, disturbance: str | None = None) -> Scenario:
    """Load a scenario from a file path or a template name; optionally swap in a named disturbance.

    Parameters
    ----------
    ref : str or Path
        A YAML or JSON file (``.json`` is read as JSON, anything else as YAML), or a template name
        (:func:`template_names`).
    disturbance : str, optional
        A preset name (``paper-table7/8``) replacing the file's wind.

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        No such file or template, unreadable or not UTF-8, not YAML/JSON, or an invalid scenario.
    """
    path = Path(ref)
    if not path.exists():
        named = templates_dir() / f"{ref}.yaml"
        if not named.exists():
            raise ScenarioError(
                f"no file {str(ref)!r} and no template of that name; templates: {', '.join(template_names())}",
                source=str(ref),
            )
        path = named
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ScenarioError(f"cannot read {path}: {exc.strerror}", source=str(ref)) from exc
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{path} is not UTF-8 text (byte {exc.start}): not a YAML or JSON scenario", source=str(ref)) from exc
    if path.suffix.lower() == ".json":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ScenarioError(f"not valid JSON: {exc}", source=str(ref)) from exc
    else:
        try:
            data = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise ScenarioError(f"not valid YAML: {exc}", source=str(ref)) from exc
    if disturbance is not None and isinstance(data, dict):
        data = {**data, "disturbance": disturbance}
    return parse_scenario(data, source=str(ref))
