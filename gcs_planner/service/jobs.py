"""Plan jobs: each runs the bi-level planner in a service thread; the heavy solves go to its executor.

Live progress is kept in memory (and written to the database at most once a second, and on every
state change), so ``GET`` and the event stream see the best makespan while the search runs, and a
restarted service still knows how far a job had got before it was interrupted.

The database may fail under a job (busy, locked, gone). A progress write that fails is skipped; a
state change is retried for ``job_db_retry_s`` and then the job fails with the error as its reason.
Its final state is kept in memory (``GET`` shows it) and written as soon as the database takes it
again, so a job never stays ``running`` with nothing behind it.
"""

from __future__ import annotations

import asyncio
import contextlib
import threading
import time
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from typing import Any

from sqlalchemy.engine import Engine
from sqlalchemy.exc import SQLAlchemyError
from tenacity import Retrying, retry_if_exception_type, stop_after_delay, wait_exponential

from gcs_planner.errors import ConflictError, GcsPlannerError, NotFoundError
from gcs_planner.model import problem_from_scenario
from gcs_planner.scenario import parse_scenario
from gcs_planner.service import logs
from gcs_planner.service.db import JobState, PlanJobRow, PlanRow, ScenarioRow, Session, update_row, utcnow
from gcs_planner.service.settings import Settings

_DB_WRITE_INTERVAL_S = 1.0


@dataclass
class LiveJob:
    """What the job thread reports; readers wait on ``changed`` for the next version."""

    id: str
    cancel: threading.Event = field(default_factory=threading.Event)
    state: JobState = JobState.QUEUED
    progress: float = 0.0
    best_makespan_s: float | None = None
    exact_solves: int = 0
    message: str = ""
    error: str | None = None
    version: int = 0
    changed: threading.Condition = field(default_factory=threading.Condition)
    claimed: bool = False  # by its thread (to run it) or by a cancel (to end it unrun); once
    # the event streams' wake-ups, set from the job's thread on the stream's own loop
    _listeners: list[tuple[asyncio.AbstractEventLoop, asyncio.Event]] = field(default_factory=list)

    def claim(self) -> bool:
        with self.changed:
            if self.claimed:
                return False
            self.claimed = True
            return True

    def snapshot(self) -> dict[str, Any]:
        return {
            "state": self.state.value,
            "progress": self.progress,
            "best_makespan_s": self.best_makespan_s,
            "exact_solves": self.exact_solves,
            "message": self.message,
            "error": self.error,
        }

    def bump(self) -> None:
        with self.changed:
            self.version += 1
            self.changed.notify_all()
            listeners = list(self._listeners)
        for loop, event in listeners:
            with contextlib.suppress(RuntimeError):  # a loop closed since: its stream is gone
                loop.call_soon_threadsafe(event.set)

    async def next_version(self, seen: int, timeout_s: float) -> int:
        """The version once it differs from ``seen``, or the current one after ``timeout_s``.

        Awaited on the event loop: an event stream wakes when the job reports, not on a poll (50
        streams polling 5 times a second were 250 wake-ups a second of the loop that answers
        ``/api/health``).
        """
        event = asyncio.Event()
        entry = (asyncio.get_running_loop(), event)
        with self.changed:
            if self.version != seen:
                return self.version
            self._listeners.append(entry)
        try:
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(event.wait(), timeout_s)
        finally:
            with self.changed:
                self._listeners.remove(entry)
        return self.version


def planner_options(options: dict[str, Any], settings: Settings) -> Any:
    """The planner's options for a job: its stored ``options`` over the service's ``settings``."""
    # the solver (SciPy, multiprocessing) loads with the first job, not on `import gcs_planner.service`
    from gcs_planner.assignment import PlannerOptions

    kw: dict[str, Any] = {
        "method": options.get("method", "bilevel"),
        "deterministic": bool(options.get("deterministic", False)),
        "refine": bool(options.get("refine", False)),
        "budget_s": float(options.get("budget_s") or settings.planner_budget_s),
        "seed": int(options.get("seed", 0)),
        "executor": settings.executor,
    }
    seqs = options.get("sequences") or {}
    if seqs:
        kw["fixed_sequences"] = {str(k): tuple(str(s) for s in v) for k, v in seqs.items()}
    return PlannerOptions(**kw)


