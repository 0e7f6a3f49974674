"""The service under load: open event streams, a burst of concurrent GETs and plan jobs at once.

    python bench/service_load.py [--streams 100] [--gets 500] [--jobs 2] [--port 0] [--executor local]
    python bench/service_load.py --small-jobs 3 [--template paper-two-uav-12-sites]

Starts ``gcs-plan serve`` as its own process on 127.0.0.1 (a fresh SQLite file, a fresh key), seeds
it (scenarios, one imported plan, two vehicles whose endpoints are silent loopback ports), then at
once: starts ``--jobs`` plan jobs, opens ``--streams`` event streams (half on the jobs' events, half
on the vehicles' telemetry), fires ``--gets`` concurrent GETs across the read routes, and probes
``/api/health`` every 50 ms throughout. It waits for every job to finish (each job has a 20 s
budget), then stops the service with SIGTERM and counts what is left of its process tree.

Prints: ``/api/health`` latency with only the jobs running (the baseline, same run), answers by status (every non-2xx is an error), GET latency p50/p95/max, health p50/p95/max,
each job's final state and reason, and the processes left behind. Exit status 1 if any goal of the
issue is missed: an error, health p95 > 200 ms, a job not finished or failed without a reason, or a
process left. ``--small-jobs N`` measures something else: POST to a finished small job (the 12-site
template), on a pool per job (``GCS_EXECUTOR=local``, the service of before) against the default
(inline at most 12 free sites), N jobs each after a first, printed with the ratio of the medians.
Everything runs on loopback; the whole run is bounded by ``--timeout`` (default 300 s).
The client runs on the same cores as the service, so the latencies are pessimistic.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import os
import secrets
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path
from typing import Any

import httpx
import psutil

READ_ROUTES = ("/api/health", "/api/scenarios", "/api/plan-jobs", "/api/plans", "/api/templates", "/api/vehicles")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def start_service(port: int, key: str, db: Path, executor: str | None) -> subprocess.Popen[bytes]:
    """``gcs-plan serve`` on ``port``; ``executor`` None: the service's default (no GCS_EXECUTOR)."""
    env = {
        **{k: v for k, v in os.environ.items() if k != "GCS_EXECUTOR"},
        "GCS_LOOP_STALL_MS": os.environ.get("GCS_LOOP_STALL_MS", "100"),  # the stalls' stacks
        "GCS_API_KEYS": key, "GCS_DATABASE_URL": f"sqlite:///{db}", "GCS_LOG_LEVEL": "WARNING",
        "GCS_HOST": "127.0.0.1", "GCS_PORT": str(port), **({"GCS_EXECUTOR": executor} if executor else {}),
    }
    return subprocess.Popen(
        [sys.executable, "-c", "from gcs_planner.cli import main; main()", "serve"], env=env, stdout=subprocess.DEVNULL,
        stderr=open(db.with_suffix(".log"), "wb"), start_new_session=True,  # noqa: SIM115
    )


def wait_up(base: str, proc: subprocess.Popen[bytes], timeout_s: float = 60.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise SystemExit(f"the service exited with {proc.returncode} before it answered")
        try:
            if httpx.get(f"{base}/api/health", timeout=2).status_code == 200:
                return
        except httpx.HTTPError:
            pass
        time.sleep(0.2)
    raise SystemExit("the service did not answer /api/health in time")


def seed(c: httpx.Client, silent_ports: list[int]) -> None:
    for name in ("paper-single-uav-5-sites", "paper-two-uav-12-sites"):
        body = c.get(f"/api/templates/{name}").json()
        c.post("/api/scenarios", json=body).raise_for_status()
    for i, port in enumerate(silent_ports, start=1):
        r = c.post("/api/vehicles", json={"name": f"uav{i}", "connection": f"udpout:127.0.0.1:{port}", "system_id": i})
        r.raise_for_status()


def pct(values: list[float], q: float) -> float:
    if not values:
        return float("nan")
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(round(q * (len(ordered) - 1))))]


async def hold_stream(c: httpx.AsyncClient, path: str, stop: asyncio.Event, statuses: Counter[str]) -> None:
    try:
        async with c.stream("GET", path) as r:
            statuses[f"stream {r.status_code}"] += 1
            async for _ in r.aiter_bytes():
                if stop.is_set():
                    return
    except httpx.HTTPError as exc:
        if not stop.is_set():
            statuses[f"stream {type(exc).__name__}"] += 1


