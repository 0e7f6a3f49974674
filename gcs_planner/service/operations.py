"""Live operations run by the service: one :class:`~gcs_planner.operation.Operation` per row, in this process.

Each operation runs on a thread of its own (connect, upload, start, then the operation's own loop).
Its events go to memory (the live operation's log, which the event stream follows) and, through one
writer thread, to the ``operation_events`` table together with the operation's checkpoint (in the
same transaction, so the two always agree), so the operation's own loop never waits for the
database. The checkpoint is what lets an operation survive the service: a stop (SIGTERM) or a crash
(``kill -9``) leaves the row running and the checkpoint on disk, and the next start reattaches it
(:meth:`OperationManager.resume`): it connects to the vehicles, reads what they fly and carries on.
An operator's request (a site, a cancel, a value, a wind, a replan, an abort) is written to the
``operation_requests`` table before it is answered, marked taken in the transaction of the first
checkpoint that counts it, and taken again at the reattach if no checkpoint did.
"""

from __future__ import annotations

import math
import queue
import threading
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from sqlalchemy import update
from sqlalchemy.engine import Engine
from sqlmodel import col, select

from gcs_planner.errors import GcsPlannerError
from gcs_planner.operation import (
    Operation,
    OperationEvent,
    OperationOptions,
    OperatorRequest,
    ReplanOptions,
    VehicleLink,
)
from gcs_planner.plan import Plan
from gcs_planner.service import logs
from gcs_planner.service.db import (
    OperationCheckpointRow,
    OperationEventRow,
    OperationRequestRow,
    OperationRow,
    OperationState,
    Session,
    VehicleRow,
    update_row,
    utcnow,
)
from gcs_planner.service.keys import resolve_signing_key
from gcs_planner.service.settings import Settings
from gcs_planner.wind.live import WindWatchOptions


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


def operation_options(stored: dict[str, Any], settings: Settings) -> OperationOptions:
    """The library's options of an operation, from its row's ``options`` (the request's, as JSON)."""
    return OperationOptions(
        lost_after_s=float(stored["lost_after_s"]), navigation=stored["navigation"], replanning=bool(stored["replanning"]),
        replan=ReplanOptions(budget_s=float(stored["budget_s"])), upload_timeout_s=settings.link_timeout_s,
        # a row stored before the wind options existed has none: the defaults
        wind=WindWatchOptions(**stored["wind"]) if "wind" in stored else WindWatchOptions(),
    )


def event_dict(e: OperationEventRow) -> dict[str, Any]:
    """A stored event as :meth:`OperationEvent.to_dict` gives it."""
    return {"seq": e.seq, "kind": e.kind, "time_s": e.time_s, "message": e.message, "data": e.data, "wall_time": e.wall_time}


@dataclass
class LiveOperation:
    """An operation this service process runs: the library object and its row's state."""

    id: str
    operation: Operation
    state: OperationState = OperationState.STARTING
    error: str | None = None
    thread: threading.Thread | None = field(default=None, repr=False)

    def snapshot(self) -> dict[str, Any]:
        """The operation's state, JSON-safe."""
        return json_safe(self.operation.snapshot())

    def events_after(self, seq: int) -> list[OperationEvent]:
        """The events with a sequence number above ``seq``, in order."""
        return [e for e in list(self.operation.events) if e.seq > seq]


