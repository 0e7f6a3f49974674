"""Work that stops when asked: cancel ends the solver workers, and no stop of the service leaves any.

Real processes throughout: `gcs-plan serve` as its own process with its per-job process pools, killed
with SIGKILL and stopped with SIGTERM; the test counts the processes of its tree afterwards. A job
above the planner's inline limit gets its own pool; a small one runs in its job thread with no
process at all, and is stopped there (by the cancel event, at the next IPOPT iteration).
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import httpx
import psutil
import pytest

from gcs_planner.scenario import load_scenario
from gcs_planner.service import Settings
from gcs_planner.service.db import JobState, PlanJobRow, Session, make_engine

from .conftest import API_KEY, PAPER_TWO_UAV_SEQUENCES, start_service, wait_job


def _thirteen_sites() -> dict:
    """The 12-site template with a 13th site (and room for it): one site above the planner's inline
    limit, so the job gets a pool of its own, and its solves start as soon as the 12-site job's."""
    body = load_scenario("paper-two-uav-12-sites").model_dump(mode="json")
    body["name"] = "paper-two-uav-13-sites"
    body["sites"].append({"id": "13", "x_m": -200.0, "y_m": 900.0, "type": "relief", "value": 80.0})
    for uav in body["fleet"]:
        uav["capacity"] = {"relief": 7}
    return body


# Its budget is short so that a test that fails to stop it does not hold the suite.
POOL_JOB = {"scenario": _thirteen_sites(), "options": {"budget_s": 30}}
# at the limit: the planner runs it inline by itself, so the service does too
SMALL_JOB = {"template": "paper-two-uav-12-sites", "options": {"budget_s": 600}}
PLANNER_CODE = str(Path("gcs_planner", "assignment"))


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


def _our_processes() -> set[int]:
    """This process's live descendants (the pools' workers, the forkserver)."""
    return set(_alive(_descendants(os.getpid())))


def _running_with_workers(c: httpx.Client, job_id: str, root: int, workers: int) -> list[int]:
    if c.get(f"/api/plan-jobs/{job_id}").json()["state"] != "running":
        return []
    kids = _alive(_descendants(root))
    return kids if len(kids) >= workers else []


def _cancelled(c: httpx.Client, job_id: str) -> dict:
    """Cancel a job and wait for it to say so: the job's last state."""
    assert c.post(f"/api/plan-jobs/{job_id}/cancel").status_code == 200
    done = wait_job(c, job_id, timeout_s=60)
    assert done["state"] == "cancelled", done
    return done


def test_cancel_stops_the_jobs_solver_workers(tmp_path) -> None:
    settings = Settings(database_url=f"sqlite:///{tmp_path / 'c.db'}", api_keys=(API_KEY,))
    svc = start_service(settings)
    try:
        with svc.client() as c:
            before = _our_processes()
            job = c.post("/api/plan-jobs", json=POOL_JOB).json()
            # the job's own pool: at least one worker beyond what this process had (the forkserver stays)
            workers = _wait_for(lambda: [p for p in _running_with_workers(c, job["id"], os.getpid(), 1)
                                         if p not in before and _is_pool_worker(p)], 120, "the job's workers did not start")
            _cancelled(c, job["id"])
            _wait_for(lambda: not _alive(workers) or None, 20,
                      f"workers {[(p.pid, p.ppid(), p.cmdline()[-1][:60]) for p in map(psutil.Process, _alive(workers))]} "
                      "still run after cancel")
    finally:
        svc.stop()


def _job_threads_planning() -> list[str]:
    """The service's job threads (this process's) that are inside the planner now."""
    frames = sys._current_frames()
    inside = []
    for t in threading.enumerate():
        f = frames.get(t.ident) if t.name.startswith("plan-job") and t.ident is not None else None
        while f is not None and PLANNER_CODE not in f.f_code.co_filename:
            f = f.f_back
        if f is not None:
            inside.append(t.name)
    return inside


def _new_processes(before: set[int]) -> list[int]:
    return [p for p in _our_processes() if p not in before]


