"""A small vehicle monitor for the service and the demo: telemetry state, events, and commands.

One reader thread owns the link's receive side; it keeps the latest state under a lock, puts events
(items reached, status texts, heartbeat lost) on a queue, and hands COMMAND_ACKs to the waiting caller.
"""

from __future__ import annotations

import math
import queue
import threading
import time
from dataclasses import dataclass, replace
from typing import Any

from gcs_planner.autopilots import AutopilotProfile, profile_from_heartbeat
from gcs_planner.errors import InputError, LinkError, LinkTimeout
from gcs_planner.link._connection import Connection, parse_connection
from gcs_planner.link._pymavlink import Heartbeat, MavLink, Message
from gcs_planner.link._telemetry import WindTelemetryRecorder

MAV_CMD_NAV_LOITER_UNLIM = 17
MAV_CMD_NAV_RETURN_TO_LAUNCH = 20
MAV_CMD_DO_SET_MODE = 176
MAV_CMD_DO_SET_MISSION_CURRENT = 224
MAV_CMD_MISSION_START = 300
MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_MODE_FLAG_SAFETY_ARMED = 128
MAV_RESULT_ACCEPTED = 0
MAV_RESULT_NAMES = {0: "ACCEPTED", 1: "TEMPORARILY_REJECTED", 2: "DENIED", 3: "UNSUPPORTED", 4: "FAILED", 5: "IN_PROGRESS", 6: "CANCELLED"}

_TELEMETRY = {"HEARTBEAT", "GLOBAL_POSITION_INT", "MISSION_ITEM_REACHED", "MISSION_CURRENT", "STATUSTEXT", "COMMAND_ACK"} | WindTelemetryRecorder.TYPES
# wind telemetry kept for the current estimate: ten minutes at 5 Hz
WIND_ROWS_KEPT = 3000


@dataclass(frozen=True)
class VehicleState:
    """What one vehicle last reported of itself: its heartbeat and GLOBAL_POSITION_INT, its mission progress.

    Attributes
    ----------
    system_id : int
        The vehicle's MAVLink system id.
    autopilot : int
        MAV_AUTOPILOT from the heartbeat.
    vehicle_type : int
        MAV_TYPE from the heartbeat.
    connected : bool
        Whether a heartbeat came recently enough (the monitor's loss threshold).
    armed : bool
        Whether the last heartbeat said armed.
    base_mode, custom_mode : int
        The last heartbeat's mode fields, named by the vehicle's autopilot profile.
    lat_deg, lon_deg : float
        The last reported position (degrees, WGS 84); NaN before the first report.
    relative_alt_m : float
        Altitude above home (m).
    ground_speed_m_s : float
        Horizontal speed over ground (m/s).
    velocity_north_m_s, velocity_east_m_s : float
        Horizontal velocity over ground (m/s).
    heading_from_north_deg : float
        Heading, clockwise from north (degrees); NaN when the vehicle does not know it.
    time_boot_s : float
        The vehicle's clock at the last position (s since its boot, at its own rate).
    mission_current : int
        The seq of the mission item it flies to; -1 before the first MISSION_CURRENT.
    last_reached : int
        The seq of the last mission item it reached; -1 before any.
    mission_state : int
        MISSION_CURRENT's MISSION_STATE (1 no mission, 2 not started, 3 active, 4 paused, 5 complete);
        0 when unknown (none received yet, or a MAVLink 1 vehicle without the field).
    heartbeat_age_s : float
        Time since the last heartbeat (s); infinite before the first.
    """

    system_id: int
    autopilot: int
    vehicle_type: int = 0  # MAV_TYPE from the heartbeat
    connected: bool = False
    armed: bool = False
    base_mode: int = 0
    custom_mode: int = 0
    lat_deg: float = math.nan
    lon_deg: float = math.nan
    relative_alt_m: float = math.nan
    ground_speed_m_s: float = math.nan
    velocity_north_m_s: float = math.nan
    velocity_east_m_s: float = math.nan
    heading_from_north_deg: float = math.nan
    time_boot_s: float = math.nan  # the vehicle's clock at the last position (runs at its own rate)
    mission_current: int = -1
    last_reached: int = -1
    mission_state: int = 0  # MISSION_STATE from MISSION_CURRENT; 0 unknown
    heartbeat_age_s: float = math.inf