async def one_get(c: httpx.AsyncClient, path: str, statuses: Counter[str], lat: list[float]) -> None:
    t = time.perf_counter()
    try:
        r = await c.get(path)
        statuses[str(r.status_code)] += 1
    except httpx.HTTPError as exc:
        statuses[type(exc).__name__] += 1
        return
    lat.append(time.perf_counter() - t)


async def probe_health(base: str, stop: asyncio.Event, lat: list[float], statuses: Counter[str]) -> None:
    async with httpx.AsyncClient(base_url=base, timeout=30) as c:
        while not stop.is_set():
            t = time.perf_counter()
            try:
                r = await c.get("/api/health")
                statuses[f"health {r.status_code}"] += 1
                lat.append(time.perf_counter() - t)
            except httpx.HTTPError as exc:
                statuses[f"health {type(exc).__name__}"] += 1
            await asyncio.sleep(0.05)


async def load(base: str, key: str, args: argparse.Namespace) -> dict[str, Any]:
    limits = httpx.Limits(max_connections=args.streams + args.gets + 50, max_keepalive_connections=0)
    statuses: Counter[str] = Counter()
    get_lat: list[float] = []
    health_lat: list[float] = []
    stop = asyncio.Event()
    async with httpx.AsyncClient(base_url=base, headers={"X-API-Key": key}, timeout=args.timeout, limits=limits) as c:
        jobs = []
        for i in range(args.jobs):
            r = await c.post("/api/plan-jobs", json={"template": "paper-two-uav-12-sites",
                                                     "options": {"budget_s": 20, "seed": i}})
            statuses[f"job post {r.status_code}"] += 1
            jobs.append(r.json()["id"])
        vehicles = [v["id"] for v in (await c.get("/api/vehicles")).json()]
        idle_lat: list[float] = []
        idle_stop = asyncio.Event()
        idle = asyncio.create_task(probe_health(base, idle_stop, idle_lat, Counter()))
        await asyncio.sleep(5.0)  # baseline: the jobs run, nothing else
        idle_stop.set()
        await idle
        prober = asyncio.create_task(probe_health(base, stop, health_lat, statuses))
        paths = [f"/api/plan-jobs/{jobs[i % len(jobs)]}/events" if i % 2 == 0 and jobs else
                 f"/api/vehicles/{vehicles[i % len(vehicles)]}/telemetry" for i in range(args.streams)]
        streams = [asyncio.create_task(hold_stream(c, p, stop, statuses)) for p in paths]
        await asyncio.sleep(1.0)  # let the streams open before the burst
        t0 = time.perf_counter()
        await asyncio.gather(*(one_get(c, READ_ROUTES[i % len(READ_ROUTES)], statuses, get_lat) for i in range(args.gets)))
        burst_s = time.perf_counter() - t0
        finished: dict[str, Any] = {}
        deadline = time.monotonic() + args.timeout
        while len(finished) < len(jobs) and time.monotonic() < deadline:
            for j in jobs:
                row = (await c.get(f"/api/plan-jobs/{j}")).json()
                if row["state"] not in ("queued", "running"):
                    finished[j] = row
            await asyncio.sleep(0.5)
        stop.set()
        for t in streams:
            t.cancel()
        await asyncio.gather(*streams, return_exceptions=True)
        await prober
        job_rows = [finished.get(j) or (await c.get(f"/api/plan-jobs/{j}")).json() for j in jobs]
    return {"statuses": statuses, "get_lat": get_lat, "health_lat": health_lat, "burst_s": burst_s, "jobs": job_rows,
            "idle_lat": idle_lat}


def stop_and_count(proc: subprocess.Popen[bytes]) -> tuple[int, float]:
    """SIGTERM the service; the processes of its tree still alive 15 s later, and the stop time."""
    tree = [proc.pid]
    with contextlib.suppress(psutil.NoSuchProcess):
        tree += [p.pid for p in psutil.Process(proc.pid).children(recursive=True)]
    t = time.perf_counter()
    proc.send_signal(signal.SIGTERM)
    with contextlib.suppress(subprocess.TimeoutExpired):
        proc.wait(timeout=15)
    stop_s = time.perf_counter() - t
    time.sleep(1.0)
    left = [pid for pid in tree if psutil.pid_exists(pid) and psutil.Process(pid).status() != psutil.STATUS_ZOMBIE]
    for pid in left:  # the bench must not leave them either
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)
    return len(left), stop_s


