"""Scenario templates shipped with gcs-planner."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter

from gcs_planner.errors import NotFoundError
from gcs_planner.scenario import load_scenario, template_names
from gcs_planner.service.http import ERRORS

router = APIRouter(tags=["scenarios"])


@router.get("/templates")
def list_templates() -> list[str]:
    """Names of the scenario templates shipped with gcs-planner."""
    return template_names()


@router.get("/templates/{name}", responses=ERRORS)
def get_template(name: str) -> dict[str, Any]:
    if name not in template_names():
        raise NotFoundError(f"no template {name!r}; templates: {', '.join(template_names())}")
    return load_scenario(name).model_dump(mode="json")
