"""One emulated flight of an operation under scheduled events, closed loop or static: the demo's and the bench's unit.

``live_trial`` starts fresh emulated vehicles (sim/) for a plan, schedules the events (a UAV lost, three
urgent sites, a wind shift), runs an :class:`~gcs_planner.operation.Operation` with replanning on
(closed loop) or off (static: the same telemetry and judging, the plan flown as it is), and returns
the record ``gcs-plan demo --live --json`` prints per mode. The wind shift is found by the operation's
own wind trigger from its vehicles' telemetry, not told (``TrialEvents.wind_from``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

from gcs_planner.errors import InputError
from gcs_planner.model import Disturbance, Site
from gcs_planner.operation.live import Operation, OperationOptions, VehicleLink
from gcs_planner.operation.replan import ReplanOptions
from gcs_planner.plan import Plan
from gcs_planner.wind.live import WindWatchOptions

EVENTS: tuple[str, ...] = ("uav-loss", "new-sites", "wind-shift")
# position telemetry per vehicle second in the emulated trials (at any speed-up)
TELEMETRY_VEHICLE_HZ = 2.0


@dataclass(frozen=True)
class TrialEvents:
    """What happens during a flight (mission seconds). The defaults are the issue's: loss at 30 s, sites and wind at 20 s."""

    kinds: tuple[str, ...] = ("uav-loss",)
    loss_at_s: float = 30.0
    lost_uav: str | None = None  # None: the plan's last UAV
    sites_at_s: float = 20.0
    wind_at_s: float = 20.0
    wind_mean_m_s: tuple[float, float] = (3.0, -2.0)
    wind_from: Literal["estimate", "operator"] = "estimate"  # who tells the operation of the shift

    def __post_init__(self) -> None:
        bad = [k for k in self.kinds if k not in EVENTS]
        if bad:
            raise InputError(f"unknown event(s) {', '.join(bad)}; choose from {', '.join(EVENTS)}")
        if self.wind_from not in ("estimate", "operator"):
            raise InputError(f"wind_from must be estimate or operator, got {self.wind_from!r}")


def urgent_sites(plan: Plan, n: int = 3) -> list[Site]:
    """``n`` new sites among the plan's (about the centroid, spread over its extent), of its first demand type."""
    sites = plan.problem().sites
    cx = sum(s.xy_m[0] for s in sites) / len(sites)
    cy = sum(s.xy_m[1] for s in sites) / len(sites)
    r = 0.25 * max(max(abs(s.xy_m[0] - cx), abs(s.xy_m[1] - cy)) for s in sites)
    return [
        Site(f"urgent{i + 1}", (cx + r * math.cos(2 * math.pi * i / n), cy + r * math.sin(2 * math.pi * i / n)),
             sites[0].demand_type, max(s.value for s in sites))
        for i in range(n)
    ]


def fly_trial(
    plan: Plan, events: TrialEvents, *, seed: int, closed_loop: bool, speedup: float = 8.0,
    navigation: str = "gnss", lost_after_s: float = 3.0, budget_s: float = 5.0, wind: WindWatchOptions | None = None,
    start_turn_reserve: float | None = None,
) -> Operation:
    """Fly once on fresh emulated vehicles; the operation, stopped, with its events and deliveries.

    The wind shift is the emulator's (``ScheduledEvent("wind-shift")``): with ``events.wind_from``
    "estimate" (the default) nobody tells the operation, which learns it from its vehicles'
    telemetry (``wind``, its wind trigger's options); with "operator" it is told at the shift, the
    shifted mean with the planned spread (an oracle to compare the estimate against). The emulator
    streams position telemetry at 2 Hz of vehicle time (a real autopilot's rate is 2–10 Hz), so an
    estimate sees the same number of samples whatever the speed-up. ``start_turn_reserve``: the
    replanner's reserve on each new route's first segment (None: its default; 0: the baseline).
    """
    from sim import Emulator, NavigationConfig, Rates, ScheduledEvent, setup_from_scenario

    lost = events.lost_uav or plan.vehicles[-1].vehicle_id
    scheduled = []
    if "uav-loss" in events.kinds:
        scheduled.append(ScheduledEvent("uav-loss", events.loss_at_s, vehicle_id=lost))
    if "wind-shift" in events.kinds:
        scheduled.append(ScheduledEvent("wind-shift", events.wind_at_s, mean_m_s=events.wind_mean_m_s))
    setup = setup_from_scenario(plan.scenario)
    options = OperationOptions(lost_after_s=lost_after_s, replanning=closed_loop, navigation=navigation,  # type: ignore[arg-type]
                               replan=_replan_options(budget_s, start_turn_reserve), wind=wind or WindWatchOptions())
    rates = Rates(position_hz=max(Rates().position_hz, TELEMETRY_VEHICLE_HZ * speedup))
    with Emulator(list(setup.vehicles), wind=setup.wind, origin=setup.origin, speedup=speedup, seed=seed, rates=rates,
                  navigation=NavigationConfig(mode=navigation), events=scheduled) as emu:  # type: ignore[arg-type]
        links = [VehicleLink(u, f"udpout:{h}:{p}", emu.vehicle(u).config.system_id) for u, (h, p) in emu.endpoints.items()]
        op = Operation(plan, links, options)
        op.start()
        try:
            _drive(op, plan, events, speedup)
        finally:
            op.stop()
    return op


