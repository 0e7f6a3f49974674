"""Where lower-level solves run, and the cache that keeps each (UAV, sequence, options) solved once.

``executor`` is one of: ``None`` or ``"local"`` (a process pool sized to the cores, kept for the life
of the process so every worker builds its CasADi NLPs once and reuses them), ``"inline"`` (in this
process, no parallelism), ``"dask://HOST:PORT"`` (a Dask distributed scheduler: the engine to move to
when one machine is not enough), or any :class:`concurrent.futures.Executor`.

Results never depend on which executor ran them: requests are submitted in batches whose make-up is
fixed by the search, and the answers are read back in request order.
"""

from __future__ import annotations

import atexit
import logging
import multiprocessing
import os
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Executor, Future, ProcessPoolExecutor, wait
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any, TypeVar

from gcs_planner.errors import InputError, SolverError
from gcs_planner.model import Problem
from gcs_planner.trajectory import (
    RouteResult,
    TrajectoryOptions,
    deadline_or_cancel,
    plan_route,
    stop_solves_when,
)

ExecutorSpec = str | Executor | None
_R = TypeVar("_R")
_log = logging.getLogger("gcs_planner.assignment")

_POOLS: dict[int, ProcessPoolExecutor] = {}
_POOLS_LOCK = threading.Lock()


class Cancelled(Exception):
    """Raised inside the search when the caller's cancel event is set (never leaves plan_problem)."""


class BudgetOverrun(Cancelled):
    """Raised inside the search when a solve is still running at the hard deadline: it is abandoned."""


def solve_route(problem: Problem, vehicle_id: str, sequence: tuple[str, ...], options: TrajectoryOptions) -> RouteResult:
    """One lower-level solve (module level, so it pickles by reference)."""
    return plan_route(problem, vehicle_id, sequence, options)


def timed_solve(
    problem: Problem, vehicle_id: str, sequence: tuple[str, ...], options: TrajectoryOptions
) -> tuple[RouteResult, float]:
    """The unit of work sent to a worker: a solve and the CPU seconds it took there.

    The worker's own CPU time (not the wall time the search waited) is what tells, on a shared
    machine, how much of a search could run in parallel.
    """
    t = time.thread_time()
    result = plan_route(problem, vehicle_id, sequence, options)
    return result, time.thread_time() - t


def _warm_worker(owner_pid: int | None = None) -> None:
    # Unpickling this initializer imports this module, hence the lower level (CasADi), once per
    # worker before the first task arrives; what is left is to watch the pool's owner.
    if owner_pid is not None:
        _die_with(owner_pid)


def _die_with(owner_pid: int) -> None:
    """End this worker as soon as ``owner_pid`` (the process whose pool it serves) has ended.

    A worker blocks in the pool's queue or inside a solve and never notices its owner killed with
    SIGKILL: it lived on under PID 1 with its memory, and kept the forkserver and the resource tracker
    alive with it (each worker holds the forkserver's liveness pipe, so the forkserver waits for them).
    A daemon thread waits on a pidfd of the owner (Linux ≥ 5.3), or polls it where there is none.
    """
    import select

    def watch() -> None:
        try:
            fd = os.pidfd_open(owner_pid)
        except (AttributeError, OSError):
            fd = None
        if fd is not None:
            select.select([fd], [], [])
        else:
            while True:
                try:
                    os.kill(owner_pid, 0)
                except ProcessLookupError:
                    break
                except PermissionError:  # pragma: no cover - a reused pid of another user
                    break
                time.sleep(1.0)
        os._exit(1)

    try:
        os.kill(owner_pid, 0)
    except ProcessLookupError:
        os._exit(1)
    threading.Thread(target=watch, name="owner-watch", daemon=True).start()


def _is_dask(executor: Executor | None) -> bool:
    """Whether ``executor`` is a Dask client's (checked without importing Dask when nobody has)."""
    if executor is None or "distributed" not in sys.modules:
        return False
    from distributed.cfexecutor import ClientExecutor

    return isinstance(executor, ClientExecutor)


