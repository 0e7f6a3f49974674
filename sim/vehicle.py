"""One emulated vehicle: a UDP MAVLink endpoint, its telemetry, commands, faults and flight.

The vehicle binds a UDP port and answers whoever sends to it (``udpin`` semantics); with a ground
station address configured it also pushes its stream there, as SITL does. Everything runs in one
thread per vehicle: socket reads, delayed packets, mission timers, physics in batches of steps.
"""

from __future__ import annotations

import heapq
import itertools
import json
import math
import selectors
import socket
import threading
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from sim._mavlink import Codec
from sim._mavlink import dialect as d
from sim.autopilot import (
    AUTOPILOT_IDS,
    attitude,
    bytewise_params,
    decode_custom_mode,
    decode_param,
    decode_set_mode,
    encode_param,
    heartbeat_mode,
    mav_type,
    throttle_percent,
)
from sim.config import (
    FaultConfig,
    LinkFaults,
    NavigationConfig,
    Origin,
    Rates,
    ScheduledEvent,
    VehicleConfig,
    WindConfig,
)
from sim.errors import EmulatorStateError
from sim.flight import Delivery, Flight, FlightEvent, PositionSample
from sim.mission import MISSION_PEERS, MissionItem, MissionServer
from sim.sensors import Reading, SensorNoise, Sensors, ardupilot_wind_fields, px4_wind_cov_fields
from sim.wind import GustProcess

PEER_TIMEOUT_S = 10.0
MAX_STEPS_PER_WAKE = 4000
WAKE_S = 0.02
FORCE_DISARM_MAGIC = 21196