def _replan_options(budget_s: float, start_turn_reserve: float | None) -> ReplanOptions:
    if start_turn_reserve is None:
        return ReplanOptions(budget_s=budget_s)
    return ReplanOptions(budget_s=budget_s, start_turn_reserve=start_turn_reserve)


def trial_record(op: Operation) -> dict[str, Any]:
    """``{"deliveries", "replans", "makespan_s", "sites_total"}`` of a flown operation (the demo's per-mode record)."""
    snap = op.snapshot()
    return {
        "deliveries": [{"site_id": d.site_id, "uav_id": d.uav_id, "within_eps": d.within_eps, "miss_m": d.miss_m}
                       for d in op.deliveries],
        "replans": [{"reason": r["reason"], "latency_s": r["latency_s"], "makespan_before_s": r["makespan_before_s"],
                     "makespan_after_s": r["makespan_after_s"]} for r in op.replans if r["status"] == "REPLANNED"],
        "makespan_s": snap["makespan_s"],
        "sites_total": snap["sites_total"],
    }


def live_trial(
    plan: Plan, events: TrialEvents, *, seed: int, closed_loop: bool, speedup: float = 8.0,
    navigation: str = "gnss", lost_after_s: float = 3.0, budget_s: float = 5.0, wind: WindWatchOptions | None = None,
) -> dict[str, Any]:
    """Fly once; ``{"deliveries", "replans", "makespan_s", "sites_total"}`` (sites added by an event count)."""
    return trial_record(fly_trial(plan, events, seed=seed, closed_loop=closed_loop, speedup=speedup, navigation=navigation,
                                  lost_after_s=lost_after_s, budget_s=budget_s, wind=wind))


def _drive(op: Operation, plan: Plan, events: TrialEvents, speedup: float) -> None:
    """Feed the operator's events at their times and wait for the end (bounded)."""
    longest_s = max(v.route.total_time_s for v in plan.vehicles if v.route.ok)
    wall_limit_s = 5.0 * longest_s / speedup + 60.0
    sites_due = "new-sites" in events.kinds
    wind_due = "wind-shift" in events.kinds and events.wind_from == "operator"
    waited = 0.0
    while waited < wall_limit_s:
        if sites_due and op.time_s >= events.sites_at_s:
            for s in urgent_sites(plan):
                op.add_site(s)
            sites_due = False
        if wind_due and op.time_s >= events.wind_at_s:
            # the oracle: the operator is told of the shift as it happens
            d = op.problem.disturbance
            shift = (events.wind_mean_m_s[0] - d.mean_m_s[0], events.wind_mean_m_s[1] - d.mean_m_s[1])
            op.set_wind(Disturbance(
                events.wind_mean_m_s, d.covariance_m2_s,
                (d.support_lo_m_s[0] + shift[0], d.support_lo_m_s[1] + shift[1]),
                (d.support_hi_m_s[0] + shift[0], d.support_hi_m_s[1] + shift[1]), d.correlation_time_s,
            ), reason=f"the mean wind shifted to {events.wind_mean_m_s} m/s")
            wind_due = False
        if op.wait(0.2):
            return
        waited += 0.2


def live_demo(plan: Plan, events: TrialEvents, *, flights: int, seed: int = 0, compare_static: bool = True,
              speedup: float = 8.0, navigation: str = "gnss") -> dict[str, Any]:
    """``{"flights": [{"seed", "closed_loop": {…}, "static": {…}}]}`` (static only with ``compare_static``)."""
    out: list[dict[str, Any]] = []
    for i in range(flights):
        s = seed + i
        rec: dict[str, Any] = {"seed": s,
                               "closed_loop": live_trial(plan, events, seed=s, closed_loop=True, speedup=speedup, navigation=navigation)}
        if compare_static:
            rec["static"] = live_trial(plan, events, seed=s, closed_loop=False, speedup=speedup, navigation=navigation)
        out.append(rec)
    return {"flights": out}