class JobManager:
    def __init__(self, engine: Engine, settings: Settings):
        self._engine = engine
        self._settings = settings
        self._pool = ThreadPoolExecutor(max_workers=settings.max_concurrent_jobs, thread_name_prefix="plan-job")
        self._live: dict[str, LiveJob] = {}
        self._lock = threading.Lock()
        self._closed = False
        self._pools: dict[str, Any] = {}  # job id -> the job's own solver pool, while it runs
        self._unrecorded: dict[str, dict[str, Any]] = {}  # job id -> final fields the database refused
        self._stop = threading.Event()
        self._recorder = threading.Thread(target=self._record_loop, name="plan-job-recorder", daemon=True)
        self._recorder.start()

    def live(self, job_id: str) -> LiveJob | None:
        with self._lock:
            return self._live.get(job_id)

    def submit(self, job_id: str) -> LiveJob:
        live = LiveJob(job_id)
        with self._lock:
            if self._closed:
                raise ConflictError("the service is shutting down; no new plan jobs")
            self._live[job_id] = live
        self._pool.submit(self._run, live)
        return live

    def cancel(self, job_id: str) -> None:
        live = self.live(job_id)
        if live is None or live.state.finished:
            with Session(self._engine) as s:
                row = s.get(PlanJobRow, job_id)
                if row is None:
                    raise NotFoundError(f"no plan job {job_id!r}")
                raise ConflictError(f"plan job {job_id} is {row.state}; only queued or running jobs can be cancelled")
        live.cancel.set()
        if live.claim():  # not started: it ends now; its thread, when it gets a slot, finds it taken
            self._finish(live, JobState.CANCELLED, "cancelled before it started")
        else:
            live.message = "cancelling"
            live.bump()
        logs.info("cancel requested", job_id=job_id)

    def shutdown(self, wait_s: float = 5.0) -> None:
        """Ask every job to stop; a job stopped this way is `interrupted` and can be re-run."""
        with self._lock:
            self._closed = True
            lives = list(self._live.values())
        for live in lives:
            live.cancel.set()
        deadline = time.monotonic() + wait_s
        for live in lives:
            with live.changed:
                while not live.state.finished and time.monotonic() < deadline:
                    live.changed.wait(0.1)
        # Whatever still runs a solve now loses its workers: a solve cannot be interrupted otherwise,
        # and the process must not leave them computing after it is gone. Jobs still running after the
        # wait stay `running` in the database; the next start marks them interrupted (init_db).
        with self._lock:
            pools = list(self._pools.values())
        for pool in pools:
            _stop_pool(pool)
        self._pool.shutdown(wait=False, cancel_futures=True)
        self._stop.set()
        self._record_pending()

    # -- the job thread ------------------------------------------------------------------------

    def _retrying(self) -> Retrying:
        return Retrying(
            stop=stop_after_delay(self._settings.job_db_retry_s),
            wait=wait_exponential(multiplier=0.1, max=2.0),
            retry=retry_if_exception_type(SQLAlchemyError),
            reraise=True,
        )

    def _write_row(self, job_id: str, fields: dict[str, Any]) -> None:
        update_row(self._engine, PlanJobRow, job_id, fields)

    def _write(self, live: LiveJob, **fields: Any) -> None:
        """A state change of the job, retried; raises the database's error once the retries are spent."""
        for attempt in self._retrying():
            with attempt:
                self._write_row(live.id, {**live.snapshot(), **fields})

    def _write_progress(self, live: LiveJob) -> None:
        try:  # progress only: a failed write is skipped, the next one carries it
            self._write_row(live.id, live.snapshot())
        except SQLAlchemyError as exc:
            logs.warning("plan job progress not written", error=_db_reason(exc))

    def _finish(self, live: LiveJob, state: JobState, message: str, **fields: Any) -> None:
        # The database first: a reader that sees the live state finished must find the final row.
        final = {**live.snapshot(), "state": state.value, "message": message, "finished_at": utcnow(), **fields}
        try:
            self._write(live, **final)
        except SQLAlchemyError as exc:
            reason = f"the job's final state ({state.value}) could not be stored: {_db_reason(exc)}"
            logs.error("plan job state not stored", error=reason)
            state, message = JobState.FAILED, "failed: database error"
            final.update(state=state.value, message=message, error=reason, plan_id=None)
            with self._lock:
                self._unrecorded[live.id] = final
        live.state, live.message = state, message
        live.error = final.get("error")
        live.bump()

    def _record_pending(self) -> None:
        with self._lock:
            pending = dict(self._unrecorded)
        for job_id, fields in pending.items():
            try:
                self._write_row(job_id, fields)
            except SQLAlchemyError:
                continue
            with self._lock:
                self._unrecorded.pop(job_id, None)
            logs.info("plan job final state stored late", job_id=job_id, state=fields["state"])

    def _record_loop(self) -> None:
        while not self._stop.wait(2.0):
            self._record_pending()

    def _run(self, live: LiveJob) -> None:
        with logs.log_ids(job_id=live.id):
            try:
                self._run_inner(live)
            except SQLAlchemyError as exc:
                logs.warning("plan job failed on the database", error=_db_reason(exc))
                self._finish(live, JobState.FAILED, "failed: database error", error=f"database error: {_db_reason(exc)}")
            except Exception as exc:  # a job thread must always leave its job in a final state
                logs.log.exception("plan job crashed")
                self._finish(live, JobState.FAILED, "internal error", error=f"internal error: {type(exc).__name__}: {exc}")

    def _read_job(self, job_id: str) -> tuple[PlanJobRow | None, dict[str, Any] | None]:
        with Session(self._engine) as s:
            job = s.get(PlanJobRow, job_id)
            if job is None:
                return None, None
            scenario_row = s.get(ScenarioRow, job.scenario_id)
            s.expunge(job)
            return job, (dict(scenario_row.body) if scenario_row else None)

    def _run_inner(self, live: LiveJob) -> None:
        if not live.claim():  # cancelled while it waited for a slot
            return
        job: PlanJobRow | None = None
        for attempt in self._retrying():
            with attempt:
                job, body = self._read_job(live.id)
        if job is None:
            return
        options = dict(job.options)
        if live.cancel.is_set():
            if self._closed:
                self._finish(live, JobState.INTERRUPTED, "stopped by service shutdown")
            else:
                self._finish(live, JobState.CANCELLED, "cancelled before it started")
            return
        live.state = JobState.RUNNING
        live.message = "planning"
        self._write(live, started_at=utcnow())
        live.bump()
        logs.info("plan job started", scenario_id=job.scenario_id, options=options)

        last_write = [time.monotonic()]

        def on_progress(ev: Any) -> None:
            if live.cancel.is_set():  # the search's closing "done" event is not progress of a cancelled job
                return
            live.progress = float(min(max(getattr(ev, "fraction", 0.0), 0.0), 1.0))
            best = getattr(ev, "best_makespan_s", None)
            live.best_makespan_s = float(best) if best is not None and best == best and best != float("inf") else None
            live.exact_solves = int(getattr(ev, "exact_solves", 0) or 0)
            live.message = str(getattr(ev, "message", "") or "")
            live.bump()
            now = time.monotonic()
            if now - last_write[0] >= _DB_WRITE_INTERVAL_S:
                last_write[0] = now
                self._write_progress(live)

        try:
            # the solver loads with the first job (see planner_options)
            from gcs_planner.assignment import plan_problem

            if body is None:
                raise NotFoundError(f"the job's scenario {job.scenario_id!r} is gone")
            scenario = parse_scenario(body, source=f"scenario {job.scenario_id}")
            problem = problem_from_scenario(scenario)
            opts = planner_options(options, self._settings)
            with self._job_executor(live.id, problem, opts) as executor:
                logs.info("plan job solves", where=_where(executor))
                opts = replace(opts, executor=executor)
                plan = plan_problem(problem, opts, scenario=scenario, progress=on_progress, cancel=live.cancel)
        except GcsPlannerError as exc:
            logs.warning("plan job failed", error=str(exc))
            self._finish(live, JobState.FAILED, "failed", error=str(exc))
            return

        if plan.ok:
            live.best_makespan_s = plan.makespan_s
        if live.cancel.is_set():
            state = JobState.INTERRUPTED if self._closed else JobState.CANCELLED
            message = "stopped by service shutdown" if self._closed else f"cancelled; best plan so far: {plan.status.value}"
        else:
            state = JobState.SUCCEEDED
            message = f"{plan.status.value}: {plan.reason}" if plan.reason else plan.status.value
            live.progress = 1.0
        try:
            plan_id = None
            for attempt in self._retrying():
                with attempt:
                    plan_id = self._store_plan(live, job.scenario_id, plan)
        except SQLAlchemyError as exc:
            reason = f"the plan ({plan.status.value}) could not be stored: {_db_reason(exc)}"
            logs.warning("plan job failed on the database", error=reason)
            self._finish(live, JobState.FAILED, "failed: database error", error=reason)
            return
        with logs.log_ids(plan_id=plan_id):
            logs.info("plan job finished", state=state.value, status=plan.status.value, makespan_s=plan.makespan_s)
        self._finish(live, state, message, plan_id=plan_id)

    @contextmanager
    def _job_executor(self, job_id: str, problem: Any, options: Any) -> Iterator[Any]:
        """Where the job's solves run: the settings' executor where they name one other than the
        local pool; with none named, ``"inline"`` (this thread) for a search the planner's default
        runs inline (small enough, see ``small_enough_inline``); else the job's own process pool.

        Inline, the job's cancel event stops a solve at its next IPOPT iteration. A pool's solve
        cannot be interrupted, so the job's pool is stopped with its workers when the job ends: a
        cancelled or abandoned solve must not keep computing. Its start (forkserver, imports, every
        worker's NLP builds) costs a small job more than its whole search, and the service never
        keeps a pool warm between jobs, so the planner's "while no pool is warm" holds for every job.
        """
        from gcs_planner.assignment import small_enough_inline

        if options.executor is None and small_enough_inline(problem, options):
            yield "inline"
            return
        if options.executor not in (None, "local"):
            yield options.executor
            return
        # the solver's pool, like the solver, loads with the first job (see planner_options)
        from gcs_planner.assignment.executor import new_local_pool

        pool = new_local_pool()
        with self._lock:
            self._pools[job_id] = pool
        try:
            yield pool
        finally:
            with self._lock:
                self._pools.pop(job_id, None)
            _stop_pool(pool)

    def _store_plan(self, live: LiveJob, scenario_id: str, plan: Any) -> str:
        with Session(self._engine) as s:
            row = PlanRow(
                job_id=live.id,
                scenario_id=scenario_id,
                status=plan.status.value,
                makespan_s=plan.makespan_s if plan.ok else None,
                body=plan.to_dict(),
            )
            s.add(row)
            s.commit()
            return row.id


def _where(executor: Any) -> str:
    return executor if isinstance(executor, str) else "the job's own process pool"


def _stop_pool(pool: Any) -> None:
    # the solver's pool, like the solver, loads with the first job (see planner_options)
    from gcs_planner.assignment.executor import stop_pool

    stop_pool(pool)


def _db_reason(exc: SQLAlchemyError) -> str:
    """The database's own sentence, without SQLAlchemy's statement dump and link."""
    orig = getattr(exc, "orig", None)
    return f"{type(exc).__name__}: {orig if orig is not None else str(exc).splitlines()[0]}"[:300]
