"""Plan → MAVLink mission for one UAV: a pure function of the plan and the options.

The path is shaped by pass-through waypoints sampled from the nominal (ground-track) trajectory, the
planned airspeed by DO_CHANGE_SPEED, and each delivery is a waypoint at the site whose acceptance
radius is the margin-adjusted delivery radius ε − γ_i the planner met, followed by a payload release.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace
from typing import Any, Literal

import numpy as np

from gcs_planner.autopilots import (
    FAMILIES,
    LEAD_RADIUS_FACTOR,
    SPEED_TYPE_GROUNDSPEED,
    AutopilotProfile,
    Completion,
    DeliveryPlacement,
    Param2Rule,
    VehicleKind,
    profile_for,
)
from gcs_planner.errors import InputError
from gcs_planner.geodesy import geodetic_to_local, local_to_geodetic
from gcs_planner.mission._items import (
    CMD_DO_CHANGE_SPEED,
    CMD_DO_GRIPPER,
    CMD_DO_SET_SERVO,
    CMD_NAV_LOITER_UNLIM,
    CMD_NAV_RETURN_TO_LAUNCH,
    CMD_NAV_WAYPOINT,
    FRAME_GLOBAL,
    FRAME_GLOBAL_RELATIVE_ALT_INT,
    FRAME_MISSION,
    MissionItem,
    deg_to_e7,
)
from gcs_planner.model import Autopilot, Problem, Vehicle
from gcs_planner.plan import Plan
from gcs_planner.trajectory.result import Arrival, RouteResult

Release = Literal["gripper", "servo"]
APPROACH_RADIUS_M = 1.0  # acceptance radius of the approach points around a delivery
MissionEnd = Literal["loiter", "rtl"]
# "flavour": each profile's DeliveryPlacement; "site": the waypoint at the site for every flavour (the
# placement before the per-flavour rules, kept as the baseline bench/releases.py compares against)
Placement = Literal["flavour", "site"]

@dataclass(frozen=True)
class MissionOptions:
    """How a route becomes mission items. Distances in metres, speeds in m/s, angles in degrees."""

    waypoint_spacing_m: float = 200.0  # longest path between pass-through waypoints
    heading_change_deg: float = 30.0  # a turn this large since the last waypoint also places one
    # Farthest the nominal path may bow away from the straight leg between two pass-through waypoints:
    # an autopilot flies the chords, so this bounds how far the flown track can leave the plan's.
    chord_tolerance_m: float = 2.0
    # No leg between path waypoints shorter than the distance flown in this long at the planned speed
    # (nor than twice pass_radius_m): a shorter one is done before the autopilot's L1/NPFG settles on it
    # (ArduPlane navigates at 10 Hz, PX4 at 10-50 Hz) and, within its neighbour's radius, is skipped.
    min_leg_s: float = 1.0
    # Small on purpose: with waypoints a few tens of metres apart on turns, a generous radius would
    # complete the next waypoint the moment it becomes current; the finish line completes the rest.
    pass_radius_m: float = 5.0
    # DO_CHANGE_SPEED when the planned airspeed (rounded to 0.1 m/s) moves by more than this; small,
    # because an offset left standing accumulates: 0.5 m/s at 50 m/s is 2 s late after 240 s
    speed_change_m_s: float = 0.05
    # Pass-through waypoints at the nominal arrival point before and after each delivery waypoint, so
    # the release happens where the plan arrives (the planned path only touches the ε − γ circle) and
    # the next leg starts on the planned path, not at the site.
    mark_arrivals: bool = True
    # How far inside the ε − γ circle the approach point is moved; None: what the autopilot's
    # waypoint-completion rule and the delivery's placement need (AutopilotProfile.approach_inset_m).
    arrival_inset_m: float | None = None
    release: Release = "gripper"
    gripper_instance: int = 1
    servo_number: int = 9
    servo_release_pwm: int = 1900
    end: MissionEnd = "loiter"
    # None: the UAV's own turn radius v/ω_max at the final airspeed (rounded up to whole metres), the
    # tightest circle it can hold; a smaller value is raised to it. Positive: clockwise (NAV_LOITER_UNLIM p3).
    loiter_radius_m: float | None = None
    vehicle_kind: VehicleKind = "plane"
    autopilot: Autopilot | None = None  # None: the scenario's autopilot for this UAV
    min_delivery_radius_m: float = 1.0  # p2 = 0 can make a waypoint unreachable on some autopilots
    yaw_at_deliveries: bool = False  # p4 = planned course at the site (copters); NaN keeps the autopilot's
    delivery_placement: Placement = "flavour"

    def __post_init__(self) -> None:
        problems = []
        for name in ("waypoint_spacing_m", "chord_tolerance_m", "pass_radius_m", "loiter_radius_m", "min_delivery_radius_m",
                     "min_leg_s"):
            value = getattr(self, name)
            if value is None and name == "loiter_radius_m":
                continue
            if not (math.isfinite(value) and value > 0):
                problems.append(f"{name} must be a positive number, got {value!r}")
        if not (0 < self.heading_change_deg <= 180):
            problems.append(f"heading_change_deg must be in (0, 180], got {self.heading_change_deg!r}")
        if self.arrival_inset_m is not None and not (math.isfinite(self.arrival_inset_m) and self.arrival_inset_m >= 0):
            problems.append(f"arrival_inset_m must be >= 0, got {self.arrival_inset_m!r}")
        if not (math.isfinite(self.speed_change_m_s) and self.speed_change_m_s >= 0):
            problems.append(f"speed_change_m_s must be >= 0, got {self.speed_change_m_s!r}")
        if self.release not in ("gripper", "servo"):
            problems.append(f"release must be 'gripper' or 'servo', got {self.release!r}")
        if self.delivery_placement not in ("flavour", "site"):
            problems.append(f"delivery_placement must be 'flavour' or 'site', got {self.delivery_placement!r}")
        if self.end not in ("loiter", "rtl"):
            problems.append(f"end must be 'loiter' or 'rtl', got {self.end!r}")
        if self.vehicle_kind not in ("plane", "copter"):
            problems.append(f"vehicle_kind must be 'plane' or 'copter', got {self.vehicle_kind!r}")
        if self.autopilot is not None and self.autopilot not in FAMILIES:
            problems.append(f"autopilot must be one of {', '.join(FAMILIES)}, got {self.autopilot!r}")
        if not 800 <= self.servo_release_pwm <= 2200:
            problems.append(f"servo_release_pwm must be 800..2200 µs, got {self.servo_release_pwm!r}")
        if self.servo_number < 1 or self.gripper_instance < 1:
            problems.append("servo_number and gripper_instance start at 1")
        if problems:
            raise InputError("mission options: " + "; ".join(problems))


@dataclass(frozen=True)
class DeliveryNote:
    """What the mission does at one site, and why its acceptance radius is what it is."""

    site: str
    seq: int  # the delivery waypoint's seq
    release_seq: int  # the payload release command's seq
    lat_deg: float
    lon_deg: float
    radius_m: float  # param2 as sent
    planned_radius_m: float  # ε − γ_i from the plan
    margin_m: float  # γ_i
    arrival_time_s: float
    nominal_distance_m: float
    course_from_north_deg: float  # planned course over ground at arrival, MAVLink convention
    fallback: bool = False
    fallback_reason: str = ""
    note: str = ""
    # DeliveryPlacement: where the waypoint is (the site, the release point, or ahead of it) and
    # where the release is expected (lat/lon of the point the autopilot's rule completes it at)
    placement: str = DeliveryPlacement.SITE.value
    release_lat_deg: float | None = None  # None in a mission stored before placements existed
    release_lon_deg: float | None = None

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> DeliveryNote:
        return cls(**{k: d[k] for k in cls.__dataclass_fields__ if k in d})


@dataclass(frozen=True, eq=False)
class Mission:
    """The items one vehicle receives, with what a person needs to trust them."""

    vehicle_id: str
    system_id: int
    autopilot: Autopilot
    vehicle_kind: VehicleKind
    items: tuple[MissionItem, ...]
    home: tuple[float, float, float]  # lat_deg, lon_deg, alt_m AMSL of the start point
    deliveries: tuple[DeliveryNote, ...] = ()
    warnings: tuple[str, ...] = ()
    cruise_speed_m_s: float = 0.0
    metadata: dict[str, Any] = field(default_factory=dict)

    @property
    def profile(self) -> AutopilotProfile:
        """The autopilot flavour the items are built for."""
        return profile_for(self.autopilot, self.vehicle_kind)

    @property
    def has_home_item(self) -> bool:
        """Seq 0 is home (ArduPilot); the mission's own items then start at 1."""
        return self.profile.home_at_seq0

    def to_dict(self) -> dict[str, Any]:
        return {
            "format": "gcs-planner/mission",
            "version": 1,
            "vehicle_id": self.vehicle_id,
            "system_id": self.system_id,
            "autopilot": self.autopilot,
            "vehicle_kind": self.vehicle_kind,
            "home": list(self.home),
            "cruise_speed_m_s": self.cruise_speed_m_s,
            "items": [it.to_dict() for it in self.items],
            "deliveries": [d.to_dict() for d in self.deliveries],
            "warnings": list(self.warnings),
            "metadata": self.metadata,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Mission:
        if not isinstance(d, dict) or d.get("format") != "gcs-planner/mission":
            raise InputError('not a gcs-planner mission (expected "format": "gcs-planner/mission")')
        profile_for(d.get("autopilot", ""), d.get("vehicle_kind", "plane"))  # names a bad flavour
        try:
            return cls(
                vehicle_id=str(d["vehicle_id"]),
                system_id=int(d["system_id"]),
                autopilot=d["autopilot"],
                vehicle_kind=d.get("vehicle_kind", "plane"),
                items=tuple(MissionItem.from_dict(it) for it in d["items"]),
                home=(float(d["home"][0]), float(d["home"][1]), float(d["home"][2])),
                deliveries=tuple(DeliveryNote.from_dict(x) for x in d.get("deliveries", ())),
                warnings=tuple(str(w) for w in d.get("warnings", ())),
                cruise_speed_m_s=float(d.get("cruise_speed_m_s", 0.0)),
                metadata=dict(d.get("metadata", {})),
            )
        except (KeyError, TypeError, ValueError, IndexError) as exc:
            raise InputError(f"malformed mission: {exc!r}") from exc


def heading_from_north_deg(heading_from_east_rad: float) -> float:
    """The paper's heading (from east, counter-clockwise, rad) as MAVLink's (from north, clockwise, °).

    Parameters
    ----------
    heading_from_east_rad : float
        Heading in radians, counter-clockwise from east.

    Returns
    -------
    float
        Degrees clockwise from north, in [0, 360).
    """
    return (90.0 - math.degrees(heading_from_east_rad)) % 360.0


class _Items:
    """Accumulates items, numbering them in order."""

    def __init__(self, first_seq: int) -> None:
        self.items: list[MissionItem] = []
        self.first_seq = first_seq

    @property
    def next_seq(self) -> int:
        return self.first_seq + len(self.items)

    def add(self, **kw: Any) -> int:
        seq = self.next_seq
        self.items.append(MissionItem(seq=seq, **kw))
        return seq


def _geodetic(problem: Problem, xy_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    # Positions are ground footprints (the sites are on the ground), so lat/lon come from the
    # tangent plane at height 0; the flying height travels separately as relative altitude.
    lat, lon = local_to_geodetic(xy_m[:, 0], xy_m[:, 1], problem.origin)
    return np.atleast_1d(lat), np.atleast_1d(lon)


def _radius_for_autopilot(planned_m: float, profile: AutopilotProfile, options: MissionOptions) -> tuple[float, str]:
    """param2 for a delivery waypoint and a note on what changed it."""
    notes = []
    radius = planned_m
    if not math.isfinite(radius) or radius < options.min_delivery_radius_m:
        notes.append(
            f"planned radius {planned_m:.2f} m is below the minimum acceptance radius; "
            f"sent {options.min_delivery_radius_m:g} m (a zero radius can make the waypoint unreachable)"
        )
        radius = options.min_delivery_radius_m
    # Down to whole centimetres so that float32's rounding cannot push it above ε − γ_i.
    radius = math.floor(radius * 100.0) / 100.0
    if radius > profile.param2_max_m:
        notes.append(f"{profile.title} stores at most {profile.param2_max_m:g} m; {radius:.2f} m clipped")
        radius = profile.param2_max_m
    if profile.param2 == Param2Rule.WHOLE_METRES:
        step = profile.param2_step_m
        whole = max(step, math.floor(radius / step) * step)
        if whole != radius:
            # Down, not to nearest: the radius must never exceed ε − γ_i.
            notes.append(f"{profile.title} stores whole metres; {radius:.2f} m rounded down to {whole:g} m")
            radius = whole
    return radius, "; ".join(notes)


def _course_deg(traj_x: np.ndarray, traj_y: np.ndarray, i: int) -> float:
    # backward difference: the course flown *into* the site, not the turn after it
    j0, j1 = (i - 1, i) if i > 0 else (0, min(1, len(traj_x) - 1))
    dx, dy = traj_x[j1] - traj_x[j0], traj_y[j1] - traj_y[j0]
    if dx == 0 and dy == 0:
        return float("nan")
    return heading_from_north_deg(math.atan2(dy, dx))


def min_leg_m(speed_m_s: float, options: MissionOptions) -> float:
    """The shortest leg between path waypoints a UAV flying at ``speed_m_s`` is given, in metres."""
    return max(options.min_leg_s * max(speed_m_s, 0.0), 2.0 * options.pass_radius_m)


def _sample_indices(
    x: np.ndarray, y: np.ndarray, lo: int, hi: int, options: MissionOptions, min_leg: float = 0.0
) -> list[int]:
    """Indices strictly between lo and hi where pass-through waypoints go.

    Greedy: each waypoint is the farthest sample whose straight leg from the previous one keeps every
    nominal sample in between within ``chord_tolerance_m`` (so a turn of radius R gets waypoints about
    sqrt(8·R·tolerance) apart), no longer than ``waypoint_spacing_m`` of path and turning less than
    ``heading_change_deg``. No leg is shorter than ``min_leg`` metres of path: a waypoint that would
    leave less than that to hi is not placed (the last leg then bows at most min_leg²/(2R) more at
    the turn radius R, a few metres at the airframe's limits).
    """
    if hi - lo < 2:
        return []
    xs, ys = x[lo : hi + 1], y[lo : hi + 1]
    seg = np.hypot(np.diff(xs), np.diff(ys))
    s = np.concatenate([[0.0], np.cumsum(seg)])  # path length from index lo
    heading = np.unwrap(np.arctan2(np.diff(ys), np.diff(xs)))
    turn = math.radians(options.heading_change_deg)
    tol = options.chord_tolerance_m
    n = hi - lo

    def fits(j: int, k: int) -> bool:
        if s[k] - s[j] > options.waypoint_spacing_m and s[k] - s[j] > min_leg:
            return False
        if k - j >= 2 and abs(heading[k - 1] - heading[j]) >= turn and s[k] - s[j] > min_leg:
            return False
        dx, dy = xs[k] - xs[j], ys[k] - ys[j]
        chord = math.hypot(dx, dy)
        if chord < 1e-9 or k - j < 2 or s[k] - s[j] <= min_leg:
            return True
        px, py = xs[j + 1 : k] - xs[j], ys[j + 1 : k] - ys[j]
        return bool(np.max(np.abs(dx * py - dy * px)) / chord <= tol)

    out: list[int] = []
    j = 0
    while not fits(j, n) and s[n] - s[j] >= 2.0 * min_leg:
        k = j + 1
        while k + 1 < n and (fits(j, k + 1) or s[k] - s[j] < min_leg):
            k += 1
        if s[n] - s[k] < min_leg:
            # too close to the end: back up to leave the last leg its minimum, still min_leg from j
            k = max(int(np.searchsorted(s, s[n] - min_leg, side="right")) - 1, j + 1)
            if s[k] - s[j] < min_leg:
                break
        out.append(lo + k)
        j = k
    return out


def _approach_point(
    nominal_xy_m: tuple[float, float], site_xy_m: tuple[float, float], radius_m: float, inset_m: float
) -> tuple[float, float]:
    """The nominal arrival point, moved towards the site until it is ``inset_m`` inside the circle.

    The planner's delivery constraint is usually active, so the nominal arrival lies on the ε − γ
    circle itself; a vehicle tracking the path to within the chord tolerance then reaches its
    delivery waypoint at once instead of skimming past the circle.
    """
    ax, ay = float(nominal_xy_m[0]), float(nominal_xy_m[1])
    sx, sy = float(site_xy_m[0]), float(site_xy_m[1])
    dist = math.hypot(ax - sx, ay - sy)
    want = max(radius_m - inset_m, 0.5 * radius_m)
    if dist <= want:
        return ax, ay
    f = want / dist
    return sx + f * (ax - sx), sy + f * (ay - sy)


@dataclass(frozen=True)
class _Track:
    """The nominal ground track on the plan's time grid: positions, times, the speed to command."""

    x_m: np.ndarray
    y_m: np.ndarray
    t_s: np.ndarray
    speed_m_s: np.ndarray  # airspeed, or ground speed for a profile that flies DO_CHANGE_SPEED as such
    airspeed_m_s: np.ndarray


@dataclass
class _Build:
    """Everything the path, delivery and end builders share for one UAV's mission."""

    problem: Problem
    vehicle: Vehicle
    route: RouteResult
    profile: AutopilotProfile
    options: MissionOptions
    track: _Track
    out: _Items
    warnings: list[str]
    deliveries: list[DeliveryNote] = field(default_factory=list)
    commanded_speed_m_s: float | None = None
    last_nav_xy_m: tuple[float, float] | None = None  # the leg the next waypoint ends starts here

    def nav(self, xy: tuple[float, float], radius_m: float, yaw_deg: float = math.nan) -> int:
        self.last_nav_xy_m = (float(xy[0]), float(xy[1]))
        lat, lon = _geodetic(self.problem, np.array([xy], float))
        return self.out.add(
            frame=FRAME_GLOBAL_RELATIVE_ALT_INT, command=CMD_NAV_WAYPOINT, param1=0.0, param2=radius_m, param3=0.0,
            param4=yaw_deg, x=deg_to_e7(float(lat[0])), y=deg_to_e7(float(lon[0])), z=self.vehicle.cruise_alt_m,
        )


def _track(problem: Problem, vehicle: Vehicle, route: RouteResult, profile: AutopilotProfile, warnings: list[str]) -> _Track:
    traj = route.trajectory
    if traj is not None and len(traj.t_s) >= 2:
        tx, ty = np.asarray(traj.x_m, float), np.asarray(traj.y_m, float)
        tt, tv = np.asarray(traj.t_s, float), np.asarray(traj.speed_m_s, float)
    else:
        warnings.append(
            f"{vehicle.id}: the plan carries no trajectory, so the mission flies straight legs between the "
            "sites at the start airspeed; the planned path and speeds are not reproduced"
        )
        pts = [vehicle.start_xy_m, *(problem.site(s).xy_m for s in route.sequence), vehicle.return_xy_m]
        tx = np.array([p[0] for p in pts], float)
        ty = np.array([p[1] for p in pts], float)
        tt = np.concatenate([[0.0], [a.time_s for a in route.arrivals], [route.total_time_s]])
        tv = np.full(len(pts), vehicle.start_speed_m_s)
    speed = tv
    if profile.speed_type == SPEED_TYPE_GROUNDSPEED and len(tt) >= 2 and np.all(np.diff(tt) > 0):
        # A copter flies DO_CHANGE_SPEED as ground speed (WPNAV speed, MPC_XY_CRUISE): command the
        # planned speed over ground, which the wind's mean makes differ from the airspeed.
        # Backward differences: the speed flown *into* each sample, as the stretch-end rule wants.
        step = np.hypot(np.diff(tx), np.diff(ty)) / np.diff(tt)
        speed = np.concatenate([[step[0]], step])
    return _Track(tx, ty, tt, speed, tv)


def _speed_for(b: _Build, i0: int, i1: int) -> None:
    """DO_CHANGE_SPEED for the stretch of trajectory between samples i0 and i1, if it changed."""
    # The speed planned at the stretch's end, not its mean: the autopilot moves its speed to the
    # command at its acceleration limit, as the minimum-time plan does, so the vehicle keeps the
    # plan's schedule; a mean lags every acceleration by half a stretch.
    speed = round(float(b.track.speed_m_s[max(i1, i0)]), 1)
    if b.commanded_speed_m_s is not None and abs(speed - b.commanded_speed_m_s) <= b.options.speed_change_m_s:
        return
    b.commanded_speed_m_s = speed
    b.out.add(frame=FRAME_MISSION, command=CMD_DO_CHANGE_SPEED, param1=float(b.profile.speed_type), param2=speed, param3=-1.0, param4=0.0)


def _home_items(b: _Build, home: tuple[float, float, float]) -> None:
    """Seq 0 for a profile that keeps home there (ArduPilot overwrites it with its own)."""
    if b.profile.home_at_seq0:
        # We send the planned start so that files and read-backs agree with the plan.
        b.out.add(frame=FRAME_GLOBAL, command=CMD_NAV_WAYPOINT, x=deg_to_e7(home[0]), y=deg_to_e7(home[1]), z=home[2], current=1)


def _release(b: _Build) -> int:
    o = b.options
    if o.release not in b.profile.release_commands:
        raise InputError(f"{b.profile.title} runs no '{o.release}' release in a mission; use one of {', '.join(b.profile.release_commands)}")
    if o.release == "gripper":
        return b.out.add(frame=FRAME_MISSION, command=CMD_DO_GRIPPER, param1=o.gripper_instance, param2=0.0)
    return b.out.add(frame=FRAME_MISSION, command=CMD_DO_SET_SERVO, param1=o.servo_number, param2=o.servo_release_pwm)


@dataclass(frozen=True)
class _Placed:
    """Where one delivery's waypoint goes, with what param2, and where the release is expected."""

    waypoint_xy_m: tuple[float, float]
    radius_m: float
    release_xy_m: tuple[float, float]
    mark_before: bool  # the approach point as a pass-through right before the waypoint
    mark_after: bool  # the release point as a pass-through right after the release
    note: str


def _ground_speed_m_s(t: _Track, i: int) -> float:
    j0, j1 = (i - 1, i) if i > 0 else (0, min(1, len(t.t_s) - 1))
    dt = float(t.t_s[j1] - t.t_s[j0])
    if dt <= 0:
        return float(t.airspeed_m_s[i])
    return math.hypot(float(t.x_m[j1] - t.x_m[j0]), float(t.y_m[j1] - t.y_m[j0])) / dt


def _place(b: _Build, arrival: Arrival, hi: int) -> _Placed:
    """The delivery waypoint for this flavour's completion rule (AutopilotProfile.delivery)."""
    site_xy = b.problem.site(arrival.site).xy_m
    radius, note = _radius_for_autopilot(arrival.radius_m, b.profile, b.options)
    placement = b.profile.delivery if b.options.delivery_placement == "flavour" else DeliveryPlacement.SITE
    inset = b.profile.approach_inset_m(placement, radius) if b.options.arrival_inset_m is None else b.options.arrival_inset_m
    release = _approach_point(arrival.nominal_xy_m, site_xy, radius, inset)
    if placement == DeliveryPlacement.SITE:
        mark = b.options.mark_arrivals and math.dist(release, site_xy) >= 1.0
        return _Placed(site_xy, radius, release if mark else site_xy, mark, mark, note)
    # The slack the release point leaves to ε − γ_i: completing within it of the release point keeps
    # the release inside the circle (triangle inequality), whatever side the vehicle is on.
    slack, slack_note = _radius_for_autopilot(max(radius - math.dist(release, site_xy), 0.0), b.profile, b.options)
    notes = [n for n in (note, slack_note) if n]
    if placement == DeliveryPlacement.RELEASE_POINT:
        notes.append(f"waypoint at the release point, {math.dist(release, site_xy):.1f} m from the site; param2 = its slack")
        return _Placed(release, slack, release, False, False, "; ".join(notes))
    # Along the planned course at the arrival: a circle of radius R around a point R ahead on it is,
    # near the release point, the line through it square to the course, so the vehicle releases
    # abeam the release point wherever it is blown, as ArduPlane's finish line would.
    course = math.radians(90.0 - _course_deg(b.track.x_m, b.track.y_m, hi))
    ux, uy, norm = math.cos(course), math.sin(course), 1.0
    if not math.isfinite(course):
        prev = b.last_nav_xy_m or b.vehicle.start_xy_m
        ux, uy = release[0] - prev[0], release[1] - prev[1]
        norm = max(math.hypot(ux, uy), 1e-9)
    switch_m = b.profile.acceptance_radius_m(slack, _ground_speed_m_s(b.track, hi))
    lead = float(math.ceil(max(LEAD_RADIUS_FACTOR * switch_m, slack)))
    waypoint = (release[0] + lead * ux / norm, release[1] + lead * uy / norm)
    notes.append(
        f"waypoint {lead:g} m ahead of the release point on the leg, param2 {lead:g} m: {b.profile.title} completes "
        f"within max(param2, its switch distance), estimated {switch_m:.0f} m at the planned ground speed"
    )
    return _Placed(waypoint, lead, release, False, True, "; ".join(notes))


def _delivery(b: _Build, arrival: Arrival, hi: int) -> None:
    """The delivery waypoint (placed for this autopilot's completion rule), its release, and the
    approach or release point marked before and after it."""
    site = b.problem.site(arrival.site)
    placed = _place(b, arrival, hi)
    course = _course_deg(b.track.x_m, b.track.y_m, hi)
    yaw = course if b.options.yaw_at_deliveries else math.nan
    # Under a radius-or-finish-line rule the approach point completes at its finish line (abeam
    # it), not metres early inside a pass radius: the vehicle is then inside the delivery circle and
    # the delivery waypoint completes at once, inside param2, where the plan arrives.
    abeam = b.profile.completion == Completion.RADIUS_OR_ABEAM_PREVIOUS
    mark_radius_m = b.options.pass_radius_m if abeam else min(b.options.pass_radius_m, APPROACH_RADIUS_M)
    if placed.mark_before:
        b.nav(placed.release_xy_m, mark_radius_m)
    seq = b.nav(placed.waypoint_xy_m, placed.radius_m, yaw)
    item = b.out.items[-1]
    rseq = _release(b)
    if placed.mark_after:
        b.nav(placed.release_xy_m, mark_radius_m if abeam else b.options.pass_radius_m)
    rlat, rlon = _geodetic(b.problem, np.array([placed.release_xy_m], float))
    placement = b.profile.delivery if b.options.delivery_placement == "flavour" else DeliveryPlacement.SITE
    b.deliveries.append(
        DeliveryNote(
            site=site.id, seq=seq, release_seq=rseq, lat_deg=item.lat_deg, lon_deg=item.lon_deg, radius_m=item.param2,
            planned_radius_m=arrival.radius_m, margin_m=arrival.margin_m, arrival_time_s=arrival.time_s,
            nominal_distance_m=arrival.distance_m, course_from_north_deg=course, fallback=arrival.fallback,
            fallback_reason=arrival.fallback_reason, note=placed.note, placement=placement.value,
            release_lat_deg=float(rlat[0]), release_lon_deg=float(rlon[0]),
        )
    )
    if arrival.fallback:
        b.warnings.append(
            f"{b.vehicle.id}: site {site.id}: the margin fell back ({arrival.fallback_reason or 'no reason given'}); "
            f"delivery radius {arrival.radius_m:g} m"
        )


def _path(b: _Build) -> None:
    """Pass-through waypoints and speed changes along the nominal track, a delivery at each arrival,
    and the waypoint back at the start."""
    t = b.track
    # Segment ends: index of each arrival on the trajectory's time grid, then the final sample.
    arrival_idx = [int(np.argmin(np.abs(t.t_s - a.time_s))) for a in b.route.arrivals]
    ends = [*arrival_idx, len(t.t_s) - 1]
    lo = 0
    for k, hi in enumerate(ends):
        leg_m = min_leg_m(float(np.max(t.speed_m_s[lo : hi + 1])), b.options)
        for idx in [*_sample_indices(t.x_m, t.y_m, lo, hi, b.options, leg_m), hi]:
            _speed_for(b, lo, idx)
            if idx != hi:
                b.nav((float(t.x_m[idx]), float(t.y_m[idx])), b.options.pass_radius_m)
            elif k < len(b.route.arrivals):
                _delivery(b, b.route.arrivals[k], hi)
            else:
                b.nav(b.vehicle.return_xy_m, b.options.pass_radius_m)  # back home
            lo = idx


def loiter_radius_for(vehicle: Vehicle, speed_m_s: float, requested_m: float | None) -> tuple[float, str]:
    """The loiter radius a UAV can hold at ``speed_m_s``: at least its turn radius v/ω_max.

    Returns the radius (whole metres, rounded up) and a note when the requested one was raised.
    """
    omega = max(abs(vehicle.turn_rate_bounds_rad_s[0]), abs(vehicle.turn_rate_bounds_rad_s[1]))
    turn_m = math.ceil(speed_m_s / omega) if omega > 0 and math.isfinite(speed_m_s) else 0.0
    if requested_m is None:
        return float(max(turn_m, 1.0)), ""
    if requested_m < turn_m:
        return float(turn_m), (
            f"{vehicle.id}: loiter radius {requested_m:g} m is tighter than the UAV's turn radius at "
            f"{speed_m_s:.1f} m/s ({speed_m_s:.1f} / {omega:g} rad/s); sent {turn_m:g} m"
        )
    return float(requested_m), ""


def _end(b: _Build) -> None:
    """After the return: an unlimited loiter at the start (radius the UAV can hold) or RTL."""
    if b.options.end == "rtl":
        b.out.add(frame=FRAME_MISSION, command=CMD_NAV_RETURN_TO_LAUNCH)
        return
    speed = float(b.track.airspeed_m_s[-1])
    radius, note = loiter_radius_for(b.vehicle, speed, b.options.loiter_radius_m)
    if note:
        b.warnings.append(note)
    lat, lon = _geodetic(b.problem, np.array([b.vehicle.return_xy_m], float))
    b.out.add(
        frame=FRAME_GLOBAL_RELATIVE_ALT_INT, command=CMD_NAV_LOITER_UNLIM, param3=radius, param4=math.nan,
        x=deg_to_e7(float(lat[0])), y=deg_to_e7(float(lon[0])), z=b.vehicle.cruise_alt_m,
    )


def _usable_route(plan: Plan, vehicle_id: str) -> RouteResult:
    route: RouteResult = plan.vehicle(vehicle_id).route
    if not route.ok:
        raise InputError(f"UAV {vehicle_id}'s route is {route.status.value}: {route.reason or 'no reason given'}; no mission to build")
    if len(route.arrivals) != len(route.sequence):
        raise InputError(f"UAV {vehicle_id}'s route has {len(route.arrivals)} arrivals for {len(route.sequence)} sites")
    return route


def build_mission(
    plan: Plan, vehicle_id: str, options: MissionOptions | None = None, *, profile: AutopilotProfile | None = None
) -> Mission:
    """The mission for one UAV of a plan, built for one autopilot.

    Parameters
    ----------
    plan : Plan
        The plan; it says nothing about autopilots beyond the scenario's default per UAV.
    vehicle_id : str
        The UAV.
    options : MissionOptions, optional
        How the route becomes items.
    profile : AutopilotProfile, optional
        The autopilot to build for (e.g. the one the vehicle's HEARTBEAT reports). None: the
        profile of ``options.autopilot`` (or the scenario's autopilot for the UAV) and ``options.vehicle_kind``.

    Raises
    ------
    InputError
        When the plan has no usable route for that UAV (nothing safe to fly), or the profile cannot
        run the requested release.
    """
    options = options or MissionOptions()
    problem = plan.problem()
    vehicle = problem.vehicle(vehicle_id)
    route = _usable_route(plan, vehicle_id)
    profile = profile or profile_for(options.autopilot or vehicle.autopilot, options.vehicle_kind)
    warning = profile.param2_warning(vehicle_id)
    warnings = [warning] if warning else []
    track = _track(problem, vehicle, route, profile, warnings)
    # home: where the UAV launched, also for a mission built in flight from its current state on
    home_lat, home_lon = _geodetic(problem, np.array([vehicle.return_xy_m], float))
    home = (float(home_lat[0]), float(home_lon[0]), float(problem.origin[2]))

    b = _Build(problem, vehicle, route, profile, options, track, _Items(first_seq=0), warnings)
    _home_items(b, home)
    _path(b)
    _end(b)
    items = b.out.items
    if items and items[0].current == 0:
        # MAVSDK (and QGC) expect exactly one item marked current; ArduPilot's home already is
        items[0] = replace(items[0], current=1)
    if options.pass_radius_m > profile.param2_max_m:
        warnings.append(f"{vehicle_id}: pass radius {options.pass_radius_m:g} m exceeds {profile.title}'s {profile.param2_max_m:g} m")
    return Mission(
        vehicle_id=vehicle.id, system_id=vehicle.system_id, autopilot=profile.family, vehicle_kind=profile.kind,
        items=tuple(items), home=home, deliveries=tuple(b.deliveries), warnings=tuple(warnings),
        cruise_speed_m_s=float(np.median(track.airspeed_m_s)),
        metadata={
            "plan_status": plan.status.value, "route_status": route.status.value, "sequence": list(route.sequence),
            "total_time_s": route.total_time_s, "robust": route.robust, "delta": route.delta,
            "cruise_alt_m": vehicle.cruise_alt_m, "profile": profile.name, "options": asdict(options),
        },
    )


def _local(problem: Problem, item: MissionItem) -> tuple[float, float]:
    e, n = geodetic_to_local(item.lat_deg, item.lon_deg, problem.origin)
    return float(e), float(n)


def _circle_entry(
    path: tuple[np.ndarray, np.ndarray, np.ndarray], after_s: float, center: tuple[float, float], radius_m: float
) -> tuple[float, float] | None:
    """The first point of the nominal path after ``after_s`` within ``radius_m`` of ``center``."""
    x, y, t = path
    cx, cy = center
    for i in range(max(int(np.searchsorted(t, after_s)), 1), len(t)):
        x0, y0, x1, y1 = float(x[i - 1]), float(y[i - 1]), float(x[i]), float(y[i])
        if math.hypot(x1 - cx, y1 - cy) > radius_m:
            continue
        dx, dy, fx, fy = x1 - x0, y1 - y0, x0 - cx, y0 - cy
        a, bq, c = dx * dx + dy * dy, 2 * (fx * dx + fy * dy), fx * fx + fy * fy - radius_m * radius_m
        disc = bq * bq - 4 * a * c
        f = 0.0 if c <= 0 or a == 0 else max(0.0, (-bq - math.sqrt(max(disc, 0.0))) / (2 * a))
        return x0 + f * dx, y0 + f * dy
    return None


def _check_release(
    problem: Problem, mission: Mission, note: DeliveryNote, arrival: Arrival, item: MissionItem,
    route_xy_m: tuple[np.ndarray, np.ndarray, np.ndarray], after_s: float,
) -> list[str]:
    """Where this delivery's waypoint makes the autopilot release, against the plan's ε − γ_i.

    ``route_xy_m`` is the nominal path (x, y, t) and ``after_s`` the previous arrival's time: a lead
    point's circle must be entered, by a vehicle on that path, within ε − γ_i of the site.
    """
    wp = _local(problem, item)
    site = problem.site(note.site).xy_m
    limit = arrival.radius_m + 0.02  # 1e-7° is about 1.1 cm: the integer encoding may move a point by that much
    if note.placement == DeliveryPlacement.SITE:
        off = math.dist(wp, arrival.nominal_xy_m)
        out = []
        if off > limit:
            out.append(
                f"site {note.site}: the nominal arrival point is {off:.2f} m from the delivery waypoint, "
                f"more than ε − γ = {arrival.radius_m:.2f} m"
            )
        if not arrival.fallback and item.param2 > arrival.radius_m + 1e-4 and arrival.radius_m >= 1.0:
            out.append(f"site {note.site}: acceptance radius {item.param2:g} m exceeds ε − γ = {arrival.radius_m:.2f} m")
        return out
    if note.placement == DeliveryPlacement.RELEASE_POINT:
        # completed inside param2 of the waypoint (or abeam it): the far edge must stay in the circle
        honoured = mission.profile.param2 != Param2Rule.IGNORED
        reach = math.dist(wp, site) + (item.param2 if honoured else 0.0)
        where = "the waypoint's acceptance circle reaches" if honoured else "the waypoint lies"
    else:
        # param2 travels as float32 and the waypoint at 1e-7°: a path that only touches the circle counts
        entry = _circle_entry(route_xy_m, after_s, wp, item.param2 + 0.05)
        if entry is None:
            return [f"site {note.site}: the nominal path never enters the {item.param2:g} m acceptance circle of its lead point"]
        reach, where = math.dist(entry, site), "the nominal path enters the lead point's acceptance circle"
    if reach > limit and arrival.radius_m >= 1.0:
        return [f"site {note.site}: {where} {reach:.2f} m from the site, more than ε − γ = {arrival.radius_m:.2f} m"]
    return []


def check_mission(plan: Plan, mission: Mission) -> list[str]:
    """Independent check of a built mission against its plan; [] when every delivery is sound.

    Where the delivery's placement says the autopilot releases must lie within the plan's ε − γ_i of
    the site: a waypoint at the site within ε − γ_i of the nominal arrival point, with a radius not
    above it; a waypoint at the release point with its acceptance circle inside the delivery circle;
    a lead point whose acceptance circle the nominal path enters within ε − γ_i of the site.

    Parameters
    ----------
    plan : Plan
        The plan the mission was built from.
    mission : Mission
        One UAV's mission (:func:`build_mission`).

    Returns
    -------
    list of str
        One sentence per problem (site, distance m, radius m); [] when sound.
    """
    problem = plan.problem()
    route = plan.vehicle(mission.vehicle_id).route
    problems: list[str] = []
    by_seq = {it.seq: it for it in mission.items}
    if [d.site for d in mission.deliveries] != list(route.sequence):
        problems.append(f"deliveries {[d.site for d in mission.deliveries]} do not follow the sequence {list(route.sequence)}")
    traj = route.trajectory
    path = (
        (np.asarray(traj.x_m, float), np.asarray(traj.y_m, float), np.asarray(traj.t_s, float))
        if traj is not None and len(traj.t_s) >= 2 else
        (np.array([a.nominal_xy_m[0] for a in route.arrivals]), np.array([a.nominal_xy_m[1] for a in route.arrivals]),
         np.array([a.time_s for a in route.arrivals]))
    )
    after_s = 0.0
    for note, arrival in zip(mission.deliveries, route.arrivals, strict=False):
        item = by_seq.get(note.seq)
        if item is None or item.command != CMD_NAV_WAYPOINT:
            problems.append(f"site {note.site}: seq {note.seq} is not a NAV_WAYPOINT")
            continue
        problems.extend(_check_release(problem, mission, note, arrival, item, path, after_s))
        after_s = arrival.time_s
        follow = by_seq.get(note.seq + 1)
        if follow is None or follow.command not in (CMD_DO_GRIPPER, CMD_DO_SET_SERVO):
            problems.append(f"site {note.site}: no payload release follows the delivery waypoint")
    seqs = [it.seq for it in mission.items]
    if seqs != list(range(len(seqs))):
        problems.append("items are not numbered 0, 1, 2, …")
    return problems