def default_workers() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def local_pool(workers: int | None = None) -> ProcessPoolExecutor:
    """The process-wide pool of ``workers`` processes (created on first use, shut down at exit).

    Parameters
    ----------
    workers : int, optional
        Pool size; None: the cores this process may use."""
    n = workers or default_workers()
    with _POOLS_LOCK:
        pool = _POOLS.get(n)
        if pool is None:
            ctx = _worker_context()
            pool = ProcessPoolExecutor(max_workers=n, mp_context=ctx, initializer=_warm_worker, initargs=(os.getpid(),))
            _POOLS[n] = pool
        return pool


# Linux's sun_path holds 108 bytes; the forkserver listens at <tempdir>/pymp-XXXXXXXX/listener-XXXXXXXX.
_UNIX_SOCKET_PATH_MAX = 107


def _worker_context() -> multiprocessing.context.BaseContext:
    """forkserver where its socket fits, else spawn.

    Forking a parent that already runs threads (a web server, a Dask client) can deadlock a child, so
    never plain fork. The forkserver preloads the lower level once for all workers, but it listens on a
    Unix socket under the temp folder, and a long TMPDIR makes that path too long to bind ("AF_UNIX path
    too long" at the first solve); spawn needs no socket and only costs each worker its own imports.
    """
    socket_path = os.path.join(tempfile.gettempdir(), "pymp-xxxxxxxx", "listener-xxxxxxxx")
    if len(socket_path.encode()) > _UNIX_SOCKET_PATH_MAX:
        return multiprocessing.get_context("spawn")
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(["gcs_planner.trajectory"])
    return ctx


def pool_running(workers: int | None = None) -> bool:
    """Whether the process-wide pool of ``workers`` processes has been started already."""
    with _POOLS_LOCK:
        return (workers or default_workers()) in _POOLS


# Up to this many free sites, a default (unnamed) executor runs the search inline unless the pool is
# already up: starting it (forkserver, CasADi import, every worker building its own NLPs) costs more
# than the small case's whole search, and its batches are too small to keep two workers busy.
INLINE_SITES = 12


def small_search(free_sites: int | None) -> bool:
    """Whether a search that places ``free_sites`` sites is one the default executor runs inline
    while no pool is warm (at most :data:`INLINE_SITES`)."""
    return free_sites is not None and free_sites <= INLINE_SITES


def new_local_pool(workers: int | None = None) -> ProcessPoolExecutor:
    """A pool of ``workers`` processes of the caller's own (not the process-wide one), which the
    caller may stop with :func:`stop_pool` without touching anyone else's solves."""
    return ProcessPoolExecutor(
        max_workers=workers or default_workers(), mp_context=_worker_context(), initializer=_warm_worker,
        initargs=(os.getpid(),),
    )


def stop_pool(pool: ProcessPoolExecutor, *, grace_s: float = 2.0) -> None:
    """Stop ``pool`` now: drop what waits, terminate the workers and reap them.

    A running solve cannot be interrupted from outside its process, so cancelling its future leaves it
    computing; only ending the worker frees the core and the memory.
    """
    # ProcessPoolExecutor has no public way to end its workers before Python 3.14 (terminate_workers)
    procs = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        p.terminate()
    for p in procs:
        p.join(grace_s)
        if p.is_alive():
            p.kill()
            p.join(grace_s)


@atexit.register
def _shutdown_pools() -> None:
    with _POOLS_LOCK:
        pools = list(_POOLS.values())
        _POOLS.clear()
    for pool in pools:
        stop_pool(pool)


def dask_address(spec: str) -> str:
    rest = spec[len("dask://") :]
    host, sep, port = rest.rpartition(":")
    if not sep or not host or not port.isdigit():
        raise InputError(f"executor {spec!r}: expected dask://HOST:PORT (e.g. dask://127.0.0.1:8786)")
    return f"tcp://{host}:{port}"


