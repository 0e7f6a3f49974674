"""Kinematics, navigation and mission execution of one fixed-wing UAV (no sockets, plain floats).

The airframe follows the planner's model: the air-relative velocity has magnitude V (airspeed) and
heading ψ (from east, counter-clockwise); V' is limited by the tangential acceleration bounds, ψ' by
the turn-rate bounds; the ground velocity is the air velocity plus the wind. Guidance is the L1 law
(Park, Deyst & How, 2004) on the believed position: the reference point lies one L1 distance ahead
on the path the coming waypoints draw, from the previous waypoint through the current one and on,
so the vehicle starts a turn as the path bends instead of after it passed the waypoint. On a
straight leg this is ArduPlane's L1 controller; on a path of short chords it flies the arc they
sample, as a pure-pursuit tracker does.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pymap3d

from sim._mavlink import dialect as d
from sim.config import NavigationConfig, Origin, VehicleConfig
from sim.mission import RELATIVE_FRAMES, MissionItem

RELEASE_COMMANDS = frozenset({d.MAV_CMD_DO_GRIPPER, d.MAV_CMD_DO_SET_SERVO})
LOITER_COMMANDS = frozenset({d.MAV_CMD_NAV_LOITER_UNLIM, d.MAV_CMD_NAV_LOITER_TIME})
TWO_PI = 2.0 * math.pi


def _wrap(angle: float) -> float:
    return (angle + math.pi) % TWO_PI - math.pi


def _clip(v: float, lo: float, hi: float) -> float:
    return lo if v < lo else hi if v > hi else v


@dataclass(frozen=True)
class PositionSample:
    time_s: float
    true_xy_m: tuple[float, float]
    believed_xy_m: tuple[float, float]
    alt_m: float
    airspeed_m_s: float
    heading_rad: float
    wind_m_s: tuple[float, float]
    mission_seq: int


@dataclass(frozen=True)
class FlightEvent:
    time_s: float
    kind: str
    message: str
    seq: int | None = None


@dataclass(frozen=True)
class Delivery:
    """A payload release: where the vehicle truly was, where it thought it was, and the true miss."""

    time_s: float
    mission_time_s: float
    release_seq: int
    waypoint_seq: int
    command: int
    true_xy_m: tuple[float, float]
    believed_xy_m: tuple[float, float]
    waypoint_xy_m: tuple[float, float]
    true_lat_deg: float
    true_lon_deg: float
    acceptance_radius_m: float
    miss_distance_m: float
    believed_miss_m: float

    @property
    def within_radius(self) -> bool:
        return self.miss_distance_m <= self.acceptance_radius_m


@dataclass
class FlightLog:
    positions: list[PositionSample] = field(default_factory=list)
    events: list[FlightEvent] = field(default_factory=list)
    deliveries: list[Delivery] = field(default_factory=list)
    reached: list[tuple[int, float, float]] = field(default_factory=list)  # seq, time_s, believed distance m


@dataclass(frozen=True)
class _Target:
    """A mission item made local: east/north position and relative altitude."""

    seq: int
    command: int
    xy_m: tuple[float, float] | None
    alt_rel_m: float | None
    radius_m: float
    item: MissionItem


class Flight:
    """State of one airframe and the execution of its mission.

    ``step(dt, wind_x, wind_y)`` advances by one physics step; callbacks report what a MAVLink
    vehicle announces (item reached, current changed, statustext).
    """

    def __init__(
        self,
        vehicle: VehicleConfig,
        origin: Origin,
        navigation: NavigationConfig,
        wind_mean_m_s: tuple[float, float],
        rng: np.random.Generator,
        *,
        on_reached: Callable[[int], None] = lambda seq: None,
        on_current: Callable[[int], None] = lambda seq: None,
        on_text: Callable[[str, int], None] = lambda text, severity: None,
        log_interval_s: float = 1.0,
    ):
        self.cfg = vehicle
        self.origin = origin
        self.nav = navigation
        self.mu_x, self.mu_y = (float(v) for v in wind_mean_m_s)
        self._rng = rng
        self._on_reached = on_reached
        self._on_current = on_current
        self._on_text = on_text
        self.log_interval_s = log_interval_s
        self.log = FlightLog()
        self.vmin, self.vmax = vehicle.airspeed_m_s
        self.amin, self.amax = vehicle.tangential_accel_m_s2
        self.wmin, self.wmax = vehicle.turn_rate_rad_s
        self.home_xy_m = (float(vehicle.start_xy_m[0]), float(vehicle.start_xy_m[1]))
        self.time_s = 0.0
        self.mission_start_s: float | None = None
        self.targets: list[_Target] = []
        self.current_seq = vehicle.first_mission_seq
        self.mode = "MANUAL"
        self.armed = False
        self.mission_complete = False
        self.wind_x = self.mu_x
        self.wind_y = self.mu_y
        self._jump_counts: dict[int, int] = {}
        # ArduPilot's cached NAV command: the old mission's target, flown after an in-flight replace
        self._cached: _Target | None = None
        self._path_key: tuple[int, tuple[float, float]] | None = None
        self._path: list[tuple[float, float]] = []
        self._leg_dir = (math.cos(vehicle.start_heading_rad), math.sin(vehicle.start_heading_rad))
        self._reset_airframe()

    # -- set-up --------------------------------------------------------------------------------
    def _reset_airframe(self) -> None:
        c = self.cfg
        self.x, self.y = self.home_xy_m
        self.bx, self.by = self.x, self.y
        self.heading = float(c.start_heading_rad)
        self.airspeed = float(c.start_speed_m_s)
        self.speed_cmd = float(c.start_speed_m_s)
        self.alt = float(c.cruise_alt_m)
        self.alt_cmd = float(c.cruise_alt_m)
        self.leg_from: tuple[float, float] = (self.bx, self.by)
        self.turn_rate_rad_s = 0.0
        self.accel_m_s2 = 0.0
        self.climb_m_s = 0.0
        self.loiter_center: tuple[float, float] | None = None
        self.loiter_until_s: float | None = None
        self._next_log_s = self.time_s

    def to_local(self, item: MissionItem) -> tuple[float, float] | None:
        if item.x == 0 and item.y == 0:
            return None  # MAVLink's "no position": loiter / RTL here
        e, n, _u = pymap3d.geodetic2enu(item.lat_deg, item.lon_deg, self.origin.alt_m, *self._origin3)
        return float(e), float(n)

    def to_geodetic(self, x_m: float, y_m: float) -> tuple[float, float]:
        lat, lon, _h = pymap3d.enu2geodetic(x_m, y_m, 0.0, *self._origin3)
        return float(lat), float(lon)

    @property
    def _origin3(self) -> tuple[float, float, float]:
        return (self.origin.lat_deg, self.origin.lon_deg, self.origin.alt_m)

    def load_mission(self, items: list[MissionItem]) -> None:
        self._load_targets(items)
        self.set_current(self.cfg.first_mission_seq if len(self.targets) > self.cfg.first_mission_seq else 0)

    def replace_mission_in_flight(self, items: list[MissionItem]) -> str:
        """A new mission stored while flying AUTO, taken up the way each autopilot does; says how.

        ArduPilot (AP_Mission, MissionItemProtocol_Waypoints): the items are rewritten in place and the
        index of the running NAV command is kept, but the command itself stays cached: the vehicle
        flies on to the old target and then goes on at the next index of the *new* mission (past its
        end: mission complete). MISSION_SET_CURRENT / DO_SET_MISSION_CURRENT restart it at once.
        PX4 (mavlink_mission.cpp, MissionBase::updateMavlinkMission): the item uploaded with current = 1
        becomes current at once; with none marked, the old index is kept, clamped to the new mission.
        generic: starts the new mission from its first item.
        """
        old_seq, old_target = self.current_seq, self._current_target()
        self._load_targets(items)
        n = len(self.targets)
        if not n:
            return "mission cleared"
        if self.cfg.autopilot == "ardupilot":
            self.current_seq = old_seq
            self._cached = old_target
            self._path_key = None
            return f"index {old_seq} kept, its old target flown until reached (ArduPilot)"
        if self.cfg.autopilot == "px4":
            marked = [t.seq for t in self.targets if t.item.current]
            seq = marked[0] if marked else min(max(old_seq, 0), n - 1)
            self.set_current(seq)
            self._run_do_items()
            how = "the item marked current" if marked else "the old index, clamped"
            return f"current {seq}: {how} (PX4)"
        self.set_current(self.cfg.first_mission_seq if n > self.cfg.first_mission_seq else 0)
        self._run_do_items()
        return f"restarted at item {self.current_seq} (generic)"

    def _load_targets(self, items: list[MissionItem]) -> None:
        targets = []
        for it in items:
            xy = self.to_local(it) if it.command in (d.MAV_CMD_NAV_WAYPOINT, *LOITER_COMMANDS, d.MAV_CMD_NAV_LAND) else None
            if it.frame in RELATIVE_FRAMES:
                alt: float | None = it.z
            elif it.command < 100 and it.command != d.MAV_CMD_NAV_RETURN_TO_LAUNCH:
                alt = it.z - self.origin.alt_m
            else:
                alt = None
            radius = it.param2 if it.command == d.MAV_CMD_NAV_WAYPOINT and math.isfinite(it.param2) else 0.0
            targets.append(_Target(it.seq, it.command, xy, alt, max(radius, 0.0), it))
        self.targets = targets
        self._path_key = None
        self._jump_counts = {}
        self._cached = None
        self.mission_complete = False

    def set_current(self, seq: int) -> bool:
        if self.targets and not 0 <= seq < len(self.targets):
            return False
        self._cached = None
        if self.cfg.autopilot == "ardupilot" and seq == 0 and len(self.targets) > 1:
            seq = 1  # seq 0 is home, never flown
        self.current_seq = seq
        self.mission_complete = False
        self.leg_from = (self.bx, self.by)
        self.loiter_center = None
        self.loiter_until_s = None
        self._on_current(seq)
        return True

    def arm(self) -> None:
        if not self.armed:
            self.armed = True
            self._reset_airframe()
            self.event("armed", "armed")
            if self.mode == "AUTO":
                self._begin_auto()

    def disarm(self) -> None:
        if self.armed:
            self.armed = False
            self.event("disarmed", "disarmed")

    def set_mode(self, mode: str) -> None:
        if mode == self.mode:
            return
        self.mode = mode
        self.event("mode", f"mode {mode}")
        self.loiter_center = None
        self.loiter_until_s = None
        if mode == "AUTO" and self.armed:
            self._begin_auto()

    def _begin_auto(self) -> None:
        if self.mission_start_s is None:
            self.mission_start_s = self.time_s
        self.leg_from = (self.bx, self.by)
        self.event("mission", f"mission started at item {self.current_seq}", self.current_seq)
        self._run_do_items()

    def event(self, kind: str, message: str, seq: int | None = None) -> None:
        self.log.events.append(FlightEvent(round(self.time_s, 3), kind, message, seq))

    # -- one physics step ---------------------------------------------------------------------
    def step(self, dt: float, wind_x: float, wind_y: float) -> None:
        self.time_s += dt
        self.wind_x, self.wind_y = wind_x, wind_y
        if not self.armed:
            return
        if self.mission_start_s is None and self.mode == "MANUAL":
            # Armed on the launcher: the plan's t = 0 is the start state (position, airspeed, heading)
            # at the moment the mission starts, so the airframe waits in it rather than drifting
            # ahead for however long the ground station takes between ARM and AUTO.
            return
        turn_cmd = self._guidance()
        w = _clip(turn_cmd, self.wmin, self.wmax)
        a = _clip((self.speed_cmd - self.airspeed) / dt, self.amin, self.amax)
        self.turn_rate_rad_s, self.accel_m_s2 = w, a  # what ATTITUDE and VFR_HUD report
        self.airspeed = _clip(self.airspeed + a * dt, self.vmin, self.vmax)
        self.heading = _wrap(self.heading + w * dt)
        vax = self.airspeed * math.cos(self.heading)
        vay = self.airspeed * math.sin(self.heading)
        self.x += (vax + wind_x) * dt
        self.y += (vay + wind_y) * dt
        if self.nav.mode == "dead-reckoning":
            self.bx += (vax + self.mu_x) * dt
            self.by += (vay + self.mu_y) * dt
        elif self.nav.gnss_noise_m > 0:
            n = self._rng.normal(0.0, self.nav.gnss_noise_m, 2)
            self.bx, self.by = self.x + float(n[0]), self.y + float(n[1])
        else:
            self.bx, self.by = self.x, self.y
        climb = self.cfg.climb_rate_m_s * dt
        step_m = _clip(self.alt_cmd - self.alt, -climb, climb)
        self.alt += step_m
        self.climb_m_s = step_m / dt
        if self.mode == "AUTO":
            self._check_progress()
        if self.time_s + 1e-9 >= self._next_log_s:
            self._next_log_s = self.time_s + self.log_interval_s
            self.log.positions.append(self.sample())

    def sample(self) -> PositionSample:
        return PositionSample(
            round(self.time_s, 3),
            (self.x, self.y),
            (self.bx, self.by),
            self.alt,
            self.airspeed,
            self.heading,
            (self.wind_x, self.wind_y),
            self.current_seq,
        )

    @property
    def believed_ground_velocity(self) -> tuple[float, float]:
        vax = self.airspeed * math.cos(self.heading)
        vay = self.airspeed * math.sin(self.heading)
        if self.nav.mode == "dead-reckoning":
            return vax + self.mu_x, vay + self.mu_y
        return vax + self.wind_x, vay + self.wind_y

    # -- guidance -------------------------------------------------------------------------------
    def _guidance(self) -> float:
        if self.mode == "AUTO" and not self.mission_complete and self.loiter_center is None:
            tgt = self._current_target()
            if tgt is not None:
                dest = tgt.xy_m if tgt.xy_m is not None else self.home_xy_m
                if tgt.alt_rel_m is not None:
                    self.alt_cmd = tgt.alt_rel_m
                if tgt.command == d.MAV_CMD_NAV_WAYPOINT:
                    return self._pursue(self._path_ahead())
                return self._l1(self.leg_from, dest)
        if self.mode == "RTL" and self.loiter_center is None:
            if math.hypot(self.bx - self.home_xy_m[0], self.by - self.home_xy_m[1]) <= self.loiter_radius_m:
                self.loiter_center = self.home_xy_m
            else:
                return self._l1(self.leg_from, self.home_xy_m)
        if self.mode in ("LOITER", "RTL", "AUTO"):
            if self.loiter_center is None:
                self.loiter_center = (self.bx, self.by)
            return self._loiter(self.loiter_center)
        return 0.0

    @property
    def loiter_radius_m(self) -> float:
        # a circle the vehicle can hold at full airspeed with the mean wind pushing it, with slack
        return 1.5 * (self.airspeed + math.hypot(self.mu_x, self.mu_y)) / self.wmax

    def _l1(self, a: tuple[float, float], b: tuple[float, float]) -> float:
        return self._pursue([a, b])

    @staticmethod
    def _completes_on_arrival(prev: tuple[float, float], tgt: _Target) -> bool:
        """Whether a waypoint is reached the moment it becomes current after ``prev`` is reached.

        Such a waypoint (a delivery whose acceptance circle holds the approach point) does not bend
        the path: the vehicle never flies towards it.
        """
        assert tgt.xy_m is not None
        return math.hypot(tgt.xy_m[0] - prev[0], tgt.xy_m[1] - prev[1]) <= tgt.radius_m

    def _path_ahead(self) -> list[tuple[float, float]]:
        """The path the guidance follows: the leg's start, then where each coming waypoint completes.

        It runs over the coming NAV_WAYPOINTs (DO items in between do not move the vehicle) until a
        command that does not simply pass a point, or until it is long enough for the L1 look-ahead.
        """
        key = (self.current_seq, self.leg_from)
        if self._path_key == key:
            return self._path
        pts = [self.leg_from]
        length, horizon = 0.0, 4.0 * self.cfg.l1_damping * self.cfg.l1_period_s * self.vmax / math.pi
        coming = self.targets[self.current_seq :]
        if self._cached is not None:
            coming = [self._cached, *self.targets[self.current_seq + 1 :]]
        for tgt in coming:
            if tgt.command >= 176:
                continue
            if tgt.command != d.MAV_CMD_NAV_WAYPOINT or tgt.xy_m is None:
                break
            # A coming waypoint that will complete on arrival does not shape the path; the current
            # one, not reached yet, does on ArduPilot and PX4: they track the leg towards it (L1 on
            # prev_WP → next_WP), so a vehicle that came out of the approach point wide turns in.
            generic_skip = self.cfg.autopilot == "generic" and tgt.seq == self.current_seq
            if (tgt.seq != self.current_seq or generic_skip) and self._completes_on_arrival(pts[-1], tgt):
                continue
            length += math.hypot(tgt.xy_m[0] - pts[-1][0], tgt.xy_m[1] - pts[-1][1])
            pts.append(tgt.xy_m)
            if length > horizon:
                break
        if len(pts) == 1:
            cur = self._current_target()
            pts.append(cur.xy_m if cur is not None and cur.xy_m is not None else (self.bx, self.by))
        self._path_key, self._path = key, pts
        return pts

    def _pursue(self, path: list[tuple[float, float]]) -> float:
        """Turn-rate command of the L1 law towards the point one L1 distance ahead on ``path``."""
        vgx, vgy = self.believed_ground_velocity
        vg = max(math.hypot(vgx, vgy), 0.1)
        l1 = max(self.cfg.l1_damping * self.cfg.l1_period_s * vg / math.pi, 1.0)
        ax_, ay_ = path[0]
        bx_, by_ = path[1]
        abx, aby = bx_ - ax_, by_ - ay_
        ab = math.hypot(abx, aby)
        if ab < 1e-6:
            rx, ry = bx_, by_
        else:
            ux, uy = abx / ab, aby / ab
            px, py = self.bx - ax_, self.by - ay_
            along = px * ux + py * uy
            xtrack = ux * py - uy * px
            # Far off the path the look-ahead shrinks to the 45° intercept ArduPlane also flies.
            ahead = math.sqrt(max(l1 * l1 - xtrack * xtrack, 0.5 * l1 * l1))
            rx, ry = self._point_along(path, max(along, 0.0) + ahead)
        tx, ty = rx - self.bx, ry - self.by
        dist = max(math.hypot(tx, ty), 1.0)
        nu = math.atan2(vgx * ty - vgy * tx, vgx * tx + vgy * ty)
        nu = _clip(nu, -math.pi / 2, math.pi / 2)
        k_l1 = 4.0 * self.cfg.l1_damping**2
        lat_acc = k_l1 * vg * vg / dist * math.sin(nu)
        return lat_acc / vg

    @staticmethod
    def _point_along(path: list[tuple[float, float]], s_m: float) -> tuple[float, float]:
        """The point ``s_m`` metres along the polyline, continuing its last leg beyond the end."""
        last = len(path) - 2
        for i in range(last + 1):
            (x0, y0), (x1, y1) = path[i], path[i + 1]
            seg = math.hypot(x1 - x0, y1 - y0)
            if s_m <= seg or i == last:
                if seg < 1e-9:
                    return x1, y1
                f = s_m / seg
                return x0 + f * (x1 - x0), y0 + f * (y1 - y0)
            s_m -= seg
        return path[-1]

    def _loiter(self, center: tuple[float, float]) -> float:
        r_target = self.loiter_radius_m
        dx, dy = self.bx - center[0], self.by - center[1]
        r = math.hypot(dx, dy)
        direction = 1.0  # counter-clockwise
        tgt = self._current_target() if self.mode == "AUTO" else None
        if tgt is not None and tgt.command in LOITER_COMMANDS:
            p3 = tgt.item.param3
            if math.isfinite(p3) and abs(p3) > r_target:
                r_target = abs(p3)
            if math.isfinite(p3) and p3 > 0:
                direction = -1.0  # MAVLink: positive radius = clockwise
        course_des = math.atan2(dy, dx) + direction * (math.pi / 2 + math.atan((r - r_target) / (0.5 * r_target)))
        vgx, vgy = self.believed_ground_velocity
        err = _wrap(course_des - math.atan2(vgy, vgx))
        return 0.5 * err

    # -- mission progress -------------------------------------------------------------------------
    def _current_target(self) -> _Target | None:
        if self._cached is not None:
            return self._cached
        if 0 <= self.current_seq < len(self.targets):
            return self.targets[self.current_seq]
        return None

    def _check_progress(self) -> None:
        if self.mission_complete:
            return
        tgt = self._current_target()
        if tgt is None:
            return
        if self.loiter_center is not None:
            timed = tgt.command == d.MAV_CMD_NAV_LOITER_TIME and self.loiter_until_s is not None
            if timed and self.time_s >= (self.loiter_until_s or 0.0):
                self.loiter_center = None
                self.leg_from = (self.bx, self.by)
                self._advance()
            return
        dest = tgt.xy_m if tgt.xy_m is not None else (self.home_xy_m if tgt.command == d.MAV_CMD_NAV_RETURN_TO_LAUNCH else None)
        if tgt.command == d.MAV_CMD_NAV_WAYPOINT:
            assert dest is not None
            if self._waypoint_reached(tgt, dest):
                self._reach(tgt)
                if self.cfg.autopilot != "generic" or not self._completes_on_arrival(self.leg_from, tgt):
                    lx, ly = dest[0] - self.leg_from[0], dest[1] - self.leg_from[1]
                    norm = math.hypot(lx, ly)
                    if norm > 1e-6:
                        self._leg_dir = (lx / norm, ly / norm)
                    self.leg_from = dest  # the next leg runs from this waypoint (ArduPlane's prev_WP_loc)
                self._advance()
        elif tgt.command in LOITER_COMMANDS or tgt.command == d.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            center = dest if dest is not None else (self.bx, self.by)
            if math.hypot(self.bx - center[0], self.by - center[1]) <= self.loiter_radius_m:
                self._reach(tgt)
                self.loiter_center = center
                if tgt.command == d.MAV_CMD_NAV_LOITER_TIME:
                    self.loiter_until_s = self.time_s + max(tgt.item.param1, 0.0)
                else:
                    self._finish(f"loitering at item {tgt.seq}")
        elif tgt.command == d.MAV_CMD_NAV_LAND:
            assert dest is not None
            if self._passed(self.leg_from, dest, max(tgt.radius_m, 5.0)):
                self._reach(tgt)
                self._finish("landed")
                self.disarm()
        else:
            # take-off (we are airborne already) and NAV commands we do not fly complete at once
            self._reach(tgt)
            self._advance()

    def l1_distance_m(self) -> float:
        """The L1 look-ahead at the current ground speed: ζ·P·V/π (the distance PX4 switches at)."""
        vgx, vgy = self.believed_ground_velocity
        return self.cfg.l1_damping * self.cfg.l1_period_s * max(math.hypot(vgx, vgy), 0.1) / math.pi

    def _waypoint_reached(self, tgt: _Target, dest: tuple[float, float]) -> bool:
        """Each flavour's own rule for a NAV_WAYPOINT.

        ArduPlane (commands_logic.cpp ``verify_nav_wp``): within param2 (param2 = 0: its turn distance
        from WP_RADIUS, here the L1 distance), or past the finish line through the waypoint, square to
        the leg. PX4 fixed-wing (navigator ``get_acceptance_radius``): within param2 raised to the
        position controller's switch distance, the L1 distance; no finish line. Generic: within
        param2 or past the finish line. Copters: :meth:`_copter_reached`.
        """
        dist = math.hypot(self.bx - dest[0], self.by - dest[1])
        if self.cfg.kind == "copter" and self.cfg.autopilot != "generic":
            return self._copter_reached(tgt, dest, dist)
        if self.cfg.autopilot == "generic" and self._completes_on_arrival(self.leg_from, tgt):
            # The generic vehicle's own rule: its circle holds the previous waypoint, which completed
            # a few metres short; the finish line is then the one through that point, square to the
            # leg that led there, so the vehicle never turns back for it.
            dx, dy = self.bx - self.leg_from[0], self.by - self.leg_from[1]
            return dist <= tgt.radius_m or dx * self._leg_dir[0] + dy * self._leg_dir[1] >= 0.0
        if self.cfg.autopilot == "px4":
            # PX4 has no finish line; the emulator keeps one as a safety net, because its guidance,
            # unlike PX4's, would orbit a waypoint that lies inside its turn circle for ever.
            return dist <= max(tgt.radius_m, self.l1_distance_m()) or self._passed(self.leg_from, dest, 0.0)
        radius = tgt.radius_m
        if radius <= 0 and self.cfg.autopilot == "ardupilot":
            radius = self.l1_distance_m()
        return self._passed(self.leg_from, dest, radius)

    def _copter_reached(self, tgt: _Target, dest: tuple[float, float], dist: float) -> bool:
        """ArduCopter (AC_WPNav ``advance_wp_target_along_track``) ignores param2: a waypoint with no
        hold time followed by another ("fast") completes when its intermediate target reaches it, one
        with a hold when the vehicle is also within WPNAV_RADIUS. PX4 multicopter (mission_block.cpp
        ``is_mission_item_reached``): within param2, NAV_ACC_RAD when param2 is 0.

        The airframe is the planner's (it cannot stop or turn on the spot), so the target reaching a
        fast waypoint is modelled by the vehicle reaching the line through it square to the leg, and
        every copter waypoint also completes there, so that a point inside the turn circle is not
        orbited for ever (a real copter slows down and gets there).
        """
        if self.cfg.autopilot == "ardupilot":
            return self._passed(self.leg_from, dest, self.cfg.wpnav_radius_m)
        radius = tgt.radius_m if tgt.radius_m > 0 else (self.cfg.nav_acc_rad_m if self.cfg.autopilot == "px4" else 0.0)
        return dist <= radius or self._passed(self.leg_from, dest, 0.0)

    def _passed(self, a: tuple[float, float], b: tuple[float, float], radius_m: float) -> bool:
        dx, dy = self.bx - b[0], self.by - b[1]
        if dx * dx + dy * dy <= radius_m * radius_m:
            return True
        # ArduPlane also completes a waypoint when the line through it, square to the leg, is crossed
        abx, aby = b[0] - a[0], b[1] - a[1]
        return abx * dx + aby * dy > 0 and (abx * abx + aby * aby) > 1.0

    def _reach(self, tgt: _Target) -> None:
        dest = tgt.xy_m if tgt.xy_m is not None else (self.bx, self.by)
        self.log.reached.append((tgt.seq, round(self.time_s, 3), math.hypot(self.bx - dest[0], self.by - dest[1])))
        self._on_reached(tgt.seq)

    def _advance(self) -> None:
        self._cached = None
        self.current_seq += 1
        self._run_do_items()
        if self.current_seq >= len(self.targets):
            self.current_seq = len(self.targets) - 1 if self.targets else 0
            self._finish("mission complete")
            if self.cfg.autopilot == "ardupilot":
                self.set_mode("RTL")
                self.leg_from = (self.bx, self.by)
            return
        self._on_current(self.current_seq)

    def _finish(self, why: str) -> None:
        if not self.mission_complete:
            self.mission_complete = True
            self.event("mission_complete", why, self.current_seq)
            self._on_text(f"Mission: {why}", d.MAV_SEVERITY_INFO)

    def _run_do_items(self) -> None:
        """DO commands between NAV commands run at once, as soon as they become current."""
        guard = 0
        while 0 <= self.current_seq < len(self.targets):
            tgt = self.targets[self.current_seq]
            if tgt.command < 176:
                return
            guard += 1
            if guard > 10 * len(self.targets) + 10:
                self._finish("DO_JUMP loop stopped")
                return
            it = tgt.item
            if tgt.command == d.MAV_CMD_DO_CHANGE_SPEED:
                # param1 speed type (airspeed or ground speed: both flown as airspeed), param2 m/s, −1 = keep
                if math.isfinite(it.param2) and it.param2 > 0:
                    self.speed_cmd = _clip(it.param2, self.vmin, self.vmax)
                    self.event("speed", f"speed {self.speed_cmd:.2f} m/s", tgt.seq)
            elif tgt.command in RELEASE_COMMANDS:
                is_release = tgt.command == d.MAV_CMD_DO_SET_SERVO or (
                    tgt.command == d.MAV_CMD_DO_GRIPPER and int(it.param2) == d.GRIPPER_ACTION_RELEASE
                )
                if is_release:
                    self._release(tgt)
            elif tgt.command == d.MAV_CMD_DO_JUMP:
                done = self._jump_counts.get(tgt.seq, 0)
                repeat = int(it.param2)
                if repeat < 0 or done < repeat:
                    self._jump_counts[tgt.seq] = done + 1
                    self.current_seq = int(it.param1)
                    continue
            self.current_seq += 1

    def _release(self, tgt: _Target) -> None:
        wp = None
        for k in range(tgt.seq - 1, -1, -1):
            prev = self.targets[k]
            if prev.command == d.MAV_CMD_NAV_WAYPOINT:
                wp = prev
                break
            if prev.command < 176:
                break
        lat, lon = self.to_geodetic(self.x, self.y)
        start = self.mission_start_s if self.mission_start_s is not None else 0.0
        if wp is None or wp.xy_m is None:
            self.event("release", f"payload released at item {tgt.seq} with no delivery waypoint before it", tgt.seq)
            self._on_text(f"Payload released (item {tgt.seq}), no delivery waypoint", d.MAV_SEVERITY_WARNING)
            return
        miss = math.hypot(self.x - wp.xy_m[0], self.y - wp.xy_m[1])
        believed = math.hypot(self.bx - wp.xy_m[0], self.by - wp.xy_m[1])
        delivery = Delivery(
            time_s=round(self.time_s, 3),
            mission_time_s=round(self.time_s - start, 3),
            release_seq=tgt.seq,
            waypoint_seq=wp.seq,
            command=tgt.command,
            true_xy_m=(self.x, self.y),
            believed_xy_m=(self.bx, self.by),
            waypoint_xy_m=wp.xy_m,
            true_lat_deg=lat,
            true_lon_deg=lon,
            acceptance_radius_m=wp.radius_m,
            miss_distance_m=miss,
            believed_miss_m=believed,
        )
        self.log.deliveries.append(delivery)
        self.event("release", f"payload released at item {tgt.seq}, miss {miss:.1f} m", tgt.seq)
        # An autopilot states only what it believes (ArduPlane: "Reached waypoint #n dist m"); the true
        # miss, which dead reckoning cannot see, stays in the flight log.
        self._on_text(
            f"Payload released item {tgt.seq} wp {wp.seq}: miss {believed:.1f} m (radius {wp.radius_m:.1f} m) "
            f"t={delivery.mission_time_s:.1f}s",
            d.MAV_SEVERITY_NOTICE,
        )
