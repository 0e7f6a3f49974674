"""The first turn of a replanned route: releases after one in-flight switch, per turn-rate reserve.

bench/live.py's case without its sockets and wall clock: the paper's two-UAV 12-site template with
spare capacity, uav2 lost at 30 s, uav1 replanned at a trigger time with uav2's open sites added,
its new mission in effect exactly ``--late`` seconds after the new route's start
(``gcs_planner.operation.switch_trial.fly_switch``: the emulator's airframe and L1 guidance, the
scenario's gusts, one seed per flight). Each variant is the replanner's reserve
(``ReplanOptions.start_turn_reserve`` on the new route's first segment, ``turn_reserve`` on all of
it); ``r0`` is the paper's lower level (no reserve), the baseline.

    python bench/first_turn.py [--seeds 12] [--triggers 20,33,45,55] [--late 0,2]
        [--variants r0,start0.1,start0.2,start0.3,start0.2+all0.1] [--plan-cache plan.json]

Prints per variant and lateness: releases beyond ε (of all), flights with one, the new route's
planned time (median), the worst offset from the new path in the first 30 s (median), CPU seconds.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

from rich.console import Console
from rich.table import Table

from gcs_planner.operation import ReplanOptions
from gcs_planner.operation.switch_trial import SwitchFlight, fly_switch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from live import spare_capacity_plan  # noqa: E402


def variant(spec: str) -> ReplanOptions:
    """``r0``, ``start0.2``, ``all0.1`` or ``start0.2+all0.1`` as replan options."""
    start = whole = 0.0
    for part in spec.split("+"):
        if part == "r0":
            continue
        if part.startswith("start"):
            start = float(part[5:])
        elif part.startswith("all"):
            whole = float(part[3:])
        else:
            raise SystemExit(f"unknown variant part {part!r} in {spec!r}: use r0, startR, allR joined by +")
    return ReplanOptions(start_turn_reserve=start, turn_reserve=whole)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=12)
    ap.add_argument("--triggers", default="20,33,45,55", help="mission seconds of uav1 at the replan")
    ap.add_argument("--late", default="0,2", help="seconds the new mission takes effect after the new route's start")
    ap.add_argument("--variants", default="r0,start0.1,start0.2,start0.3,start0.2+all0.1")
    ap.add_argument("--plan-cache", type=Path, default=None)
    ap.add_argument("--budget", type=float, default=60.0)
    a = ap.parse_args(argv)
    plan = spare_capacity_plan(a.budget, a.plan_cache)
    lost = plan.vehicles[-1].vehicle_id
    keep = plan.vehicles[0].vehicle_id
    orphans = tuple(x.site for x in plan.vehicle(lost).route.arrivals if x.time_s > 30.0)
    table = Table(title=f"{keep} takes over {lost}'s sites {', '.join(orphans)} after one switch, {a.seeds} seeds")
    for col in ("variant", "late s", "beyond ε", "flights with one", "route median s", "offset ≤30 s median m", "CPU s"):
        table.add_column(col)
    for late in (float(x) for x in a.late.split(",")):
        for spec in a.variants.split(","):
            options = variant(spec)
            cpu = time.process_time()
            runs: list[SwitchFlight] = [
                fly_switch(plan, keep, orphans=orphans, trigger_s=float(t), late_s=late, options=options, seed=s)
                for s in range(a.seeds) for t in a.triggers.split(",")
            ]
            table.add_row(
                spec, f"{late:g}", f"{sum(r.beyond_eps for r in runs)} of {sum(len(r.releases) for r in runs)}",
                f"{sum(1 for r in runs if r.beyond_eps)} of {len(runs)}",
                f"{statistics.median(r.route.total_time_s for r in runs):.1f}",
                f"{statistics.median(r.worst_cross_track_m(30.0) for r in runs):.1f}",
                f"{time.process_time() - cpu:.1f}",
            )
    Console().print(table)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
