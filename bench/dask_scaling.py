"""Scale-out on a real Dask deployment: the same plan on `dask scheduler` + 1, then 2, `dask worker`s.

    python bench/dask_scaling.py [--cases 12,96] [--workers 1,2] [--budget 600] [--log DIR] [--worker-env K=V]

Per case (12 = the paper's robust 12-site template, N = a generated instance of N sites and N/6 UAVs,
bench/instances.py seed 1) and per worker count it starts a scheduler and that many
``dask worker --nworkers 1 --nthreads 1`` processes on loopback, plans once with
``executor=dask://…`` and stops every process it started (also on Ctrl-C or SIGTERM; they end with
this process even when it is SIGKILLed). Printed per run:

- wall s, the driver's CPU s (this process: the search itself) and the workers' CPU s;
- the solves' own CPU s (``search["solve_time"]``, measured inside each task) and the wall s the
  driver waited for them; the solves started ahead (speculation) that the search used / sent (the
  workers' CPU beyond the solves' is mostly the unused ones); makespan and whether the plan is the
  first run's;
- the **parallelisable fraction** p = solve CPU / (solve CPU + driver CPU), which does not depend on
  the machine's load, with Amdahl's bound 1 / ((1 − p) + p / 2) for two workers, and the speed-up
  predicted from the run's own batches: (driver + solves) / (driver + the batches' span on two
  workers), which adds the workers' idling at the end of each batch.

Then the measured ratio wall(1 worker) / wall(2 workers), and the workers' CPU against the first
run's: every run makes the same solves, so at scale, where what two workers duplicate (each its
own NLPs, solves started ahead) is a few percent, a larger difference is the machine's speed
changing between the runs (a note says so), and the wall ratio changes with it. On a
shared machine read the CPU columns and the predictions; the wall ratio holds only on a quiet one. The workers build their NLPs in
every run (no warm-up plan), as a fresh deployment does.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import time
from pathlib import Path
from typing import Any

import psutil
from rich.console import Console
from rich.table import Table

sys.path.insert(0, str(Path(__file__).resolve().parent))

from assignment import case_scenario, load_line  # noqa: E402  (bench/assignment.py)

from gcs_planner.assignment import BilevelSettings, PlannerOptions, plan_problem  # noqa: E402
from gcs_planner.assignment.dask_deployment import DaskDeployment  # noqa: E402
from gcs_planner.model import problem_from_scenario  # noqa: E402

ROOT = str(Path(__file__).resolve().parents[1])
# Two runs of a case do the same solves: their workers' CPU differing by more than this says the
# machine's speed changed between them (on a quiet machine two workers burn about 5 % more, shared caches)
CPU_DRIFT = 0.08


def _cpu(pids: list[int]) -> float:
    total = 0.0
    for pid in pids:
        try:
            t = psutil.Process(pid).cpu_times()
        except psutil.NoSuchProcess:
            continue
        total += t.user + t.system
    return total


def measure(
    label: str, workers: int, budget_s: float, log: Path | None, environ: dict[str, str], parallel_kicks: int | None = None
) -> dict[str, Any]:
    sc = case_scenario(label)
    pb = problem_from_scenario(sc)
    with DaskDeployment(workers, log=log, pythonpath=ROOT, worker_environ=environ) as dask:
        pids = [p.pid for p in dask.workers]
        w0, d0, t0 = _cpu(pids), time.process_time(), time.perf_counter()
        bilevel = BilevelSettings() if parallel_kicks is None else BilevelSettings(parallel_kicks=parallel_kicks)
        plan = plan_problem(pb, PlannerOptions(executor=dask.spec, budget_s=budget_s, bilevel=bilevel), scenario=sc)
        wall, driver, worker_cpu = time.perf_counter() - t0, time.process_time() - d0, _cpu(pids) - w0
    st = plan.search.get("solve_time", {})
    solves, span2 = float(st.get("task_cpu_s", 0.0)), float(st.get("span_2_workers_s", 0.0))
    p = solves / max(solves + driver, 1e-9)
    return {
        "case": sc.name, "sites": len(sc.sites), "uavs": len(sc.fleet), "workers": workers, "wall": wall,
        "driver": driver, "worker_cpu": worker_cpu, "solves": solves, "wait": float(st.get("wait_s", 0.0)),
        "batches": int(st.get("batches", 0)), "p": p, "amdahl2": 1.0 / ((1.0 - p) + p / 2.0),
        "pred2": (driver + solves) / max(driver + span2, 1e-9), "makespan": plan.makespan_s,
        "routes": tuple(v.sequence for v in plan.vehicles), "stop": plan.search.get("stop_reason"),
        "coarse": plan.search.get("coarse_solves"), "exact": plan.search.get("exact_solves"),
        "ahead": f"{st.get('ahead_used', 0)} / {st.get('prefetched', 0)}",
    }


def _load() -> str:
    return " / ".join(f"{x:.1f}" for x in os.getloadavg())


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cases", default="12,96", help="e.g. 12,96: the template and generated instances")
    ap.add_argument("--workers", default="1,2", help="worker counts to run, in order (the first is the baseline)")
    ap.add_argument("--budget", type=float, default=600.0, help="the search's budget s (large: it should stall by itself)")
    ap.add_argument("--log", type=Path, help="folder for the deployment's logs")
    ap.add_argument(
        "--worker-env", action="append", default=[], metavar="KEY=VALUE",
        help="a variable in the workers' environment, e.g. MALLOC_TRIM_THRESHOLD_=65536 (what a default nanny sets)",
    )
    ap.add_argument(
        "--parallel-kicks", type=int, help="perturbations in flight at scale (BilevelSettings.parallel_kicks; 1: one after another)"
    )
    args = ap.parse_args()
    bad = [e for e in args.worker_env if "=" not in e or not e.split("=", 1)[0]]
    if bad:
        ap.error(f"--worker-env wants KEY=VALUE, got {bad[0]!r}")
    environ = dict(e.split("=", 1) for e in args.worker_env)
    # SIGTERM ends the run the way Ctrl-C does: the deployments' exits stop their processes
    signal.signal(signal.SIGTERM, lambda *_: (_ for _ in ()).throw(KeyboardInterrupt()))
    console = Console(width=200)
    counts = [int(n) for n in args.workers.split(",")]
    table = Table(
        "case", "workers", "wall s", "driver CPU s", "workers CPU s", "solve CPU s", "waited s", "batches",
        "p", "Amdahl 2×", "predicted 2×", "ahead used / sent", "makespan s", "same plan", "coarse / exact", "stop",
        "workers CPU / first", "wall ratio",
    )
    drifted: list[str] = []
    for label in args.cases.split(","):
        runs = []
        for n in counts:
            log = args.log / f"dask-{label}-{n}.log" if args.log else None
            if args.log:
                args.log.mkdir(parents=True, exist_ok=True)
            console.print(f"{label} sites, {n} worker(s): load {_load()} …")
            r = measure(label, n, args.budget, log, environ, args.parallel_kicks)
            runs.append(r)
            base = runs[0]
            table.add_row(
                r["case"], str(n), f"{r['wall']:.1f}", f"{r['driver']:.1f}", f"{r['worker_cpu']:.1f}", f"{r['solves']:.1f}",
                f"{r['wait']:.1f}", str(r["batches"]), f"{r['p']:.3f}", f"{r['amdahl2']:.2f}", f"{r['pred2']:.2f}", r["ahead"],
                f"{r['makespan']:.2f}", "yes" if (r["routes"], r["makespan"]) == (base["routes"], base["makespan"]) else "NO",
                f"{r['coarse']} / {r['exact']}", str(r["stop"]), f"{r['worker_cpu'] / base['worker_cpu']:.2f}",
                f"{base['wall'] / r['wall']:.2f}",
            )
            if abs(r["worker_cpu"] / base["worker_cpu"] - 1.0) > CPU_DRIFT:
                drifted.append(f"{label} sites, {n} worker(s)")
            console.print(
                f"  wall {r['wall']:.1f} s, driver {r['driver']:.1f} s CPU, solves {r['solves']:.1f} s CPU, "
                f"p = {r['p']:.3f}, predicted 2-worker speed-up {r['pred2']:.2f} (Amdahl {r['amdahl2']:.2f}), "
                f"makespan {r['makespan']:.2f} s, load {_load()}"
            )
    console.print(table)
    if drifted:
        console.print(
            f"note: the workers' CPU differs from the first run's by more than {CPU_DRIFT:.0%} ({', '.join(drifted)}). "
            "The runs make the same solves, so that is the machine's speed changing between them, or work two workers "
            "duplicate (each its own NLPs, solves started ahead: a large share on a small case); the wall ratio is not the code's alone"
        )
    if environ:
        console.print(f"workers' environment: {' '.join(f'{k}={v}' for k, v in environ.items())}")
    console.print(load_line())


if __name__ == "__main__":
    try:
        main()
    except KeyboardInterrupt:
        sys.exit(130)
