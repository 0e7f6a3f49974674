"""A Dask deployment on this machine: a ``dask scheduler`` and ``dask worker`` processes, as an operator
would start them, for ``executor="dask://HOST:PORT"``.

Used by the deployment test and the scaling benchmark; each process is its own session (a signal
meant for the caller's terminal does not reach it), ends with its owner even when the owner is
SIGKILLed (the preload below watches the owner's pid, as the local pool's workers do), and is stopped
by pid with a bounded wait.

    with DaskDeployment(workers=2) as dask:
        plan_problem(problem, PlannerOptions(executor=dask.spec))
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator, Mapping
from pathlib import Path
from types import TracebackType
from typing import Any

import click

from gcs_planner.errors import InputError, SolverError

_PRELOAD = __name__


# Dask configuration under which a nanny leaves glibc's trim threshold alone (its default sets
# MALLOC_TRIM_THRESHOLD_=65536, which makes the solves slower: executor.dask_worker_notes)
NANNY_KEEPS_MALLOC = {"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None}


@contextlib.contextmanager
def environ_kept() -> Iterator[None]:
    """This process's environment as it was, once the block ends.

    A Dask nanny started in this process (a ``LocalCluster`` of processes) writes its workers'
    variables into this process's own environment before it spawns them (``MALLOC_TRIM_THRESHOLD_``,
    ``OMP_NUM_THREADS``, …; distributed's nanny.py says so), and every process started later would
    inherit them: a subprocess's solves about 30 % slower (docs/assignment.md).
    """
    saved = dict(os.environ)
    try:
        yield
    finally:
        if os.environ != saved:
            os.environ.clear()
            os.environ.update(saved)


@click.command()
@click.option("--owner-pid", type=int, required=True, help="end this process when that one has ended")
def dask_setup(server: Any, owner_pid: int) -> None:
    """Dask preload (``--preload gcs_planner.assignment.dask_deployment --owner-pid PID``)."""
    from gcs_planner.assignment.executor import _die_with

    _die_with(owner_pid)


class DaskDeployment:
    """``dask scheduler`` on a free loopback port and ``workers`` single-threaded ``dask worker``
    processes without a nanny (a killed worker stays dead, so the scheduler must reschedule).

    Parameters
    ----------
    workers : int
        Worker processes, one thread each.
    log : Path, optional
        Where every process's output goes (appended); default: discarded.
    pythonpath : str, optional
        PYTHONPATH of the processes (the checkout whose planner the workers import).
    start_timeout_s : float
        How long the scheduler and the workers may take to come up.
    worker_environ : mapping, optional
        Variables added to the workers' environment (the benchmark sets the one a default nanny would).
    """

    def __init__(
        self,
        workers: int,
        *,
        log: Path | None = None,
        pythonpath: str | None = None,
        start_timeout_s: float = 120.0,
        worker_environ: Mapping[str, str] | None = None,
    ):
        if workers < 1:
            raise InputError(f"a Dask deployment needs at least one worker, got {workers}")
        self.worker_environ = dict(worker_environ or {})
        self.n_workers = workers
        self.log = log
        self.pythonpath = pythonpath
        self.start_timeout_s = start_timeout_s
        self.scheduler: subprocess.Popen[bytes] | None = None
        self.workers: list[subprocess.Popen[bytes]] = []
        self.address = ""
        self._tmp: tempfile.TemporaryDirectory[str] | None = None

    @property
    def spec(self) -> str:
        """The planner's executor for this deployment (``dask://HOST:PORT``)."""
        return "dask://" + self.address.removeprefix("tcp://")

    def _start(self, kind: str, *args: str) -> subprocess.Popen[bytes]:
        env = dict(os.environ)
        if self.pythonpath is not None:
            env["PYTHONPATH"] = self.pythonpath
        if kind == "worker":
            env.update(self.worker_environ)
        cmd = [sys.executable, "-m", f"distributed.cli.dask_{kind}", *args, "--no-dashboard",
               "--preload", _PRELOAD, "--owner-pid", str(os.getpid())]
        if self.log is None:
            return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT, env=env, start_new_session=True)
        with open(self.log, "ab") as out:
            return subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT, env=env, start_new_session=True)

    def start(self) -> DaskDeployment:
        """Start the scheduler and the workers; on any failure (Ctrl-C too) stop what was started."""
        try:
            return self._start_all()
        except BaseException:
            self.stop()
            raise

    def _start_all(self) -> DaskDeployment:
        self._tmp = tempfile.TemporaryDirectory(prefix="gcs-dask-")
        sched_file = Path(self._tmp.name) / "scheduler.json"
        scheduler = self.scheduler = self._start(
            "scheduler", "--host", "127.0.0.1", "--port", "0", "--scheduler-file", str(sched_file)
        )
        deadline = time.monotonic() + self.start_timeout_s
        while not (address := _address(sched_file)):  # the file can be seen before it is written whole
            if scheduler.poll() is not None or time.monotonic() > deadline:
                raise SolverError(f"the dask scheduler did not start (exit code {scheduler.returncode}){self._log_tail()}")
            time.sleep(0.05)
        self.address = address
        self.workers = [
            self._start("worker", self.address, "--host", "127.0.0.1", "--nworkers", "1", "--nthreads", "1", "--no-nanny")
            for _ in range(self.n_workers)
        ]
        from distributed import Client

        try:
            with Client(self.address, timeout="30s", set_as_default=False) as client:
                client.wait_for_workers(self.n_workers, timeout=max(1.0, deadline - time.monotonic()))
        except Exception as exc:
            raise SolverError(f"{self.n_workers} dask worker(s) did not come up: {exc}{self._log_tail()}") from exc
        return self

    def _log_tail(self) -> str:
        if self.log is None or not self.log.exists():
            return ""
        return "\n" + self.log.read_text(errors="replace")[-2000:]

    def stop(self, *, grace_s: float = 3.0) -> None:
        """SIGTERM the workers, then the scheduler, each given ``grace_s``; SIGKILL what is left; reap.

        Workers first: a worker closing while the scheduler is closing too waits on it (3 s, then
        killed, measured), and one closing alone ends in a fraction of a second.
        """
        for group in (self.workers, [self.scheduler] if self.scheduler is not None else []):
            for p in group:
                _signal(p, signal.SIGTERM)
            deadline = time.monotonic() + grace_s
            for p in group:
                try:
                    p.wait(timeout=max(0.0, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    _signal(p, signal.SIGKILL)
                    p.wait()
        if self._tmp is not None:
            self._tmp.cleanup()
            self._tmp = None

    def __enter__(self) -> DaskDeployment:
        return self.start()

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        self.stop()


def _address(sched_file: Path) -> str:
    """The scheduler's address from its file, or "" while the file is missing or half-written."""
    try:
        return str(json.loads(sched_file.read_text())["address"])
    except (OSError, ValueError, KeyError):
        return ""


def _signal(p: subprocess.Popen[bytes], sig: signal.Signals) -> None:
    if p.poll() is None:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(p.pid, sig)  # its own session: the group is the process and what it started
