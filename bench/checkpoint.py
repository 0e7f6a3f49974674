"""What an operation's checkpoint costs: its size, taking it, and writing it as the service does.

The service takes a checkpoint after every event and stores it with the events in one transaction
(docs/operations.md, "Surviving a restart of the service"). This measures, for the paper's two-UAV
12-site plan (and the small two-UAV plan of the operation tests), the JSON size and the time of:

- ``Operation.checkpoint()`` the first time (every route, mission and plan serialised) and after
  (the cache by identity: only what changed), with one more delivery recorded before each (as many
  as the plan has sites at most);
- making it strict JSON (``json_safe``, as the service does before storing it);
- one SQLite transaction replacing it (a fresh file database, WAL, as the service's; the JSON text
  is written by SQLAlchemy inside it).

No vehicle is needed: the operation is built over its plan and not started. Each plan is measured
twice: as before, and with what a flying operation's checkpoint also carries since the wind
trigger survives a restart — one wind window per UAV (60 s of wind telemetry at 2 Hz, 121 rows, held
by a monitor that is never connected). The machine is shared, so the absolute times are
pessimistic; medians of ``--repeat`` runs.

    python bench/checkpoint.py [--repeat 200] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.table import Table

from gcs_planner.assignment import PlannerOptions, plan_problem
from gcs_planner.link import VehicleMonitor
from gcs_planner.mission import build_mission
from gcs_planner.model import problem_from_scenario
from gcs_planner.operation import Operation, VehicleLink
from gcs_planner.operation.state import Delivery
from gcs_planner.plan import Plan
from gcs_planner.scenario import load_scenario, parse_scenario
from gcs_planner.service.db import (
    OperationCheckpointRow,
    OperationRow,
    PlanRow,
    Session,
    init_db,
    make_engine,
)
from gcs_planner.service.operations import json_safe

PAPER_SEQUENCES = {"uav1": ("1", "8", "9", "10", "11", "6"), "uav2": ("7", "2", "3", "4", "5", "12")}


def _plans() -> dict[str, Plan]:
    sc = load_scenario("paper-two-uav-12-sites")
    paper = plan_problem(problem_from_scenario(sc), PlannerOptions(executor="inline", fixed_sequences=PAPER_SEQUENCES),
                         scenario=sc)
    sys.path.insert(0, str(Path(__file__).parents[1] / "tests" / "operation"))
    from ops_helpers import small_scenario

    small_sc = parse_scenario(small_scenario())
    small = plan_problem(problem_from_scenario(small_sc), PlannerOptions(budget_s=30, executor="inline"), scenario=small_sc)
    return {"paper-two-uav-12-sites": paper, "tests/operation small": small}


def _wind_window(n: int = 121, hz: float = 2.0) -> dict[str, Any]:
    """One window of wind telemetry as a monitor records it (the values do not matter here, the size does)."""
    rows = [{"time_s": 100.0 + k / hz, "ground_velocity_en_m_s": [19.87 + 0.01 * k, -2.13 - 0.01 * k],
             "airspeed_m_s": 20.0 + 0.001 * k, "heading_from_north_rad": 0.013 * k} for k in range(n)]
    return {"gnss_fix": True, "telemetry": rows}


def _operation(plan: Plan, *, wind: bool) -> Operation:
    links = [VehicleLink(v.vehicle_id, f"udpout:127.0.0.1:{9 + i}", v.system_id) for i, v in enumerate(plan.vehicles)]
    op = Operation(plan, links)
    for u in op._uavs.values():  # what a launch leaves: a mission and a route per UAV
        u.missions.append((time.time(), build_mission(plan, u.state.uav_id)))
        if wind:  # and, flying a while, a window of wind telemetry in its monitor
            u.monitor = VehicleMonitor(u.link.connection, u.link.system_id)
            u.monitor.seed_wind_telemetry(_wind_window())
    return op


def measure(name: str, plan: Plan, repeat: int, db_dir: Path, *, wind: bool = False) -> dict[str, Any]:
    op = _operation(plan, wind=wind)
    t0 = time.perf_counter()
    op.checkpoint()
    first_ms = 1e3 * (time.perf_counter() - t0)
    engine = make_engine(f"sqlite:///{db_dir / (name.replace('/', '_') + ('-wind' if wind else '') + '.db')}")
    init_db(engine)
    with Session(engine) as s:
        s.add(PlanRow(id="p", status=plan.status.value, body={}))
        s.commit()
        s.add(OperationRow(id="o", plan_id="p", vehicles={}, options={}))
        s.commit()
    taken, text, stored, sizes = [], [], [], []
    sites = [s.id for s in op.problem.sites]
    for i in range(repeat):
        # one more release each time, as many as the plan has sites at most (what an operation logs)
        op.deliveries.append(Delivery(sites[i % len(sites)], plan.vehicles[0].vehicle_id, float(i), (0.0, 0.0), 1.0, 50.0))
        op.deliveries = op.deliveries[-len(sites):]
        t0 = time.perf_counter()
        ckpt = op.checkpoint()
        t1 = time.perf_counter()
        body = json_safe(ckpt)
        t2 = time.perf_counter()
        with Session(engine) as s:
            row = s.get(OperationCheckpointRow, "o") or OperationCheckpointRow(operation_id="o", seq=0, body={})
            row.seq, row.body = i, body
            s.add(row)
            s.commit()
        t3 = time.perf_counter()
        taken.append(1e3 * (t1 - t0))
        text.append(1e3 * (t2 - t1))
        stored.append(1e3 * (t3 - t2))
        sizes.append(len(json.dumps(body)))
    engine.dispose()
    return {"plan": name, "wind_window": wind, "kb": statistics.median(sizes) / 1e3, "first_ms": first_ms,
            "checkpoint_ms": statistics.median(taken), "json_safe_ms": statistics.median(text),
            "sqlite_write_ms": statistics.median(stored), "repeat": repeat}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=200)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        rows = [measure(name, plan, a.repeat, Path(d), wind=wind) for name, plan in _plans().items()
                for wind in (False, True)]
    if a.json:
        print(json.dumps(rows, indent=2))
        return
    t = Table(title=f"operation checkpoint (medians of {a.repeat}; one more delivery before each, at most one per site)")
    for col in ("plan", "wind window", "size (kB)", "first (ms)", "checkpoint (ms)", "json_safe (ms)", "SQLite write (ms)"):
        t.add_column(col)
    for r in rows:
        t.add_row(r["plan"], "2 × 121 rows" if r["wind_window"] else "none", f"{r['kb']:.0f}", f"{r['first_ms']:.2f}", f"{r['checkpoint_ms']:.2f}",
                  f"{r['json_safe_ms']:.2f}", f"{r['sqlite_write_ms']:.2f}")
    Console().print(t)


if __name__ == "__main__":
    main()