class EmulatedVehicle:
    """A MAVLink vehicle on a UDP port. Construct, :meth:`start`, then talk to :attr:`endpoint`."""

    def __init__(
        self,
        config: VehicleConfig,
        *,
        origin: Origin,
        wind: WindConfig | None = None,
        navigation: NavigationConfig | None = None,
        faults: FaultConfig | None = None,
        listen: tuple[str, int] = ("127.0.0.1", 0),
        gcs: tuple[str, int] | None = None,
        speedup: float = 1.0,
        step_s: float = 0.05,
        seed: int | np.random.SeedSequence = 0,
        signing_key: bytes | None = None,
        signing_required: bool = True,
        rates: Rates | None = None,
        log_path: Path | None = None,
        sensor_noise: SensorNoise | None = None,
    ):
        if not speedup > 0 or not math.isfinite(speedup):
            raise ValueError(f"speedup must be a positive number, got {speedup}")
        if not 0 < step_s <= 1.0:
            raise ValueError(f"step_s must be in (0, 1] s, got {step_s}")
        self.config = config
        self.origin = origin
        self.wind_config = wind if wind is not None else WindConfig.calm()
        self.navigation = navigation if navigation is not None else NavigationConfig()
        self.faults = faults if faults is not None else FaultConfig()
        self.speedup = float(speedup)
        self.step_s = float(step_s)
        self.rates = rates if rates is not None else Rates()
        self.log_path = log_path
        seq = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
        wind_seq, fault_seq, nav_seq, mission_seq = seq.spawn(4)
        self._wind_rng = np.random.default_rng(wind_seq)
        self._fault_rng = np.random.default_rng(fault_seq)
        # a fifth child of the same seed: the first four (and so every existing stream) are unchanged
        self.sensors = Sensors(sensor_noise if sensor_noise is not None else SensorNoise(), np.random.default_rng(seq.spawn(1)[0]))
        self._reading: Reading | None = None
        # what a ground station recording the vehicle's telemetry at the log interval would hold
        self._telemetry_log: list[dict[str, Any]] = []
        self._lock = threading.RLock()
        self._codec = Codec(config.system_id, 1)
        if signing_key is not None:
            self._codec.setup_signing(signing_key, required=signing_required)
        self.gusts = GustProcess(self.wind_config, self.step_s, self._wind_rng)
        self.flight = Flight(
            config, origin, self.navigation, self.wind_config.mean_m_s, np.random.default_rng(nav_seq),
            on_reached=self._announce_reached, on_current=self._announce_current, on_text=self._statustext,
            log_interval_s=self.rates.log_interval_s,
        )
        self.missions = self._mission_server(np.random.default_rng(mission_seq))
        self._listen = listen
        self._gcs = gcs
        self._sock: socket.socket | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._peers: dict[tuple[str, int], float] = {}
        self._delayed: list[tuple[float, int, str, bytes, tuple[str, int] | None]] = []
        self._tie = itertools.count()
        self._cut_until = self._rebooting_until = 0.0
        self._gcs_heard: float | None = None  # wall clock of the last ground-station heartbeat
        self._failsafe_on = False
        self._rebooted_once = False
        self._boot_real = time.monotonic()
        self._boot_sim_s = 0.0
        self._steps_done = 0
        self._wind_block: list[list[float]] = []
        self._wind_index = 0
        self._next: dict[str, float] = {}
        self._params = self._initial_params()
        self._stats = {"received": 0, "sent": 0, "dropped_in": 0, "dropped_out": 0, "rejected": 0}
        self.lag_s = 0.0
        self._scheduled: list[ScheduledEvent] = []

    def _mission_server(self, rng: np.random.Generator) -> MissionServer:
        """The mission protocol's vehicle side, with this flavour's rules on clearing and replacing in AUTO."""
        ardupilot = self.config.autopilot == "ardupilot"

        def flying_auto() -> bool:
            return self.flight.armed and self.flight.mode == "AUTO"

        return MissionServer(
            self._send,
            on_replaced=self._on_mission_replaced,
            home_item=self._home_item if ardupilot else None,
            can_clear=lambda: not (ardupilot and flying_auto()),
            can_upload=lambda: not (self.faults.refuse_in_flight and flying_auto()),
            nack_probability=self.faults.nack_probability,
            rng=rng, on_item_received=self._on_item_received,
            timing=MISSION_PEERS[self.faults.mission_peer],
        )

    # -- public API -------------------------------------------------------------------------------
    @property
    def id(self) -> str:
        return self.config.id

    @property
    def system_id(self) -> int:
        return self.config.system_id

    @property
    def endpoint(self) -> tuple[str, int]:
        if self._sock is None:
            raise EmulatorStateError(f"vehicle {self.id} is not started")
        host, port = self._sock.getsockname()[:2]
        return str(host), int(port)

    def start(self) -> None:
        if self._thread is not None:
            raise EmulatorStateError(f"vehicle {self.id} is already started")
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            sock.bind(self._listen)
        except OSError as exc:
            sock.close()
            raise EmulatorStateError(f"vehicle {self.id}: cannot listen on {self._listen[0]}:{self._listen[1]}: {exc}") from exc
        sock.setblocking(False)
        self._sock = sock
        self._boot_real = time.monotonic()
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name=f"sim-{self.id}", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        if self._sock is not None:
            self._sock.close()
            self._sock = None
        if self.log_path is not None:
            self.write_log(self.log_path)

    @property
    def mission_items(self) -> list[dict[str, Any]]:
        with self._lock:
            return [it.as_dict() for it in self.missions.items(d.MAV_MISSION_TYPE_MISSION)]

    def items_of(self, mission_type: int) -> list[dict[str, Any]]:
        with self._lock:
            return [it.as_dict() for it in self.missions.items(mission_type)]

    @property
    def flight_log(self) -> dict[str, Any]:
        """Positions, events and deliveries so far (plain data; ``deliveries`` carry the true miss)."""
        with self._lock:
            log = self.flight.log
            return {
                "vehicle_id": self.id,
                "system_id": self.system_id,
                "origin": asdict(self.origin),
                "navigation": self.navigation.mode,
                "time_s": round(self.flight.time_s, 3),
                "positions": [asdict(p) for p in log.positions],
                "events": [asdict(e) for e in log.events],
                "deliveries": [asdict(x) for x in log.deliveries],
                "reached": [{"seq": s, "time_s": t, "believed_distance_m": dist} for s, t, dist in log.reached],
                "telemetry": list(self._telemetry_log),
            }

    @property
    def deliveries(self) -> list[Delivery]:
        with self._lock:
            return list(self.flight.log.deliveries)

    @property
    def positions(self) -> list[PositionSample]:
        with self._lock:
            return list(self.flight.log.positions)

    @property
    def events(self) -> list[FlightEvent]:
        with self._lock:
            return list(self.flight.log.events)

    @property
    def sim_time_s(self) -> float:
        with self._lock:
            return self.flight.time_s

    @property
    def state(self) -> dict[str, Any]:
        with self._lock:
            f = self.flight
            return {
                "armed": f.armed,
                "mode": f.mode,
                "current_seq": f.current_seq,
                "mission_complete": f.mission_complete,
                "true_xy_m": (f.x, f.y),
                "believed_xy_m": (f.bx, f.by),
                "airspeed_m_s": f.airspeed,
                "heading_rad": f.heading,
                "time_s": f.time_s,
                "upload_in_progress": self.missions.upload_in_progress,
                "uploads_accepted": self.missions.uploads_accepted,
                "uploads_failed": self.missions.uploads_failed,
                **self._stats,
            }

    def write_log(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(self.flight_log, indent=1, allow_nan=False), encoding="utf-8")

    def cut_link(self, duration_s: float = math.inf) -> None:
        """Drop everything both ways for ``duration_s`` wall-clock seconds (∞ = until restored)."""
        with self._lock:
            self._cut_until = time.monotonic() + duration_s

    def schedule(self, events: list[ScheduledEvent]) -> None:
        """Run ``events`` at their mission times (simulated seconds since this vehicle's mission started)."""
        with self._lock:
            self._scheduled = sorted([*self._scheduled, *events], key=lambda e: e.at_s)

    def _run_scheduled(self) -> None:
        f = self.flight
        if not self._scheduled or f.mission_start_s is None:
            return
        t = f.time_s - f.mission_start_s
        while self._scheduled and self._scheduled[0].at_s <= t:
            ev = self._scheduled.pop(0)
            if ev.kind in ("uav-loss", "link-cut"):
                self._cut_until = math.inf
            if ev.kind == "uav-loss":
                f.event("failure", f"vehicle failed at {t:.1f} s (silent, mission abandoned)")
                f.disarm()
                f.mode = "MANUAL"
            elif ev.kind == "link-cut":
                f.event("link_cut", f"link cut at {t:.1f} s")
            elif ev.kind == "wind-shift" and ev.mean_m_s is not None:
                self.gusts.shift_mean(ev.mean_m_s)
                self._wind_index = len(self._wind_block)  # drop the winds drawn about the old mean
                f.event("wind_shift", f"mean wind now ({ev.mean_m_s[0]:g}, {ev.mean_m_s[1]:g}) m/s at {t:.1f} s")

    def restore_link(self) -> None:
        with self._lock:
            self._cut_until = 0.0

    def reboot(self, *, keep_mission: bool | None = None) -> None:
        """Go silent for the fault's reboot time, forget any transfer; keep the mission or lose it."""
        with self._lock:
            keep = self.faults.reboot_keeps_mission if keep_mission is None else keep_mission
            self._rebooting_until = time.monotonic() + self.faults.reboot_duration_s
            self._delayed.clear()
            self.missions.reset(keep_lists=keep)
            self.flight.disarm()
            self.flight.mode = "MANUAL"
            self.flight.event("reboot", f"reboot ({'mission kept' if keep else 'mission lost'})")
            self.flight.load_mission(self.missions.items(d.MAV_MISSION_TYPE_MISSION))
            self._boot_sim_s = self.flight.time_s

    def wait_until(self, predicate: Any, timeout_s: float, poll_s: float = 0.02) -> bool:
        """Poll ``predicate(vehicle)`` until true or ``timeout_s`` wall-clock seconds pass."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if predicate(self):
                return True
            time.sleep(poll_s)
        return bool(predicate(self))

    # -- loop ---------------------------------------------------------------------------------------
    def _run(self) -> None:
        assert self._sock is not None
        sel = selectors.DefaultSelector()
        sel.register(self._sock, selectors.EVENT_READ)
        try:
            while not self._stop.is_set():
                now = time.monotonic()
                deadlines = [now + WAKE_S]
                if self._delayed:
                    deadlines.append(self._delayed[0][0])
                md = self.missions.next_deadline()
                if md is not None:
                    deadlines.append(md)
                timeout = max(0.0, min(deadlines) - now)
                ready = sel.select(timeout)
                with self._lock:
                    if ready:
                        self._read_socket()
                    now = time.monotonic()
                    self._flush_delayed(now)
                    if now >= self._rebooting_until:
                        self.missions.poll(now)
                        self._advance_physics(now)
                        self._run_scheduled()
                        self._gcs_failsafe(now)
                        self._telemetry(now)
        finally:
            sel.close()

    def _gcs_failsafe(self, now: float) -> None:
        """GCS-loss failsafe: RTL from AUTO once the ground station has been silent too long."""
        f, c = self.flight, self.config
        silent_s = now - self._gcs_heard if self._gcs_heard is not None else 0.0
        if silent_s < c.gcs_failsafe_s:
            self._failsafe_on = False  # heard again: a later loss is a new event
            return
        if c.gcs_failsafe != "rtl" or self._failsafe_on or not f.armed or f.mode != "AUTO" or f.mission_complete:
            return
        self._failsafe_on = True
        f.set_mode("RTL")
        f.leg_from = (f.bx, f.by)
        f.event("failsafe", f"GCS heartbeat lost for {silent_s:.1f} s: RTL")
        self._statustext("Failsafe: GCS heartbeat lost, RTL", d.MAV_SEVERITY_CRITICAL)

    def _read_socket(self) -> None:
        assert self._sock is not None
        while True:
            try:
                data, addr = self._sock.recvfrom(4096)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return
            now = time.monotonic()
            if now < self._cut_until or now < self._rebooting_until:
                self._stats["dropped_in"] += 1
                continue
            self._peers[addr] = now
            kind = self._codec.peek_type(data)
            for delay in self._fault_copies(self.faults.to_vehicle, kind, incoming=True):
                if delay <= 0:
                    self._receive(data, now)
                else:
                    heapq.heappush(self._delayed, (now + delay, next(self._tie), "in", data, None))

    def _fault_copies(self, rules: tuple[LinkFaults, ...], kind: str, *, incoming: bool) -> list[float]:
        """Delays (s) of the copies of one packet that get through: [] dropped, two entries duplicated."""
        copies = [0.0]
        rng = self._fault_rng
        for rule in rules:
            if not rule.applies_to(kind):
                continue
            if rule.drop_probability and rng.random() < rule.drop_probability:
                self._stats["dropped_in" if incoming else "dropped_out"] += 1
                return []
            if rule.duplicate_probability and rng.random() < rule.duplicate_probability:
                copies.append(copies[0])
            if rule.delay_s or rule.jitter_s:
                copies = [c + rule.delay_s + rule.jitter_s * float(rng.random()) for c in copies]
        return copies

    def _flush_delayed(self, now: float) -> None:
        while self._delayed and self._delayed[0][0] <= now:
            _, _, direction, data, addr = heapq.heappop(self._delayed)
            if direction == "in":
                self._receive(data, now)
            else:
                self._transmit(data, addr)

    def _receive(self, data: bytes, now: float) -> None:
        before = self._codec.rejected
        for msg in self._codec.decode(data):
            self._stats["received"] += 1
            self._dispatch(msg, now)
        self._stats["rejected"] += self._codec.rejected - before

    # -- sending ------------------------------------------------------------------------------------
    def _send(self, name: str, **fields: Any) -> None:
        now = time.monotonic()
        if now < self._rebooting_until:
            return
        kind, buf = self._codec.encode(name, **fields)
        if now < self._cut_until:
            self._stats["dropped_out"] += 1
            return
        for delay in self._fault_copies(self.faults.from_vehicle, kind, incoming=False):
            if delay <= 0:
                self._transmit(buf, None)
            else:
                heapq.heappush(self._delayed, (now + delay, next(self._tie), "out", buf, None))

    def _transmit(self, buf: bytes, addr: tuple[str, int] | None) -> None:
        if self._sock is None:
            return
        now = time.monotonic()
        targets = [a for a, seen in self._peers.items() if now - seen < PEER_TIMEOUT_S]
        if self._gcs is not None and self._gcs not in targets:
            targets.append(self._gcs)
        for a in targets:
            try:
                self._sock.sendto(buf, a)
                self._stats["sent"] += 1
            except OSError:
                # a ground station that is not listening yet (ICMP unreachable) is not our failure
                pass

    def _statustext(self, text: str, severity: int) -> None:
        raw = text.encode("ascii", errors="replace")
        chunks = [raw[i : i + 50] for i in range(0, len(raw), 50)] or [b""]
        msg_id = 0 if len(chunks) == 1 else (next(self._tie) % 65535) + 1
        for k, chunk in enumerate(chunks):
            self._send("statustext", severity=severity, text=chunk, id=msg_id, chunk_seq=k)

    # -- physics ------------------------------------------------------------------------------------
    def _advance_physics(self, now: float) -> None:
        target = int(((now - self._boot_real) * self.speedup) / self.step_s)
        todo = target - self._steps_done
        if todo <= 0:
            return
        n = min(todo, MAX_STEPS_PER_WAKE)
        if todo > n:
            # falling behind: let simulated time slip rather than starve the socket
            self._boot_real += (todo - n) * self.step_s / self.speedup
            self.lag_s += (todo - n) * self.step_s / self.speedup
        f = self.flight
        dt = self.step_s
        if not f.armed:
            f.time_s += n * dt
            self._steps_done += n
            return
        for _ in range(n):
            if self._wind_index >= len(self._wind_block):
                self._wind_block = self.gusts.winds(1024).tolist()
                self._wind_index = 0
            w = self._wind_block[self._wind_index]
            self._wind_index += 1
            logged = len(f.log.positions)
            f.step(dt, w[0], w[1])
            if len(f.log.positions) != logged:
                self._log_telemetry()
        self._steps_done += n

    # -- telemetry ----------------------------------------------------------------------------------
    def _due(self, key: str, hz: float, now: float) -> bool:
        if hz <= 0:
            return False
        if now >= self._next.get(key, 0.0):
            self._next[key] = now + 1.0 / hz
            return True
        return False

    def _telemetry(self, now: float) -> None:
        r = self.rates
        if self._due("heartbeat", r.heartbeat_hz, now):
            self._send_heartbeat()
        if self._due("status", r.status_hz, now):
            self._send_sys_status()
            self._send_gps()
            self._send_wind()
            self._send_mission_current()
        if self._due("position", r.position_hz, now):
            self._sense()
            self._send_position()
            self._send_attitude()
            self._send_vfr_hud()

    def _time_boot_ms(self) -> int:
        return int((self.flight.time_s - self._boot_sim_s) * 1000) & 0xFFFFFFFF

    def _send_heartbeat(self) -> None:
        f = self.flight
        base, custom = heartbeat_mode(self.config.autopilot, f.mode, f.armed, self.config.kind)
        self._send(
            "heartbeat",
            type=mav_type(self.config.kind),
            autopilot=AUTOPILOT_IDS[self.config.autopilot],
            base_mode=base,
            custom_mode=custom,
            system_status=d.MAV_STATE_ACTIVE if f.armed else d.MAV_STATE_STANDBY,
            mavlink_version=3,
        )

    def _send_sys_status(self) -> None:
        sensors = (
            d.MAV_SYS_STATUS_SENSOR_3D_GYRO | d.MAV_SYS_STATUS_SENSOR_3D_ACCEL | d.MAV_SYS_STATUS_SENSOR_3D_MAG
            | d.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE | d.MAV_SYS_STATUS_SENSOR_DIFFERENTIAL_PRESSURE
            | d.MAV_SYS_STATUS_AHRS | d.MAV_SYS_STATUS_SENSOR_BATTERY
        )
        if self.navigation.mode == "gnss":
            sensors |= d.MAV_SYS_STATUS_SENSOR_GPS
        # No fence is configured: not present, not enabled, but healthy. Ground stations (MAVProxy)
        # read a missing health bit as a breach ("fence breach" on every connect).
        self._send(
            "sys_status",
            onboard_control_sensors_present=sensors,
            onboard_control_sensors_enabled=sensors,
            onboard_control_sensors_health=sensors | d.MAV_SYS_STATUS_GEOFENCE,
            load=100,
            voltage_battery=12600,
            current_battery=-1,
            battery_remaining=100,
            drop_rate_comm=0,
            errors_comm=0,
            errors_count1=0,
            errors_count2=0,
            errors_count3=0,
            errors_count4=0,
        )

    def _geodetic_believed(self) -> tuple[float, float]:
        return self.flight.to_geodetic(self.flight.bx, self.flight.by)

    def _send_position(self) -> None:
        f = self.flight
        lat, lon = self._geodetic_believed()
        vgx, vgy = self._reading_now().ground_velocity_en_m_s
        course_from_north_deg = math.degrees(math.atan2(vgx, vgy)) % 360.0
        alt_rel = f.alt if f.armed else 0.0
        self._send(
            "global_position_int",
            time_boot_ms=self._time_boot_ms(),
            lat=round(lat * 1e7),
            lon=round(lon * 1e7),
            alt=round((self.origin.alt_m + alt_rel) * 1000),
            relative_alt=round(alt_rel * 1000),
            vx=round(vgy * 100),
            vy=round(vgx * 100),
            vz=0,
            hdg=round(course_from_north_deg * 100) % 36000,
        )

    # -- sensed state (sim/sensors.py): one reading per telemetry tick, shared by its messages -----
    def _sense(self) -> Reading:
        self._reading = self._draw_reading()
        return self._reading

    def _log_telemetry(self) -> None:
        r = self._draw_reading()
        self._telemetry_log.append({
            "time_s": round(self.flight.time_s, 3),
            "ground_velocity_en_m_s": [r.ground_velocity_en_m_s[0], r.ground_velocity_en_m_s[1]],
            "airspeed_m_s": r.airspeed_m_s,
            "heading_from_north_rad": r.yaw_from_north_rad,
        })

    def _draw_reading(self) -> Reading:
        f = self.flight
        # MAVLink's roll is positive right wing down, a clockwise (rightward) turn; our ω is counter-clockwise
        roll, pitch = attitude(f.airspeed, -f.turn_rate_rad_s, f.climb_m_s) if f.armed else (0.0, 0.0)
        return self.sensors.read(
            airspeed_m_s=f.airspeed,
            heading_east_ccw_rad=f.heading,
            turn_rate_ccw_rad_s=f.turn_rate_rad_s if f.armed else 0.0,
            roll_rad=roll,
            pitch_rad=pitch,
            ground_velocity_en_m_s=f.believed_ground_velocity,
            gnss=self.navigation.mode == "gnss",
            flying=f.armed,
        )

    def _reading_now(self) -> Reading:
        return self._reading if self._reading is not None else self._sense()

    def _send_attitude(self) -> None:
        r = self._reading_now()
        self._send(
            "attitude",
            time_boot_ms=self._time_boot_ms(),
            roll=r.roll_rad,
            pitch=r.pitch_rad,
            yaw=r.yaw_from_north_rad,
            rollspeed=0.0,
            pitchspeed=0.0,
            yawspeed=r.yawspeed_rad_s,
        )

    def _send_vfr_hud(self) -> None:
        f = self.flight
        r = self._reading_now()
        vgx, vgy = r.ground_velocity_en_m_s
        self._send(
            "vfr_hud",
            airspeed=r.airspeed_m_s,
            groundspeed=math.hypot(vgx, vgy),
            heading=round(math.degrees(r.yaw_from_north_rad)) % 360,
            throttle=throttle_percent(f.airspeed, (f.vmin, f.vmax), f.accel_m_s2, f.amax) if f.armed else 0,
            alt=self.origin.alt_m + (f.alt if f.armed else 0.0),
            climb=f.climb_m_s if f.armed else 0.0,
        )

    def _send_gps(self) -> None:
        f = self.flight
        lat, lon = self._geodetic_believed()
        gnss = self.navigation.mode == "gnss"
        vgx, vgy = f.believed_ground_velocity if f.armed else (0.0, 0.0)
        self._send(
            "gps_raw_int",
            time_usec=int(f.time_s * 1e6),
            fix_type=d.GPS_FIX_TYPE_3D_FIX if gnss else d.GPS_FIX_TYPE_NO_FIX,
            lat=round(lat * 1e7) if gnss else 0,
            lon=round(lon * 1e7) if gnss else 0,
            alt=round((self.origin.alt_m + f.alt) * 1000) if gnss else 0,
            eph=100 if gnss else 65535,
            epv=150 if gnss else 65535,
            vel=round(math.hypot(vgx, vgy) * 100) if gnss else 65535,
            cog=round(math.degrees(math.atan2(vgx, vgy)) % 360 * 100) % 36000 if gnss else 65535,
            satellites_visible=12 if gnss else 0,
        )

    def _send_wind(self) -> None:
        # the autopilot's own estimate, from its (noisy) sensors; never the true wind
        f = self.flight
        if not f.armed:
            return
        gnss = self.navigation.mode == "gnss"
        wind, var = self.sensors.wind_estimate(self._reading_now(), f.time_s, gnss=gnss, forecast_m_s=(f.mu_x, f.mu_y))
        if self.config.autopilot == "ardupilot":
            self._send("wind", **ardupilot_wind_fields(wind))
        else:
            self._send("wind_cov", **px4_wind_cov_fields(wind, var, int(f.time_s * 1e6), self.origin.alt_m + f.alt))

    def _requested_mode(self, p: list[float]) -> str | None:
        return decode_set_mode(self.config.autopilot, p[0], p[1], p[2], self.config.kind)

    def _mission_total(self) -> int:
        return len(self.missions.items(d.MAV_MISSION_TYPE_MISSION))

    def _send_mission_current(self) -> None:
        f = self.flight
        total = self._mission_total()
        if total == 0:
            state = d.MISSION_STATE_NO_MISSION
        elif f.mission_complete:
            state = d.MISSION_STATE_COMPLETE
        elif f.mission_start_s is None:
            state = d.MISSION_STATE_NOT_STARTED
        elif f.mode == "AUTO" and f.armed:
            state = d.MISSION_STATE_ACTIVE
        else:
            state = d.MISSION_STATE_PAUSED
        self._send(
            "mission_current",
            seq=f.current_seq,
            total=total,
            mission_state=state,
            mission_mode=1 if f.mode == "AUTO" else 2,
            mission_id=self.missions.opaque_ids[d.MAV_MISSION_TYPE_MISSION],
        )

    def _announce_current(self, seq: int) -> None:
        self._send_mission_current()

    def _announce_reached(self, seq: int) -> None:
        # the position with it, as a real autopilot's position stream would have it at that moment
        # (at a speed-up the periodic stream is seconds of flight apart)
        self._send_position()
        self._send("mission_item_reached", seq=seq)

    def _send_home(self) -> None:
        lat, lon = self.flight.to_geodetic(*self.flight.home_xy_m)
        self._send(
            "home_position",
            latitude=round(lat * 1e7),
            longitude=round(lon * 1e7),
            altitude=round(self.origin.alt_m * 1000),
            x=0.0,
            y=0.0,
            z=0.0,
            q=[1.0, 0.0, 0.0, 0.0],
            approach_x=0.0,
            approach_y=0.0,
            approach_z=0.0,
        )

    def _send_autopilot_version(self) -> None:
        caps = (
            d.MAV_PROTOCOL_CAPABILITY_MISSION_INT
            | d.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
            | d.MAV_PROTOCOL_CAPABILITY_MAVLINK2
            | d.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
            | d.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
            | (
                d.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
                if bytewise_params(self.config.autopilot)
                else d.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
            )
        )
        self._send(
            "autopilot_version",
            capabilities=caps,
            flight_sw_version=(0 << 24) | (1 << 16),
            middleware_sw_version=0,
            os_sw_version=0,
            board_version=0,
            flight_custom_version=[0] * 8,
            middleware_custom_version=[0] * 8,
            os_custom_version=[0] * 8,
            vendor_id=0,
            product_id=0,
            uid=self.system_id,
        )

    def _home_item(self) -> MissionItem:
        lat, lon = self.flight.to_geodetic(*self.flight.home_xy_m)
        return MissionItem(
            seq=0,
            frame=d.MAV_FRAME_GLOBAL,
            command=d.MAV_CMD_NAV_WAYPOINT,
            current=0,
            autocontinue=1,
            param1=0.0,
            param2=0.0,
            param3=0.0,
            param4=0.0,
            x=round(lat * 1e7),
            y=round(lon * 1e7),
            z=self.origin.alt_m,
        )

    # -- mission hooks -------------------------------------------------------------------------------
    def _on_mission_replaced(self, mission_type: int) -> None:
        if mission_type == d.MAV_MISSION_TYPE_MISSION:
            f = self.flight
            if f.armed and f.mode == "AUTO" and not f.mission_complete:
                how = f.replace_mission_in_flight(self.missions.items(mission_type))
                f.event("mission_replaced", f"mission of {self._mission_total()} items stored in flight: {how}")
                self._send_mission_current()
            else:
                f.load_mission(self.missions.items(mission_type))
                f.event("mission_replaced", f"mission of {self._mission_total()} items stored")

    def _on_item_received(self, n_items: int) -> None:
        k = self.faults.reboot_after_items
        if k is not None and not self._rebooted_once and n_items >= k:
            self._rebooted_once = True
            self.reboot()

    # -- dispatch ------------------------------------------------------------------------------------
    def _dispatch(self, msg: Any, now: float) -> None:
        kind = msg.get_type()
        target = getattr(msg, "target_system", None)
        if target not in (None, 0, self.system_id):
            return
        if self.missions.handle(msg, now):
            return
        if kind == "HEARTBEAT":
            if msg.type == d.MAV_TYPE_GCS:
                self._gcs_heard = now
        elif kind == "COMMAND_LONG":
            self._command(msg, [msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7])
        elif kind == "COMMAND_INT":
            self._command(msg, [msg.param1, msg.param2, msg.param3, msg.param4, msg.x, msg.y, msg.z])
        elif kind == "SET_MODE":
            mode = decode_custom_mode(self.config.autopilot, int(msg.custom_mode), int(msg.base_mode), self.config.kind)
            if mode is not None:
                self.flight.set_mode(mode)
                self._send_heartbeat()
        elif kind == "MISSION_SET_CURRENT":
            if self.flight.set_current(int(msg.seq)):
                self._send_mission_current()
        elif kind == "PARAM_REQUEST_LIST":
            for i, name in enumerate(self._params):
                self._send_param(name, i)
        elif kind == "PARAM_REQUEST_READ":
            self._param_read(msg)
        elif kind == "PARAM_SET":
            self._param_set(msg)

    def _ack(self, msg: Any, command: int, result: int, text: str | None = None) -> None:
        self._send(
            "command_ack",
            command=command,
            result=result,
            progress=0,
            result_param2=0,
            target_system=msg.get_srcSystem(),
            target_component=msg.get_srcComponent(),
        )
        if text is not None and result != d.MAV_RESULT_ACCEPTED:
            self._statustext(text, d.MAV_SEVERITY_WARNING)

    def _command(self, msg: Any, p: list[float]) -> None:
        cmd = int(msg.command)
        f = self.flight
        ok, denied = d.MAV_RESULT_ACCEPTED, d.MAV_RESULT_DENIED
        if cmd == d.MAV_CMD_COMPONENT_ARM_DISARM:
            if p[0] >= 0.5:
                f.arm()
                self._ack(msg, cmd, ok)
            elif f.armed and f.mode == "AUTO" and not f.mission_complete and int(p[1]) != FORCE_DISARM_MAGIC:
                self._ack(msg, cmd, denied, "Disarm refused: flying a mission")
            else:
                f.disarm()
                self._ack(msg, cmd, ok)
            self._send_heartbeat()
        elif cmd == d.MAV_CMD_DO_SET_MODE:
            mode = self._requested_mode(p)
            if mode is None:
                self._ack(msg, cmd, denied, f"Unknown mode {int(p[0])}/{int(p[1])}/{int(p[2])}")
            elif mode == "AUTO" and not self._mission_total():
                self._ack(msg, cmd, denied, "AUTO refused: no mission")
            else:
                f.set_mode(mode)
                self._ack(msg, cmd, ok)
                self._send_heartbeat()
        elif cmd == d.MAV_CMD_MISSION_START:
            total = self._mission_total()
            if total <= self.config.first_mission_seq:
                self._ack(msg, cmd, denied, "Mission start refused: no mission")
                return
            first = int(p[0])
            if 0 < first < total:
                f.set_current(first)
            f.set_mode("AUTO")
            self._ack(msg, cmd, ok)
            self._send_heartbeat()
        elif cmd == d.MAV_CMD_DO_SET_MISSION_CURRENT:
            if f.set_current(int(p[0])):
                self._ack(msg, cmd, ok)
            else:
                self._ack(msg, cmd, denied, f"No mission item {int(p[0])}")
        elif cmd == d.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            f.set_mode("RTL")
            f.leg_from = (f.bx, f.by)
            self._ack(msg, cmd, ok)
        elif cmd == d.MAV_CMD_NAV_LOITER_UNLIM:
            f.set_mode("LOITER")
            self._ack(msg, cmd, ok)
        elif cmd == d.MAV_CMD_DO_CHANGE_SPEED:
            if math.isfinite(p[1]) and p[1] > 0:
                f.speed_cmd = min(max(p[1], f.vmin), f.vmax)
                self._ack(msg, cmd, ok)
            else:
                self._ack(msg, cmd, denied, "Speed must be positive")
        elif cmd in (d.MAV_CMD_REQUEST_MESSAGE, d.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES):
            self._request_message(msg, cmd, p)
        elif cmd == d.MAV_CMD_GET_HOME_POSITION:
            # deprecated for REQUEST_MESSAGE(HOME_POSITION), but MAVProxy and older ground stations send it
            self._ack(msg, cmd, ok)
            self._send_home()
        elif cmd == d.MAV_CMD_SET_MESSAGE_INTERVAL:
            # streams run at fixed wall-clock rates; accepting keeps clients that ask for rates happy
            self._ack(msg, cmd, ok)
        elif cmd == d.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN:
            if int(p[0]) == 1 and not f.armed:
                self._ack(msg, cmd, ok)
                self.reboot()
            else:
                self._ack(msg, cmd, denied, "Reboot refused: armed or not a reboot")
        else:
            self._ack(msg, cmd, d.MAV_RESULT_UNSUPPORTED)

    def _request_message(self, msg: Any, cmd: int, p: list[float]) -> None:
        wanted = d.MAVLINK_MSG_ID_AUTOPILOT_VERSION if cmd != d.MAV_CMD_REQUEST_MESSAGE else int(p[0])
        sender = {
            d.MAVLINK_MSG_ID_AUTOPILOT_VERSION: self._send_autopilot_version,
            d.MAVLINK_MSG_ID_HOME_POSITION: self._send_home,
            d.MAVLINK_MSG_ID_HEARTBEAT: self._send_heartbeat,
            d.MAVLINK_MSG_ID_MISSION_CURRENT: self._send_mission_current,
            d.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: self._send_position,
            d.MAVLINK_MSG_ID_SYS_STATUS: self._send_sys_status,
        }.get(wanted)
        if sender is None:
            self._ack(msg, cmd, d.MAV_RESULT_DENIED)
        else:
            self._ack(msg, cmd, d.MAV_RESULT_ACCEPTED)
            sender()

    # -- parameters -----------------------------------------------------------------------------------
    def _initial_params(self) -> dict[str, tuple[float, int, bool]]:
        c = self.config
        real, i32 = d.MAV_PARAM_TYPE_REAL32, d.MAV_PARAM_TYPE_INT32
        # name: (value, type, writable)
        return {
            "SYSID_THISMAV": (float(c.system_id), i32, False),
            "AIRSPEED_MIN": (c.airspeed_m_s[0], real, False),
            "AIRSPEED_MAX": (c.airspeed_m_s[1], real, False),
            "AIRSPEED_CRUISE": (c.start_speed_m_s, real, True),
            "ACCEL_MAX": (c.tangential_accel_m_s2[1], real, False),
            "TURN_RATE_MAX": (c.turn_rate_rad_s[1], real, False),
            "NAVL1_PERIOD": (c.l1_period_s, real, True),
            "SIM_SPEEDUP": (self.speedup, real, False),
        }

    def _send_param(self, name: str, index: int) -> None:
        value, ptype, _w = self._params[name]
        self._send(
            "param_value",
            param_id=name.encode(),
            param_value=encode_param(self.config.autopilot, value, ptype),
            param_type=ptype,
            param_count=len(self._params),
            param_index=index,
        )

    @staticmethod
    def _param_name(raw: Any) -> str:
        if isinstance(raw, bytes):
            raw = raw.decode("ascii", errors="replace")
        return str(raw).split("\x00", 1)[0]

    def _param_read(self, msg: Any) -> None:
        names = list(self._params)
        if int(msg.param_index) >= 0:
            if int(msg.param_index) < len(names):
                self._send_param(names[int(msg.param_index)], int(msg.param_index))
            return
        name = self._param_name(msg.param_id)
        if name in self._params:
            self._send_param(name, names.index(name))

    def _param_set(self, msg: Any) -> None:
        name = self._param_name(msg.param_id)
        if name not in self._params:
            return  # the protocol answers an unknown name with silence
        value, ptype, writable = self._params[name]
        new = decode_param(self.config.autopilot, float(msg.param_value), ptype)
        if writable and math.isfinite(new) and new > 0:
            if name == "AIRSPEED_CRUISE":
                new = min(max(new, self.flight.vmin), self.flight.vmax)
                self.flight.speed_cmd = new
            if name == "NAVL1_PERIOD":
                from dataclasses import replace

                self.flight.cfg = replace(self.flight.cfg, l1_period_s=new)
            self._params[name] = (new, ptype, writable)
        self._send_param(name, list(self._params).index(name))
