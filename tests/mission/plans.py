"""Plans for mission tests, built from hand-made routes (test data, not planner output).

The route flies straight legs at a chosen airspeed through points offset from each site by a known
distance, so the nominal arrival point and ε − γ_i are known exactly.
"""

from __future__ import annotations

import math

import numpy as np

from gcs_planner.model import problem_from_scenario
from gcs_planner.plan import Plan, PlanStatus, VehiclePlan
from gcs_planner.scenario import Scenario, load_scenario
from gcs_planner.trajectory.result import Arrival, RouteResult, RouteStatus, StepGrid, Trajectory


def straight_route(
    scenario: Scenario,
    vehicle_id: str,
    sequence: tuple[str, ...],
    *,
    speeds_m_s: tuple[float, ...] | None = None,
    offset_m: float = 10.0,
    dt_s: float = 1.0,
    fallback_site: str | None = None,
) -> RouteResult:
    pb = problem_from_scenario(scenario)
    veh = pb.vehicle(vehicle_id)
    eps = veh.delivery_radius_m
    tr_sigma = float(np.trace(pb.disturbance.sigma))
    start = np.array(veh.start_xy_m, float)
    targets = []
    for sid in sequence:
        site = np.array(pb.site(sid).xy_m, float)
        # approach point: offset_m short of the site along the leg's direction
        prev = targets[-1] if targets else start
        d = site - prev
        targets.append(site - offset_m * d / np.linalg.norm(d))
    points = [start, *targets, start]
    speeds = speeds_m_s or tuple([25.0] * (len(points) - 1))
    ts, xs, ys, vs = [0.0], [start[0]], [start[1]], [speeds[0]]
    arrivals = []
    t = 0.0
    for leg, (p0, p1) in enumerate(zip(points[:-1], points[1:], strict=True)):
        length = float(np.linalg.norm(p1 - p0))
        dur = length / speeds[leg]
        n = max(2, int(math.ceil(dur / dt_s)))
        for k in range(1, n + 1):
            f = k / n
            p = p0 + f * (p1 - p0)
            ts.append(t + f * dur)
            xs.append(p[0])
            ys.append(p[1])
            vs.append(speeds[leg])
        t += dur
        if leg < len(sequence):
            sid = sequence[leg]
            gamma = math.sqrt(t * tr_sigma / pb.delta) if tr_sigma > 0 else 0.0
            radius = eps - gamma
            fb = sid == fallback_site
            if fb:
                radius = 0.5 * eps
            arrivals.append(
                Arrival(
                    site=sid,
                    time_s=t,
                    margin_m=gamma,
                    distance_m=offset_m,
                    radius_m=radius,
                    nominal_xy_m=(float(p1[0]), float(p1[1])),
                    fallback=fb,
                    fallback_reason="ε − γ < 0 at this site; capped at 0.5ε" if fb else "",
                )
            )
    t_arr = np.array(ts)
    v = np.array(vs)
    heading = np.arctan2(np.gradient(np.array(ys)), np.gradient(np.array(xs)))
    traj = Trajectory(
        t_s=t_arr,
        x_m=np.array(xs),
        y_m=np.array(ys),
        vx_m_s=v * np.cos(heading),
        vy_m_s=v * np.sin(heading),
        ax_m_s2=np.zeros_like(t_arr),
        ay_m_s2=np.zeros_like(t_arr),
        speed_m_s=v,
        tangential_accel_m_s2=np.zeros_like(t_arr),
        turn_rate_rad_s=np.zeros_like(t_arr),
    )
    arrival_nodes = tuple(int(np.argmin(np.abs(t_arr - a.time_s))) for a in arrivals)
    return RouteResult(
        status=RouteStatus.FALLBACK_USED if fallback_site else RouteStatus.OPTIMAL,
        reason="",
        vehicle_id=vehicle_id,
        sequence=tuple(sequence),
        total_time_s=t,
        arrivals=tuple(arrivals),
        trajectory=traj,
        steps=StepGrid(t_arr, arrival_nodes),
    )


def make_plan(
    template: str = "paper-single-uav-5-sites",
    *,
    autopilot: str | None = None,
    sequences: dict[str, tuple[str, ...]] | None = None,
    **route_kw,
) -> Plan:
    sc = load_scenario(template)
    if autopilot is not None:
        data = sc.model_dump(mode="json")
        for v in data["fleet"]:
            v["autopilot"] = autopilot
        sc = Scenario.model_validate(data)
    if sequences is None:
        sequences = {sc.fleet[0].id: tuple(s.id for s in sc.sites)}
    vehicles = []
    for vid, seq in sequences.items():
        route = straight_route(sc, vid, seq, **route_kw)
        sysid = next(v.system_id for v in sc.fleet if v.id == vid)
        vehicles.append(VehiclePlan(vid, sysid, route))
    makespan = max(v.route.total_time_s for v in vehicles)
    return Plan(
        status=PlanStatus.FEASIBLE,
        reason="",
        makespan_s=makespan,
        demand_fulfilled=float(sum(len(s) for s in sequences.values())),
        demand_required=0.0,
        vehicles=tuple(vehicles),
        scenario=sc.model_dump(mode="json"),
    )
