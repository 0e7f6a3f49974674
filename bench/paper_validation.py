"""The paper's validation numbers side by side with ours, as the Markdown tables of docs/validation.md.

    python bench/paper_validation.py [--samples 100000] [--seed 0] [--step-s 3.5] [--json out.json]

Tables 5/6 (deterministic vs robust under Table 4's sets), Table 9 (robust plan under the twelve
Table 7 sets), Table 11 (moment vs Wasserstein margins), the independent-steps margin against the
moment margin, and the risk–time trade-off for both (gcs_planner.validation.paper computes them).
"""

from __future__ import annotations

import argparse
import json

from gcs_planner.validation.paper import markdown, reproduce


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--samples", type=int, default=100_000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--step-s", type=float, default=3.5, help="step length the independent margin assumes")
    ap.add_argument("--json", default=None, help="also write the raw numbers to this file")
    args = ap.parse_args()
    res = reproduce(args.samples, args.seed, args.step_s)
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(res, fh, indent=1)
    print(markdown(res))


if __name__ == "__main__":
    main()