@contextmanager
def open_executor(
    spec: ExecutorSpec, *, workers: int | None = None, free_sites: int | None = None
) -> Iterator[Executor | None]:
    """Resolve ``spec`` to an executor for the duration of one search (None = run inline).

    Parameters
    ----------
    spec : str, Executor or None
        ``"inline"``, ``"local"`` (the process pool), ``"dask://HOST:PORT"``, an Executor, or None:
        inline for at most :data:`INLINE_SITES` ``free_sites`` while the pool is not running yet,
        the local pool otherwise.
    workers : int, optional
        Size of the local pool.
    free_sites : int, optional
        Sites the search places (for the None choice).

    Yields
    ------
    Executor or None
        None means: solve in this thread.
    """
    if isinstance(spec, Executor):
        yield spec
        return
    if spec is None and small_search(free_sites) and not pool_running(workers):
        yield None
        return
    if spec is None or spec == "local":
        yield local_pool(workers)
        return
    if spec == "inline":
        yield None
        return
    if isinstance(spec, str) and spec.startswith("dask://"):
        address = dask_address(spec)
        from distributed import Client

        try:
            client = Client(address, timeout="10s", set_as_default=False)
        except (OSError, TimeoutError) as exc:
            raise SolverError(f"cannot reach the Dask scheduler at {address}: {exc}") from exc
        try:
            for note in dask_worker_notes(client):
                _log.warning(note)
            yield client.get_executor(pure=False)
        finally:
            client.close()
        return
    raise InputError(f"unknown executor {spec!r}: use local, inline, dask://HOST:PORT or an Executor")


# A glibc trim threshold set in a worker's environment: the nanny of a default `dask worker` sets
# MALLOC_TRIM_THRESHOLD_=65536 (distributed.nanny.pre-spawn-environ). Any value set turns off
# glibc's dynamic trim and mmap thresholds, and the solves pay for the memory handed back and mapped
# again: 30 coarse solves of the 12-site template took 2.84 s of CPU (median of 5) with 65536 and
# 2.5-2.8 s with 32 MiB, against 2.08 s with none; in a nanny's worker 2.5-2.8 s against 1.9-2.2 s.
def _trim_threshold() -> str | None:
    return os.environ.get("MALLOC_TRIM_THRESHOLD_")


def dask_worker_notes(client: object) -> list[str]:
    """What makes the workers of ``client``'s cluster slow at solves, each a sentence naming the fix:
    today a glibc trim threshold in their environment (the default nanny's MALLOC_TRIM_THRESHOLD_)."""
    try:
        found: dict[str, str | None] = client.run(_trim_threshold)  # type: ignore[attr-defined]
    except Exception:  # noqa: BLE001 - a note is advice; the search must not fail for want of it
        return []
    slow = sorted(w for w, v in found.items() if v is not None)
    if not slow:
        return []
    return [
        f"{len(slow)} of {len(found)} Dask worker(s) run with MALLOC_TRIM_THRESHOLD_={found[slow[0]]} in their "
        "environment (the default nanny sets it), which makes lower-level solves about 30 % slower: start them "
        "with --no-nanny, or with distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_ set to null in "
        "their Dask configuration"
    ]


RouteKey = tuple[str, tuple[str, ...], TrajectoryOptions]


@dataclass
class EvaluationStats:
    solves: dict[int, int]  # K -> solves run
    cache_hits: int = 0
    task_cpu_s: float = 0.0  # CPU seconds inside the solves, where they ran
    wait_s: float = 0.0  # wall seconds the search spent waiting for solves
    prefetched: int = 0  # solves started ahead of a request (evaluate's ``ahead``), used or not
    ahead_used: int = 0  # of those, the ones the search asked for later
    # per batch sent (one evaluate call with new routes): each new solve's CPU seconds, in the order sent
    batches: list[tuple[float, ...]] = field(default_factory=list)

    def count(self, k: int) -> int:
        return self.solves.get(k, 0)

    def span_s(self, workers: int) -> float:
        """CPU seconds the batches take on ``workers`` equal workers, each batch waited for whole.

        Each solve goes to the worker free first, in the order sent (what the pool and Dask's
        scheduler do with equal workers); a batch ends with its last solve. With one worker this is
        :attr:`task_cpu_s`; the gap to ``task_cpu_s / workers`` is the workers' idling at batch ends.
        """
        total = 0.0
        for batch in self.batches:
            free = [0.0] * max(1, workers)
            for cpu in batch:
                i = free.index(min(free))
                free[i] += cpu
            total += max(free, default=0.0)
        return total

    def to_dict(self) -> dict[str, float | int]:
        """The plan's ``search["solve_time"]``: the solves' CPU s where they ran, the search's wall s
        waiting for them, the batches sent, and what those batches would take on two workers."""
        return {
            "task_cpu_s": self.task_cpu_s,
            "wait_s": self.wait_s,
            "batches": len(self.batches),
            "prefetched": self.prefetched,
            "ahead_used": self.ahead_used,
            "span_2_workers_s": self.span_s(2),
        }


