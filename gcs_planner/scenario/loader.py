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


MAX_NESTING = 32  # a scenario nests 5 deep; more is not a scenario, and deep enough breaks parsers


class _NoAliasLoader(yaml.SafeLoader):
    """YAML without anchors and aliases: a scenario never needs them, and nested aliases expand
    exponentially in whatever walks the result (the "billion laughs")."""

    def compose_node(self, parent: Any, index: Any) -> Any:
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            raise yaml.composer.ComposerError(
                None, None, "anchors and aliases (*name) are not accepted in a scenario", event.start_mark
            )
        return super().compose_node(parent, index)


def _depth(data: Any) -> int:
    """How deep lists and mappings nest in ``data`` (iteratively: no recursion limit to hit)."""
    deepest, stack = 0, [(data, 1)]
    while stack:
        node, d = stack.pop()
        if isinstance(node, dict | list):
            deepest = max(deepest, d)
            if deepest > MAX_NESTING:
                return deepest
            stack.extend((v, d + 1) for v in (node.values() if isinstance(node, dict) else node))
    return deepest


def parse_document(text: str, fmt: str, *, source: str | None = None) -> Any:
    """JSON or YAML text to plain data, with every hostile shape a ScenarioError naming it.

    Parameters
    ----------
    text : str
        The document.
    fmt : {"json", "yaml"}
        How to read it (YAML also reads JSON).
    source : str, optional
        Where it came from, for the error message.

    Raises
    ------
    ScenarioError
        Not JSON/YAML; nested deeper than :data:`MAX_NESTING` levels (a parser's recursion, caught
        here, or the data after parsing); an integer too long to convert (Python refuses more than
        4,300 digits); YAML anchors or aliases.
    """
    what = "JSON" if fmt == "json" else "YAML"
    try:
        data = json.loads(text) if fmt == "json" else yaml.load(text, Loader=_NoAliasLoader)  # noqa: S506
    except (json.JSONDecodeError, yaml.YAMLError) as exc:
        raise ScenarioError(f"not valid {what}: {exc}", source=source) from exc
    except RecursionError:
        raise ScenarioError(f"the {what} nests deeper than {MAX_NESTING} levels", source=source) from None
    except ValueError as exc:  # int('…') of more than 4,300 digits
        raise ScenarioError(f"not a usable {what} document: {exc}", source=source) from None
    if _depth(data) > MAX_NESTING:
        raise ScenarioError(f"the {what} nests deeper than {MAX_NESTING} levels", source=source)
    return data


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
    return parse_scenario(parse_document(text, "yaml", source=source), source=source)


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
    data = parse_document(text, "json" if path.suffix.lower() == ".json" else "yaml", source=str(ref))
    if disturbance is not None and isinstance(data, dict):
        data = {**data, "disturbance": disturbance}
    return parse_scenario(data, source=str(ref))
