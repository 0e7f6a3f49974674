"""One in-flight switch flown on the emulator's airframe and guidance, without sockets or wall clock.

The live trials (:mod:`.trial`) fly whole operations over MAVLink at a speed-up, so what a switch
does to the releases after it is mixed there with the machine's load (a late upload, a stale
position). This flies the same decisions — the start one lead ahead on the old route
(:func:`~.switch.start_and_committed`), the repair replan (:func:`~.replan.replan`), the new mission
built for the vehicle, replaced in flight and made current at :func:`~.switch.first_item` — on
``sim.flight.Flight`` step by step, so a switch is reproducible from a seed and the new mission
takes effect exactly ``late_s`` after the new route's start. ``bench/first_turn.py`` and
``tests/operation/test_first_turn.py`` use it to measure the first turn of a replanned route.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from gcs_planner.geodesy import geodetic_to_local
from gcs_planner.mission import Mission, MissionOptions, build_mission
from gcs_planner.operation.replan import ReplanOptions, ReplanResult, ResidualInput, UavStart, replan
from gcs_planner.operation.state import ActiveRoute
from gcs_planner.operation.switch import first_item, start_and_committed
from gcs_planner.plan import Plan
from gcs_planner.trajectory import RouteResult


@dataclass(frozen=True)
class SwitchFlight:
    """What one switch gave: the new route, each of its releases' true miss, and the flown path's offset.

    ``cross_track_m`` is (seconds since the switch, distance from the new route's nominal path) each second.
    """

    route: RouteResult
    releases: tuple[tuple[str, float], ...]  # (site, true distance of the release from it, m)
    eps_m: float
    cross_track_m: np.ndarray

    @property
    def beyond_eps(self) -> int:
        """Releases farther than ε from their site (a site never released counts)."""
        return sum(1 for _, miss in self.releases if not miss <= self.eps_m)

    def worst_cross_track_m(self, within_s: float = math.inf) -> float:
        """The largest offset from the new path in the first ``within_s`` seconds after the switch."""
        xt = self.cross_track_m
        sel = xt[xt[:, 0] <= within_s, 1] if xt.size else xt
        return float(sel.max()) if sel.size else math.nan


def _sim_items(mission: Mission) -> list[Any]:
    from sim.mission import MissionItem

    return [MissionItem.copy_of(it) for it in mission.items]


class _Flyer:
    """The emulated vehicle of one UAV of a plan, stepped through its gusts."""

    def __init__(self, plan: Plan, uav_id: str, seed: int, gusts: bool, step_s: float):
        from sim import NavigationConfig, setup_from_scenario
        from sim.flight import Flight
        from sim.wind import GustProcess

        setup = setup_from_scenario(plan.scenario)
        cfg = next(v for v in setup.vehicles if v.id == uav_id)
        rng = np.random.default_rng(seed)
        self.flight = Flight(cfg, setup.origin, NavigationConfig("gnss"), setup.wind.mean_m_s, rng)
        self.step_s = step_s
        self._gusts = GustProcess(setup.wind, step_s, rng) if gusts else None
        self._mean = setup.wind.mean_m_s
        self._winds = np.empty((0, 2))

    def step(self) -> None:
        if not len(self._winds):
            self._winds = (self._gusts.winds(2000) if self._gusts is not None
                           else np.tile(np.asarray(self._mean, float), (2000, 1)))
        w, self._winds = self._winds[0], self._winds[1:]
        self.flight.step(self.step_s, float(w[0]), float(w[1]))

    def mission_s(self) -> float:
        start = self.flight.mission_start_s
        return -math.inf if start is None else self.flight.time_s - start

    def fly_until(self, mission_s: float, limit_s: float = 3600.0) -> None:
        while self.mission_s() < mission_s and self.flight.time_s < limit_s:
            self.step()


def _replan_ahead(plan: Plan, uav_id: str, flyer: _Flyer, old: Mission, orphans: Sequence[str], lead_s: float,
                  options: ReplanOptions) -> tuple[float, ReplanResult]:
    """The repair replan of ``uav_id`` from one lead ahead on its route, with ``orphans`` to take over."""
    f = flyer.flight
    route = ActiveRoute(plan.vehicle(uav_id).route, origin_vehicle_s=f.time_s - flyer.mission_s())
    route.follow((f.bx, f.by), f.time_s)
    released = {d.waypoint_seq for d in f.log.deliveries}
    route.done = {n.site for n in old.deliveries if n.seq in released}
    tau_start, committed = start_and_committed(route, route.open_sites(), lead_s, after_s=1.6)
    x, y, v, h = route.state_at(tau_start)
    problem = plan.problem()
    veh = problem.vehicle(uav_id)
    capacity = {k: n - sum(1 for s in (*route.done, *committed) if problem.site(s).demand_type == k)
                for k, n in veh.capacity}
    rest = tuple(s for s in route.open_sites() if s not in committed)
    start = UavStart(uav_id, (x, y), v, h, capacity, veh.max_duration_s - tau_start)
    inp = ResidualInput(problem, {uav_id: start}, (*rest, *orphans), problem.required_demand)
    return tau_start, replan(inp, {uav_id: rest}, options)


def fly_switch(plan: Plan, uav_id: str, *, orphans: Sequence[str], trigger_s: float, lead_s: float = 12.0,
               late_s: float = 0.0, options: ReplanOptions = ReplanOptions(), seed: int = 0, gusts: bool = True,
               step_s: float = 0.05) -> SwitchFlight:
    """Fly ``uav_id``'s mission, replan at ``trigger_s`` mission seconds with ``orphans`` added, switch, fly on.

    The new route starts ``lead_s`` ahead on the old one (past the sites committed to it); its
    mission (the scenario's autopilot flavour) is stored in flight ``late_s`` seconds after that
    start (< 0: before it) and made current at the item :func:`~.switch.first_item` picks from the
    vehicle's position then. GNSS navigation; the scenario's wind with its gusts (``gusts=False``:
    the mean alone). Raises :class:`ValueError` when the replan finds no plan.
    """
    flyer = _Flyer(plan, uav_id, seed, gusts, step_s)
    old = build_mission(plan, uav_id, MissionOptions())
    f = flyer.flight
    f.load_mission(_sim_items(old))
    f.arm()
    f.set_mode("AUTO")
    flyer.fly_until(trigger_s)
    tau_start, res = _replan_ahead(plan, uav_id, flyer, old, orphans, lead_s, options)
    if res.plan is None or not res.plan.ok:
        raise ValueError(f"the replan of {uav_id} at {trigger_s} s found no plan: {res.reason}")
    new_plan = replace(res.plan, scenario=plan.scenario)
    route = new_plan.vehicle(uav_id).route
    mission = build_mission(new_plan, uav_id, MissionOptions())
    flyer.fly_until(tau_start + late_s)
    f.replace_mission_in_flight(_sim_items(mission))
    origin = f.time_s - flyer.mission_s() + tau_start
    on_route = ActiveRoute(route, origin_vehicle_s=origin).follow((f.bx, f.by), f.time_s) if late_s >= 0 else late_s
    origin3 = plan.problem().origin

    def local(lat_deg: float, lon_deg: float) -> tuple[float, float]:
        east, north = geodetic_to_local(lat_deg, lon_deg, origin3)
        return float(east), float(north)

    f.set_current(first_item(mission, route, (), on_route, local))
    return _fly_on(flyer, mission, route, plan)


def _fly_on(flyer: _Flyer, mission: Mission, route: RouteResult, plan: Plan) -> SwitchFlight:
    """The rest of the flight on the new mission: releases and the offset from the new path."""
    f = flyer.flight
    t_switch, n_before = f.time_s, len(f.log.deliveries)
    tr = route.trajectory
    assert tr is not None
    rx, ry = np.asarray(tr.x_m, float), np.asarray(tr.y_m, float)
    offsets = []
    per_s = max(1, round(1.0 / flyer.step_s))
    steps = 0
    while not f.mission_complete and f.time_s - t_switch < 3.0 * route.total_time_s + 60.0:
        flyer.step()
        steps += 1
        if steps % per_s == 0:
            offsets.append((f.time_s - t_switch, float(np.min(np.hypot(rx - f.x, ry - f.y)))))
    problem = plan.problem()
    by_seq = {d.waypoint_seq: d for d in f.log.deliveries[n_before:]}
    releases = []
    for note in mission.deliveries:
        d = by_seq.get(note.seq)
        releases.append((note.site, math.dist(d.true_xy_m, problem.site(note.site).xy_m) if d is not None else math.inf))
    eps = problem.vehicle(mission.vehicle_id).delivery_radius_m
    return SwitchFlight(route, tuple(releases), eps, np.asarray(offsets, float).reshape(-1, 2))
