"""What an emulated vehicle is: kinematic limits, wind, navigation, link faults (frozen dataclasses).

Conventions: ``xy`` is local east/north metres about the geodetic origin, headings are from east,
counter-clockwise (the planner's convention); MAVLink's from-north headings appear only in telemetry.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from sim.errors import EmulatorConfigError

Autopilot = Literal["generic", "px4", "ardupilot"]
Kind = Literal["plane", "copter"]
KINDS: tuple[str, ...] = ("plane", "copter")
Navigation = Literal["gnss", "dead-reckoning"]
AUTOPILOTS: tuple[str, ...] = ("generic", "px4", "ardupilot")
NAVIGATIONS: tuple[str, ...] = ("gnss", "dead-reckoning")


def _pair(value: tuple[float, float], what: str, *, ordered: bool = True) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError):
        raise EmulatorConfigError(f"{what} must be a pair of numbers [min, max], got {value!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise EmulatorConfigError(f"{what} must be finite, got [{lo:g}, {hi:g}]")
    if ordered and lo > hi:
        raise EmulatorConfigError(f"{what}: lower bound {lo:g} is above upper bound {hi:g}")
    return lo, hi


@dataclass(frozen=True)
class Origin:
    """Geodetic origin of the local east/north frame (WGS-84, altitude above mean sea level)."""

    lat_deg: float
    lon_deg: float
    alt_m: float = 0.0

    def __post_init__(self) -> None:
        if not -90.0 <= self.lat_deg <= 90.0 or not -180.0 <= self.lon_deg <= 180.0:
            raise EmulatorConfigError(f"origin ({self.lat_deg}, {self.lon_deg}) is not a valid latitude/longitude")


@dataclass(frozen=True)
class VehicleConfig:
    """One UAV: identity, start state and the limits its autopilot flies by.

    ``kind`` selects the autopilot's copter or plane rules (waypoint completion, HEARTBEAT type); the
    airframe is the planner's model for both (airspeed bounds, acceleration and turn-rate limits).
    """

    id: str
    system_id: int
    start_xy_m: tuple[float, float] = (0.0, 0.0)
    start_speed_m_s: float = 15.0
    start_heading_rad: float = 0.0
    airspeed_m_s: tuple[float, float] = (10.0, 30.0)
    tangential_accel_m_s2: tuple[float, float] = (-3.0, 3.0)
    turn_rate_rad_s: tuple[float, float] = (-0.3, 0.3)
    cruise_alt_m: float = 100.0
    autopilot: Autopilot = "generic"
    kind: Kind = "plane"
    climb_rate_m_s: float = 5.0
    # Copter acceptance radii: ArduCopter's WPNAV_RADIUS (default 200 cm; it ignores param2) and
    # PX4's NAV_ACC_RAD (default 10 m), which PX4 uses when a waypoint's param2 is 0.
    wpnav_radius_m: float = 2.0
    nav_acc_rad_m: float = 10.0
    # L1 guidance period. ArduPlane's NAVL1_PERIOD default (17-20 s) allows for a real roll response;
    # these kinematics turn at once, and the look-ahead (L1 = ζ·P·V/π, 127 m at 50 m/s) is what makes
    # the vehicle start a turn early: 8 s keeps a max-rate turn of the plan within ~3 m (12 s: ~5 m).
    l1_period_s: float = 8.0
    l1_damping: float = 0.75
    # What the vehicle does in AUTO when the ground station's heartbeat stops (wall-clock seconds, as the
    # heartbeats are): "continue" (ArduPlane FS_LONG_ACTN = 0 in AUTO, PX4 NAV_DLL_ACT = 0) or "rtl"
    # (FS_LONG_ACTN = 1 / NAV_DLL_ACT = 3). Only after a ground station has been heard at all.
    gcs_failsafe: str = "continue"
    gcs_failsafe_s: float = 5.0  # ArduPlane FS_LONG_TIMEOUT's default (PX4 COM_DL_LOSS_T: 10 s)

    def __post_init__(self) -> None:
        if not self.id:
            raise EmulatorConfigError("vehicle id must be a non-empty string")
        if not 1 <= int(self.system_id) <= 255:
            raise EmulatorConfigError(f"vehicle {self.id}: system_id must be 1..255, got {self.system_id}")
        vmin, vmax = _pair(self.airspeed_m_s, f"vehicle {self.id}: airspeed_m_s")
        if vmin <= 0:
            raise EmulatorConfigError(f"vehicle {self.id}: airspeed_m_s lower bound must be positive, got {vmin:g}")
        amin, amax = _pair(self.tangential_accel_m_s2, f"vehicle {self.id}: tangential_accel_m_s2")
        if not amin < 0 < amax:
            raise EmulatorConfigError(
                f"vehicle {self.id}: tangential_accel_m_s2 must satisfy min < 0 < max, got [{amin:g}, {amax:g}]"
            )
        wmin, wmax = _pair(self.turn_rate_rad_s, f"vehicle {self.id}: turn_rate_rad_s")
        if not wmin < 0 < wmax:
            raise EmulatorConfigError(
                f"vehicle {self.id}: turn_rate_rad_s must satisfy min < 0 < max, got [{wmin:g}, {wmax:g}]"
            )
        if not vmin <= self.start_speed_m_s <= vmax:
            raise EmulatorConfigError(
                f"vehicle {self.id}: start speed {self.start_speed_m_s:g} m/s is outside airspeed_m_s [{vmin:g}, {vmax:g}]"
            )
        if self.autopilot not in AUTOPILOTS:
            raise EmulatorConfigError(
                f"vehicle {self.id}: autopilot must be one of {', '.join(AUTOPILOTS)}, got {self.autopilot!r}"
            )
        if self.kind not in KINDS:
            raise EmulatorConfigError(f"vehicle {self.id}: kind must be one of {', '.join(KINDS)}, got {self.kind!r}")
        if not (self.wpnav_radius_m > 0 and self.nav_acc_rad_m > 0):
            raise EmulatorConfigError(f"vehicle {self.id}: wpnav_radius_m and nav_acc_rad_m must be positive")
        if self.gcs_failsafe not in ("continue", "rtl") or not self.gcs_failsafe_s > 0:
            raise EmulatorConfigError(
                f"vehicle {self.id}: gcs_failsafe must be 'continue' or 'rtl' with gcs_failsafe_s > 0, "
                f"got {self.gcs_failsafe!r}, {self.gcs_failsafe_s!r}"
            )
        if self.cruise_alt_m <= 0 or self.climb_rate_m_s <= 0 or self.l1_period_s <= 0 or self.l1_damping <= 0:
            raise EmulatorConfigError(
                f"vehicle {self.id}: cruise_alt_m, climb_rate_m_s, l1_period_s and l1_damping must be positive"
            )

    @property
    def first_mission_seq(self) -> int:
        """ArduPilot keeps home in seq 0, so its missions start at 1."""
        return 1 if self.autopilot == "ardupilot" else 0


@dataclass(frozen=True)
class WindConfig:
    """Wind = mean μ + a zero-mean gust g(t) whose integral over T has covariance T·Σc, clipped to Λ.

    ``correlation_time_s`` = 0: white gusts, held piecewise constant over ``gust_hold_s`` (see
    :meth:`hold_s`); > 0: a first-order Gauss–Markov process with stationary covariance Σc/(2τ).
    """

    mean_m_s: tuple[float, float] = (0.0, 0.0)
    covariance_m2_s: tuple[tuple[float, float], tuple[float, float]] = ((0.0, 0.0), (0.0, 0.0))
    support_lo_m_s: tuple[float, float] | None = None
    support_hi_m_s: tuple[float, float] | None = None
    correlation_time_s: float = 0.0
    gust_hold_s: float | None = None

    def __post_init__(self) -> None:
        sigma = self.sigma
        if sigma.shape != (2, 2) or not np.all(np.isfinite(sigma)):
            raise EmulatorConfigError(f"wind covariance_m2_s must be a finite 2x2 matrix, got {self.covariance_m2_s!r}")
        if not math.isclose(sigma[0, 1], sigma[1, 0], rel_tol=1e-9, abs_tol=1e-12):
            raise EmulatorConfigError("wind covariance_m2_s must be symmetric")
        eig = np.linalg.eigvalsh(sigma)
        if eig.min() < -1e-12 * max(1.0, abs(eig.max())):
            raise EmulatorConfigError(f"wind covariance_m2_s must be positive semi-definite, eigenvalues {eig}")
        lo, hi = self.support_lo, self.support_hi
        if np.any(lo > self.mu) or np.any(hi < self.mu):
            raise EmulatorConfigError(
                f"wind mean {tuple(self.mu)} lies outside the support box lo={tuple(lo)} hi={tuple(hi)}"
            )
        if self.correlation_time_s < 0 or not math.isfinite(self.correlation_time_s):
            raise EmulatorConfigError(f"wind correlation_time_s must be >= 0, got {self.correlation_time_s}")
        if self.gust_hold_s is not None and not self.gust_hold_s > 0:
            raise EmulatorConfigError(f"wind gust_hold_s must be positive, got {self.gust_hold_s}")

    @classmethod
    def calm(cls) -> WindConfig:
        return cls()

    @property
    def mu(self) -> np.ndarray:
        return np.array(self.mean_m_s, dtype=float)

    @property
    def sigma(self) -> np.ndarray:
        return np.array(self.covariance_m2_s, dtype=float)

    @property
    def support_lo(self) -> np.ndarray:
        return np.array(self.support_lo_m_s if self.support_lo_m_s is not None else (-np.inf, -np.inf), dtype=float)

    @property
    def support_hi(self) -> np.ndarray:
        return np.array(self.support_hi_m_s if self.support_hi_m_s is not None else (np.inf, np.inf), dtype=float)

    @property
    def is_calm(self) -> bool:
        return not np.any(self.sigma) and not np.any(self.mu)

    def hold_s(self, step_s: float) -> float:
        """How long one white-gust sample is held.

        White noise of intensity Σc sampled every Δt has variance Σc/Δt, which for a physics step of
        0.05 s far exceeds any realistic support box (Σc = 0.6 m²/s gives σ = 3.5 m/s against a box
        of ±1.5 m/s), so clipping would destroy the covariance the planner's margins assume. Holding
        each sample for h seconds with variance Σc/h keeps the integral's covariance at T·Σc for T a
        multiple of h; h is chosen so that every axis's box edge lies at least 3σ from the mean
        (clipping then removes < 0.3 % of the variance).
        """
        if self.gust_hold_s is not None:
            return max(self.gust_hold_s, step_s)
        lo_gap = self.mu - self.support_lo
        hi_gap = self.support_hi - self.mu
        gap = np.minimum(lo_gap, hi_gap)
        diag = np.diag(self.sigma)
        need = [9.0 * d / (g * g) for d, g in zip(diag, gap, strict=True) if d > 0 and np.isfinite(g) and g > 0]
        h = max(need, default=step_s)
        # whole number of physics steps so that sample boundaries fall on steps
        return max(step_s, math.ceil(h / step_s - 1e-9) * step_s)


@dataclass(frozen=True)
class LinkFaults:
    """Faults applied to one direction of the link, optionally only to some message types.

    ``message_types`` holds MAVLink message names (``"MISSION_ITEM_INT"``); empty = every message.
    Delays are real (wall-clock) seconds; a random jitter reorders packets.
    """

    drop_probability: float = 0.0
    duplicate_probability: float = 0.0
    delay_s: float = 0.0
    jitter_s: float = 0.0
    message_types: frozenset[str] = frozenset()

    def __post_init__(self) -> None:
        for name in ("drop_probability", "duplicate_probability"):
            p = getattr(self, name)
            if not 0.0 <= p <= 1.0:
                raise EmulatorConfigError(f"{name} must be a probability in [0, 1], got {p}")
        if self.delay_s < 0 or self.jitter_s < 0:
            raise EmulatorConfigError(f"delay_s and jitter_s must be >= 0, got {self.delay_s}, {self.jitter_s}")
        object.__setattr__(self, "message_types", frozenset(t.upper() for t in self.message_types))

    def applies_to(self, message_type: str) -> bool:
        return not self.message_types or message_type in self.message_types


@dataclass(frozen=True)
class FaultConfig:
    """Everything that can go wrong on purpose.

    ``to_vehicle`` / ``from_vehicle``: rules per direction (every matching rule applies).
    ``nack_probability``: per received mission item, answer MISSION_ACK(INVALID_SEQUENCE) and drop the
    item but keep the transfer going, as ArduPilot does, so the client must wait for the re-request.
    ``reboot_after_items``: reboot once when an upload has received that many items.
    ``reboot_keeps_mission``: whether a stored mission survives a reboot (ArduPilot keeps it in EEPROM).
    ``reboot_duration_s``: silent time of a reboot (wall clock).
    ``mission_peer``: how the vehicle times its side of an upload (``fast``, ``spec``, ``ardupilot``,
    ``px4``; see :mod:`sim.mission`), so a client can be tried against the timings real autopilots use.
    ``refuse_in_flight``: answer a mission upload begun while flying AUTO with MISSION_ACK(DENIED) and
    keep the old mission (a vehicle configured to lock its mission in flight).
    """

    to_vehicle: tuple[LinkFaults, ...] = ()
    from_vehicle: tuple[LinkFaults, ...] = ()
    nack_probability: float = 0.0
    reboot_after_items: int | None = None
    reboot_keeps_mission: bool = True
    reboot_duration_s: float = 1.0
    mission_peer: str = "fast"
    refuse_in_flight: bool = False

    def __post_init__(self) -> None:
        from sim.mission import MISSION_PEERS

        if self.mission_peer not in MISSION_PEERS:
            raise EmulatorConfigError(f"mission_peer must be one of {', '.join(MISSION_PEERS)}, got {self.mission_peer!r}")
        if not 0.0 <= self.nack_probability <= 1.0:
            raise EmulatorConfigError(f"nack_probability must be in [0, 1], got {self.nack_probability}")
        if self.reboot_after_items is not None and self.reboot_after_items < 0:
            raise EmulatorConfigError(f"reboot_after_items must be >= 0, got {self.reboot_after_items}")
        if self.reboot_duration_s < 0:
            raise EmulatorConfigError(f"reboot_duration_s must be >= 0, got {self.reboot_duration_s}")
        object.__setattr__(self, "to_vehicle", tuple(self.to_vehicle))
        object.__setattr__(self, "from_vehicle", tuple(self.from_vehicle))

    @classmethod
    def lossy(
        cls, drop_probability: float, *, message_types: frozenset[str] | set[str] = frozenset(), both_ways: bool = True
    ) -> FaultConfig:
        rule = LinkFaults(drop_probability=drop_probability, message_types=frozenset(message_types))
        return cls(to_vehicle=(rule,), from_vehicle=(rule,) if both_ways else ())

    @property
    def is_clean(self) -> bool:
        return (
            not self.to_vehicle
            and not self.from_vehicle
            and not self.nack_probability
            and self.reboot_after_items is None
            and self.mission_peer == "fast"
            and not self.refuse_in_flight
        )


@dataclass(frozen=True)
class NavigationConfig:
    """How the vehicle knows where it is.

    ``gnss``: guidance on the true position plus white noise of ``gnss_noise_m`` (1σ per axis).
    ``dead-reckoning``: guidance on a position integrated from airspeed, heading and the forecast mean
    wind μ; the true position drifts from it by the integrated gusts.
    """

    mode: Navigation = "gnss"
    gnss_noise_m: float = 0.0

    def __post_init__(self) -> None:
        if self.mode not in NAVIGATIONS:
            raise EmulatorConfigError(f"navigation must be one of {', '.join(NAVIGATIONS)}, got {self.mode!r}")
        if self.gnss_noise_m < 0:
            raise EmulatorConfigError(f"gnss_noise_m must be >= 0, got {self.gnss_noise_m}")


@dataclass(frozen=True)
class Rates:
    """Telemetry rates in wall-clock Hz (a client's timeouts are wall-clock, whatever the speed-up)."""

    heartbeat_hz: float = 1.0
    position_hz: float = 4.0
    status_hz: float = 1.0
    log_interval_s: float = 1.0  # flight-log position samples, in simulated seconds


INJECT_KINDS: tuple[str, ...] = ("uav-loss", "wind-shift", "link-cut")


@dataclass(frozen=True)
class ScheduledEvent:
    """Something that happens to the vehicles at a mission time (simulated seconds since the start).

    ``uav-loss``: the vehicle fails (goes silent and stops flying its mission: a crash, as a ground
    station sees it). ``link-cut``: it goes silent but flies on. ``wind-shift``: the true mean wind
    becomes ``mean_m_s`` (the support box moves with it; the forecast the vehicle navigates by does not).
    """

    kind: str
    at_s: float
    vehicle_id: str | None = None  # None: every vehicle (wind-shift); uav-loss and link-cut need one
    mean_m_s: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        if self.kind not in INJECT_KINDS:
            raise EmulatorConfigError(f"unknown event {self.kind!r}; use one of {', '.join(INJECT_KINDS)}")
        if not (math.isfinite(self.at_s) and self.at_s >= 0):
            raise EmulatorConfigError(f"event {self.kind}: the time must be a number of seconds >= 0, got {self.at_s!r}")
        if self.kind in ("uav-loss", "link-cut") and not self.vehicle_id:
            raise EmulatorConfigError(f"event {self.kind} needs a vehicle: {self.kind}:ID@SECONDS")
        if self.kind == "wind-shift" and self.mean_m_s is None:
            raise EmulatorConfigError("event wind-shift needs a mean: wind-shift:mean=E,N@SECONDS")


def parse_inject_spec(text: str) -> ScheduledEvent:
    """``uav-loss:uav2@30``, ``link-cut:uav1@12.5``, ``wind-shift:mean=3,-2@20`` (mission seconds)."""
    body, at, when = text.strip().rpartition("@")
    if not at:
        raise EmulatorConfigError(f"event {text!r}: give its time as …@SECONDS")
    try:
        at_s = float(when)
    except ValueError:
        raise EmulatorConfigError(f"event {text!r}: {when!r} is not a number of seconds") from None
    kind, _, arg = body.partition(":")
    if kind == "wind-shift":
        key, eq, value = arg.partition("=")
        try:
            east, north = (float(v) for v in value.split(","))
        except ValueError:
            raise EmulatorConfigError(f"event {text!r}: expected mean=EAST,NORTH in m/s") from None
        if key != "mean" or not eq:
            raise EmulatorConfigError(f"event {text!r}: expected mean=EAST,NORTH in m/s")
        return ScheduledEvent(kind, at_s, mean_m_s=(east, north))
    return ScheduledEvent(kind, at_s, vehicle_id=arg or None)


_RULE_KEYS = {"drop": "drop_probability", "dup": "duplicate_probability", "delay": "delay_s", "jitter": "jitter_s"}


def parse_fault_spec(text: str) -> FaultConfig:
    """Faults from a command-line spec, clauses separated by ``;``.

    ``up:drop=0.05,dup=0.02,delay=0.05,jitter=0.1,types=MISSION_ITEM_INT+MISSION_COUNT`` (``up`` = to
    the vehicle, ``down`` = from it, ``both``), ``nack=0.1``, ``reboot-after=3``, ``reboot=keep|lose``,
    ``peer=fast|spec|ardupilot|px4`` (the vehicle's mission-protocol timing), ``refuse-in-flight``.
    """
    to_v: list[LinkFaults] = []
    from_v: list[LinkFaults] = []
    top: dict[str, object] = {}
    for clause in (c.strip() for c in text.split(";")):
        if not clause:
            continue
        head, _, rest = clause.partition(":")
        if head in ("up", "down", "both"):
            kw: dict[str, object] = {}
            for part in (p.strip() for p in rest.split(",") if p.strip()):
                key, eq, value = part.partition("=")
                if not eq:
                    raise EmulatorConfigError(f"fault clause {clause!r}: expected key=value, got {part!r}")
                if key == "types":
                    kw["message_types"] = frozenset(t for t in value.split("+") if t)
                elif key in _RULE_KEYS:
                    try:
                        kw[_RULE_KEYS[key]] = float(value)
                    except ValueError:
                        raise EmulatorConfigError(f"fault clause {clause!r}: {key} must be a number, got {value!r}") from None
                else:
                    raise EmulatorConfigError(
                        f"fault clause {clause!r}: unknown key {key!r}; use drop, dup, delay, jitter, types"
                    )
            rule = LinkFaults(**kw)  # type: ignore[arg-type]
            if head in ("up", "both"):
                to_v.append(rule)
            if head in ("down", "both"):
                from_v.append(rule)
            continue
        key, eq, value = clause.partition("=")
        try:
            if key == "refuse-in-flight" and not eq:
                top["refuse_in_flight"] = True
            elif key == "nack":
                top["nack_probability"] = float(value)
            elif key == "reboot-after":
                top["reboot_after_items"] = int(value)
            elif key == "reboot" and value in ("keep", "lose"):
                top["reboot_keeps_mission"] = value == "keep"
            elif key == "peer":
                top["mission_peer"] = value
            else:
                raise EmulatorConfigError(
                    f"unknown fault clause {clause!r}; use up:/down:/both: rules, nack=P, reboot-after=N, "
                    "reboot=keep|lose, peer=fast|spec|ardupilot|px4, refuse-in-flight"
                )
        except ValueError:
            raise EmulatorConfigError(f"fault clause {clause!r}: {value!r} is not a number") from None
    return FaultConfig(to_vehicle=tuple(to_v), from_vehicle=tuple(from_v), **top)  # type: ignore[arg-type]
