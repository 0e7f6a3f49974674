"""Work that stops when asked: cancel ends the solver workers, and no stop of the service leaves any.

Real processes throughout: `gcs-plan serve` as its own process with its per-job process pools, killed
with SIGKILL and stopped with SIGTERM; the test counts the processes of its tree afterwards.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx
import psutil
import pytest

from gcs_planner.service import Settings

from .conftest import API_KEY, start_service, wait_job

LONG_JOB = {"template": "paper-two-uav-12-sites", "options": {"budget_s": 600}}


def _alive(pids: list[int]) -> list[int]:
    out = []
    for pid in pids:
        try:
            if psutil.Process(pid).status() != psutil.STATUS_ZOMBIE:
                out.append(pid)
        except psutil.NoSuchProcess:
            pass
    return out


def _wait_for(pred, timeout_s: float, what: str):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        got = pred()
        if got:
            return got
        time.sleep(0.2)
    raise AssertionError(f"{what} within {timeout_s} s")


def _descendants(pid: int) -> list[int]:
    try:
        return [p.pid for p in psutil.Process(pid).children(recursive=True)]
    except psutil.NoSuchProcess:
        return []


def _is_pool_worker(pid: int) -> bool:
    """A process the forkserver forked (the workers), not the forkserver or the resource tracker."""
    try:
        parent = psutil.Process(pid).parent()
        return parent is not None and any("forkserver" in part for part in parent.cmdline())
    except psutil.NoSuchProcess:
        return False


def _running_with_workers(c: httpx.Client, job_id: str, root: int, workers: int) -> list[int]:
    if c.get(f"/api/plan-jobs/{job_id}").json()["state"] != "running":
        return []
    kids = _alive(_descendants(root))
    return kids if len(kids) >= workers else []


def test_cancel_stops_the_jobs_solver_workers(tmp_path) -> None:
    settings = Settings(database_url=f"sqlite:///{tmp_path / 'c.db'}", api_keys=(API_KEY,), executor="local")
    svc = start_service(settings)
    try:
        with svc.client() as c:
            before = set(_alive(_descendants(os.getpid())))
            job = c.post("/api/plan-jobs", json=LONG_JOB).json()
            # the job's own pool: at least one worker beyond what this process had (the forkserver stays)
            workers = _wait_for(lambda: [p for p in _running_with_workers(c, job["id"], os.getpid(), 1)
                                         if p not in before and _is_pool_worker(p)], 120, "the job's workers did not start")
            assert c.post(f"/api/plan-jobs/{job['id']}/cancel").status_code == 200
            done = wait_job(c, job["id"], timeout_s=60)
            assert done["state"] == "cancelled", done
            _wait_for(lambda: not _alive(workers) or None, 20,
                      f"workers {[(p.pid, p.ppid(), p.cmdline()[-1][:60]) for p in map(psutil.Process, _alive(workers))]} "
                      "still run after cancel")
    finally:
        svc.stop()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.mark.parametrize("how", [signal.SIGKILL, signal.SIGTERM], ids=["kill -9", "SIGTERM"])
def test_no_process_outlives_a_stopped_service(tmp_path: Path, how: signal.Signals) -> None:
    port = _free_port()
    env = {**os.environ, "GCS_API_KEYS": API_KEY, "GCS_DATABASE_URL": f"sqlite:///{tmp_path / 's.db'}",
           "GCS_EXECUTOR": "local", "GCS_HOST": "127.0.0.1", "GCS_PORT": str(port), "GCS_LOG_LEVEL": "WARNING"}
    proc = subprocess.Popen([sys.executable, "-c", "from gcs_planner.cli import main; main()", "serve"], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    tree: list[int] = []
    try:
        base = f"http://127.0.0.1:{port}"

        def up() -> bool:
            try:
                return httpx.get(f"{base}/api/health", timeout=2).status_code == 200
            except httpx.HTTPError:
                return False

        _wait_for(up, 60, "the service did not answer")
        with httpx.Client(base_url=base, headers={"X-API-Key": API_KEY}, timeout=30) as c:
            job = c.post("/api/plan-jobs", json=LONG_JOB).json()
            # forkserver, resource tracker and the job's workers: what the issue found re-parented to PID 1
            tree = _wait_for(lambda: _running_with_workers(c, job["id"], proc.pid, 3), 120,
                             "the job's pool did not start")
        tree = [proc.pid, *sorted(set(tree) | set(_descendants(proc.pid)))]
        proc.send_signal(how)
        proc.wait(timeout=30)
        _wait_for(lambda: not _alive(tree) or None, 20, f"processes {_alive(tree)} of the service outlived it")
    finally:
        for pid in _alive([proc.pid, *tree]):  # never leave them, whatever failed above
            os.kill(pid, signal.SIGKILL)
        proc.wait(timeout=10)
