"""`gcs-plan demo --live`: the demo's flights as live operations, closed loop beside the static plan."""

from __future__ import annotations

from typing import Any

from rich.markup import escape
from rich.table import Table

from gcs_planner.cli._app import cli_errors, console, print_json, say


def demo_live(
    *, template: str, flights: int, seed: int, budget_s: float, speedup: float, navigation: str, events: str,
    compare_static: bool, as_json: bool,
) -> None:
    """Plan the template, then fly it ``flights`` times under ``events`` (see :mod:`gcs_planner.operation.trial`)."""
    from gcs_planner.demo import DemoOptions, plan_for_demo
    from gcs_planner.operation.trial import TrialEvents, live_demo

    announce = (lambda _msg: None) if as_json else (lambda msg: say(escape(msg)))
    with cli_errors():
        kinds = tuple(k.strip() for k in events.split(",") if k.strip())
        trial_events = TrialEvents(kinds=kinds)
        options = DemoOptions(template=template, flights=flights, seed=seed, budget_s=budget_s, speedup=speedup,
                              navigation=navigation)  # type: ignore[arg-type]
        plan = plan_for_demo(options, deterministic=False, say=announce)
        announce(f"flying {flights} flight(s) as live operations under {', '.join(kinds) or 'no events'} …")
        report = live_demo(plan, trial_events, flights=flights, seed=seed, compare_static=compare_static,
                           speedup=speedup, navigation=navigation)
    if as_json:
        print_json(report)
        return
    console.print(_table(report))


def _table(report: dict[str, Any]) -> Table:
    t = Table(title="live operation: closed loop vs static plan, same wind seeds")
    for col in ("seed", "mode", "within ε", "makespan s", "replans", "latency median s"):
        t.add_column(col)
    for f in report["flights"]:
        for mode in ("closed_loop", "static"):
            if mode not in f:
                continue
            r = f[mode]
            hits = len({d["site_id"] for d in r["deliveries"] if d["within_eps"]})
            lat = sorted(x["latency_s"] for x in r["replans"])
            t.add_row(str(f["seed"]), mode, f"{hits}/{r['sites_total']}", f"{r['makespan_s']:.1f}", str(len(lat)),
                      f"{lat[len(lat) // 2]:.2f}" if lat else "-")
    return t
