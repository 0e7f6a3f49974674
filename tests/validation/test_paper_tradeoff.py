"""The reproduction's risk–time trade-off plans its independent-margin routes within that margin's assumption."""

from __future__ import annotations

from gcs_planner.validation.paper import tradeoff


def test_independent_rows_are_flown_on_grids_the_margin_holds_for():
    step_s = 3.5
    rows = tradeoff(samples=200, seed=0, step_s=step_s)
    for row in rows:
        x = row["independent"]
        assert x["status"] in ("OPTIMAL", "FALLBACK_USED"), (row["delta"], x)
        assert x["max_step_s"] <= step_s * (1 + 1e-6), (row["delta"], x)