def test_a_cancelled_small_job_ends_in_its_thread_and_starts_no_process(tmp_path) -> None:
    # the default executor: the service decides per job, as the planner would
    settings = Settings(database_url=f"sqlite:///{tmp_path / 'c.db'}", api_keys=(API_KEY,))
    svc = start_service(settings)
    try:
        with svc.client() as c:
            before = _our_processes()
            job = c.post("/api/plan-jobs", json=SMALL_JOB).json()
            # its solves run in its job thread...
            _wait_for(_job_threads_planning, 60, "the small job's thread did not start planning")
            # ...and once it has solved routes (a best makespan reported), still no process of its own
            _wait_for(lambda: c.get(f"/api/plan-jobs/{job['id']}").json()["best_makespan_s"], 60, "no route solved")
            assert _new_processes(before) == []
            done = _cancelled(c, job["id"])
            plan = c.get(f"/api/plans/{done['plan_id']}").json()
            assert plan["search"]["stop_reason"] == "cancelled", plan["search"]
            assert plan["options"]["executor"] == "inline"
            # the cancel stopped the search itself: no job thread is left inside the planner
            assert _job_threads_planning() == []
            assert _new_processes(before) == []
    finally:
        svc.stop()


def test_a_service_stop_interrupts_a_small_job_in_its_thread(tmp_path) -> None:
    url = f"sqlite:///{tmp_path / 'i.db'}"
    svc = start_service(Settings(database_url=url, api_keys=(API_KEY,)))
    try:
        with svc.client() as c:
            job = c.post("/api/plan-jobs", json=SMALL_JOB).json()
            _wait_for(_job_threads_planning, 60, "the small job's thread did not start planning")
    finally:
        svc.stop()
    assert _job_threads_planning() == []
    engine = make_engine(url)
    try:
        with Session(engine) as s:
            row = s.get(PlanJobRow, job["id"])
            assert row is not None
            # written by the job itself as the stop reached it, not by the next start's clean-up
            assert (row.state, row.message) == (JobState.INTERRUPTED.value, "stopped by service shutdown")
    finally:
        engine.dispose()


def _routes(c: httpx.Client, job_id: str) -> tuple[float, dict[str, list[str]]]:
    done = wait_job(c, job_id, timeout_s=60)
    assert done["state"] == "succeeded", done
    plan = c.get(f"/api/plans/{done['plan_id']}").json()
    assert plan["status"] in ("OPTIMAL", "FEASIBLE"), plan["reason"]
    return plan["makespan_s"], {v["id"]: v["sequence"] for v in plan["vehicles"]}


def test_two_small_jobs_at_once_plan_as_each_does_alone(tmp_path) -> None:
    # Both inline in one process, in two job threads: the solvers are shared and IPOPT is serialised
    # per process. One searched exhaustively, one by the bi-level search.
    jobs = [
        {"template": "paper-single-uav-5-sites", "options": {"budget_s": 60}},
        {"template": "paper-two-uav-12-sites",
         "options": {"budget_s": 60, "sequences": {"uav1": PAPER_TWO_UAV_SEQUENCES["uav1"]}}},
    ]
    settings = Settings(database_url=f"sqlite:///{tmp_path / 'two.db'}", api_keys=(API_KEY,), max_concurrent_jobs=2)
    svc = start_service(settings)
    try:
        with svc.client() as c:
            before = _our_processes()
            alone = [_routes(c, c.post("/api/plan-jobs", json=j).json()["id"]) for j in jobs]
            ids = [c.post("/api/plan-jobs", json=j).json()["id"] for j in jobs]
            at_once = False  # sampled often: the exhaustive job plans for well under a second
            while not at_once and any(c.get(f"/api/plan-jobs/{i}").json()["state"] in ("queued", "running") for i in ids):
                at_once = len(_job_threads_planning()) == 2
                time.sleep(0.01)
            assert at_once, "the two jobs did not plan at once"
            together = [_routes(c, i) for i in ids]
            assert _new_processes(before) == []
    finally:
        svc.stop()
    assert together == alone


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.mark.parametrize("how", [signal.SIGKILL, signal.SIGTERM], ids=["kill -9", "SIGTERM"])
def test_no_process_outlives_a_stopped_service(tmp_path: Path, how: signal.Signals) -> None:
    port = _free_port()
    env = {**{k: v for k, v in os.environ.items() if k != "GCS_EXECUTOR"}, "GCS_API_KEYS": API_KEY, "GCS_DATABASE_URL": f"sqlite:///{tmp_path / 's.db'}",
           "GCS_HOST": "127.0.0.1", "GCS_PORT": str(port), "GCS_LOG_LEVEL": "WARNING"}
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
            job = c.post("/api/plan-jobs", json=POOL_JOB).json()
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
