"""Lower-level benchmark: paper figures, the K study, wall time against a rebuild-every-call baseline,
convergence on random routes, and our unicycle transcription side by side with the paper's flat one.

    python bench/trajectory.py [--repeats 15] [--random 50] [--seed 0] [--only-transcriptions]

Prints tables; wall times are medians over the repeats, the baseline (the same transcription with its
NLP rebuilt on every call, i.e. no per-process cache) is measured in the same run.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import statistics
import sys
import time
from pathlib import Path

from rich.console import Console
from rich.table import Table

from gcs_planner.model import Disturbance, Problem, problem_from_scenario
from gcs_planner.scenario import load_scenario
from gcs_planner.trajectory import DEFAULT_K, TrajectoryOptions, _nlp, check_route, limit_excess, plan_route

sys.path.insert(0, str(Path(__file__).resolve().parent))
from route_instances import random_route_problems, route_of  # noqa: E402

console = Console()
wide = Console(width=220)  # the side-by-side tables have many columns
FIVE = ["1", "2", "3", "4", "5"]


def _timed(fn, repeats: int) -> tuple[float, object]:
    times, last = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        last = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), last


def paper_figures() -> None:
    five = problem_from_scenario(load_scenario("paper-single-uav-5-sites"))
    calm = dataclasses.replace(five, disturbance=Disturbance.calm(), _site_index={})
    state = dataclasses.replace(five, terminal="state", _site_index={})
    t = Table("case", "total s", "paper s", "Δ %", title=f"paper figures (K = {DEFAULT_K})")
    rows = [
        ("5 sites deterministic (mean wind kept)", five, FIVE, TrajectoryOptions(deterministic=True), 239.87),
        ("5 sites deterministic, calm (μ = 0)", calm, FIVE, TrajectoryOptions(deterministic=True), 239.87),
        ("5 sites robust single pass", five, FIVE, TrajectoryOptions(), 244.71),
        ("5 sites robust refined (§4.3)", five, FIVE, TrajectoryOptions(refine=True), 243.71),
        ("5 sites deterministic, terminal state", state, FIVE, TrajectoryOptions(deterministic=True), 239.87),
    ]
    det12 = problem_from_scenario(load_scenario("paper-two-uav-12-sites-deterministic"))
    rob12 = problem_from_scenario(load_scenario("paper-two-uav-12-sites"))
    for uav, seq, paper in [
        ("uav1", "1,2,9,10,11,6", 66.07),
        ("uav2", "7,8,3,4,5,12", 66.07),
        ("uav1", "1,2,3,4,5,6", 94.03),
        ("uav2", "7,8,9,10,11,12", 100.63),
    ]:
        rows.append(
            (
                f"12 sites det. {uav} {seq}",
                det12,
                (uav, seq.split(",")),
                TrajectoryOptions(deterministic=True),
                paper,
            )
        )
    for uav, seq, paper in [("uav1", "1,2,9,10,5,6", 75.63), ("uav2", "7,8,3,4,11,12", 72.65)]:
        rows.append(
            (f"12 sites robust {uav} {seq}", rob12, (uav, seq.split(",")), TrajectoryOptions(), paper)
        )
    for name, pb, seq, opts, paper in rows:
        uav, s = seq if isinstance(seq, tuple) else ("uav1", seq)
        r = plan_route(pb, uav, s, opts)
        tot = r.total_time_s if r.ok else math.nan
        t.add_row(
            name, f"{tot:.2f}" if r.ok else r.status.value, f"{paper:.2f}", f"{100 * (tot / paper - 1):+.2f}"
        )
    console.print(t)
    r = plan_route(five, "uav1", FIVE, TrajectoryOptions(refine=True))
    a = Table("site", "T_i s", "γ_i m", "ε−γ_i m", title="5 sites refined: arrivals")
    for x in r.arrivals:
        a.add_row(x.site, f"{x.time_s:.2f}", f"{x.margin_m:.2f}", f"{x.radius_m:.2f}")
    console.print(a)


def k_study() -> None:
    five = problem_from_scenario(load_scenario("paper-single-uav-5-sites"))
    t = Table(
        "K",
        "deterministic s",
        "robust s",
        "Δ robust vs previous K %",
        "robust wall s",
        title="K study (5 sites)",
    )
    prev = None
    for k in (4, 6, 8, 10, 12, 16, 20, 24, 32, 40):
        d = plan_route(five, "uav1", FIVE, TrajectoryOptions(deterministic=True, K=k))
        wall, r = _timed(lambda k=k: plan_route(five, "uav1", FIVE, TrajectoryOptions(K=k)), 3)
        change = "" if prev is None else f"{100 * (r.total_time_s / prev - 1):+.3f}"
        t.add_row(str(k), f"{d.total_time_s:.3f}", f"{r.total_time_s:.3f}", change, f"{wall:.3f}")
        prev = r.total_time_s
    console.print(t)


def speed(repeats: int) -> None:
    five = problem_from_scenario(load_scenario("paper-single-uav-5-sites"))
    rob12 = problem_from_scenario(load_scenario("paper-two-uav-12-sites"))
    cases = [
        ("5 sites robust (both stages)", five, "uav1", FIVE, TrajectoryOptions()),
        ("5 sites robust refined", five, "uav1", FIVE, TrajectoryOptions(refine=True)),
        (
            "12-site template, uav1 6-site leg, robust",
            rob12,
            "uav1",
            ["1", "2", "9", "10", "5", "6"],
            TrajectoryOptions(),
        ),
    ]
    t = Table(
        "case",
        "median s (cached NLP)",
        "median s (rebuilt each call)",
        "ratio",
        "IPOPT iterations",
        title=f"wall time, median of {repeats}",
    )
    for name, pb, uav, seq, opts in cases:
        plan_route(pb, uav, seq, opts)  # build once
        fast, r = _timed(lambda pb=pb, uav=uav, seq=seq, opts=opts: plan_route(pb, uav, seq, opts), repeats)

        def rebuilt(pb=pb, uav=uav, seq=seq, opts=opts):
            _nlp.SOLVERS.clear()
            return plan_route(pb, uav, seq, opts)

        slow, _ = _timed(rebuilt, max(3, repeats // 3))
        t.add_row(name, f"{fast:.3f}", f"{slow:.3f}", f"{slow / fast:.1f}×", str(list(r.solver.iterations)))
    console.print(t)


def random_routes(n: int, seed: int) -> None:
    fails, starts, walls, worst = [], [], [], []
    for i, pb in enumerate(random_route_problems(n, seed)):
        m = len(pb.sites)
        t0 = time.perf_counter()
        r = plan_route(pb, "uav1", route_of(pb), TrajectoryOptions())
        walls.append(time.perf_counter() - t0)
        starts.append(r.solver.starts)
        if not r.ok or check_route(pb, "uav1", r):
            fails.append((i, m, pb.terminal, r.status.value, r.reason[:120]))
        else:
            worst.append(max(r.solver.iterations))
    t = Table(
        "routes",
        "failures",
        "median wall s",
        "max wall s",
        "starts > 2 (needed a second start)",
        "max IPOPT iter",
        title=f"random routes (seed {seed}, 2–6 sites, both terminals, calm or Table 4/3 wind)",
    )
    t.add_row(
        str(n),
        str(len(fails)),
        f"{statistics.median(walls):.3f}",
        f"{max(walls):.3f}",
        str(sum(s > 2 for s in starts)),
        str(max(worst) if worst else "-"),
    )
    console.print(t)
    for f in fails:
        console.print(f"  failure: {f}")


def _paper_routes() -> list[tuple[str, Problem, str, list[str], bool]]:
    five = problem_from_scenario(load_scenario("paper-single-uav-5-sites"))
    det12 = problem_from_scenario(load_scenario("paper-two-uav-12-sites-deterministic"))
    rob12 = problem_from_scenario(load_scenario("paper-two-uav-12-sites"))
    return [
        ("5 sites det.", five, "uav1", FIVE, True),
        ("5 sites robust", five, "uav1", FIVE, False),
        ("12 det. uav1 1,2,9,10,11,6", det12, "uav1", ["1", "2", "9", "10", "11", "6"], True),
        ("12 det. uav2 7,8,3,4,5,12", det12, "uav2", ["7", "8", "3", "4", "5", "12"], True),
        ("12 robust uav1 1,2,9,10,5,6", rob12, "uav1", ["1", "2", "9", "10", "5", "6"], False),
        ("12 robust uav2 7,8,3,4,11,12", rob12, "uav2", ["7", "8", "3", "4", "11", "12"], False),
    ]


def _pct(x: float) -> str:
    return f"{100 * x:.1f}"


def transcriptions(repeats: int) -> None:
    """Unicycle (ours) vs paper-flat on the paper's routes: time, between-node excess, wall time."""
    t = Table(
        "route",
        "unicycle s",
        "paper-flat s",
        "flat/uni",
        "flat turn-rate excess %",
        "flat min-speed dip %",
        "flat tangential excess %",
        "uni wall s",
        "flat wall s",
        "wall flat/uni",
        "IPOPT iter uni | flat",
        title=f"transcriptions side by side (K = {DEFAULT_K}; wall = median of {repeats}, same run)",
    )
    for name, pb, uav, seq, det in _paper_routes():
        cells = {}
        for tr in ("unicycle", "paper-flat"):
            opts = TrajectoryOptions(deterministic=det, transcription=tr)
            plan_route(pb, uav, seq, opts)  # build the NLP once
            wall, r = _timed(
                lambda pb=pb, uav=uav, seq=seq, opts=opts: plan_route(pb, uav, seq, opts), repeats
            )
            cells[tr] = (r, wall)
        (u, uw), (f, fw) = cells["unicycle"], cells["paper-flat"]
        ex = limit_excess(pb, uav, f)
        t.add_row(
            name,
            f"{u.total_time_s:.2f}" if u.ok else u.status.value,
            f"{f.total_time_s:.2f}" if f.ok else f.status.value,
            f"{f.total_time_s / u.total_time_s:.4f}",
            _pct(ex["turn_rate"]),
            _pct(ex["min_speed"]),
            _pct(ex["tangential_accel"]),
            f"{uw:.3f}",
            f"{fw:.3f}",
            f"{fw / uw:.1f}×",
            f"{list(u.solver.iterations)} | {list(f.solver.iterations)}",
        )
    wide.print(t)