class RouteEvaluator:
    """Solves (UAV, sequence, options) requests on an executor, each one once (cache)."""

    def __init__(
        self,
        problem: Problem,
        executor: Executor | None,
        cancel: threading.Event | None = None,
        *,
        hard_deadline: float | None = None,
    ):
        self.problem = problem
        self.executor = executor
        self.cancel = cancel
        self.hard_deadline = hard_deadline  # time.perf_counter() value past which no solve is waited for
        self.cache: dict[RouteKey, RouteResult] = {}
        # the same results by options, then (UAV, sequence): the search's route costs read one
        # options' results per call, and hashing and comparing TrajectoryOptions per lookup showed
        # in the 96-site profile
        self._solved: dict[TrajectoryOptions, dict[tuple[str, tuple[str, ...]], RouteResult]] = {}
        self.stats = EvaluationStats({})
        # Solves started ahead of a request (prefetch): their answers reach the cache only when asked
        self._ahead: dict[RouteKey, Future[tuple[RouteResult, float]]] = {}
        self._workers_seen: int | None = None  # RouteEvaluator.workers
        self._tasks: list[Future[Any]] = []  # submit_task's, until seen done: what holds the workers
        self._dask = _is_dask(executor)

    def known(self, key: RouteKey) -> RouteResult | None:
        return self.cache.get(key)

    def solved_at(self, options: TrajectoryOptions) -> Mapping[tuple[str, tuple[str, ...]], RouteResult]:
        """Every result at ``options`` by (UAV id, sequence), in the order solved (a live view)."""
        return self._solved.setdefault(options, {})

    def _check_cancel(self) -> None:
        if self.cancel is not None and self.cancel.is_set():
            raise Cancelled
        if self.hard_deadline is not None and time.perf_counter() > self.hard_deadline:
            raise BudgetOverrun

    def evaluate(self, keys: Sequence[RouteKey], *, ahead: Sequence[RouteKey] = ()) -> list[RouteResult]:
        """Results in the order of ``keys``; unknown ones are solved in parallel.

        ``ahead``: what the search may ask for next (speculation), started once ``keys`` are out, to
        fill the workers that would idle at the end of this batch. An answer enters the cache, the
        solve counts and the statistics only when asked for, so what the search sees never depends
        on the executor or on how far ahead it ran. Inline, ``ahead`` is ignored.
        """
        todo: list[RouteKey] = []
        for key in keys:
            if key in self.cache:
                self.stats.cache_hits += 1
            elif key not in todo:
                todo.append(key)
        if todo:
            self._check_cancel()
            started = time.perf_counter()
            try:
                cpu = self._solve(todo, [k for k in dict.fromkeys(ahead) if k not in self.cache])
            finally:
                self.stats.wait_s += time.perf_counter() - started
            self.stats.batches.append(tuple(cpu))
        return [self.cache[k] for k in keys]

    def prefetch(self, keys: Sequence[RouteKey]) -> None:
        """Start solving ``keys`` now, for an :meth:`evaluate` the search will make after work of its own.

        As with ``ahead``, nothing reaches the cache or the counts before that evaluate asks; unlike
        it, these run at the same priority as what is waited for (the search means to ask for them).
        Inline this does nothing.
        """
        if self.executor is None:
            return
        for key in dict.fromkeys(keys):
            if key not in self.cache and key not in self._ahead:
                self._start_ahead(key, ahead=False)

    def drop_ahead(self, keep: frozenset[RouteKey] = frozenset()) -> None:
        """Cancel the solves started ahead that have not begun (and are not in ``keep``).

        One already running cannot be stopped from here and is left to finish; it and those done
        stay available, should the search ask for them later.
        """
        for key in [k for k, fut in self._ahead.items() if k not in keep and not fut.done()]:
            if self._ahead[key].cancel():
                del self._ahead[key]

    def __enter__(self) -> RouteEvaluator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.drop_ahead()  # what the search did not ask for must not hold the workers past it
        self._ahead.clear()

    @property
    def workers(self) -> int | None:
        """How many solves the executor runs at once (1 inline; None: it does not say), as the last
        batch found it: a Dask cluster is asked once per batch, not on every budget check."""
        if self._workers_seen is None:
            self._workers_seen = self._count_workers()
        return self._workers_seen

    def _count_workers(self) -> int | None:
        if self.executor is None:
            return 1
        if self._dask:
            client = getattr(self.executor, "_client", None)  # the Dask executor's own client
            return sum(client.nthreads().values()) if client is not None else None
        n = getattr(self.executor, "_max_workers", None)  # process and thread pools
        return n if isinstance(n, int) and n > 0 else None

    def _submit(self, key: RouteKey, *, ahead: bool = False) -> Future[tuple[RouteResult, float]]:
        if self.executor is None:  # pragma: no cover - evaluate solves inline without submitting
            raise SolverError("no executor to submit to")
        if self._dask:
            # Dask runs higher priorities first: what the search waits for before what it may ask
            # (the client's executor hands priority to Client.submit, not to the function)
            return self.executor.submit(timed_solve, self.problem, *key, priority=-1 if ahead else 0)  # type: ignore[call-arg]
        return self.executor.submit(timed_solve, self.problem, *key)

    def _start_ahead(self, key: RouteKey, *, ahead: bool = True) -> Future[tuple[RouteResult, float]]:
        """Start ``key`` before it is asked for (:meth:`_submit`'s ``ahead``: below what is waited for)."""
        fut = self._ahead[key] = self._submit(key, ahead=ahead)
        self.stats.prefetched += 1
        return fut

    def _solve(self, todo: list[RouteKey], ahead: list[RouteKey]) -> list[float]:
        """Solve ``todo`` (none of it cached), store each answer; each solve's CPU seconds, in the order sent."""
        cpu: list[float] = []
        if self.executor is None:
            # in this thread, so a cancel or the hard deadline can stop a solve in progress
            with stop_solves_when(deadline_or_cancel(self.cancel, self.hard_deadline)):
                for key in todo:
                    self._check_cancel()
                    result, c = timed_solve(self.problem, *key)
                    self._check_cancel()  # a solve stopped half-way is no answer: never cached
                    self._store(key, result, c)
                    cpu.append(c)
            return cpu
        # a pool runs in submission order: speculative solves not begun would go before these
        self.drop_ahead(keep=frozenset(todo) | frozenset(ahead))
        # Longest routes first (a solve's time grows with its sites): the worker that takes the last
        # one ends the batch sooner. The answers are still read back and stored in request order.
        order = sorted(range(len(todo)), key=lambda i: -len(todo[i][1]))
        sent: dict[int, Future[tuple[RouteResult, float]]] = {}
        for i in order:
            fut = self._ahead.pop(todo[i], None)
            self.stats.ahead_used += fut is not None
            sent[i] = fut or self._submit(todo[i])
        futures = [sent[i] for i in range(len(todo))]
        # Only as many solves ahead as workers this batch leaves idle at its end: a solve sent ahead
        # and then not asked for took a core from the driver (on 2 cores, 30 % of the workers' CPU
        # at 96 sites when the whole next batch went ahead).
        self._workers_seen = workers = self._count_workers()  # a worker may have left or joined
        idle = -len(todo) % workers if workers else len(ahead)
        for key in [k for k in ahead if k not in self._ahead and k not in todo][:idle]:
            self._start_ahead(key)
        for key, (result, c) in zip(todo, self._gather(futures), strict=True):
            self._store(key, result, c)
            cpu.append(c)
        return [cpu[i] for i in order]  # in the order sent, as EvaluationStats.span_s schedules them

    def _gather(self, futures: Sequence[Future[_R]]) -> Iterator[_R]:
        """The futures' answers in their order, each as it comes; a cancel, the hard deadline or a
        failed worker cancels the rest (a cancel or a deadline raised as such, a worker's failure as
        SolverError)."""
        try:
            for fut in futures:
                while True:
                    self._check_cancel()
                    try:
                        answer = fut.result(timeout=0.2)
                        break
                    except TimeoutError:
                        continue
                yield answer
        except Cancelled:
            for fut in futures:
                fut.cancel()
            raise
        except (InputError, SolverError):
            raise
        except Exception as exc:  # a dead worker, a lost Dask connection
            for fut in futures:
                fut.cancel()
            raise SolverError(f"a lower-level worker failed: {type(exc).__name__}: {exc}") from exc

    def submit_task(self, fn: Callable[..., _R], item: Any) -> Future[_R]:
        """``fn(item)`` on the executor, for work larger than one solve that the search hands out whole
        (its own steps and their solves: bilevel's perturbations); read it with :meth:`task_result`.

        ``fn`` must be a pure module-level function, so its answer does not depend on where it ran.
        Inline it runs now, in this thread, with ``cancel=`` this evaluator's cancel event. What the
        answer solved reaches the cache only through :meth:`absorb`.
        """
        self._check_cancel()
        if self.executor is None:
            done: Future[_R] = Future()
            started = time.perf_counter()
            try:
                done.set_result(fn(item, cancel=self.cancel))
            finally:
                self.stats.wait_s += time.perf_counter() - started
            return done
        self.drop_ahead()  # speculative solves must not hold the workers the task waits for
        task = self.executor.submit(fn, item)
        self._tasks = [t for t in self._tasks if not t.done()] + [task]
        return task

    def task_result(self, future: Future[_R], *, idle_work: Callable[[], Sequence[RouteKey]] | None = None) -> _R:
        """The answer of a :meth:`submit_task`, waited for as a batch of solves is (cancel, deadline).

        ``idle_work``: the solves the search will ask for later, best first (read only when a worker
        is idle): while ``future`` runs, every worker that neither a task nor such a solve holds
        starts the next of them. As with ``ahead``, an answer reaches the cache only when asked for.
        """
        started = time.perf_counter()
        try:
            if idle_work is not None and self.executor is not None:
                self._fill_idle(future, idle_work)
            return next(self._gather([future]))
        finally:
            self.stats.wait_s += time.perf_counter() - started

    def _fill_idle(self, future: Future[Any], idle_work: Callable[[], Sequence[RouteKey]]) -> None:
        workers, exhausted = self.workers or 0, False
        while not future.done():
            self._check_cancel()
            busy = [f for f in (*self._tasks, *self._ahead.values()) if not f.done()]
            if not exhausted and len(busy) < workers:
                todo = [k for k in dict.fromkeys(idle_work()) if k not in self.cache and k not in self._ahead]
                for key in todo[: workers - len(busy)]:
                    busy.append(self._start_ahead(key))
                exhausted = not todo  # nothing left to start until the search learns more
            wait([future, *busy], timeout=0.2, return_when=FIRST_COMPLETED)

    def cancel_tasks(self, futures: Sequence[Future[Any]]) -> None:
        """Cancel tasks whose answers will not be read (one running is left to finish)."""
        for fut in futures:
            fut.cancel()

    def absorb(self, key: RouteKey, result: RouteResult, cpu_s: float) -> None:
        """Store a solve made elsewhere (inside a task of :meth:`submit_task`): cached and counted as this
        evaluator's own; one already cached adds its CPU seconds only (the work was done twice)."""
        if key in self.cache:
            self.stats.task_cpu_s += cpu_s
            return
        self._store(key, result, cpu_s)

    def preload(self, key: RouteKey, result: RouteResult) -> None:
        """Know ``key``'s answer from elsewhere (a task's copy of its search's solves): cached, not
        counted as a solve."""
        self.cache[key] = result
        self._solved.setdefault(key[2], {})[(key[0], key[1])] = result

    def _store(self, key: RouteKey, result: RouteResult, cpu_s: float) -> None:
        self.preload(key, result)
        self.stats.task_cpu_s += cpu_s
        k = key[2].k
        self.stats.solves[k] = self.stats.solves.get(k, 0) + 1