MISSION_STATE_COMPLETE = 5


@dataclass(frozen=True)
class VehicleEvent:
    """Something a vehicle reported once: an item reached, a new current item, a text, a lost heartbeat.

    Attributes
    ----------
    kind : str
        "reached", "current", "statustext", "heartbeat_lost" or "heartbeat_back".
    time_s : float
        When the ground station received it (s, wall clock, :func:`time.time`).
    seq : int or None
        The mission item's seq ("reached" and "current" events).
    text : str
        A STATUSTEXT's text, or why an event was inferred rather than reported.
    severity : int or None
        A STATUSTEXT's MAV_SEVERITY.
    lat_deg, lon_deg : float
        Where the vehicle last reported itself when the event came (degrees, WGS 84), NaN if unknown.
    time_boot_s : float
        The vehicle's clock at that position (s since its boot).
    """

    kind: str  # "reached" | "current" | "statustext" | "heartbeat_lost" | "heartbeat_back"
    time_s: float  # wall clock (time.time())
    seq: int | None = None
    text: str = ""
    severity: int | None = None
    # where the vehicle last reported itself when the event came (an item's completion position)
    lat_deg: float = math.nan
    lon_deg: float = math.nan
    time_boot_s: float = math.nan


@dataclass(frozen=True)
class CommandResult:
    """A vehicle's COMMAND_ACK to one command.

    Attributes
    ----------
    command : int
        The MAV_CMD that was acknowledged.
    result : int
        The MAV_RESULT; :attr:`accepted` and :attr:`name` read it.
    """

    command: int
    result: int

    @property
    def accepted(self) -> bool:
        """Whether the vehicle accepted the command (MAV_RESULT_ACCEPTED)."""
        return self.result == MAV_RESULT_ACCEPTED

    @property
    def name(self) -> str:
        """The MAV_RESULT's name, or its number when it is not a known one."""
        return MAV_RESULT_NAMES.get(self.result, str(self.result))


