"""Upload success and time per back end and loss rate, against a vehicle with real autopilot timings.

Each trial uploads the 5-site test mission (81 items) to a fresh emulated vehicle whose mission
protocol runs with a chosen peer timing (``spec``: mavlink.io's 1.5 s per item, 5 retries, duplicates
ignored, a lost final ACK never repeated; also ``ardupilot``, ``px4``, ``fast``), with the given loss
in both directions on every message type, ACKs included. A trial succeeds when the result is VERIFIED
*and* the vehicle really holds the new mission; a result that says otherwise than the vehicle holds
is counted as a lie. Trials run in parallel threads (each its own vehicle and port), so the times
are per upload, not per row. The machine is shared: absolute times are pessimistic; compare rows
with the clean baseline measured in the same run.

    python bench/upload.py [--trials 20] [--losses 0,0.2,0.3] [--backends pymavlink,mavsdk] [--peer spec]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parents[1] / "tests" / "mission"))

from plans import make_plan  # noqa: E402
from rich.console import Console  # noqa: E402
from rich.table import Table  # noqa: E402

from gcs_planner.link import Timeouts, UploadStatus, upload_mission  # noqa: E402
from gcs_planner.mission import build_mission  # noqa: E402
from sim import Emulator, FaultConfig, LinkFaults, Origin, VehicleConfig  # noqa: E402


def _faults(loss: float, peer: str) -> FaultConfig:
    rule = (LinkFaults(drop_probability=loss),) if loss else ()
    return FaultConfig(to_vehicle=rule, from_vehicle=rule, mission_peer=peer)


def trial(backend: str, loss: float, peer: str, seed: int, timeout_s: float) -> tuple[str, float, bool, str]:
    """(status, seconds, whether the vehicle holds the new mission, reason)."""
    mission = build_mission(make_plan(), "uav1")
    cfg = VehicleConfig("uav1", system_id=1, start_speed_m_s=10.0, airspeed_m_s=(10.0, 50.0), cruise_alt_m=120.0)
    with Emulator([cfg], origin=Origin(34.25, 108.95, 400.0), speedup=1.0, faults=_faults(loss, peer), seed=seed) as emu:
        host, port = emu.endpoints["uav1"]
        t0 = time.monotonic()
        res = upload_mission(
            f"udpout:{host}:{port}", mission, backend=backend,  # type: ignore[arg-type]
            timeouts=Timeouts(overall_s=timeout_s), heartbeat_timeout_s=10.0,
        )
        elapsed = time.monotonic() - t0
        held = [(it["seq"], it["command"], it["x"], it["y"]) for it in emu.vehicle("uav1").mission_items]
        holds_new = held == [(it.seq, it.command, it.x, it.y) for it in mission.items]
    return res.status.value, elapsed, holds_new, res.reason


def row(backend: str, loss: float, peer: str, trials: int, parallel: int, timeout_s: float) -> dict:
    with ThreadPoolExecutor(max_workers=parallel) as pool:
        runs = list(pool.map(lambda s: trial(backend, loss, peer, s, timeout_s), range(trials)))
    ok = [t for st, t, held, _r in runs if st == UploadStatus.VERIFIED.value and held]
    lies = sum(1 for st, _t, held, _r in runs if (st == UploadStatus.VERIFIED.value) != held)
    statuses: dict[str, int] = {}
    for st, _t, _h, reason in runs:
        statuses[st] = statuses.get(st, 0) + 1
        if st != UploadStatus.VERIFIED.value:
            Console(stderr=True, soft_wrap=True).print(f"{backend} {loss:.0%}: {st}: {reason}", markup=False)
    return {"backend": backend, "loss": loss, "verified": len(ok), "trials": trials, "lies": lies,
            "median_s": statistics.median(ok) if ok else float("nan"), "max_s": max(ok) if ok else float("nan"),
            "statuses": statuses}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--trials", type=int, default=20)
    ap.add_argument("--losses", default="0,0.2,0.3")
    ap.add_argument("--backends", default="pymavlink,mavsdk")
    ap.add_argument("--peer", default="spec", choices=("spec", "ardupilot", "px4", "fast"))
    ap.add_argument("--parallel", type=int, default=10)
    ap.add_argument("--timeout", type=float, default=90.0, help="overall seconds per transfer (upload, then read-back)")
    args = ap.parse_args()
    rows = [
        row(b, float(loss), args.peer, args.trials, args.parallel, args.timeout)
        for b in args.backends.split(",") for loss in args.losses.split(",")
    ]
    base = rows[0]["median_s"]
    table = Table("backend", "loss both ways", "verified", "median s", "max s", "ratio vs first row", "wrong status", "statuses")
    for r in rows:
        table.add_row(
            r["backend"], f"{r['loss']:.0%}", f"{r['verified']}/{r['trials']}", f"{r['median_s']:.2f}", f"{r['max_s']:.2f}",
            f"{r['median_s'] / base:.1f}", str(r["lies"]), ", ".join(f"{k} {v}" for k, v in sorted(r["statuses"].items())),
        )
    console = Console()
    console.print(f"5-site mission (81 items), peer timing '{args.peer}', {args.trials} trials per row, {args.parallel} in parallel")
    console.print(table)


if __name__ == "__main__":
    main()
