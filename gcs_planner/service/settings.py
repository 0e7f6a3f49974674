"""Service settings, read once from the environment (``GCS_`` prefix) or a ``.env`` file.

Tests build their own :class:`Settings` and hand it to ``create_app``; nothing reads a module-level
instance, so two apps with different databases can live in one process.
"""

from __future__ import annotations

import secrets
from functools import lru_cache
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, SecretStr, field_validator
from pydantic_settings import BaseSettings, NoDecode, SettingsConfigDict


class VehicleSetting(BaseModel):
    model_config = ConfigDict(extra="forbid")

    name: str = Field(min_length=1, max_length=64)
    connection: str = Field(min_length=1, max_length=256)
    system_id: int = Field(ge=1, le=255)
    backend: Literal["pymavlink", "mavsdk"] = "pymavlink"
    signing_key_ref: str | None = None


class Settings(BaseSettings):
    """The service's settings: each field is read from ``GCS_<FIELD>`` in the environment or ``.env``.

    Durations are in seconds (``*_s``) and sizes in bytes (``*_bytes``); each field's ``description``
    says what it governs (docs/service.md lists them). API keys are held as ``SecretStr``, so a
    printed instance does not show them.
    """

    model_config = SettingsConfigDict(env_prefix="GCS_", env_file=".env", extra="ignore")

    database_url: str = Field(
        default="sqlite:///gcs-planner.db",
        description="SQLAlchemy URL: a SQLite file by default, postgresql+psycopg://… for PostgreSQL",
    )
    api_keys: Annotated[tuple[SecretStr, ...], NoDecode] = Field(
        default=(), description="comma-separated keys accepted in the API-key header: they may read and change"
    )
    read_keys: Annotated[tuple[SecretStr, ...], NoDecode] = Field(
        default=(), description="comma-separated keys that may only read (every GET and the event streams)"
    )
    open_reads: bool = Field(
        default=False,
        description="open read-only mode: GETs and event streams need no key (changes still do); off by default",
    )
    max_body_bytes: int = Field(
        default=4_000_000, ge=1024, le=1_000_000_000,
        description="largest request body accepted on any route, refused (413) before it is read or parsed",
    )
    executor: str | None = Field(
        default=None,
        description="where the planner's lower-level solves run: none (a job of at most 12 free sites in its "
        "thread, a larger one on a pool of its own), local (a pool per job), inline, or dask://HOST:PORT",
    )
    planner_budget_s: float = Field(default=60.0, gt=0, description="default search budget of a plan job")
    max_concurrent_jobs: int = Field(default=2, ge=1, description="plan jobs running at once; more wait queued")
    worker_threads: int = Field(
        default=32, ge=4, le=256,
        description="threads answering requests that touch the database; the pool holds one connection for each",
    )
    db_pool_timeout_s: float = Field(
        default=10.0, gt=0, le=120, description="wait for a free database connection before answering 503 (busy)"
    )
    job_db_retry_s: float = Field(
        default=20.0, ge=0, le=600,
        description="how long a plan job retries a failed database write before it fails with the error",
    )
    loop_stall_ms: float = Field(
        default=500.0, ge=0, le=60_000,
        description="log where the event loop was held when it stalls longer than this (ms); 0: do not watch",
    )
    gil_switch_ms: float = Field(
        default=1.0, gt=0, le=100,
        description="the interpreter's thread switch interval under `serve` (ms; Python's default is 5)",
    )
    host: str = "127.0.0.1"
    port: int = Field(default=8000, ge=0, le=65535)
    log_level: str = "INFO"
    log_json: bool = Field(default=True, description="one JSON object per log line (ids as fields)")
    telemetry_timeout_s: float = Field(default=5.0, gt=0, description="heartbeat silence after which a vehicle is lost")
    link_timeout_s: float = Field(default=10.0, gt=0, description="time allowed for one mission upload")
    attach_timeout_s: float = Field(
        default=15.0, gt=0, le=600,
        description="at a start, how long each vehicle of an operation left running gets to answer before it counts as lost",
    )
    vehicles: list[VehicleSetting] = Field(
        default_factory=list,
        description='vehicles registered at start (JSON): [{"name": "uav1", "connection": "udpout:HOST:PORT", "system_id": 1}]',
    )
    signing_key_dir: str | None = Field(
        default=None,
        description="the folder whose files vehicles name as signing_key_ref key:NAME (none: only secret:NAME)",
    )
    key_file: str = Field(
        default=".gcs-api-key", description="where `gcs-plan serve` writes the key it makes when GCS_API_KEYS is empty"
    )

    @field_validator("api_keys", "read_keys", mode="before")
    @classmethod
    def _split_keys(cls, value: object) -> object:
        if isinstance(value, str):
            return tuple(k.strip() for k in value.split(",") if k.strip())
        return value

    def key_accepted(self, candidate: str | None, *, write: bool = True) -> bool:
        """Whether ``candidate`` is one of the keys that may change (``write``) or read."""
        if not candidate:
            return False
        keys = self.api_keys if write else (*self.api_keys, *self.read_keys)
        # compare_digest on every key, no early exit: the time taken does not tell which key or prefix
        # matched; as bytes, because on str it raises for non-ASCII text, and a header may carry any
        # Latin-1 character
        given = candidate.encode("utf-8")
        hits = [secrets.compare_digest(given, k.get_secret_value().encode("utf-8")) for k in keys]
        return any(hits)


@lru_cache(maxsize=1)
def get_settings() -> Settings:
    """The process's settings, built on first use (tests pass their own to ``create_app`` instead).

    Returns
    -------
    Settings
        One instance per process, read once from the environment and ``.env``.
    """
    return Settings()
