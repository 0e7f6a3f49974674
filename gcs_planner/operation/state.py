"""What an operation knows about each UAV and each site, built from telemetry alone.

Pure bookkeeping: no sockets here. :mod:`gcs_planner.operation.live` feeds it telemetry; the replanner
(:mod:`gcs_planner.operation.replan`) reads it. Times are on the vehicle's own clock (``time_boot``),
which is the flight's time whatever the link's latency or an emulator's speed-up.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from enum import StrEnum
from typing import Any

import numpy as np

from gcs_planner.trajectory.result import RouteResult


class UavPhase(StrEnum):
    """Where a UAV stands in the operation (a LOST UAV's open sites go back to the pool)."""

    READY = "READY"  # connected, its mission not started
    FLYING = "FLYING"  # flying its mission
    LOST = "LOST"  # dropped out of the operation (reason in phase_reason); its open sites went back to the pool
    DONE = "DONE"  # its mission complete
    ABORTED = "ABORTED"  # sent home by the operator


@dataclass(frozen=True)
class ReleaseJudgement:
    """How far a release landed from its site, and whether that is within ε.

    Attributes
    ----------
    miss_m : float
        Distance of the release position from the site (m).
    within_eps : bool
        ``miss_m`` ≤ ε.
    reported_miss_m : float or None
        What the vehicle itself stated (an emulator's true miss): kept for the log, never the judge.
    """

    miss_m: float
    within_eps: bool
    reported_miss_m: float | None = None


def judge_release(
    site_xy_m: tuple[float, float], release_xy_m: tuple[float, float], epsilon_m: float,
    *, reported_miss_m: float | None = None,
) -> ReleaseJudgement:
    """Judge one delivery from telemetry: the vehicle's reported position at its release, against ε.

    The one rule for every part that judges a delivery (the live operation, the service's delivery
    reports). The position is what the vehicle reports (under dead reckoning, where it believes it
    is, as a real autopilot's telemetry would have it); a miss the vehicle states of itself (the
    emulator reports its true miss) is logged beside it and never decides.

    Parameters
    ----------
    site_xy_m, release_xy_m : tuple of float
        Local east/north (m) of the site and of the reported release position.
    epsilon_m : float
        The delivery radius ε (m): not ε − γ (the margin is the planner's business).
    reported_miss_m : float or None
        The vehicle's own statement, if any.

    Returns
    -------
    ReleaseJudgement
    """
    miss = math.hypot(release_xy_m[0] - site_xy_m[0], release_xy_m[1] - site_xy_m[1])
    return ReleaseJudgement(miss, bool(miss <= epsilon_m), reported_miss_m)


@dataclass(frozen=True)
class Delivery:
    """One release as the ground station saw it: the vehicle's reported position when the item completed.

    ``position_known`` is False for a release made while the ground station was not listening (a
    service restart): the vehicle's mission progress shows it was made, but not where; ``miss_m``
    is then NaN and ``note`` says so (see :attr:`within_eps`).
    """

    site_id: str
    uav_id: str
    time_s: float  # operation time (vehicle clock since the operation began)
    release_xy_m: tuple[float, float]
    miss_m: float  # distance of the release position from the site
    epsilon_m: float
    reported_miss_m: float | None = None  # what the vehicle itself said (an emulator's true miss), logged only
    position_known: bool = True
    note: str = ""

    @property
    def within_eps(self) -> bool:
        """Released within ε of the site; one whose position was not seen counts as the mission made it.

        The autopilot completed the delivery waypoint, whose acceptance radius is ε − γ (inside ε):
        re-flying the site on a guess would spend a payload the vehicle no longer has.
        """
        return self.miss_m <= self.epsilon_m if self.position_known else True

    def to_dict(self) -> dict[str, Any]:
        return {**asdict(self), "release_xy_m": list(self.release_xy_m), "within_eps": self.within_eps}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Delivery:
        def num(v: Any) -> float:
            return math.nan if v is None else float(v)

        xy = d["release_xy_m"]
        return cls(
            str(d["site_id"]), str(d["uav_id"]), float(d["time_s"]), (num(xy[0]), num(xy[1])), num(d["miss_m"]),
            float(d["epsilon_m"]), None if d.get("reported_miss_m") is None else float(d["reported_miss_m"]),
            bool(d.get("position_known", True)), str(d.get("note", "")),
        )


@dataclass
class UavState:
    """One UAV in an operation. Positions are local east/north metres about the scenario's origin."""

    uav_id: str
    system_id: int
    capacity_left: dict[str, int]
    endurance_s: float  # t_max of the scenario (inf: unlimited)
    phase: UavPhase = UavPhase.READY
    phase_reason: str = ""
    xy_m: tuple[float, float] | None = None
    ground_velocity_m_s: tuple[float, float] = (math.nan, math.nan)  # east, north
    course_from_east_rad: float = math.nan
    mode: str = ""
    armed: bool = False
    mission_current: int = -1
    last_reached: int = -1
    heartbeat_age_s: float = math.inf
    vehicle_time_s: float = math.nan  # the vehicle's clock at its last position
    launched_vehicle_s: float | None = None  # the vehicle's clock when its first mission started
    home_time_s: float | None = None  # flight time when it came home (DONE)
    pinned: bool = False  # refused a new mission: keeps its own, the replanner leaves its route alone

    @property
    def flight_time_s(self) -> float:
        if self.launched_vehicle_s is None or not math.isfinite(self.vehicle_time_s):
            return 0.0
        return max(0.0, self.vehicle_time_s - self.launched_vehicle_s)

    @property
    def endurance_left_s(self) -> float:
        return self.endurance_s - self.flight_time_s

    @property
    def active(self) -> bool:
        return self.phase in (UavPhase.READY, UavPhase.FLYING)

    def to_dict(self) -> dict[str, Any]:
        def num(v: float) -> float | None:
            return v if math.isfinite(v) else None

        return {
            "uav_id": self.uav_id,
            "system_id": self.system_id,
            "phase": self.phase.value,
            "phase_reason": self.phase_reason,
            "x_m": None if self.xy_m is None else self.xy_m[0],
            "y_m": None if self.xy_m is None else self.xy_m[1],
            "ground_velocity_m_s": [num(v) for v in self.ground_velocity_m_s],
            "course_from_east_rad": num(self.course_from_east_rad),
            "mode": self.mode,
            "armed": self.armed,
            "mission_current": self.mission_current,
            "last_reached": self.last_reached,
            "heartbeat_age_s": num(self.heartbeat_age_s),
            "capacity_left": dict(self.capacity_left),
            "flight_time_s": self.flight_time_s,
            "endurance_s": num(self.endurance_s),
            "endurance_left_s": num(self.endurance_left_s),
            "pinned": self.pinned,
            "home_time_s": self.home_time_s,
            "launched_vehicle_s": self.launched_vehicle_s,
        }


@dataclass
class ActiveRoute:
    """The route a UAV is flying now, and where on it the vehicle is.

    ``origin_vehicle_s`` is the vehicle clock at the route's t = 0 (its start state); ``tau_s`` the
    route time of the trajectory point nearest the vehicle's last position. ``committed`` holds the
    sites the replanner must leave to this route (delivered before a new mission can take effect).
    """

    route: RouteResult
    origin_vehicle_s: float
    deviation_time_s: float = 0.0  # navigation error time already grown at the route's start
    tau_s: float = 0.0
    done: set[str] = field(default_factory=set)  # its sites already released (hit or missed)

    def open_sites(self) -> tuple[str, ...]:
        return tuple(s for s in self.route.sequence if s not in self.done)

    def arrival_s(self, site_id: str) -> float:
        for a in self.route.arrivals:
            if a.site == site_id:
                return a.time_s
        return math.inf

    def follow(self, xy_m: tuple[float, float], vehicle_time_s: float) -> float:
        """Update ``tau_s`` from a position: the nearest trajectory point not behind the last one."""
        tr = self.route.trajectory
        if tr is None or len(tr.t_s) == 0:
            self.tau_s = max(self.tau_s, vehicle_time_s - self.origin_vehicle_s)
            return self.tau_s
        t = np.asarray(tr.t_s, float)
        scheduled = vehicle_time_s - self.origin_vehicle_s
        # a window about the schedule keeps a path that crosses itself from matching the wrong pass
        lo = min(self.tau_s, scheduled) - 5.0
        hi = max(self.tau_s, scheduled) + 30.0
        idx = np.nonzero((t >= lo) & (t <= hi))[0]
        if idx.size == 0:
            self.tau_s = float(np.clip(scheduled, 0.0, t[-1]))
            return self.tau_s
        d = np.hypot(np.asarray(tr.x_m, float)[idx] - xy_m[0], np.asarray(tr.y_m, float)[idx] - xy_m[1])
        self.tau_s = max(self.tau_s, float(t[idx[int(np.argmin(d))]]))
        return self.tau_s

    def state_at(self, tau_s: float) -> tuple[float, float, float, float]:
        """(x_m, y_m, airspeed_m_s, heading_from_east_rad) on the nominal trajectory at route time tau_s."""
        tr = self.route.trajectory
        assert tr is not None
        t = np.asarray(tr.t_s, float)
        tau = float(np.clip(tau_s, t[0], t[-1]))
        x = float(np.interp(tau, t, np.asarray(tr.x_m, float)))
        y = float(np.interp(tau, t, np.asarray(tr.y_m, float)))
        vx = float(np.interp(tau, t, np.asarray(tr.vx_m_s, float)))
        vy = float(np.interp(tau, t, np.asarray(tr.vy_m_s, float)))
        return x, y, math.hypot(vx, vy), math.atan2(vy, vx)


@dataclass(frozen=True)
class VehicleLink:
    """Where one UAV of the plan is reached."""

    uav_id: str
    connection: str
    system_id: int
    signing_key: bytes | None = None