def transcription_k_study() -> None:
    five = problem_from_scenario(load_scenario("paper-single-uav-5-sites"))
    t = Table(
        "K",
        "uni det. s",
        "flat det. s",
        "uni robust s",
        "flat robust s",
        "flat/uni robust",
        "flat turn-rate excess %",
        "flat min-speed dip %",
        "flat tangential excess %",
        "flat robust wall s",
        title="K study, both transcriptions (5 sites, paper: 239.87 det., 244.71 robust)",
    )
    for k in (4, 6, 8, 12, 16, 24, 32):
        row = {}
        for tr in ("unicycle", "paper-flat"):
            d = plan_route(five, "uav1", FIVE, TrajectoryOptions(deterministic=True, K=k, transcription=tr))
            wall, r = _timed(
                lambda k=k, tr=tr: plan_route(five, "uav1", FIVE, TrajectoryOptions(K=k, transcription=tr)), 3
            )
            row[tr] = (d, r, wall)
        (ud, ur, _), (fd, fr, fw) = row["unicycle"], row["paper-flat"]
        ex = limit_excess(five, "uav1", fr)
        t.add_row(
            str(k),
            f"{ud.total_time_s:.3f}",
            f"{fd.total_time_s:.3f}" if fd.ok else fd.status.value,
            f"{ur.total_time_s:.3f}",
            f"{fr.total_time_s:.3f}" if fr.ok else fr.status.value,
            f"{fr.total_time_s / ur.total_time_s:.4f}",
            _pct(ex["turn_rate"]),
            _pct(ex["min_speed"]),
            _pct(ex["tangential_accel"]),
            f"{fw:.3f}",
        )
    wide.print(t)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument("--random", type=int, default=50)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--skip-k-study", action="store_true")
    ap.add_argument("--only-transcriptions", action="store_true", help="only the side-by-side tables")
    args = ap.parse_args()
    if args.only_transcriptions:
        transcriptions(args.repeats)
        transcription_k_study()
        return
    paper_figures()
    if not args.skip_k_study:
        k_study()
    speed(args.repeats)
    random_routes(args.random, args.seed)
    transcriptions(args.repeats)
    if not args.skip_k_study:
        transcription_k_study()


if __name__ == "__main__":
    main()