def tree_cpu_s(proc: subprocess.Popen[bytes]) -> float:
    """CPU seconds of the service and every process under it, reaped children included."""
    total = 0.0
    try:
        procs = [psutil.Process(proc.pid)]
        procs += procs[0].children(recursive=True)
    except psutil.NoSuchProcess:
        return total
    for p in procs:
        with contextlib.suppress(psutil.NoSuchProcess):
            t = p.cpu_times()
            total += t.user + t.system + t.children_user + t.children_system
    return total


def one_small_job(c: httpx.Client, proc: subprocess.Popen[bytes], template: str) -> dict[str, Any]:
    """POST a plan job of ``template`` and poll it (every 20 ms) until it has finished."""
    cpu0, t0 = tree_cpu_s(proc), time.perf_counter()
    job = c.post("/api/plan-jobs", json={"template": template, "options": {"budget_s": 60}}).json()
    while (row := c.get(f"/api/plan-jobs/{job['id']}").json())["state"] in ("queued", "running"):
        time.sleep(0.02)
    wall_s, cpu_s = time.perf_counter() - t0, tree_cpu_s(proc) - cpu0
    plan = c.get(f"/api/plans/{row['plan_id']}").json() if row.get("plan_id") else {}
    return {"wall_s": wall_s, "cpu_s": cpu_s, "state": row["state"], "makespan_s": plan.get("makespan_s"),
            "executor": plan.get("options", {}).get("executor"),
            "search_s": plan.get("search", {}).get("wall_time_s")}


