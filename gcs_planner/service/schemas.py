"""Request and response models of the REST API (pydantic: the edge, separate from the tables)."""

from __future__ import annotations

from datetime import datetime
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from gcs_planner.scenario.schema import Identifier
from gcs_planner.service.keys import ref_problem


class ErrorOut(BaseModel):
    error: str = Field(description="machine-readable kind: invalid_scenario, not_found, conflict, link_failed, …")
    detail: str = Field(description="a sentence a person can act on")
    path: str = Field(description="where the problem is: a field path for bad input, else the request path")
    problems: list[dict[str, str]] | None = Field(default=None, description="every problem found, each with its path")


class ScenarioOut(BaseModel):
    id: str
    name: str
    created_at: datetime
    sites: int
    uavs: list[str]
    body: dict[str, Any] | None = None


class ValidationOut(BaseModel):
    valid: bool
    name: str | None = None
    problems: list[dict[str, str]] = []


class PlanOptionsIn(BaseModel):
    model_config = ConfigDict(extra="forbid")

    method: Literal["bilevel", "euclidean", "ga"] = "bilevel"
    deterministic: bool = Field(default=False, description="plan without margins (γ = 0, calm wind)")
    refine: bool = Field(default=False, description="damped margin refinement (paper §4.3)")
    budget_s: float | None = Field(default=None, gt=0, le=3600, description="search budget; default from settings")
    seed: int = Field(default=0, ge=0, le=2**31 - 1)
    sequences: dict[Identifier, list[Identifier]] = Field(
        default_factory=dict, description="fix a UAV's site order: {uav id: [site ids]}"
    )


class PlanJobIn(BaseModel):
    model_config = ConfigDict(extra="forbid")

    scenario_id: str | None = Field(default=None, max_length=32, description="a stored scenario")
    template: str | None = Field(default=None, max_length=64, description="or a shipped template name")
    scenario: dict[str, Any] | None = Field(default=None, description="or a scenario written out in the request")
    options: PlanOptionsIn = Field(default_factory=lambda: PlanOptionsIn())

    @model_validator(mode="after")
    def _one_source(self) -> PlanJobIn:
        given = [n for n in ("scenario_id", "template", "scenario") if getattr(self, n) is not None]
        if len(given) != 1:
            raise ValueError(
                "give exactly one of scenario_id, template or scenario"
                + (f" (got {', '.join(given)})" if given else "")
            )
        return self


class JobOut(BaseModel):
    id: str
    scenario_id: str
    state: str
    progress: float
    best_makespan_s: float | None
    exact_solves: int
    message: str
    error: str | None
    plan_id: str | None
    rerun_of: str | None
    options: dict[str, Any]
    created_at: datetime
    started_at: datetime | None
    finished_at: datetime | None


class PlanSummary(BaseModel):
    id: str
    job_id: str | None
    scenario_id: str | None
    scenario_name: str
    status: str
    makespan_s: float | None
    created_at: datetime
    vehicles: list[dict[str, Any]]


class CheckOut(BaseModel):
    ok: bool
    vehicles: dict[str, list[str]] = Field(description="per UAV: constraint violations found ([] = none)")


class VehicleIn(BaseModel):
    model_config = ConfigDict(extra="forbid")

    name: Identifier
    connection: str = Field(
        min_length=1, max_length=256, pattern=r"^(udpout|udpin|udp|tcp|serial):\S+$",
        description="MAVLink connection, e.g. udpout:127.0.0.1:14550",
    )
    system_id: int = Field(ge=1, le=255)
    backend: Literal["pymavlink", "mavsdk"] = "pymavlink"
    signing_key_ref: str | None = Field(
        default=None, max_length=80,
        description="the signing key's name: key:NAME (a file in GCS_SIGNING_KEY_DIR) or secret:NAME "
        "(the variable GCS_SIGNING_KEY_NAME); never the key itself",
    )

    @field_validator("signing_key_ref")
    @classmethod
    def _ref_form(cls, value: str | None) -> str | None:
        why = None if value is None else ref_problem(value)
        if why is not None:
            raise ValueError(why)
        return value


class VehicleOut(BaseModel):
    id: str
    name: str
    connection: str
    system_id: int
    backend: str
    signed: bool = Field(description="whether a signing key reference is set (the reference is not shown)")
    created_at: datetime
    link: dict[str, Any] = Field(default_factory=dict, description="heartbeat state and last position")


class UploadIn(BaseModel):
    model_config = ConfigDict(extra="forbid")

    plan_id: str = Field(max_length=32)
    vehicles: dict[Identifier, str] | None = Field(
        default=None, description="{plan UAV id: registered vehicle id}; default: match by MAVLink system id"
    )
    start: bool = Field(default=False, description="after a verified upload, arm, switch to AUTO and start the mission")


class UploadOut(BaseModel):
    id: str
    plan_id: str
    verified: bool
    started: bool
    created_at: datetime
    results: list[dict[str, Any]]


class DeliveryOut(BaseModel):
    id: str
    upload_id: str
    plan_id: str
    vehicle_id: str
    uav_id: str
    site_id: str
    source: str
    planned_time_s: float | None
    margin_m: float | None
    radius_m: float
    x_m: float
    y_m: float
    lat_deg: float
    lon_deg: float
    position_miss_m: float
    reported_miss_m: float | None
    miss_distance_m: float
    within_radius: bool
    created_at: datetime
