"""Fingerprint the lower level's outputs, to show that a refactor changes nothing.

    python bench/route_fingerprint.py --out before.json            # on the old code
    python bench/route_fingerprint.py --out after.json --against before.json

Plans a fixed set of routes — the paper's 5-site figures (deterministic, robust, refined, terminal
state, K = 6), the 12-site sequences, the paper-flat baseline, the independent margin with a binding
and an impossible step bound, a time limit, an iteration cap, an empty route — and ``--random N``
random routes (seed 0), and writes every result as JSON without wall times: statuses, reasons, IPOPT
iterations and starts, totals and the whole sampled trajectory. ``--against`` names every route
whose record differs in any field (bit for bit), and exits 1 if one does.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

from gcs_planner.model import Problem, problem_from_scenario
from gcs_planner.scenario import load_scenario
from gcs_planner.trajectory import TrajectoryOptions, plan_route

sys.path.insert(0, str(Path(__file__).resolve().parent))
from route_instances import TABLE_WIND, random_route_problems, route_of  # noqa: E402

FIVE = ["1", "2", "3", "4", "5"]
WIND = TABLE_WIND


def _record(pb: Problem, uav: str, seq: list[str], opts: TrajectoryOptions) -> dict:
    d = plan_route(pb, uav, seq, opts).to_dict(include_trajectory=True)
    d["solver"].pop("wall_time_s")
    d["solver"].pop("total_wall_time_s")
    return d


def _cases() -> list[tuple[str, Problem, str, list[str], TrajectoryOptions]]:
    five = problem_from_scenario(load_scenario("paper-single-uav-5-sites"))
    state = dataclasses.replace(five, terminal="state", _site_index={})
    det12 = problem_from_scenario(load_scenario("paper-two-uav-12-sites-deterministic"))
    rob12 = problem_from_scenario(load_scenario("paper-two-uav-12-sites"))
    ind = {"margin_method": "independent"}
    T = TrajectoryOptions
    return [
        ("5 det", five, "uav1", FIVE, T(deterministic=True)),
        ("5 robust", five, "uav1", FIVE, T()),
        ("5 refined", five, "uav1", FIVE, T(refine=True)),
        ("5 det state", state, "uav1", FIVE, T(deterministic=True)),
        ("5 robust K=6", five, "uav1", FIVE, T(K=6)),
        ("5 flat", five, "uav1", FIVE, T(transcription="paper-flat")),
        ("5 flat refined", five, "uav1", FIVE, T(transcription="paper-flat", refine=True)),
        ("5 independent 4 s", five, "uav1", FIVE, T(**ind, margin_options=(("step_s", 4.0),))),
        ("5 independent 2 s K=4", five, "uav1", FIVE, T(K=4, **ind, margin_options=(("step_s", 2.0),))),
        ("5 iteration cap", five, "uav1", FIVE, T(ipopt_max_iter=3)),
        ("empty", five, "uav1", [], T()),
        ("12 robust uav1", rob12, "uav1", ["1", "2", "9", "10", "5", "6"], T()),
        ("12 det uav2", det12, "uav2", ["7", "8", "3", "4", "5", "12"], T(deterministic=True)),
        ("12 flat uav2", rob12, "uav2", ["7", "8", "3", "4", "11", "12"], T(transcription="paper-flat")),
    ]


def _random_cases(n: int) -> list[tuple[str, Problem, str, list[str], TrajectoryOptions]]:
    return [(f"random {i}", pb, "uav1", route_of(pb), TrajectoryOptions()) for i, pb in enumerate(random_route_problems(n, 0))]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True, help="write the fingerprint (JSON) here")
    ap.add_argument("--against", help="a fingerprint to compare with, field by field")
    ap.add_argument("--random", type=int, default=8, help="random routes besides the fixed ones")
    args = ap.parse_args()
    records = {
        name: _record(pb, uav, seq, opts)
        for name, pb, uav, seq, opts in _cases() + _random_cases(args.random)
    }
    with open(args.out, "w", encoding="utf-8") as fh:
        json.dump(records, fh)
    for name, r in records.items():
        total = "—" if r["total_time_s"] is None else f"{r['total_time_s']:.4f} s"
        print(f"{name:24} {r['status']:20} {total:>14}  iterations {r['solver']['iterations']}")
    if args.against:
        with open(args.against, encoding="utf-8") as fh:
            base = json.load(fh)
        differ = [
            f"{name}: {', '.join(k for k in base[name] if base[name][k] != records.get(name, {}).get(k))}"
            for name in base
            if base[name] != records.get(name)
        ]
        print(f"{len(base) - len(differ)} of {len(base)} routes identical to {args.against}")
        for line in differ:
            print(f"  differs: {line}")
        sys.exit(1 if differ else 0)


if __name__ == "__main__":
    main()
