"""Persistence: SQLModel tables and the engine (SQLite file by default, PostgreSQL by URL).

Every row the API answers 201 for is committed before the answer goes out. Documents that other
stages define (scenario, plan, upload results) are stored whole as JSON, so a stored plan is exactly
``Plan.to_dict()`` and can be read back with ``Plan.from_dict``.
"""

from __future__ import annotations

import asyncio
import time
import uuid
from dataclasses import dataclass
from datetime import UTC, datetime
from enum import StrEnum
from typing import Any

import anyio
import anyio.to_thread
from sqlalchemy import JSON, Column, event, text, update
from sqlalchemy.engine import Engine
from sqlmodel import Field, Session, SQLModel, create_engine


def new_id() -> str:
    return uuid.uuid4().hex[:16]


def utcnow() -> datetime:
    return datetime.now(UTC)


class JobState(StrEnum):
    QUEUED = "queued"
    RUNNING = "running"
    SUCCEEDED = "succeeded"  # the planner returned a plan (its own status may still be INFEASIBLE)
    FAILED = "failed"  # the planner raised: bad input or a broken solver (error says which)
    CANCELLED = "cancelled"
    INTERRUPTED = "interrupted"  # the service stopped while the job ran; POST …/rerun starts it again

    @property
    def finished(self) -> bool:
        return self not in (JobState.QUEUED, JobState.RUNNING)


class ScenarioRow(SQLModel, table=True):
    __tablename__ = "scenarios"

    id: str = Field(default_factory=new_id, primary_key=True, max_length=32)
    name: str = Field(index=True, max_length=64)
    created_at: datetime = Field(default_factory=utcnow)
    body: dict[str, Any] = Field(sa_column=Column(JSON, nullable=False))


class PlanJobRow(SQLModel, table=True):
    __tablename__ = "plan_jobs"

    id: str = Field(default_factory=new_id, primary_key=True, max_length=32)
    scenario_id: str = Field(foreign_key="scenarios.id", index=True, max_length=32)
    state: str = Field(default=JobState.QUEUED.value, index=True, max_length=16)
    options: dict[str, Any] = Field(sa_column=Column(JSON, nullable=False))
    progress: float = 0.0
    best_makespan_s: float | None = None
    exact_solves: int = 0
    message: str = ""
    error: str | None = None
    plan_id: str | None = Field(default=None, max_length=32)
    rerun_of: str | None = Field(default=None, max_length=32)
    created_at: datetime = Field(default_factory=utcnow)
    started_at: datetime | None = None
    finished_at: datetime | None = None


class PlanRow(SQLModel, table=True):
    __tablename__ = "plans"

    id: str = Field(default_factory=new_id, primary_key=True, max_length=32)
    job_id: str | None = Field(default=None, index=True, max_length=32)
    scenario_id: str | None = Field(default=None, index=True, max_length=32)
    status: str = Field(max_length=16)
    makespan_s: float | None = None
    created_at: datetime = Field(default_factory=utcnow)
    body: dict[str, Any] = Field(sa_column=Column(JSON, nullable=False))


class VehicleRow(SQLModel, table=True):
    __tablename__ = "vehicles"

    id: str = Field(default_factory=new_id, primary_key=True, max_length=32)
    name: str = Field(max_length=64)
    connection: str = Field(max_length=256)
    system_id: int
    backend: str = Field(default="pymavlink", max_length=16)
    # Only where the key lives (``file:/path`` or ``env:NAME``); the key itself is never stored.
    signing_key_ref: str | None = Field(default=None, max_length=256)
    created_at: datetime = Field(default_factory=utcnow)


class UploadRow(SQLModel, table=True):
    __tablename__ = "uploads"

    id: str = Field(default_factory=new_id, primary_key=True, max_length=32)
    plan_id: str = Field(foreign_key="plans.id", index=True, max_length=32)
    verified: bool = False
    started: bool = False
    created_at: datetime = Field(default_factory=utcnow)
    results: list[dict[str, Any]] = Field(sa_column=Column(JSON, nullable=False))