def small_jobs(repeats: int, template: str) -> int:
    """Wall time from POST to a finished small job: a pool per job (GCS_EXECUTOR=local, the service of
    before) against the default (inline at most 12 free sites), both services up at once, one job
    at a time, alternating; the first job of each fresh service process apart from the rest."""
    modes = {"pool per job (GCS_EXECUTOR=local)": "local", "default (inline <= 12 free sites)": None}
    rows: dict[str, list[dict[str, Any]]] = {m: [] for m in modes}
    with tempfile.TemporaryDirectory(prefix="gcs-small-") as tmp:
        key, svcs = secrets.token_hex(16), {}
        try:
            for i, (mode, executor) in enumerate(modes.items()):
                port = free_port()
                svcs[mode] = (start_service(port, key, Path(tmp) / f"s{i}.db", executor), f"http://127.0.0.1:{port}")
            for proc, base in svcs.values():
                wait_up(base, proc)
            clients = {m: httpx.Client(base_url=b, headers={"X-API-Key": key}, timeout=60) for m, (_, b) in svcs.items()}
            for r in range(repeats + 1):
                for mode in list(modes)[:: 1 if r % 2 == 0 else -1]:
                    rows[mode].append(one_small_job(clients[mode], svcs[mode][0], template))
            for cl in clients.values():
                cl.close()
        finally:
            left = sum(stop_and_count(proc)[0] for proc, _ in svcs.values())
    print(f"{template}: wall s from POST to finished, {repeats} jobs after the first (medians), "
          f"load average {os.getloadavg()[0]:.1f}")
    print("| service | first job wall s | wall s (each) | median wall s | median CPU s | search s | makespan s | solves on |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    med = {}
    for mode, rs in rows.items():
        rest = rs[1:]
        med[mode] = statistics.median(x["wall_s"] for x in rest)
        each = " / ".join(f"{x['wall_s']:.2f}" for x in rest)
        print(f"| {mode} | {rs[0]['wall_s']:.2f} | {each} | {med[mode]:.2f} | "
              f"{statistics.median(x['cpu_s'] for x in rest):.2f} | {statistics.median(x['search_s'] or 0 for x in rest):.2f} | "
              f"{rest[-1]['makespan_s']:.2f} | {rest[-1]['executor']} |")
    before, after = med.values()
    first = [rs[0]["wall_s"] for rs in rows.values()]
    print(f"ratio (pool per job / default): {before / after:.2f}x; first jobs: {first[0] / first[1]:.2f}x")
    states = {x["state"] for rs in rows.values() for x in rs}
    print(f"job states: {sorted(states)}; processes left after SIGTERM: {left}")
    return 0 if states == {"succeeded"} and left == 0 else 1


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--streams", type=int, default=100)
    ap.add_argument("--gets", type=int, default=500)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--port", type=int, default=0, help="0: any free loopback port")
    ap.add_argument("--executor", default="local", help="the planner's executor in the service (local, inline)")
    ap.add_argument("--timeout", type=float, default=300.0)
    ap.add_argument("--small-jobs", type=int, default=0, metavar="REPEATS",
                    help="instead: time REPEATS small jobs (after a first) on a pool per job and on the default")
    ap.add_argument("--template", default="paper-two-uav-12-sites", help="the small jobs' template")
    args = ap.parse_args()
    if args.small_jobs:
        return small_jobs(args.small_jobs, args.template)
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(2))  # an outer timeout still stops the service below
    key = secrets.token_hex(16)
    port = args.port or free_port()
    base = f"http://127.0.0.1:{port}"
    with tempfile.TemporaryDirectory(prefix="gcs-load-") as tmp:
        db = Path(tmp) / "load.db"
        proc = start_service(port, key, db, args.executor)
        try:
            wait_up(base, proc)
            with httpx.Client(base_url=base, headers={"X-API-Key": key}, timeout=60) as c:
                seed(c, [free_port(), free_port()])
            t0 = time.perf_counter()
            out = asyncio.run(load(base, key, args))
            wall_s = time.perf_counter() - t0
        finally:
            left, stop_s = stop_and_count(proc)
        log_lines = db.with_suffix(".log").read_text(errors="replace").splitlines()
    statuses = out["statuses"]
    errors = {k: v for k, v in statuses.items() if not any(f"{ok}" in k.split()[-1] for ok in ("200", "202"))}
    gl, hl = out["get_lat"], out["health_lat"]
    jobs = out["jobs"]
    bad_jobs = [j for j in jobs if j["state"] in ("queued", "running") or (j["state"] == "failed" and not j["error"])]
    report = {
        "streams": args.streams, "gets": args.gets, "jobs": args.jobs, "wall_s": round(wall_s, 1),
        "burst_s": round(out["burst_s"], 2), "answers": dict(statuses), "errors": errors,
        "get_ms": {"p50": round(1000 * pct(gl, 0.5)), "p95": round(1000 * pct(gl, 0.95)), "max": round(1000 * max(gl or [0]))},
        "health_ms": {"n": len(hl), "p50": round(1000 * statistics.median(hl or [0]), 1),
                      "p95": round(1000 * pct(hl, 0.95), 1), "max": round(1000 * max(hl or [0]), 1)},
        "health_ms_jobs_only": {"n": len(out["idle_lat"]), "p50": round(1000 * pct(out["idle_lat"], 0.5), 1),
                                "p95": round(1000 * pct(out["idle_lat"], 0.95), 1)},
        "load_average_1min": round(os.getloadavg()[0], 1),
        "job_states": [(j["state"], j["error"] or j["message"]) for j in jobs],
        "processes_left_after_sigterm": left, "stop_s": round(stop_s, 2),
        "non_json_log_lines": sum(1 for line in log_lines if line.startswith("{") and not _strict_json(line)),
        "loop_stalls": _loop_stalls(log_lines),
    }
    print(json.dumps(report, indent=1))
    ok = not errors and report["health_ms"]["p95"] <= 200 and not bad_jobs and left == 0
    print("goal met" if ok else "goal MISSED")
    return 0 if ok else 1


def _loop_stalls(log_lines: list[str]) -> dict[str, Any]:
    """The service's "event loop stalled" warnings: how many, the longest, the stacks most seen."""
    stalls = []
    for line in log_lines:
        if '"event loop stalled"' in line:
            with contextlib.suppress(ValueError):
                stalls.append(json.loads(line))
    stacks: Counter[str] = Counter()
    for st in stalls:
        for entry in st.get("stacks", []):
            n, _, key = entry.partition("× ")
            stacks[key] += int(n) if n.isdigit() else 1
    return {
        "count": len(stalls), "longest_ms": max((st.get("ms", 0) for st in stalls), default=0),
        "total_ms": round(sum(st.get("ms", 0) for st in stalls)), "top_stacks": stacks.most_common(6),
    }


def _strict_json(line: str) -> bool:
    def refuse(token: str) -> None:
        raise ValueError(token)

    try:
        json.loads(line, parse_constant=refuse)
        return True
    except ValueError:
        return False


if __name__ == "__main__":
    raise SystemExit(main())
