"""An independent check of a route: re-fly the sampled trajectory and test every promise it makes.

Nothing here uses the transcription's expressions. Speed and heading are recovered from the sampled
airspeed vector, tangential acceleration and turn rate by finite differences of those, and the
ground track is re-integrated from the start position (Simpson, airspeed + mean wind), so a bound
violated between nodes, a waypoint missed, or a position that does not follow from the velocities all
show up as findings.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gcs_planner.model import Problem, Vehicle
from gcs_planner.trajectory.result import TRAJECTORY_FIELDS, RouteResult, StepGrid, Trajectory


def _bound_findings(
    name: str, values: np.ndarray, times: np.ndarray, lo: float, hi: float, rel_tol: float, unit: str
) -> list[str]:
    span = max(abs(lo), abs(hi), 1e-9)
    out = []
    low = values < lo - rel_tol * max(abs(lo), 1e-3 * span)
    high = values > hi + rel_tol * max(abs(hi), 1e-3 * span)
    for mask, word, bound in ((low, "below", lo), (high, "above", hi)):
        if mask.any():
            idx = np.flatnonzero(mask)
            worst = idx[np.argmax(np.abs(values[idx] - bound))]
            out.append(
                f"{name} {word} its bound {bound:g} {unit} at {idx.size} samples "
                f"(worst {values[worst]:.4g} {unit} at t = {times[worst]:.2f} s)"
            )
    return out


@dataclass(frozen=True, eq=False)
class _Flown:
    """The trajectory re-flown from its airspeed samples (nothing from the transcription)."""

    t_s: np.ndarray
    h_s: np.ndarray  # sample spacing
    speed_m_s: np.ndarray
    heading_rad: np.ndarray  # unwrapped
    x_m: np.ndarray  # re-integrated ground track from the start
    y_m: np.ndarray


def check_route(
    problem: Problem, vehicle_id: str, result: RouteResult, *, rel_tol: float = 0.01
) -> list[str]:
    """Every violated limit, waypoint, start or terminal condition of ``result``; [] when it is sound.

    Parameters
    ----------
    problem : Problem
        The problem the route was planned for (limits, sites, mean wind, terminal condition).
    vehicle_id : str
        The UAV whose limits and start state apply.
    result : RouteResult
        The route to check; only its samples, step grid and arrivals are read.
    rel_tol : float
        Limits hold within ``rel_tol`` of their bound, positions within ``rel_tol`` × ε (m).

    Returns
    -------
    list of str
        One sentence per finding, naming the quantity, the bound and where (time s, site id).
    """
    veh = problem.vehicle(vehicle_id)
    findings = _identity_findings(veh.id, result)
    if not result.sequence:
        if result.total_time_s != 0.0:
            findings.append(f"empty sequence but total time {result.total_time_s} s")
        return findings
    traj, steps = result.trajectory, result.steps
    if traj is None or steps is None:
        return [*findings, "no trajectory or step grid to check"]
    broken = _malformed(traj, steps.node_t_s)
    if broken:
        return [*findings, broken]
    findings += _grid_findings(result, traj, steps.node_t_s)
    flown = _refly(traj, problem.disturbance.mu, veh.start_xy_m)
    findings += _limit_findings(veh, traj, flown, rel_tol)
    pos_tol_m = rel_tol * veh.delivery_radius_m
    drift = np.hypot(flown.x_m - np.asarray(traj.x_m, float), flown.y_m - np.asarray(traj.y_m, float))
    if drift.max() > pos_tol_m:
        k = int(np.argmax(drift))
        findings.append(
            "positions do not follow from the airspeed and mean wind: "
            f"{drift[k]:.2f} m off at t = {flown.t_s[k]:.2f} s"
        )
    findings += _start_findings(veh, traj, flown)
    findings += _waypoint_findings(problem, veh, result, steps, flown, pos_tol_m)
    findings += _terminal_findings(problem, veh, flown, rel_tol, pos_tol_m)
    return findings


def _identity_findings(vehicle_id: str, result: RouteResult) -> list[str]:
    findings: list[str] = []
    if result.vehicle_id != vehicle_id:
        findings.append(f"result is for UAV {result.vehicle_id!r}, checked against {vehicle_id!r}")
    if len(result.arrivals) != len(result.sequence) or any(
        a.site != s for a, s in zip(result.arrivals, result.sequence, strict=False)
    ):
        findings.append(
            f"arrivals {[a.site for a in result.arrivals]} do not match the sequence {list(result.sequence)}"
        )
    return findings


def _malformed(traj: Trajectory, node_t_s: np.ndarray) -> str:
    """Why the samples cannot be checked at all ("" when they can)."""
    # NaN compares False with every bound, so a non-finite sample would pass every check below
    arrays = {name: np.asarray(getattr(traj, name), dtype=float) for name in TRAJECTORY_FIELDS}
    lengths = {a.size for a in arrays.values()}
    if len(lengths) != 1:
        return f"trajectory arrays differ in length: {sorted(lengths)}"
    bad = [name for name, a in arrays.items() if not np.all(np.isfinite(a))]
    bad += ["steps.node_t_s"] if not np.all(np.isfinite(np.asarray(node_t_s, dtype=float))) else []
    if bad:
        return f"non-finite values in {', '.join(bad)}"
    t = arrays["t_s"]
    if t.size < 2 or np.any(np.diff(t) <= 0.0) or abs(t[0]) > 1e-9:
        return "sample times must start at 0 and strictly increase"
    return ""


def _grid_findings(result: RouteResult, traj: Trajectory, node_t_s: np.ndarray) -> list[str]:
    findings = []
    t = np.asarray(traj.t_s, dtype=float)
    if abs(t[-1] - result.total_time_s) > 1e-6 * max(1.0, t[-1]):
        findings.append(
            f"total time {result.total_time_s:.4f} s differs from the trajectory's end {t[-1]:.4f} s"
        )
    node_t = np.asarray(node_t_s, dtype=float)
    if (
        abs(node_t[0]) > 1e-9
        or abs(node_t[-1] - t[-1]) > 1e-6 * max(1.0, t[-1])
        or np.any(np.diff(node_t) <= 0)
    ):
        findings.append("the step grid does not span the trajectory with increasing node times")
    return findings


def _refly(traj: Trajectory, mu: np.ndarray, start_xy_m: tuple[float, float]) -> _Flown:
    """Speed and heading from the airspeed vector; the ground track by Simpson on airspeed + μ."""
    t = np.asarray(traj.t_s, dtype=float)
    h = np.diff(t)
    vx, vy = np.asarray(traj.vx_m_s, float), np.asarray(traj.vy_m_s, float)
    speed = np.hypot(vx, vy)
    heading = np.unwrap(np.arctan2(vy, vx))
    # speed and heading interpolated linearly between samples
    v_mid, th_mid = 0.5 * (speed[:-1] + speed[1:]), 0.5 * (heading[:-1] + heading[1:])
    gx = speed * np.cos(heading) + mu[0]
    gy = speed * np.sin(heading) + mu[1]
    gx_mid = v_mid * np.cos(th_mid) + mu[0]
    gy_mid = v_mid * np.sin(th_mid) + mu[1]
    x0, y0 = start_xy_m
    x = x0 + np.concatenate([[0.0], np.cumsum(h / 6 * (gx[:-1] + 4 * gx_mid + gx[1:]))])
    y = y0 + np.concatenate([[0.0], np.cumsum(h / 6 * (gy[:-1] + 4 * gy_mid + gy[1:]))])
    return _Flown(t, h, speed, heading, x, y)


def _limit_findings(veh: Vehicle, traj: Trajectory, flown: _Flown, rel_tol: float) -> list[str]:
    """Airspeed, tangential acceleration and turn rate, re-derived and as reported."""
    findings = []
    t, h, speed = flown.t_s, flown.h_s, flown.speed_m_s
    if np.max(np.abs(speed - np.asarray(traj.speed_m_s, float))) > 1e-6 * max(1.0, float(np.max(speed))):
        findings.append("speed_m_s does not equal the norm of the airspeed vector")
    vmin, vmax = veh.speed_bounds_m_s
    amin, amax = veh.accel_bounds_m_s2
    wmin, wmax = veh.turn_rate_bounds_rad_s
    findings += _bound_findings("airspeed", speed, t, vmin, vmax, rel_tol, "m/s")
    accel_fd = np.diff(speed) / h
    turn_fd = np.diff(flown.heading_rad) / h
    findings += _bound_findings("tangential acceleration", accel_fd, t[:-1], amin, amax, rel_tol, "m/s²")
    findings += _bound_findings("turn rate", turn_fd, t[:-1], wmin, wmax, rel_tol, "rad/s")
    findings += _bound_findings(
        "reported tangential acceleration",
        np.asarray(traj.tangential_accel_m_s2, float),
        t,
        amin,
        amax,
        rel_tol,
        "m/s²",
    )
    findings += _bound_findings(
        "reported turn rate", np.asarray(traj.turn_rate_rad_s, float), t, wmin, wmax, rel_tol, "rad/s"
    )
    return findings


def _start_findings(veh: Vehicle, traj: Trajectory, flown: _Flown) -> list[str]:
    findings = []
    x0, y0 = veh.start_xy_m
    speed, heading = flown.speed_m_s, flown.heading_rad
    if math.hypot(traj.x_m[0] - x0, traj.y_m[0] - y0) > 1e-3:
        findings.append(
            f"starts at ({traj.x_m[0]:.2f}, {traj.y_m[0]:.2f}) m, not at the UAV's start {veh.start_xy_m}"
        )
    if abs(speed[0] - veh.start_speed_m_s) > 1e-6 * max(1.0, veh.speed_bounds_m_s[1]):
        findings.append(f"start airspeed {speed[0]:.4f} m/s, not {veh.start_speed_m_s} m/s")
    if abs(math.remainder(heading[0] - veh.start_heading_rad, 2 * math.pi)) > 1e-6:
        findings.append(f"start heading {heading[0]:.4f} rad, not {veh.start_heading_rad} rad")
    return findings


def _waypoint_findings(
    problem: Problem, veh: Vehicle, result: RouteResult, steps: StepGrid, flown: _Flown, pos_tol_m: float
) -> list[str]:
    """Each site at its arrival node: within ε − γ of the re-flown track, at the reported time and distance."""
    if len(steps.arrival_node) != len(result.sequence):
        return ["the step grid has no arrival node for every site"]
    findings = []
    eps_m = veh.delivery_radius_m
    t, x, y = flown.t_s, flown.x_m, flown.y_m
    node_t = np.asarray(steps.node_t_s, dtype=float)
    for i, (site_id, node) in enumerate(zip(result.sequence, steps.arrival_node, strict=True)):
        if not 0 < node < node_t.size:
            findings.append(f"site {site_id}: arrival node {node} outside the grid")
            continue
        t_arr = node_t[node]
        j = int(np.argmin(np.abs(t - t_arr)))
        if abs(t[j] - t_arr) > 1e-6 * max(1.0, t_arr):
            findings.append(f"site {site_id}: the arrival node at {t_arr:.3f} s is not a sample")
            continue
        site = problem.site(site_id)
        dist = math.hypot(x[j] - site.xy_m[0], y[j] - site.xy_m[1])
        arr = result.arrivals[i] if i < len(result.arrivals) else None
        if arr is None:
            continue
        radius = arr.radius_m
        if radius > eps_m - arr.margin_m + 1e-9 and not arr.fallback:
            findings.append(f"site {site_id}: radius {radius:.3f} m exceeds ε − γ = {eps_m - arr.margin_m:.3f} m")
        if dist > max(radius, 0.0) + pos_tol_m:
            findings.append(
                f"site {site_id}: nominal arrival {dist:.2f} m from the site, allowed {max(radius, 0.0):.2f} m"
            )
        if abs(arr.time_s - t_arr) > 1e-6 * max(1.0, t_arr):
            findings.append(f"site {site_id}: arrival time {arr.time_s:.3f} s but its node is at {t_arr:.3f} s")
        if abs(arr.distance_m - dist) > pos_tol_m:
            findings.append(f"site {site_id}: reported distance {arr.distance_m:.2f} m, re-flown {dist:.2f} m")
    return findings


def _terminal_findings(
    problem: Problem, veh: Vehicle, flown: _Flown, rel_tol: float, pos_tol_m: float
) -> list[str]:
    findings = []
    xe, ye = veh.return_xy_m
    speed, heading = flown.speed_m_s, flown.heading_rad
    end_off = math.hypot(flown.x_m[-1] - xe, flown.y_m[-1] - ye)
    if end_off > pos_tol_m:
        where = "start" if veh.home is None else "home"
        findings.append(f"ends {end_off:.2f} m from the {where} position (terminal condition)")
    if problem.terminal == "state":
        v_end, th_end = veh.return_speed_m_s, veh.return_heading_rad
        if abs(speed[-1] - v_end) > rel_tol * max(v_end, 1.0):
            findings.append(f"ends at {speed[-1]:.3f} m/s, the {'start' if veh.home is None else 'home'} state has {v_end} m/s")
        if abs(math.remainder(heading[-1] - th_end, 2 * math.pi)) > rel_tol:
            findings.append(
                f"ends heading {math.remainder(heading[-1], 2 * math.pi):.4f} rad, "
                f"the {'start' if veh.home is None else 'home'} state has {th_end:.4f} rad"
            )
    return findings