class DeliveryRow(SQLModel, table=True):
    __tablename__ = "deliveries"

    id: str = Field(default_factory=new_id, primary_key=True, max_length=32)
    upload_id: str = Field(foreign_key="uploads.id", index=True, max_length=32)
    plan_id: str = Field(index=True, max_length=32)
    vehicle_id: str = Field(index=True, max_length=32)  # the registered vehicle
    uav_id: str = Field(max_length=64)  # the plan's UAV id
    site_id: str = Field(max_length=64)
    source: str = Field(max_length=16)  # "release" (payload-release report) or "reached" (closest approach)
    planned_time_s: float | None = None
    margin_m: float | None = None
    radius_m: float  # ε, the delivery radius the release had to land within
    x_m: float
    y_m: float
    lat_deg: float
    lon_deg: float
    position_miss_m: float  # from the reported position (what dead reckoning believes)
    reported_miss_m: float | None = None  # what the vehicle says it missed by, if it says
    miss_distance_m: float  # the judged miss: the reported position's (operation.judge_release)
    within_radius: bool
    created_at: datetime = Field(default_factory=utcnow)


class OperationState(StrEnum):
    STARTING = "starting"  # connecting, uploading, arming
    RUNNING = "running"
    ATTACHING = "attaching"  # the service restarted: reconnecting to its vehicles, reading what they fly
    DETACHED = "detached"  # at a restart none of its vehicles answered (error says why); abort still works
    FINISHED = "finished"  # no UAV flies any more
    FAILED = "failed"  # it could not start (error says why)
    INTERRUPTED = "interrupted"  # the service stopped while it was starting, or its checkpoint is unreadable

    @property
    def live(self) -> bool:
        return self in (OperationState.STARTING, OperationState.RUNNING, OperationState.ATTACHING, OperationState.DETACHED)


class OperationRow(SQLModel, table=True):
    __tablename__ = "operations"

    id: str = Field(default_factory=new_id, primary_key=True, max_length=32)
    plan_id: str = Field(foreign_key="plans.id", index=True, max_length=32)
    vehicles: dict[str, Any] = Field(sa_column=Column(JSON, nullable=False))  # {plan UAV id: registered vehicle id}
    options: dict[str, Any] = Field(sa_column=Column(JSON, nullable=False))
    state: str = Field(default="starting", index=True, max_length=16)
    error: str | None = None
    # the operation's last state as GET answers it, stored when it ends (a live one answers from memory)
    snapshot: dict[str, Any] | None = Field(default=None, sa_column=Column(JSON, nullable=True))
    created_at: datetime = Field(default_factory=utcnow)
    finished_at: datetime | None = None


class OperationCheckpointRow(SQLModel, table=True):
    """What a running operation needs to carry on after a restart (:meth:`gcs_planner.operation.Operation.checkpoint`).

    One row per operation, replaced at every change in the same transaction as the events it
    accounts for (``seq``: how many), so a service killed at any moment finds the two agreeing.
    """

    __tablename__ = "operation_checkpoints"

    operation_id: str = Field(foreign_key="operations.id", primary_key=True, max_length=32)
    seq: int
    body: dict[str, Any] = Field(sa_column=Column(JSON, nullable=False))
    updated_at: datetime = Field(default_factory=utcnow)


class OperationRequestRow(SQLModel, table=True):
    """An operator request to a running operation (:class:`gcs_planner.operation.OperatorRequest`).

    Written before the request is answered, so a service that dies before the operation's thread
    takes it finds it at its next start; ``taken_seq`` is set (to the checkpoint's ``seq``) in the
    same transaction as the first checkpoint that counts it taken, and the reattached operation
    takes again exactly those without it.
    """

    __tablename__ = "operation_requests"

    operation_id: str = Field(foreign_key="operations.id", primary_key=True, max_length=32)
    request_id: int = Field(primary_key=True)
    kind: str = Field(max_length=32)
    body: dict[str, Any] = Field(sa_column=Column(JSON, nullable=False))
    created_at: datetime = Field(default_factory=utcnow)
    taken_seq: int | None = None


class OperationEventRow(SQLModel, table=True):
    """One entry of an operation's event log (:class:`gcs_planner.operation.OperationEvent`)."""

    __tablename__ = "operation_events"

    id: int | None = Field(default=None, primary_key=True)
    operation_id: str = Field(foreign_key="operations.id", index=True, max_length=32)
    seq: int = Field(index=True)
    kind: str = Field(max_length=16)
    time_s: float
    message: str
    data: dict[str, Any] = Field(sa_column=Column(JSON, nullable=False))
    wall_time: float