class VehicleMonitor:
    """Connect to one vehicle, follow its telemetry, and command it (arm, AUTO, mission start).

    Parameters
    ----------
    connection : str or Connection
        Where the vehicle is (:func:`~gcs_planner.link.parse_connection`'s forms).
    system_id : int
        The vehicle's MAVLink system id.
    signing_key : bytes or None
        A MAVLink 2 signing key (32 bytes).
    heartbeat_timeout_s : float
        How long :meth:`start` waits for the first HEARTBEAT (s).
    lost_after_s : float
        Time without a HEARTBEAT after which the vehicle counts as lost (s).
    """

    def __init__(
        self,
        connection: str | Connection,
        system_id: int,
        *,
        signing_key: bytes | None = None,
        heartbeat_timeout_s: float = 10.0,
        lost_after_s: float = 3.0,
    ):
        self.connection = connection if isinstance(connection, Connection) else parse_connection(connection)
        self.system_id = system_id
        self.events: queue.Queue[VehicleEvent] = queue.Queue()
        self._signing_key = signing_key
        self._hb_timeout_s = heartbeat_timeout_s
        self._lost_after_s = lost_after_s
        self._lock = threading.Lock()
        self._wind = WindTelemetryRecorder(max_rows=WIND_ROWS_KEPT)
        self._acks: dict[int, CommandResult] = {}
        self._ack_cv = threading.Condition(self._lock)
        self._stop = threading.Event()
        self._link: MavLink | None = None
        self._thread: threading.Thread | None = None
        self._last_hb = 0.0
        self._catch_up = False  # a heartbeat loss happened: the next MISSION_CURRENT or _ITEM_REACHED fills the gap
        self._state = VehicleState(system_id, 0)

    def start(self) -> VehicleMonitor:
        link = MavLink(self.connection, signing_key=self._signing_key)
        try:
            hb = link.wait_heartbeat(system_id=self.system_id, timeout_s=self._hb_timeout_s)
        except LinkError:
            link.close()
            raise
        self._link = link
        self._on_heartbeat_fields(hb)
        self._thread = threading.Thread(target=self._run, name=f"monitor sys{self.system_id}", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        if self._link is not None:
            self._link.close()

    def __enter__(self) -> VehicleMonitor:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    @property
    def autopilot(self) -> int:
        return self._state.autopilot

    @property
    def profile(self) -> AutopilotProfile:
        """The autopilot profile the vehicle's heartbeat reports."""
        return profile_from_heartbeat(self._state.autopilot, self._state.vehicle_type)

    def mode_name(self) -> str:
        """The mode in the last heartbeat, by the vehicle's own profile's names."""
        s = self._state
        return self.profile.modes.name(s.base_mode, s.custom_mode)

    def state(self) -> VehicleState:
        with self._lock:
            age = time.monotonic() - self._last_hb if self._last_hb else math.inf
            return replace(self._state, heartbeat_age_s=age, connected=age < self._lost_after_s)

    # -- reader -------------------------------------------------------------------------------------
    def _on_heartbeat_fields(self, hb: Heartbeat) -> None:
        with self._lock:
            self._last_hb = time.monotonic()
            self._state = replace(
                self._state,
                autopilot=hb.autopilot,
                vehicle_type=hb.vehicle_type,
                base_mode=hb.base_mode,
                custom_mode=hb.custom_mode,
                armed=bool(hb.base_mode & MAV_MODE_FLAG_SAFETY_ARMED),
            )

    def _run(self) -> None:
        assert self._link is not None
        lost = False
        while not self._stop.is_set():
            try:
                msg = self._link.recv(_TELEMETRY, 0.2)
            except LinkError:
                return
            # The silence is judged before the message that ends it is handled: the first messages
            # after a cut are often MISSION_ITEM_REACHED / MISSION_CURRENT, and they must already
            # know that a gap is to be filled.
            age = time.monotonic() - self._last_hb
            if not lost and age > self._lost_after_s:
                lost = True
                with self._lock:
                    self._catch_up = True
                self.events.put(VehicleEvent("heartbeat_lost", time.time(), text=f"no heartbeat for {age:.1f} s"))
            if msg is not None and msg.src_system == self.system_id:
                self._handle(msg)
            if lost and time.monotonic() - self._last_hb < self._lost_after_s:
                lost = False
                self.events.put(VehicleEvent("heartbeat_back", time.time()))

    def wind_log(self, window_s: float | None = None) -> dict[str, Any]:
        """The recent wind telemetry (the last ``window_s`` vehicle seconds) as a telemetry log."""
        with self._lock:
            return self._wind.log(vehicle_id=f"system {self.system_id}", source=str(self.connection), window_s=window_s)

    def seed_wind_telemetry(self, log: dict[str, Any]) -> None:
        """Wind telemetry recorded before this monitor (a :meth:`wind_log` of an earlier one), put before its own rows."""
        with self._lock:
            self._wind.seed(list(log.get("telemetry") or []), gnss_fix=bool(log.get("gnss_fix", False)))

    def _gap_before(self, seq: int) -> range:
        """After a heartbeat loss, the items before ``seq`` not yet reported (caller holds the lock); once."""
        missed = range(self._state.last_reached + 1, seq) if self._catch_up else range(0)
        self._catch_up = False
        return missed

    def _report_caught_up(self, missed: range) -> None:
        # Back after a silence: the items before the current or reached one were reached while we
        # could not hear the vehicle, and their MISSION_ITEM_REACHED are gone for good. Report them,
        # marked as such.
        for s in missed:
            self.events.put(VehicleEvent("reached", time.time(), seq=s, text="caught up after a link loss: before the first MISSION_CURRENT or MISSION_ITEM_REACHED heard again"))

    def _handle(self, msg: Message) -> None:
        t = msg.type
        if t in WindTelemetryRecorder.TYPES:
            with self._lock:
                self._wind.feed(msg)
        if t == "HEARTBEAT":
            if msg["type"] == 6:  # another ground station's heartbeat relayed by the vehicle
                return
            self._on_heartbeat_fields(
                Heartbeat(msg.src_system, msg.src_component, int(msg["autopilot"]), int(msg["type"]),
                          int(msg["base_mode"]), int(msg["custom_mode"]), int(msg["system_status"]))
            )
        elif t == "GLOBAL_POSITION_INT":
            vx, vy = msg["vx"] / 100.0, msg["vy"] / 100.0  # north, east cm/s
            with self._lock:
                self._state = replace(
                    self._state,
                    lat_deg=msg["lat"] / 1e7,
                    lon_deg=msg["lon"] / 1e7,
                    relative_alt_m=msg["relative_alt"] / 1000.0,
                    ground_speed_m_s=math.hypot(vx, vy),
                    velocity_north_m_s=vx,
                    velocity_east_m_s=vy,
                    heading_from_north_deg=msg["hdg"] / 100.0 if msg["hdg"] != 65535 else math.nan,
                    time_boot_s=msg["time_boot_ms"] / 1000.0,
                )
        elif t == "MISSION_ITEM_REACHED":
            seq = int(msg["seq"])
            with self._lock:
                missed = self._gap_before(seq)
                self._state = replace(self._state, last_reached=seq)
                st = self._state
            self._report_caught_up(missed)
            self.events.put(
                VehicleEvent("reached", time.time(), seq=int(msg["seq"]), lat_deg=st.lat_deg, lon_deg=st.lon_deg,
                             time_boot_s=st.time_boot_s)
            )
        elif t == "MISSION_CURRENT":
            seq = int(msg["seq"])
            with self._lock:
                changed = seq != self._state.mission_current
                missed = self._gap_before(seq)
                if missed:
                    self._state = replace(self._state, last_reached=seq - 1)
                self._state = replace(self._state, mission_current=seq, mission_state=int(msg.get("mission_state", 0) or 0))
            self._report_caught_up(missed)
            if changed:
                self.events.put(VehicleEvent("current", time.time(), seq=seq))
        elif t == "STATUSTEXT":
            text = msg["text"]
            if isinstance(text, bytes):
                text = text.decode("utf-8", "replace")
            self.events.put(VehicleEvent("statustext", time.time(), text=str(text).rstrip("\x00"), severity=int(msg["severity"])))
        elif t == "COMMAND_ACK":
            tgt = msg.get("target_system", 0)
            if tgt not in (0, 255):
                return
            with self._ack_cv:
                self._acks[int(msg["command"])] = CommandResult(int(msg["command"]), int(msg["result"]))
                self._ack_cv.notify_all()

    # -- commands -----------------------------------------------------------------------------------
    def command_long(
        self, command: int, *params: float, timeout_s: float = 1.5, retries: int = 5
    ) -> CommandResult:
        """COMMAND_LONG, re-sent (confirmation + 1) until its COMMAND_ACK; LinkTimeout when none comes."""
        if self._link is None:
            raise LinkError("the monitor is not started")
        p = [*params, *([0.0] * (7 - len(params)))]
        for confirmation in range(retries + 1):
            with self._ack_cv:
                self._acks.pop(command, None)
            self._link.send(
                "COMMAND_LONG", target_system=self.system_id, target_component=1, command=command,
                confirmation=confirmation, param1=p[0], param2=p[1], param3=p[2], param4=p[3],
                param5=p[4], param6=p[5], param7=p[6],
            )
            deadline = time.monotonic() + timeout_s
            with self._ack_cv:
                while command not in self._acks:
                    remaining = deadline - time.monotonic()
                    if remaining <= 0:
                        break
                    self._ack_cv.wait(remaining)
                result = self._acks.pop(command, None)
            if result is not None:
                return result
        raise LinkTimeout(f"system {self.system_id} did not acknowledge command {command} after {retries} retries")

    def _require(self, result: CommandResult, what: str) -> CommandResult:
        if not result.accepted:
            raise LinkError(f"system {self.system_id} refused {what}: {result.name}")
        return result

    def arm(self) -> CommandResult:
        return self._require(self.command_long(MAV_CMD_COMPONENT_ARM_DISARM, 1.0), "to arm")

    def disarm(self) -> CommandResult:
        return self._require(self.command_long(MAV_CMD_COMPONENT_ARM_DISARM, 0.0), "to disarm")

    def set_mode(self, name: str) -> CommandResult:
        """Switch to mode ``name`` (``AUTO``, ``RTL``, …) the way the vehicle's profile spells it."""
        return self._require(self.command_long(MAV_CMD_DO_SET_MODE, *self.profile.modes.set_mode_params(name)), f"mode {name}")

    def set_mode_auto(self) -> CommandResult:
        return self.set_mode("AUTO")

    def start_mission(self, first_seq: int | None = None) -> CommandResult:
        first = self.profile.first_mission_seq if first_seq is None else first_seq
        return self._require(self.command_long(MAV_CMD_MISSION_START, float(first), 0.0), "MISSION_START")

    def fly_mission(self) -> CommandResult:
        """Fly the uploaded mission from its first item: AUTO, then MISSION_START (arm first)."""
        self.set_mode_auto()
        return self.start_mission()

    def set_current(self, seq: int) -> CommandResult:
        """Make mission item ``seq`` the current one (MAV_CMD_DO_SET_MISSION_CURRENT)."""
        if seq < 0:
            raise InputError(f"mission item must be >= 0, got {seq}")
        return self._require(self.command_long(MAV_CMD_DO_SET_MISSION_CURRENT, float(seq)), f"to make item {seq} current")

    def return_to_launch(self) -> CommandResult:
        """Fly home (MAV_CMD_NAV_RETURN_TO_LAUNCH, which every flavour takes, whatever its mode numbers)."""
        return self._require(self.command_long(MAV_CMD_NAV_RETURN_TO_LAUNCH), "RTL")

    def abort(self) -> CommandResult:
        """Stop the mission and hold where the vehicle is: LOITER by the profile's mode when it has
        one, else MAV_CMD_NAV_LOITER_UNLIM here. A fixed-wing cannot stop; it circles."""
        if "LOITER" in self.profile.modes.custom:
            return self.set_mode("LOITER")
        return self._require(self.command_long(MAV_CMD_NAV_LOITER_UNLIM), "to loiter")


# the commands :func:`run_vehicle_command` knows, as the CLI spells them
VEHICLE_COMMANDS = ("arm", "disarm", "start", "set-current", "rtl", "abort")


def run_vehicle_command(monitor: VehicleMonitor, command: str, seq: int | None = None) -> CommandResult:
    """One operator command on a connected monitor; InputError names a bad command or a missing seq.

    Parameters
    ----------
    monitor : VehicleMonitor
        A started monitor.
    command : str
        One of :data:`VEHICLE_COMMANDS`.
    seq : int or None
        The mission item, for ``set-current`` only.

    Returns
    -------
    CommandResult
        The vehicle's answer.
    """
    if command == "set-current":
        if seq is None:
            raise InputError("set-current needs the mission item (seq)")
        return monitor.set_current(seq)
    actions = {
        "arm": monitor.arm, "disarm": monitor.disarm, "start": monitor.fly_mission,
        "rtl": monitor.return_to_launch, "abort": monitor.abort,
    }
    if command not in actions:
        raise InputError(f"command must be one of {', '.join(VEHICLE_COMMANDS)}, got {command!r}")
    return actions[command]()
