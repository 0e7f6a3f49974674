"""Live operations run by the service: one :class:`~gcs_planner.operation.Operation` per row, in this process.

Each operation runs on a thread of its own (connect, upload, start, then the operation's own loop)
and is stopped when the service shuts down. Its events go to memory (the live operation's log, which
the event stream follows) and, through one writer thread, to the ``operation_events`` table, so the
operation's own loop never waits for the database. An operation the service was running when it
stopped is marked ``interrupted`` at the next start (:func:`~gcs_planner.service.db.init_db`): it is
not reattached to its vehicles.
"""

from __future__ import annotations

import math
import queue
import threading
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from sqlalchemy.engine import Engine

from gcs_planner.operation import Operation, OperationEvent, OperationOptions, VehicleLink
from gcs_planner.plan import Plan
from gcs_planner.service import logs
from gcs_planner.service.db import OperationEventRow, OperationRow, OperationState, Session, utcnow
from gcs_planner.service.settings import Settings


def json_safe(value: Any) -> Any:
    """``value`` as plain JSON: NumPy scalars as Python numbers, every non-finite float as ``None``."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
    return value


@dataclass
class LiveOperation:
    """An operation this service process runs: the library object and its row's state."""

    id: str
    operation: Operation
    state: OperationState = OperationState.STARTING
    error: str | None = None
    thread: threading.Thread | None = field(default=None, repr=False)

    def snapshot(self) -> dict[str, Any]:
        """The operation's state, JSON-safe, with every replan's record (not only their count)."""
        op = self.operation
        return json_safe({**op.snapshot(), "replans": list(op.replans)})

    def events_after(self, seq: int) -> list[OperationEvent]:
        """The events with a sequence number above ``seq``, in order."""
        return [e for e in list(self.operation.events) if e.seq > seq]


class OperationManager:
    """Starts, holds and stops the service's live operations; stores their events."""

    def __init__(self, engine: Engine, settings: Settings):
        self.engine = engine
        self.settings = settings
        self._lock = threading.Lock()
        self._live: dict[str, LiveOperation] = {}
        self._events: queue.Queue[tuple[str, OperationEvent] | None] = queue.Queue()
        self._writer = threading.Thread(target=self._write_events, name="operation-events", daemon=True)
        self._writer.start()

    def live(self, operation_id: str) -> LiveOperation | None:
        with self._lock:
            return self._live.get(operation_id)

    def prepare(self, operation_id: str, plan: Plan, links: list[VehicleLink], options: OperationOptions) -> LiveOperation:
        """The operation, checked (InputError before any row or link), for :meth:`start` once its row is stored."""
        op = Operation(plan, links, options, on_event=lambda ev: self._events.put((operation_id, ev)))
        return LiveOperation(operation_id, op)

    def start(self, live: LiveOperation) -> LiveOperation:
        """Run ``live`` (its row stored) in the background: connect, upload, start, then watch."""
        live.thread = threading.Thread(target=self._run, args=(live,), name=f"operation-{live.id}", daemon=True)
        with self._lock:
            self._live[live.id] = live
        live.thread.start()
        return live

    def _run(self, live: LiveOperation) -> None:
        op = live.operation
        with logs.log_ids(operation_id=live.id):
            try:
                op.start()
            except Exception as exc:  # whatever stops the start, the row says it and the links are closed
                op.stop()
                if live.state == OperationState.STARTING:
                    live.state, live.error = OperationState.FAILED, f"{type(exc).__name__}: {exc}"
                    logs.warning("operation failed to start", error=live.error)
                    self._finish(live)
                return
            if live.state != OperationState.STARTING:  # the service shut down during the start
                op.stop()
                return
            live.state = OperationState.RUNNING
            self._write_row(live.id, state=live.state.value)
            logs.info("operation running")
            while live.state == OperationState.RUNNING and not op.finished.wait(0.5):
                pass
            if live.state == OperationState.RUNNING:  # finished by itself, not stopped by a shutdown
                op.stop()
                live.state = OperationState.FINISHED
                self._finish(live)
                logs.info("operation finished", delivered=len(op.snapshot()["delivered"]), replans=len(op.replans))

    def _finish(self, live: LiveOperation) -> None:
        self._write_row(live.id, state=live.state.value, error=live.error, finished_at=utcnow(),
                        snapshot=live.snapshot())
        with self._lock:
            self._live.pop(live.id, None)

    def _write_row(self, operation_id: str, **fields: Any) -> None:
        with Session(self.engine) as s:
            row = s.get(OperationRow, operation_id)
            if row is None:
                return
            for k, v in fields.items():
                setattr(row, k, v)
            s.add(row)
            s.commit()

    def _write_events(self) -> None:
        while True:
            item = self._events.get()
            if item is None:
                return
            batch = [item]
            while True:  # whatever else is waiting goes in the same transaction
                try:
                    more = self._events.get_nowait()
                except queue.Empty:
                    break
                if more is None:
                    self._store(batch)
                    return
                batch.append(more)
            self._store(batch)

    def _store(self, batch: list[tuple[str, OperationEvent]]) -> None:
        try:
            with Session(self.engine) as s:
                for op_id, ev in batch:
                    d = json_safe(ev.to_dict())
                    s.add(OperationEventRow(operation_id=op_id, seq=d["seq"], kind=d["kind"], time_s=d["time_s"] or 0.0,
                                            message=d["message"], data=d["data"], wall_time=d["wall_time"]))
                s.commit()
        except Exception as exc:  # a lost write must not stop the writer; the live log still has them
            logs.warning("operation events not stored", count=len(batch), error=f"{type(exc).__name__}: {exc}")

    def shutdown(self) -> None:
        """Stop every live operation (its vehicles keep flying their missions), mark it interrupted."""
        with self._lock:
            lives = list(self._live.values())
        for live in lives:
            live.state, live.error = OperationState.INTERRUPTED, "the service stopped while it ran"
            live.operation.stop()
            if live.thread is not None:
                live.thread.join(timeout=5.0)
            self._finish(live)
        self._events.put(None)
        self._writer.join(timeout=10.0)