def update_row(engine: Engine, model: type[SQLModel], row_id: str, fields: dict[str, Any]) -> None:
    """Set ``fields`` on the row ``row_id`` of ``model`` in a transaction of its own; a row gone is left gone."""
    with Session(engine) as s:
        row = s.get(model, row_id)
        if row is None:
            return
        for k, v in fields.items():
            setattr(row, k, v)
        s.add(row)
        s.commit()


def make_engine(url: str, *, pool_size: int = 5, pool_timeout_s: float = 30.0) -> Engine:
    """The engine for ``url``; ``pool_size`` connections (no overflow), waited for ``pool_timeout_s``.

    The service sizes the pool to every thread that may hold a connection at once (request threads,
    plan jobs, the health probe), so under any number of concurrent requests none waits for one; an
    in-memory SQLite database keeps SQLAlchemy's single shared connection.
    """
    if url.startswith("sqlite"):
        in_memory = url in ("sqlite://", "sqlite:///:memory:")
        pool_kw: dict[str, Any] = {} if in_memory else {
            "pool_size": pool_size, "max_overflow": 0, "pool_timeout": pool_timeout_s,
        }
        engine = create_engine(url, connect_args={"check_same_thread": False}, **pool_kw)

        @event.listens_for(engine, "connect")
        def _sqlite_pragmas(dbapi_conn: Any, _record: Any) -> None:
            # WAL lets the page read while a job thread writes; foreign keys are off by default in SQLite.
            cur = dbapi_conn.cursor()
            cur.execute("PRAGMA journal_mode=WAL")
            cur.execute("PRAGMA foreign_keys=ON")
            cur.execute("PRAGMA busy_timeout=5000")
            cur.close()

        return engine
    return create_engine(
        url, pool_pre_ping=True, pool_size=pool_size, max_overflow=0, pool_timeout=pool_timeout_s
    )


def init_db(engine: Engine) -> int:
    """Create missing tables; mark jobs left running by a stopped service as interrupted.

    Operations left running are not marked here: the operation manager reattaches them (one caught
    starting, before its first checkpoint, it marks interrupted). Returns how many jobs were marked.
    """
    SQLModel.metadata.create_all(engine)
    with Session(engine) as db:
        res = db.execute(
            update(PlanJobRow)
            .where(PlanJobRow.state.in_([JobState.QUEUED.value, JobState.RUNNING.value]))  # type: ignore[attr-defined]
            .values(state=JobState.INTERRUPTED.value, finished_at=utcnow(), message="the service stopped while this job ran")
        )
        db.commit()
        return int(res.rowcount or 0)  # type: ignore[attr-defined]



@dataclass
class DatabaseProbe:
    """The database's health, probed in the background so ``/api/health`` never waits in a queue.

    A health check that waits behind the requests it is meant to vouch for times out exactly when the
    service is busy, and an orchestrator then restarts a service that was working. Here a task runs
    ``SELECT 1`` every ``interval_s`` on a thread of its own (not the request pool's), and the health
    route only reads the last answer: healthy while the last probe succeeded within ``stale_s``.
    """

    engine: Engine
    interval_s: float = 1.0
    stale_s: float = 5.0
    last_ok: float | None = None
    last_ms: float | None = None
    last_error: str | None = None

    def probe(self) -> None:
        t0 = time.perf_counter()
        try:
            with self.engine.connect() as conn:
                conn.execute(text("SELECT 1"))
        except Exception as exc:  # any failure is the answer, not a crash of the probe
            self.last_error = f"{type(exc).__name__}: {exc}"[:300]
            return
        self.last_ms = 1000 * (time.perf_counter() - t0)
        self.last_ok = time.monotonic()
        self.last_error = None

    async def run(self) -> None:
        limiter = anyio.CapacityLimiter(1)
        while True:
            await anyio.to_thread.run_sync(self.probe, limiter=limiter, abandon_on_cancel=True)
            await asyncio.sleep(self.interval_s)

    def state(self) -> tuple[bool, str]:
        """(healthy, why): the last probe's verdict in words."""
        if self.last_ok is None:
            return False, self.last_error or "the database has not answered yet"
        age = time.monotonic() - self.last_ok
        if self.last_error is not None or age > self.stale_s:
            return False, f"the database last answered {age:.1f} s ago" + (f" ({self.last_error})" if self.last_error else "")
        return True, f"the database answered in {self.last_ms:.1f} ms, {age:.1f} s ago"