class OperationManager:
    """Starts, holds, stops and reattaches the service's live operations; stores their events and checkpoints."""

    def __init__(self, engine: Engine, settings: Settings):
        self.engine = engine
        self.settings = settings
        self._lock = threading.Lock()
        self._live: dict[str, LiveOperation] = {}
        self._closing = threading.Event()
        # the writer: woken with an operation's id (an event, or a change without one); None ends it
        self._changes: queue.Queue[tuple[str, bool] | None] = queue.Queue()
        self._ops: dict[str, Operation] = {}  # every operation whose log the writer keeps
        self._stored: dict[str, int] = {}  # per operation: the events stored (the next seq to write)
        self._store_lock = threading.Lock()
        self._writer = threading.Thread(target=self._write_changes, name="operation-events", daemon=True)
        self._writer.start()

    def live(self, operation_id: str) -> LiveOperation | None:
        with self._lock:
            return self._live.get(operation_id)

    def prepare(self, operation_id: str, plan: Plan, links: list[VehicleLink], options: OperationOptions) -> LiveOperation:
        """The operation, checked (InputError before any row or link), for :meth:`start` once its row is stored."""
        op = Operation(plan, links, options, on_event=lambda ev: self._changed(operation_id),
                       on_change=lambda: self._changed(operation_id),
                       on_request=lambda req: self._store_request(operation_id, req))
        return LiveOperation(operation_id, op)

    def _store_request(self, operation_id: str, req: OperatorRequest) -> None:
        """Write an operator request before it is queued (and so before it is answered): a crash cannot lose it."""
        with Session(self.engine) as s:
            s.add(OperationRequestRow(operation_id=operation_id, request_id=req.id, kind=req.kind.value,
                                      body=json_safe(req.body)))
            s.commit()

    def _changed(self, operation_id: str, retire: bool = False) -> None:
        self._changes.put((operation_id, retire))

    def _register(self, live: LiveOperation, stored: int) -> None:
        with self._lock:
            self._live[live.id] = live
            self._ops[live.id] = live.operation
            self._stored[live.id] = stored

    def start(self, live: LiveOperation) -> LiveOperation:
        """Run ``live`` (its row stored) in the background: connect, upload, start, then watch."""
        live.thread = threading.Thread(target=self._run, args=(live,), name=f"operation-{live.id}", daemon=True)
        self._register(live, 0)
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
            self._follow(live)

    def _follow(self, live: LiveOperation) -> None:
        """Wait for the operation to end by itself (not a shutdown), then store its final state."""
        op = live.operation
        while live.state.live and not self._closing.is_set() and not op.finished.wait(0.5):
            pass
        if op.finished.is_set() and not self._closing.is_set():
            op.stop()
            live.state = OperationState.FINISHED
            self._finish(live)
            logs.info("operation finished", delivered=len(op.snapshot()["delivered"]), replans=len(op.replans))

    # -- reattach at a start ---------------------------------------------------------------------
    def resume(self) -> int:
        """Reattach every operation the last run of the service left running; returns how many.

        One caught starting (before its first checkpoint: its vehicles may or may not hold their
        missions) and one whose checkpoint cannot be read are marked interrupted, with the reason.
        """
        with Session(self.engine) as s:
            rows = s.exec(select(OperationRow).where(col(OperationRow.state).in_([st.value for st in OperationState
                                                                                   if st.live]))).all()
        resumed = 0
        for row in rows:
            with logs.log_ids(operation_id=row.id):
                why = None
                if OperationState(row.state) == OperationState.STARTING:
                    why = "the service stopped while it was starting the vehicles (before its first checkpoint)"
                else:
                    try:
                        live = self._restore(row)
                    except GcsPlannerError as exc:
                        why = f"it cannot be reattached: {exc}"
                if why is not None:
                    self._write_row(row.id, state=OperationState.INTERRUPTED.value, error=why, finished_at=utcnow())
                    logs.warning("operation interrupted", error=why)
                    continue
                live.thread = threading.Thread(target=self._run_attached, args=(live,), name=f"operation-{live.id}",
                                               daemon=True)
                self._register(live, live.operation._next_seq)
                live.thread.start()
                resumed += 1
        return resumed

    def _restore(self, row: OperationRow) -> LiveOperation:
        """The operation of ``row`` from its checkpoint, its stored log and its vehicles as registered now."""
        with Session(self.engine) as s:
            ck = s.get(OperationCheckpointRow, row.id)
            if ck is None:
                raise GcsPlannerError("no checkpoint was stored")
            stored = s.exec(select(OperationEventRow).where(OperationEventRow.operation_id == row.id)
                            .order_by(col(OperationEventRow.seq))).all()
            events = [OperationEvent.from_dict(event_dict(e)) for e in stored]
            body = dict(ck.body)
            # the requests no checkpoint counted taken: the operation takes them again, in order
            untaken = s.exec(select(OperationRequestRow).where(
                OperationRequestRow.operation_id == row.id,
                col(OperationRequestRow.request_id) >= int(body.get("requests_taken", 0)))
                .order_by(col(OperationRequestRow.request_id))).all()
            requests = [OperatorRequest.from_dict({"id": r.request_id, "kind": r.kind, "body": r.body}) for r in untaken]
            links = []
            for uav, vid in dict(row.vehicles).items():
                v = s.get(VehicleRow, vid)
                if v is not None:  # unregistered since: the link the checkpoint stored
                    links.append(VehicleLink(uav, v.connection, v.system_id, resolve_signing_key(v.signing_key_ref, self.settings)))
        op_id = row.id
        known = {link.uav_id for link in links}
        links += [VehicleLink(uav, str(u["link"]["connection"]), int(u["link"]["system_id"]))
                  for uav, u in body.get("uavs", {}).items() if uav not in known]
        op = Operation.restore(body, links, operation_options(row.options, self.settings), events=events,
                               requests=requests, on_event=lambda ev: self._changed(op_id),
                               on_change=lambda: self._changed(op_id),
                               on_request=lambda req: self._store_request(op_id, req))
        return LiveOperation(row.id, op, state=OperationState.ATTACHING)

    def _run_attached(self, live: LiveOperation) -> None:
        op = live.operation
        with logs.log_ids(operation_id=live.id):
            self._write_row(live.id, state=live.state.value, error=None)
            try:
                found = op.attach(timeout_s=self.settings.attach_timeout_s)
            except Exception as exc:  # a broken reattach is reported on the row, and abort still works
                found, live.error = {}, f"reattach failed: {type(exc).__name__}: {exc}"
            if self._closing.is_set():
                op.stop()
                return
            if op.finished.is_set():  # it had ended before the stop: _follow marks the row finished
                logs.info("operation had ended before the stop")
            elif not op.running:
                live.state = OperationState.DETACHED
                live.error = live.error or ("none of its vehicles answered at the restart: "
                                            + "; ".join(f"{u}: {f.reason}" for u, f in found.items()))
                logs.warning("operation detached", error=live.error)
            else:
                live.state, live.error = OperationState.RUNNING, None
                logs.info("operation reattached", uavs={u: f.reason or "followed" for u, f in found.items()})
            self._write_row(live.id, state=live.state.value, error=live.error)
            self._follow(live)

    # -- storage --------------------------------------------------------------------------------------
    def _finish(self, live: LiveOperation) -> None:
        self._store(live.id)  # the whole log before the row says it ended (a replay reads the table)
        self._write_row(live.id, state=live.state.value, error=live.error, finished_at=utcnow(),
                        snapshot=live.snapshot())
        with self._lock:
            self._live.pop(live.id, None)
        self._changed(live.id, retire=True)

    def _write_row(self, operation_id: str, **fields: Any) -> None:
        update_row(self.engine, OperationRow, operation_id, fields)

    def _write_changes(self) -> None:
        while True:
            item = self._changes.get()
            done = item is None
            batch = [] if item is None else [item]
            while True:  # whatever else is waiting: one checkpoint per operation
                try:
                    more = self._changes.get_nowait()
                except queue.Empty:
                    break
                done = done or more is None
                if more is not None:
                    batch.append(more)
            for op_id in dict.fromkeys(i for i, _ in batch):
                self._store(op_id)
            with self._lock:
                for op_id, retire in batch:
                    if retire:
                        self._ops.pop(op_id, None)
                        self._stored.pop(op_id, None)
            if done:
                return

    def _store(self, operation_id: str) -> None:
        """Store an operation's new events, its checkpoint and the requests it took, in one transaction."""
        with self._store_lock:
            with self._lock:
                op, start = self._ops.get(operation_id), self._stored.get(operation_id, 0)
            if op is None:
                return
            try:
                ckpt = json_safe(op.checkpoint())
                upto = int(ckpt["seq"])
                new = [json_safe(e.to_dict()) for e in list(op.events) if start <= e.seq < upto]
                with Session(self.engine) as s:
                    for d in new:
                        s.add(OperationEventRow(operation_id=operation_id, seq=d["seq"], kind=d["kind"],
                                                time_s=d["time_s"] or 0.0, message=d["message"], data=d["data"],
                                                wall_time=d["wall_time"]))
                    row = s.get(OperationCheckpointRow, operation_id)
                    if row is None:
                        row = OperationCheckpointRow(operation_id=operation_id, seq=upto, body=ckpt)
                    else:
                        row.seq, row.body, row.updated_at = upto, ckpt, utcnow()
                    s.add(row)
                    # the requests this checkpoint counts taken, marked with it (never taken twice)
                    s.execute(update(OperationRequestRow).where(
                        col(OperationRequestRow.operation_id) == operation_id,
                        col(OperationRequestRow.request_id) < int(ckpt.get("requests_taken", 0)),
                        col(OperationRequestRow.taken_seq).is_(None)).values(taken_seq=upto))
                    s.commit()
            except Exception as exc:  # a lost write must not stop the writer; the next change writes again
                logs.warning("operation events not stored", operation_id=operation_id,
                             error=f"{type(exc).__name__}: {exc}")
                return
            with self._lock:
                if operation_id in self._stored:
                    self._stored[operation_id] = upto

    def shutdown(self) -> None:
        """Stop every live operation; its vehicles fly on, and its checkpoint lets the next start reattach it.

        One still starting (before its first checkpoint) is marked interrupted.
        """
        self._closing.set()
        with self._lock:
            lives = list(self._live.values())
        for live in lives:
            live.operation.stop()
            if live.thread is not None:
                live.thread.join(timeout=5.0)
            self._store(live.id)
            if live.state == OperationState.STARTING:
                live.state, live.error = OperationState.INTERRUPTED, "the service stopped while it was starting the vehicles"
                self._finish(live)
        self._changes.put(None)
        self._writer.join(timeout=10.0)
