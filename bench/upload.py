"""Upload time of a 100-item mission per back end, on a clean loopback link and at 20 % loss both ways.

Prints a table of medians over repeated uploads (upload + read-back verification) against the
emulator, and the ratio of each row to the clean pymavlink baseline measured in the same run.

    python bench/upload.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parents[1] / "tests" / "mission"))

from plans import make_plan  # noqa: E402
from rich.console import Console  # noqa: E402
from rich.table import Table  # noqa: E402

from gcs_planner.link import upload_mission  # noqa: E402
from gcs_planner.mission import MissionOptions, build_mission  # noqa: E402
from sim import Emulator, FaultConfig, Origin, VehicleConfig  # noqa: E402


def hundred_items():
    plan = make_plan()
    # spacing chosen so the 5-site route gives about 100 items; trimmed/padded to exactly 100 below
    m = build_mission(plan, "uav1", MissionOptions(waypoint_spacing_m=115.0))
    items = [it.with_seq(i) for i, it in enumerate(m.items[:100])]
    from dataclasses import replace

    return replace(m, items=tuple(items))


def run(backend: str, loss: float, repeats: int, mission) -> tuple[list[float], int]:
    times, failures = [], 0
    for r in range(repeats):
        faults = FaultConfig.lossy(loss) if loss else None
        cfg = VehicleConfig("uav1", system_id=1, start_speed_m_s=10.0, airspeed_m_s=(10.0, 50.0), cruise_alt_m=120.0)
        with Emulator([cfg], origin=Origin(34.25, 108.95, 400.0), speedup=1.0, faults=faults, seed=r) as emu:
            host, port = emu.endpoints["uav1"]
            res = upload_mission(f"udpout:{host}:{port}", mission, backend=backend, timeout_s=120.0)  # type: ignore[arg-type]
            if res.verified:
                times.append(res.elapsed_s)
            else:
                failures += 1
    return times, failures


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    mission = hundred_items()
    assert len(mission.items) == 100
    rows = []
    for backend in ("pymavlink", "mavsdk"):
        for loss in (0.0, 0.2):
            times, failures = run(backend, loss, args.repeats, mission)
            rows.append((backend, loss, times, failures))
    base = statistics.median(rows[0][2])
    table = Table("backend", "loss both ways", "median s (upload+verify)", "min s", "max s", "failed", "ratio vs pymavlink clean")
    for backend, loss, times, failures in rows:
        med = statistics.median(times) if times else float("nan")
        table.add_row(
            backend, f"{loss:.0%}", f"{med:.2f}", f"{min(times):.2f}" if times else "-",
            f"{max(times):.2f}" if times else "-", f"{failures}/{args.repeats}", f"{med / base:.2f}",
        )
    Console().print(f"100-item mission, {args.repeats} uploads per row, emulator on loopback")
    Console().print(table)


if __name__ == "__main__":
    main()
