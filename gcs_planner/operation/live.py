"""A live operation: fly a plan, watch every vehicle, and replan and re-upload when reality departs.

One thread owns the operation: every ``poll_s`` it reads each vehicle's telemetry (one
:class:`~gcs_planner.link.VehicleMonitor` per vehicle), records deliveries, detects triggers, and
when any is pending replans and replaces the affected vehicles' missions in flight (the replan's
compute on a worker and the uploads on threads of their own, while it keeps copying telemetry into
the state). Operator calls (:meth:`Operation.add_site`, :meth:`cancel_site`, …) are validated,
numbered, given to ``on_request`` (which may store them) and queued to that thread as
:class:`~gcs_planner.operation.requests.OperatorRequest`, so the state has one writer. Every event
goes to the log (:attr:`Operation.events`) and to ``on_event``.
"""

from __future__ import annotations

import contextlib
import logging
import math
import queue
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ThreadPoolExecutor, wait
from dataclasses import asdict, dataclass, field, replace
from typing import Any, TypeVar

import numpy as np

from gcs_planner.errors import GcsPlannerError, InputError, LinkError
from gcs_planner.geodesy import geodetic_to_local
from gcs_planner.link import VehicleEvent, VehicleMonitor, upload_mission
from gcs_planner.mission import DeliveryNote, Mission, MissionOptions, build_mission
from gcs_planner.mission._items import CMD_NAV_WAYPOINT
from gcs_planner.model import Disturbance, Problem, Site, disturbance_block
from gcs_planner.operation.attach import VehicleFound, read_vehicle, released_while_away
from gcs_planner.operation.checkpoint import (
    SerialCache,
    check_checkpoint,
    checkpoint_links,
    checkpoint_problem,
    dump_checkpoint,
    load_checkpoint,
)
from gcs_planner.operation.events import EventKind, OperationEvent
from gcs_planner.operation.replan import (
    Navigation,
    ReplanOptions,
    ReplanStatus,
    ResidualInput,
    UavStart,
    deviation_time_s,
    replan,
    with_disturbance,
    with_sites,
)
from gcs_planner.operation.requests import OperatorRequest, RequestKind
from gcs_planner.operation.state import ActiveRoute, Delivery, UavPhase, UavState, VehicleLink, judge_release
from gcs_planner.operation.switch import LeadModel, first_item, start_and_committed
from gcs_planner.operation.triggers import Trigger, TriggerKind, uav_lost_reason
from gcs_planner.plan import Plan
from gcs_planner.trajectory.result import RouteResult
from gcs_planner.wind.live import WindReading, WindWatch, WindWatchOptions

_log = logging.getLogger("gcs_planner.operation")
_T = TypeVar("_T")


class _Interrupted(Exception):
    """The operation was stopped or aborted while a replan computed: its result is not used."""

MAV_CMD_NAV_RETURN_TO_LAUNCH = 20
MAV_CMD_DO_SET_MISSION_CURRENT = 224


PATH_POINTS_MAX = 120  # points of a route's shape in a REPLAN event: smooth at map scale, a few kB per UAV


def _path_xy_m(route: RouteResult, max_points: int = PATH_POINTS_MAX) -> list[list[float]]:
    """The route's nominal path as [[x_m, y_m], …], thinned to ``max_points`` (ends kept), 0.1 m resolution."""
    tr = route.trajectory
    if tr is None or len(tr.x_m) == 0:
        return []
    n = len(tr.x_m)
    idx = np.unique(np.linspace(0, n - 1, min(n, max_points)).round().astype(int))
    return [[round(float(tr.x_m[i]), 1), round(float(tr.y_m[i]), 1)] for i in idx]


@dataclass(frozen=True)
class OperationOptions:
    """How an operation watches and replans.

    ``lost_after_s``: heartbeat silence after which a UAV is lost, in the vehicle's seconds (the
    flight's time: at an emulator's speed-up r, 1/r of it in wall time), but never under
    ``lost_min_wall_s`` of wall time (heartbeats come at 1 Hz of wall time; see
    :func:`~gcs_planner.operation.triggers.silence_limit_wall_s`). ``lead_s``: the wall
    time the first replan is expected to take from trigger to new missions in effect; the new routes
    start where each UAV will be by then (scaled by the vehicle clock's rate; later replans use the
    lags measured in vehicle seconds, see :class:`~gcs_planner.operation.switch.LeadModel`).
    ``navigation``: "gnss" restarts the margins at each new start, "dead-reckoning" carries
    the time flown since the last fix (see docs/operations.md). ``wind``: how the operation learns
    the wind from its vehicles' telemetry and when that replans (on by default; see
    :class:`~gcs_planner.wind.WindWatchOptions` and docs/wind.md).
    """

    lost_after_s: float = 5.0
    lost_min_wall_s: float = 2.5  # 2.5 periods of a 1 Hz heartbeat: fewer would call a loaded link's jitter a loss
    navigation: Navigation = "gnss"
    replan: ReplanOptions = field(default_factory=ReplanOptions)
    lead_s: float = 2.0
    backend: str = "pymavlink"
    upload_timeout_s: float = 20.0
    heartbeat_timeout_s: float = 10.0
    poll_s: float = 0.05
    wind: WindWatchOptions = field(default_factory=WindWatchOptions)
    mission: MissionOptions | None = None
    improve: bool = True  # after a quick repair, search (within replan.budget_s) and switch again if clearly better
    replanning: bool = True  # False: triggers are logged only, the plan is flown as it is (the static baseline)

    def __post_init__(self) -> None:
        problems = []
        for name in ("lost_after_s", "lost_min_wall_s", "lead_s", "upload_timeout_s", "heartbeat_timeout_s", "poll_s"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                problems.append(f"{name} must be a positive number of seconds, got {v!r}")
        if self.navigation not in ("gnss", "dead-reckoning"):
            problems.append(f"navigation must be gnss or dead-reckoning, got {self.navigation!r}")
        if not self.replan.budget_s > 0:
            problems.append(f"replan.budget_s must be positive, got {self.replan.budget_s!r}")
        if problems:
            raise InputError("operation options: " + "; ".join(problems))


@dataclass
class _Uav:
    """The live parts of one UAV: its link, its missions in time order, its route."""

    link: VehicleLink
    state: UavState
    route: ActiveRoute | None = None
    missions: list[tuple[float, Mission]] = field(default_factory=list)  # (wall time in effect from, mission)
    monitor: VehicleMonitor | None = None
    launched_wall: float | None = None
    # a new mission being uploaded: (mission, its route, how it takes effect); checkpointed before it is sent
    switching: tuple[Mission, RouteResult, dict[str, float]] | None = None
    # wind telemetry a restored operation had recorded (a monitor's wind_log), for the monitor it connects
    wind_seed: dict[str, Any] | None = None

    def mission_at(self, wall: float) -> Mission | None:
        current = None
        for since, m in self.missions:
            if since <= wall:
                current = m
        return current

    @property
    def mission(self) -> Mission | None:
        return self.missions[-1][1] if self.missions else None

    def clock_rate(self) -> float:
        """Vehicle seconds per wall second (1 for a real vehicle; an emulator's speed-up)."""
        s = self.state
        if self.launched_wall is None or s.launched_vehicle_s is None or not math.isfinite(s.vehicle_time_s):
            return 1.0
        wall = time.time() - self.launched_wall
        return max(s.flight_time_s / wall, 1e-3) if wall > 1.0 else 1.0


class Operation:
    """Fly ``plan`` with ``vehicles`` and keep it going (see the module docstring).

    Raises :class:`InputError` when a UAV of the plan has no vehicle or a vehicle names no UAV of it.
    ``problem``: the operation's problem where it is not the plan's own (a restored operation's:
    sites added, the wind changed, UAVs the current plan no longer has). ``on_change`` is called
    when the state changed without an event (a mission about to be uploaded), so that a checkpoint
    (:meth:`checkpoint`) can be stored before the vehicle holds it. ``on_request`` is given each
    operator request (:class:`~gcs_planner.operation.requests.OperatorRequest`, numbered) after it
    is validated and before it is queued, so that it can be stored before the caller answers (if it
    raises, the request is not queued and the error reaches the caller); the checkpoint's
    ``requests_taken`` counts those the operation's thread has taken.
    """

    def __init__(
        self,
        plan: Plan,
        vehicles: Sequence[VehicleLink],
        options: OperationOptions | None = None,
        *,
        on_event: Callable[[OperationEvent], None] | None = None,
        on_change: Callable[[], None] | None = None,
        on_request: Callable[[OperatorRequest], None] | None = None,
        problem: Problem | None = None,
    ):
        self.options = options or OperationOptions()
        self.plan = plan
        self.problem: Problem = problem if problem is not None else plan.problem()
        links = {v.uav_id: v for v in vehicles}
        unknown = sorted(set(links) - {v.id for v in self.problem.vehicles})
        if unknown:
            raise InputError(f"vehicles name UAVs the plan does not have: {', '.join(unknown)}")
        missing = sorted(v.vehicle_id for v in plan.vehicles if v.route.ok and v.sequence and v.vehicle_id not in links)
        if missing:
            raise InputError(f"no vehicle given for UAV(s) {', '.join(missing)} of the plan")
        self._uavs: dict[str, _Uav] = {}
        for v in self.problem.vehicles:
            if v.id in links:
                st = UavState(v.id, links[v.id].system_id, dict(v.capacity), v.max_duration_s)
                self._uavs[v.id] = _Uav(links[v.id], st)
        self.deliveries: list[Delivery] = []
        self.cancelled: set[str] = set()
        self.events: list[OperationEvent] = []
        self.replans: list[dict[str, Any]] = []
        self._pending: list[Trigger] = []
        self._in_replan: list[Trigger] = []  # taken by the running replan: checkpointed as pending until it ends
        self._abort_asked = threading.Event()  # an abort is queued: a running replan gives way to it
        self._commands: queue.Queue[OperatorRequest | None] = queue.Queue()  # None: only wakes the loop
        self._request_lock = threading.Lock()  # requests are numbered, stored and queued in one order
        self._next_request_id = 0
        self.requests_taken = 0  # the operator requests taken by the operation's thread (numbered from 0)
        self._on_request = on_request
        self._queued_sites: set[str] = set()  # added by the operator, not yet applied by the thread
        self._on_event = on_event
        self._on_change = on_change
        self._next_seq = 0  # the next event's sequence number (a restored operation goes on from its log)
        self._checkpoint_cache = SerialCache()
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._lead = LeadModel(self.options.lead_s)
        self._residual_vehicle_s: dict[str, float] = {}  # each UAV's clock when the last residual was built
        self._committed: dict[str, tuple[str, ...]] = {}  # sites the last residual left to each UAV's old mission
        self._switching: set[str] = set()  # UAVs whose new mission is being held back, sent or made current
        self._wind_watch = WindWatch(self.options.wind)
        self._wind_pool: ThreadPoolExecutor | None = None  # the estimates run beside the loop (~1 s each)
        self._replan_pool: ThreadPoolExecutor | None = None  # the replan's compute, beside the loop's telemetry copy
        self._abandoned_pools: list[ThreadPoolExecutor] = []  # an interrupted compute's, finishing alone
        self._wind_future: Future[WindReading] | None = None
        self._wind_reading: WindReading | None = None  # the last check
        self._wind_estimated: WindReading | None = None  # the last check that had an estimate
        self._wind_checks = 0
        self._last_wind_check_s = -math.inf
        self._improve_due = False
        self._known_deliveries = 0  # deliveries the last replan's residual already counted
        self.finished = threading.Event()

    # -- public ---------------------------------------------------------------------------------
    @property
    def time_s(self) -> float:
        """Operation time: the longest flight time among the UAVs (their clocks start together)."""
        return max((u.state.flight_time_s for u in self._uavs.values()), default=0.0)

    def uav(self, uav_id: str) -> UavState:
        try:
            return self._uavs[uav_id].state
        except KeyError:
            raise InputError(f"unknown UAV {uav_id!r}; operation UAVs: {', '.join(self._uavs)}") from None

    def route(self, uav_id: str) -> ActiveRoute | None:
        return self._uavs[uav_id].route if uav_id in self._uavs else None

    def mission(self, uav_id: str) -> Mission | None:
        return self._uavs[uav_id].mission if uav_id in self._uavs else None

    def start(self, *, launch: bool = True) -> Operation:
        """Connect, upload and verify every mission, arm, AUTO, start, then watch in a thread."""
        for u in self._uavs.values():
            self._connect(u)
        if launch:
            self._launch()
        self._thread = threading.Thread(target=self._run, name="operation", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            # a replan's compute no longer holds the loop (it is left to its worker), only an upload
            # under way does, up to its timeout
            self._thread.join(timeout=self.options.upload_timeout_s + 10.0)
        with self._lock:  # _compute creates no pool once _stop is set, so none outlives this
            pools = (self._wind_pool, self._replan_pool, *self._abandoned_pools)
            self._wind_pool, self._replan_pool, self._abandoned_pools = None, None, []
        for pool in pools:
            if pool is not None:
                pool.shutdown(wait=True, cancel_futures=True)
        for u in self._uavs.values():
            if u.monitor is not None:
                u.monitor.stop()
                u.monitor = None

    def __enter__(self) -> Operation:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    @property
    def running(self) -> bool:
        """Whether its loop runs (started or attached, and not stopped)."""
        return self._thread is not None and self._thread.is_alive()

    def wait(self, timeout_s: float) -> bool:
        """Block until no UAV flies any more (True) or the timeout passes (False)."""
        return self.finished.wait(timeout_s)

    # operator requests: validated here, applied by the operation's thread
    def has_site(self, site_id: str) -> bool:
        """Whether the operation has the site, counting those added but not yet taken in by its thread."""
        with self._lock:
            return site_id in self._queued_sites or any(s.id == site_id for s in self.problem.sites)

    def add_site(self, site: Site) -> None:
        """A new site; raises InputError when its id is taken, a number of it is not finite (value < 0), or no UAV carries its type.

        Checked before it is numbered and stored: a stored request is one the operation can take.
        """
        bad = [f"{name} must be a finite number{' ≥ 0' if name == 'value' else ''}, got {v!r}"
               for name, v in (("x_m", site.xy_m[0]), ("y_m", site.xy_m[1]), ("value", site.value))
               if not (isinstance(v, int | float) and math.isfinite(v) and (name != "value" or v >= 0))]
        if bad:
            raise InputError(f"site {site.id!r}: " + "; ".join(bad))
        with self._lock:  # checked and reserved at once: two quick adds of one id (mid-replan) cannot both pass
            if self.has_site(site.id):
                raise InputError(f"site {site.id!r} already exists")
            if not any(v.capacity_for(site.demand_type) > 0 for v in self.problem.vehicles if v.id in self._uavs):
                types = sorted({k for v in self.problem.vehicles for k, n in v.capacity if n > 0})
                raise InputError(f"no UAV carries demand type {site.demand_type!r}; the fleet carries {', '.join(types)}")
            self._queued_sites.add(site.id)
        try:
            self._accept(OperatorRequest.add_site(site))
        except BaseException:
            with self._lock:
                self._queued_sites.discard(site.id)
            raise

    def _known_site(self, site_id: str) -> None:
        if not self.has_site(site_id):
            self.problem.site(site_id)  # InputError naming the unknown site and the known ones

    def cancel_site(self, site_id: str) -> None:
        self._known_site(site_id)
        self._accept(OperatorRequest(RequestKind.CANCEL_SITE, {"site_id": site_id}))

    def set_site_value(self, site_id: str, value: float) -> None:
        self._known_site(site_id)
        if not (math.isfinite(value) and value >= 0):
            raise InputError(f"value must be a finite number ≥ 0, got {value!r}")
        self._accept(OperatorRequest(RequestKind.SET_SITE_VALUE, {"site_id": site_id, "value": float(value)}))

    def set_wind(self, disturbance: Disturbance, reason: str = "the operator gave a new wind") -> None:
        self._accept(OperatorRequest.set_wind(disturbance, reason))

    def request_replan(self, reason: str = "the operator asked") -> None:
        self._accept(OperatorRequest(RequestKind.REPLAN, {"reason": reason}))

    def abort(self, reason: str = "the operator aborted the operation") -> None:
        """Every UAV returns to launch (RTL); the operation ends.

        Without a running loop (a restored operation none of whose vehicles answered) it is done on a
        thread of its own: each vehicle is tried once more, and those that answer are sent home.
        """
        if not self.running:
            threading.Thread(target=self._abort_unattached, args=(reason,), name="operation-abort", daemon=True).start()
            return
        self._accept(OperatorRequest(RequestKind.ABORT, {"reason": reason}))

    def _accept(self, req: OperatorRequest) -> None:
        """Number the request, hand it to ``on_request`` (which may store it, or raise), and queue it."""
        with self._request_lock:
            req = replace(req, id=self._next_request_id)
            if self._on_request is not None:
                self._on_request(req)
            self._next_request_id += 1
            self._enqueue(req)

    def _requeue(self, req: OperatorRequest) -> None:
        """Queue a request stored before a restart (already numbered and stored), as it was accepted then."""
        if req.kind == RequestKind.ADD_SITE:
            self._queued_sites.add(str(req.body["id"]))
        self._next_request_id = max(self._next_request_id, req.id + 1)
        self._enqueue(req)

    def _enqueue(self, req: OperatorRequest) -> None:
        """Queue a numbered request for the loop; an abort also tells a running replan to give way."""
        self._commands.put(req)
        if req.kind == RequestKind.ABORT:
            self._abort_asked.set()

    def _take(self, req: OperatorRequest) -> None:
        """Apply one operator request on the operation's thread; its mark goes with its effect.

        The effect and ``requests_taken`` change in one section under the lock, so a checkpoint holds
        both or neither (abort, which talks to every vehicle, marks itself at its end: sent twice
        after a crash mid-way, RTL does no harm).
        """
        b = req.body
        if req.kind == RequestKind.ABORT:
            self._apply_abort(str(b.get("reason", "the operator aborted the operation")), request_id=req.id)
            return
        with self._lock:
            try:
                if req.kind == RequestKind.ADD_SITE:
                    self._apply_add(req.site())
                elif req.kind == RequestKind.CANCEL_SITE:
                    self._apply_cancel(str(b["site_id"]))
                elif req.kind == RequestKind.SET_SITE_VALUE:
                    self._apply_value(str(b["site_id"]), float(b["value"]))
                elif req.kind == RequestKind.SET_WIND:
                    self._apply_wind(req.disturbance(), TriggerKind.WIND_CHANGED, str(b.get("reason", "the operator gave a new wind")))
                else:
                    self._trigger(TriggerKind.OPERATOR, str(b.get("reason", "the operator asked")))
            except (GcsPlannerError, KeyError, TypeError, ValueError) as exc:
                self._emit(EventKind.ERROR, f"operator request {req.id} ({req.kind.value}) not applied: {exc}", req.to_dict())
            self.requests_taken = max(self.requests_taken, req.id + 1)

    # -- persistence and reattach -----------------------------------------------------------------
    def checkpoint(self) -> dict[str, Any]:
        """What the operation needs to carry on after a restart, as JSON-ready data (:mod:`.checkpoint`).

        Safe from any thread; ``seq`` in it is the number of events it accounts for.
        """
        return dump_checkpoint(self, self._checkpoint_cache)

    @classmethod
    def restore(
        cls,
        checkpoint: dict[str, Any],
        vehicles: Sequence[VehicleLink] | None = None,
        options: OperationOptions | None = None,
        *,
        events: Sequence[OperationEvent] = (),
        requests: Sequence[OperatorRequest] = (),
        on_event: Callable[[OperationEvent], None] | None = None,
        on_change: Callable[[], None] | None = None,
        on_request: Callable[[OperatorRequest], None] | None = None,
    ) -> Operation:
        """The operation a checkpoint describes, not yet attached to its vehicles (see :meth:`attach`).

        ``vehicles`` default to the checkpoint's links (which hold no signing key); ``events`` is the
        log stored so far, whose sequence the new events continue; ``requests`` the operator requests
        stored so far: those the checkpoint does not count as taken are queued again, in order, and
        taken once the loop runs. InputError names what is wrong with a checkpoint this version
        cannot read.
        """
        ckpt = check_checkpoint(checkpoint)
        plan = Plan.from_dict(ckpt["plan"])
        links = list(vehicles) if vehicles is not None else checkpoint_links(ckpt)
        op = cls(plan, links, options, on_event=on_event, on_change=on_change, on_request=on_request,
                 problem=checkpoint_problem(ckpt))
        op.events = list(events)
        op._next_seq = events[-1].seq + 1 if events else 0
        load_checkpoint(op, ckpt)
        for req in sorted(requests, key=lambda r: r.id):
            if req.id >= op.requests_taken:
                op._requeue(req)
        return op

    def attach(self, *, timeout_s: float = 15.0) -> dict[str, VehicleFound]:
        """Reconnect a restored operation to its vehicles, catch up on what they did, and carry on.

        Each UAV still flying is connected (its first HEARTBEAT within ``timeout_s``), its mode, arming
        and MISSION_CURRENT read and its mission downloaded and compared with the stored one; nothing
        is uploaded, armed or restarted. The ATTACHED event says what each showed; then releases its
        mission's progress shows were made meanwhile are recorded (position unknown), a vehicle that
        is gone or holds another mission is lost with the reason, and the loop carries on. When no
        vehicle answers, the loop is not started: an ERROR says so, and :meth:`abort` still works.

        Returns
        -------
        dict of str to VehicleFound
            What each UAV still flying showed.
        """
        if self.finished.is_set():  # it had ended before the stop: nothing to attach to, nothing to log
            return {}
        active = [u for u in self._uavs.values() if u.state.active]
        with ThreadPoolExecutor(max_workers=max(1, len(active))) as pool:
            found = dict(zip([u.state.uav_id for u in active], pool.map(lambda u: self._find(u, timeout_s), active),
                             strict=True))
        data = {"uavs": {uid: f.to_dict() for uid, f in found.items()}, "timeout_s": timeout_s}
        if active and not any(f.reached for f in found.values()):
            self._emit(EventKind.ERROR, "reattach failed: " + "; ".join(f"{uid}: {f.reason}" for uid, f in found.items()),
                       data)
            return found
        for uid, f in found.items():
            if f.followable and f.matched == "switching":
                self._adopt_switching(self._uavs[uid])
        caught = {uid: [n.site for n in self._released_while_away(self._uavs[uid], f)] for uid, f in found.items()}
        self._emit(EventKind.ATTACHED, f"reattached to {sum(f.followable for f in found.values())} of {len(found)} UAVs"
                   + "".join(f"; {uid}: {f.reason}" for uid, f in found.items() if not f.followable),
                   {**data, "released_while_away": caught})
        for uid, f in found.items():
            self._reconcile(self._uavs[uid], f)
        self._thread = threading.Thread(target=self._run, name="operation", daemon=True)
        self._thread.start()
        return found

    # -- set-up -----------------------------------------------------------------------------------
    def _connect(self, u: _Uav, heartbeat_timeout_s: float | None = None) -> None:
        u.monitor = self._monitor_for(u, heartbeat_timeout_s).start()
        u.wind_seed = None

    def _monitor_for(self, u: _Uav, heartbeat_timeout_s: float | None = None) -> VehicleMonitor:
        """The UAV's monitor, not yet connected; a restored one's holds the wind telemetry recorded before the stop."""
        mon = VehicleMonitor(
            u.link.connection, u.link.system_id, signing_key=u.link.signing_key,
            heartbeat_timeout_s=heartbeat_timeout_s or self.options.heartbeat_timeout_s,
            lost_after_s=self.options.lost_after_s,
        )
        if u.wind_seed is not None:
            mon.seed_wind_telemetry(u.wind_seed)
        return mon

    def _find(self, u: _Uav, timeout_s: float) -> VehicleFound:
        """Connect to one vehicle of a restored operation and read what it flies."""
        try:
            self._connect(u, timeout_s)
        except LinkError as exc:
            return VehicleFound(u.state.uav_id, False, reason=f"unreachable: {exc}")
        assert u.monitor is not None
        return read_vehicle(u.state.uav_id, u.monitor, u.mission, u.switching[0] if u.switching else None,
                            backend=self.options.backend, signing_key=u.link.signing_key,
                            timeout_s=self.options.upload_timeout_s)

    def _reconcile(self, u: _Uav, found: VehicleFound) -> None:
        """Take in what a vehicle showed at reattach (see :meth:`attach`)."""
        if not found.followable:
            self._lose(u, f"at reattach: {found.reason}")
            return
        with self._lock:
            u.switching = None  # the vehicle holds the stored mission: an unfinished upload did not take
            u.state.mission_current = found.mission_current
        assert u.route is not None
        why = (f"released while the ground station was down: the vehicle's mission progress (item "
               f"{found.mission_current}{', complete' if found.mission_complete else ''}) shows it, not where")
        for note in self._released_while_away(u, found):
            self._record_delivery(u, note.site, None, u.route.origin_vehicle_s + u.route.arrival_s(note.site), note=why)
        if found.mission_complete and not u.route.open_sites():
            with self._lock:
                u.state.phase, u.state.phase_reason = UavPhase.DONE, "its mission was complete at reattach"
                u.state.home_time_s = max(0.0, u.route.origin_vehicle_s + u.route.route.total_time_s
                                          - (u.state.launched_vehicle_s or 0.0))  # planned, not seen
            self._emit(EventKind.UAV_DONE, f"{u.state.uav_id} had finished its mission (found at reattach)",
                       {"uav_id": u.state.uav_id})
        elif not found.armed:
            self._lose(u, f"at reattach: disarmed in {found.mode or 'an unknown mode'} with its mission unfinished")

    def _released_while_away(self, u: _Uav, found: VehicleFound) -> list[DeliveryNote]:
        if not found.followable or u.mission is None or u.route is None:
            return []
        return released_while_away(u.mission, u.route.done, found)

    def _adopt_switching(self, u: _Uav) -> None:
        """The vehicle holds the mission whose upload the service was making when it stopped: fly on with it."""
        assert u.switching is not None
        mission, route, how = u.switching
        delivered = {d.site_id for d in self.deliveries if d.within_eps or d.uav_id == u.state.uav_id}
        with self._lock:
            u.missions.append((time.time(), mission))
            u.route = ActiveRoute(route, origin_vehicle_s=float(how["origin_vehicle_s"]),
                                  deviation_time_s=float(how["deviation_time_s"]))
            u.route.done = {s for s in route.sequence if s in delivered}

    def _abort_unattached(self, reason: str) -> None:
        for u in self._uavs.values():
            if u.state.active and u.monitor is None:
                try:
                    self._connect(u, min(5.0, self.options.heartbeat_timeout_s))
                except LinkError as exc:
                    with self._lock:
                        u.state.phase, u.state.phase_reason = UavPhase.LOST, f"unreachable when aborted: RTL not sent ({exc})"
                    self._emit(EventKind.ERROR, f"{u.state.uav_id} unreachable: RTL not sent ({exc})",
                               {"uav_id": u.state.uav_id})
        self._apply_abort(reason)
        self._emit(EventKind.FINISHED, "no UAV is flying any more", self._summary())
        self.finished.set()

    def _launch(self) -> None:
        flying = [u for u in self._uavs.values() if self.plan.vehicle(u.state.uav_id).route.ok]
        missions = {u.state.uav_id: build_mission(self.plan, u.state.uav_id, self.options.mission) for u in flying}
        with ThreadPoolExecutor(max_workers=max(1, len(flying))) as pool:
            results = dict(zip(missions, pool.map(lambda uid: self._upload(self._uavs[uid], missions[uid]), missions), strict=True))
        for u in flying:
            uid = u.state.uav_id
            res = results[uid]
            if not res["verified"]:
                self._lose(u, f"its first mission was not accepted: {res['status']}: {res['reason']}")
                continue
            try:
                assert u.monitor is not None
                u.monitor.arm()
                u.monitor.set_mode_auto()
                u.monitor.start_mission()
            except LinkError as exc:
                self._lose(u, f"refused a command: {exc}")
                continue
            now_v = self._wait_clock(u)
            with self._lock:
                u.missions.append((time.time(), missions[uid]))
                u.launched_wall = time.time()
                u.state.launched_vehicle_s = now_v
                u.state.vehicle_time_s = now_v
                u.state.phase = UavPhase.FLYING
                u.route = ActiveRoute(self.plan.vehicle(uid).route, origin_vehicle_s=now_v)
        self._emit(EventKind.STARTED, f"{sum(u.state.phase == UavPhase.FLYING for u in flying)} of {len(flying)} UAVs flying",
                   {"uavs": {uid: {"items": len(m.items), "sequence": [d.site for d in m.deliveries]} for uid, m in missions.items()}})
        if self._pending:
            self._commands.put(None)

    def _wait_clock(self, u: _Uav, timeout_s: float = 5.0) -> float:
        assert u.monitor is not None
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            t = u.monitor.state().time_boot_s
            if math.isfinite(t):
                return t
            time.sleep(0.02)
        return 0.0

    def _upload(self, u: _Uav, mission: Mission) -> dict[str, Any]:
        try:
            res = upload_mission(
                u.link.connection, mission, backend=self.options.backend,  # type: ignore[arg-type]
                signing_key=u.link.signing_key, timeout_s=self.options.upload_timeout_s,
                heartbeat_timeout_s=min(self.options.heartbeat_timeout_s, self.options.lost_after_s),
            )
        except GcsPlannerError as exc:
            return {"status": "LINK_ERROR", "reason": str(exc), "verified": False, "elapsed_s": None}
        return {"status": res.status.value, "reason": res.reason, "verified": res.verified, "elapsed_s": res.elapsed_s,
                "items": res.items}

    # -- the loop ---------------------------------------------------------------------------------
    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                self._tick()
            except GcsPlannerError as exc:
                self._emit(EventKind.ERROR, f"operation step failed: {exc}")
            except Exception as exc:  # noqa: BLE001 - a fault of ours must not stop the watching of the UAVs
                # The step's triggers were taken off the queue before it failed, so it does not repeat
                # every tick; the fault is logged whole and said in the log the operator reads.
                _log.exception("operation step failed")
                self._emit(EventKind.ERROR, f"operation step failed (an internal fault, logged): {type(exc).__name__}: {exc}")
            if all(not u.state.active for u in self._uavs.values()) and not self.finished.is_set():
                self._emit(EventKind.FINISHED, "no UAV is flying any more", self._summary())
                self.finished.set()
            self._stop.wait(self.options.poll_s)

    def _tick(self) -> None:
        while True:
            try:
                req = self._commands.get_nowait()
            except queue.Empty:
                break
            if req is not None:
                self._take(req)
        for u in self._uavs.values():
            self._read(u)
        self._check_wind()
        flying = any(u.state.phase == UavPhase.FLYING for u in self._uavs.values())
        if self._interrupted():
            return  # a stop, or an abort queued meanwhile (taken first at the next tick): no replan now
        if self._pending and not self.options.replanning:
            with self._lock:
                self._pending = []  # the static baseline: logged, not acted on
        elif self._pending and flying:
            with self._lock:
                triggers, self._pending = self._pending, []
                self._in_replan = triggers
            try:
                self._replan(triggers)
            except _Interrupted:
                with self._lock:  # not acted on: a restart (or nothing, after an abort) replans for them
                    self._pending = [*triggers, *self._pending]
            finally:
                with self._lock:
                    self._in_replan = []
        elif self._improve_due and flying:
            self._improve_due = False
            with contextlib.suppress(_Interrupted):  # a search is an option, not a debt: a stop or an abort drops it
                self._replan([Trigger(TriggerKind.IMPROVE, "search for a better plan than the quick repair", self.time_s)],
                             improve=True)

    def _read(self, u: _Uav) -> None:
        if u.monitor is None:
            return
        self._copy_telemetry(u)
        self._drain(u)
        st = u.state
        if st.phase == UavPhase.FLYING:
            reason = self._lost_reason(u)
            if reason is not None:
                self._lose(u, reason)

    def _lost_reason(self, u: _Uav) -> str | None:
        """Why the UAV is lost now by the operation's silence limit (vehicle seconds, a wall floor), or None."""
        return uav_lost_reason(u.state, lost_after_s=self.options.lost_after_s, clock_rate=u.clock_rate(),
                               min_wall_s=self.options.lost_min_wall_s)

    def _copy_telemetry(self, u: _Uav) -> None:
        """The monitor's latest telemetry into the UAV's state (position, clock, link, mode, where on its route).

        Only a copy under the lock: safe while a replan computes or a new mission is being sent,
        which is when :meth:`_wait_copying` calls it (deliveries and losses wait for the loop).
        """
        if u.monitor is None:
            return
        s = u.monitor.state()
        st = u.state
        with self._lock:
            st.heartbeat_age_s = s.heartbeat_age_s
            st.armed, st.mode = s.armed, u.monitor.mode_name()
            st.mission_current, st.last_reached = s.mission_current, s.last_reached
            if math.isfinite(s.lat_deg):
                st.xy_m = self._local(s.lat_deg, s.lon_deg)
                st.ground_velocity_m_s = (s.velocity_east_m_s, s.velocity_north_m_s)
                st.course_from_east_rad = math.atan2(s.velocity_north_m_s, s.velocity_east_m_s)
            if math.isfinite(s.time_boot_s) and st.phase == UavPhase.FLYING:
                st.vehicle_time_s = max(st.vehicle_time_s, s.time_boot_s) if math.isfinite(st.vehicle_time_s) else s.time_boot_s
                if u.route is not None and st.xy_m is not None:
                    u.route.follow(st.xy_m, st.vehicle_time_s)

    def _wait_copying(self, futures: Sequence[Future[_T]], *, interrupt: Callable[[], bool] | None = None) -> list[_T]:
        """The futures' results, copying telemetry into the state while they run.

        A replan's search and a mission's upload take seconds; meanwhile the snapshot (GET, the
        page, the CLI's table) shows the vehicles where they are, not where they were when it began.
        ``interrupt``: when it says so, raise :class:`_Interrupted` instead of waiting.
        """
        while not all(f.done() for f in futures):
            if interrupt is not None and interrupt():
                raise _Interrupted
            for u in self._uavs.values():
                self._copy_telemetry(u)
            wait(futures, timeout=self.options.poll_s)
        return [f.result() for f in futures]

    def _interrupted(self) -> bool:
        """Whether the operation is stopping or an abort waits: a replan must not go on (nor upload)."""
        return self._stop.is_set() or self._abort_asked.is_set()

    def _compute(self, fn: Callable[..., _T], *args: Any, yield_to_requests: bool = False) -> _T:
        """``fn(*args)`` on the replan worker, the loop copying telemetry meanwhile (see :meth:`_wait_copying`).

        Raises :class:`_Interrupted` as soon as the operation stops or an abort is queued: the loop
        does not wait out a search's budget for them (the worker finishes alone, its result unused).
        ``yield_to_requests``: an operator request queued meanwhile interrupts it too (an improve
        search, whose residual the request makes stale: the request's repair goes first).
        """
        with self._lock:
            if self._stop.is_set():
                raise _Interrupted  # stop() may have shut the pool already: never start another
            if self._replan_pool is None:
                self._replan_pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="replan")
            fut = self._replan_pool.submit(fn, *args)
        def interrupt() -> bool:
            return self._interrupted() or (yield_to_requests and not self._commands.empty())

        try:
            return self._wait_copying([fut], interrupt=interrupt)[0]
        except _Interrupted:
            with self._lock:  # the next compute must not queue behind this one: a fresh worker; stop() joins both
                if not fut.done() and self._replan_pool is not None:
                    self._replan_pool.shutdown(wait=False)
                    self._abandoned_pools.append(self._replan_pool)
                    self._replan_pool = None
            raise

    def _drain(self, u: _Uav) -> None:
        assert u.monitor is not None
        while True:
            try:
                ev = u.monitor.events.get_nowait()
            except queue.Empty:
                return
            self._on_vehicle_event(u, ev)

    def _local(self, lat_deg: float, lon_deg: float) -> tuple[float, float]:
        e, n = geodetic_to_local(lat_deg, lon_deg, self.problem.origin)
        return float(e), float(n)

    def _on_vehicle_event(self, u: _Uav, ev: VehicleEvent) -> None:
        if ev.kind != "reached" or ev.seq is None or u.state.phase != UavPhase.FLYING:
            return
        mission = u.mission_at(ev.time_s)
        if mission is None:
            return
        note = next((d for d in mission.deliveries if d.seq == ev.seq), None)
        if note is not None and math.isfinite(ev.lat_deg):
            self._record_delivery(u, note.site, self._local(ev.lat_deg, ev.lon_deg), ev.time_boot_s)
        last_nav = max((it.seq for it in mission.items if it.command == CMD_NAV_WAYPOINT), default=-1)
        # (a UAV whose new mission is on its way is not done: it came home early, before its new start)
        if ev.seq >= last_nav and u.route is not None and not u.route.open_sites() and u.state.uav_id not in self._switching:
            with self._lock:
                u.state.phase = UavPhase.DONE
                u.state.phase_reason = "back home, every site of its route served"
                u.state.home_time_s = u.state.flight_time_s
            self._emit(EventKind.UAV_DONE, f"{u.state.uav_id} is back home", {"uav_id": u.state.uav_id})

    def _record_delivery(self, u: _Uav, site_id: str, xy_m: tuple[float, float] | None, vehicle_s: float,
                         *, note: str = "") -> None:
        """Record a release; ``xy_m`` None: made while nobody listened (its position unknown, ``note`` says why)."""
        if any(d.site_id == site_id and d.within_eps for d in self.deliveries) or site_id in self.cancelled:
            return
        site = self.problem.site(site_id)
        eps = self.problem.vehicle(u.state.uav_id).delivery_radius_m
        launched = u.state.launched_vehicle_s or 0.0
        t = vehicle_s - launched if math.isfinite(vehicle_s) else self.time_s
        if xy_m is None:
            d = Delivery(site_id, u.state.uav_id, t, (math.nan, math.nan), math.nan, eps, position_known=False, note=note)
        else:
            j = judge_release(site.xy_m, xy_m, eps)
            d = Delivery(site_id, u.state.uav_id, t, xy_m, j.miss_m, eps, note=note)
        with self._lock:
            self.deliveries.append(d)
            cap = u.state.capacity_left
            cap[site.demand_type] = max(0, cap.get(site.demand_type, 0) - 1)  # a release spends a payload, hit or miss
            if u.route is not None:
                u.route.done.add(site_id)
        where = f"{d.miss_m:.1f} m from it ({'within' if d.within_eps else 'beyond'} ε = {eps:g} m)" if d.position_known \
            else f"position not seen ({note})"
        self._emit(EventKind.DELIVERY, f"{u.state.uav_id} released at site {site_id}: {where}", d.to_dict())
        if not d.within_eps:
            self._trigger(TriggerKind.DELIVERY_MISSED, f"site {site_id}: released {d.miss_m:.1f} m from it, beyond ε = {eps:g} m",
                          uav_id=u.state.uav_id, site_id=site_id)

    def _lose(self, u: _Uav, reason: str) -> None:
        with self._lock:
            u.state.phase = UavPhase.LOST
            u.state.phase_reason = reason
        open_sites = list(u.route.open_sites()) if u.route is not None else list(self.plan.vehicle(u.state.uav_id).sequence)
        self._emit(EventKind.UAV_LOST, f"{u.state.uav_id} lost: {reason}", {"uav_id": u.state.uav_id, "reason": reason,
                                                                            "open_sites": open_sites})
        self._trigger(TriggerKind.UAV_LOST, f"{u.state.uav_id}: {reason}", uav_id=u.state.uav_id)

    def _check_wind(self) -> None:
        """Take a finished wind check in, and start the next one when due.

        The estimate runs on a worker (a 120 s window costs about a second of compute), so the loop
        keeps reading deliveries and heartbeats meanwhile; due every ``wind.check_s`` of operation time.
        """
        w = self.options.wind
        if not w.enabled:
            return
        if self._wind_future is not None:
            if not self._wind_future.done():
                return
            fut, self._wind_future = self._wind_future, None
            try:
                self._take_wind(fut.result())
            except GcsPlannerError as exc:
                self._emit(EventKind.ERROR, f"wind check failed: {exc}")
        now = self.time_s
        sources = {uid: u.monitor for uid, u in self._uavs.items() if u.state.phase == UavPhase.FLYING and u.monitor is not None}
        if not sources or now - self._last_wind_check_s < w.check_s:
            return
        self._last_wind_check_s = now
        # the margins of the plan in force cover accumulated times up to its makespan
        horizon = max(self.plan.makespan_s if math.isfinite(self.plan.makespan_s) else 0.0, w.check_s)
        with self._lock:
            if self._stop.is_set():
                return  # stop() may have shut the pool already: never start another
            if self._wind_pool is None:
                self._wind_pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="wind")
            self._wind_future = self._wind_pool.submit(
                self._wind_watch.read, sources, self.problem.disturbance, time_s=now, horizon_s=horizon)

    def _take_wind(self, reading: WindReading) -> None:
        """Keep the reading; when it fires against the set still in force, replan with the estimate's set."""
        with self._lock:
            self._wind_reading = reading
            self._wind_checks += 1
            if reading.check is not None:
                self._wind_estimated = reading
        if self._on_change is not None:
            self._on_change()  # the window and the count in the checkpoint: a restart gives the same next verdict
        est = reading.estimate
        if not reading.fire or est is None:
            return
        if reading.planned != self.problem.disturbance:
            return  # the wind changed while it was estimated (the operator's): the verdict was against the old set
        new = est.disturbance()
        detail = {**reading.to_dict(), "new": disturbance_block(new)}
        detail.pop("vehicles")
        self._apply_wind(new, TriggerKind.WIND_ESTIMATE, f"{reading.used}'s {est.duration_s:.0f} s window: {reading.reason}",
                         detail=detail)

    def wind_report(self) -> dict[str, Any]:
        """The wind in force and what the vehicles say of it, JSON-ready (``GET …/wind`` answers it).

        Returns
        -------
        dict
            ``planned``: the disturbance block in force (after a wind replan, the estimate's set);
            ``status`` and ``reason`` of the last check (``INSIDE``, ``OUTSIDE``, ``NO_ESTIMATE``;
            ``NOT_CHECKED`` before the first, ``DISABLED`` without estimation) and ``checked_at_s``;
            ``estimate``: the latest estimate that was checked (None before any) — its summary (n, τ,
            confidence, …), ``vehicle_id``, ``time_s``, its ambiguity set ``disturbance``, the
            ``verdict`` (status, reason, reasons) and the block it was ``checked_against``;
            ``vehicles``: each vehicle's estimate or refusal at the last check; ``checks``,
            ``wind_triggers`` and the trigger's ``options``.
        """
        w = self.options.wind
        with self._lock:
            last, estimated, checks = self._wind_reading, self._wind_estimated, self._wind_checks
            planned = self.problem.disturbance
            fired = sum(1 for e in self.events if e.kind == EventKind.TRIGGER and e.data.get("kind") == TriggerKind.WIND_ESTIMATE)
        out: dict[str, Any] = {
            "enabled": w.enabled, "options": asdict(w), "planned": disturbance_block(planned), "checks": checks,
            "wind_triggers": fired, "estimate": None, "vehicles": {},
        }
        if last is None:
            out.update(status="NOT_CHECKED" if w.enabled else "DISABLED", checked_at_s=None,
                       reason="no wind check has run yet (no UAV flying long enough)" if w.enabled
                       else "wind estimation is off for this operation")
        else:
            r = last.to_dict()
            out.update(status=r["status"], reason=r["reason"], checked_at_s=r["time_s"], vehicles=r["vehicles"])
        if estimated is not None and estimated.estimate is not None and estimated.check is not None:
            est = estimated.estimate
            out["estimate"] = {
                "vehicle_id": estimated.used, "time_s": estimated.time_s, **est.summary(),
                "disturbance": est.disturbance_block(), "verdict": estimated.check.to_dict(),
                "checked_against": disturbance_block(estimated.planned),
            }
            del out["estimate"]["verdict"]["estimate"]  # it is the summary beside it
        return out

    # -- operator requests, applied on the operation's thread ---------------------------------------
    def _trigger(self, kind: TriggerKind, reason: str, *, uav_id: str | None = None, site_id: str | None = None,
                 detail: dict[str, Any] | None = None) -> None:
        trig = Trigger(kind, reason, self.time_s, uav_id, site_id, detail)
        with self._lock:
            self._pending.append(trig)
        self._emit(EventKind.TRIGGER, f"{kind.value}: {reason}", trig.to_dict())

    def _apply_add(self, site: Site) -> None:
        with self._lock:
            self.problem = with_sites(self.problem, [*self.problem.sites, site])
            self._queued_sites.discard(site.id)
        self._trigger(TriggerKind.SITE_ADDED, f"site {site.id} added ({site.demand_type}, value {site.value:g})",
                      site_id=site.id)

    def _apply_cancel(self, site_id: str) -> None:
        if any(d.site_id == site_id and d.within_eps for d in self.deliveries):
            self._emit(EventKind.ERROR, f"site {site_id} is already delivered; nothing to cancel")
            return
        with self._lock:
            self.cancelled.add(site_id)
        self._trigger(TriggerKind.SITE_CANCELLED, f"site {site_id} cancelled", site_id=site_id)

    def _apply_value(self, site_id: str, value: float) -> None:
        with self._lock:
            self.problem = with_sites(self.problem, [replace(s, value=value) if s.id == site_id else s
                                                     for s in self.problem.sites])
        self._trigger(TriggerKind.SITE_VALUE_CHANGED, f"site {site_id}: value now {value:g}", site_id=site_id)

    def _apply_wind(self, disturbance: Disturbance, kind: TriggerKind, reason: str,
                    detail: dict[str, Any] | None = None) -> None:
        with self._lock:
            self.problem = with_disturbance(self.problem, disturbance)
        self._trigger(kind, reason, detail=detail)

    def _apply_abort(self, reason: str, *, request_id: int | None = None) -> None:
        for u in self._uavs.values():
            # a UAV done with its route may still be in the air, loitering at its last item: it goes home too
            airborne_done = u.state.phase == UavPhase.DONE and u.state.armed
            if u.monitor is None or not (u.state.active or airborne_done):
                continue
            try:
                res = u.monitor.command_long(MAV_CMD_NAV_RETURN_TO_LAUNCH)
                ok = res.accepted
                detail = res.name
            except LinkError as exc:
                ok, detail = False, str(exc)
            with self._lock:
                if ok and not airborne_done:
                    u.state.phase, u.state.phase_reason = UavPhase.ABORTED, reason
            if not ok:
                self._emit(EventKind.ERROR, f"{u.state.uav_id} did not accept RTL: {detail}", {"uav_id": u.state.uav_id})
        with self._lock:
            self._pending = []
            if request_id is not None:
                self.requests_taken = max(self.requests_taken, request_id + 1)
        self._emit(EventKind.ABORTED, reason, {"uavs": {uid: u.state.phase.value for uid, u in self._uavs.items()}})

    def _emit(self, kind: EventKind, message: str, data: dict[str, Any] | None = None) -> None:
        with self._lock:
            ev = OperationEvent(self._next_seq, kind, self.time_s, message, data or {})
            self._next_seq += 1
            self.events.append(ev)
        if self._on_event is not None:
            self._on_event(ev)

    # -- replanning -------------------------------------------------------------------------------
    def _residual(self, extra_wall_s: float = 0.0) -> tuple[ResidualInput, dict[str, tuple[str, ...]], dict[str, float]]:
        """The residual input, the warm start, and each flying UAV's lead in vehicle seconds.

        ``extra_wall_s``: wall time the replan will take beyond a quick repair (a search's budget).
        """
        delivered = {d.site_id for d in self.deliveries if d.within_eps}
        starts: dict[str, UavStart] = {}
        warm: dict[str, tuple[str, ...]] = {}
        leads: dict[str, float] = {}
        demand = sum(self.problem.vehicle(d.uav_id).success_rate_at(d.site_id) * self.problem.site(d.site_id).value
                     for d in self.deliveries if d.within_eps and d.site_id not in self.cancelled)
        committed_all: set[str] = set()
        self._committed = {}
        for uid, u in self._uavs.items():
            if u.state.phase != UavPhase.FLYING or u.route is None:
                continue
            ar = u.route
            lead = self._lead.lead_vehicle_s(u.clock_rate(), extra_wall_s)  # vehicle seconds
            self._residual_vehicle_s[uid] = u.state.vehicle_time_s
            open_here = [s for s in ar.open_sites() if s not in self.cancelled]
            # The new route starts where the vehicle will be when its new mission takes effect; the
            # sites the old route reaches before that are left to it (the switch waits for their
            # release). Past the route's end it starts from home, where it circles, and may still take
            # new sites. A pinned UAV keeps its whole route.
            committed: tuple[str, ...] = ()
            if u.state.pinned:
                tau_start = ar.tau_s + lead
            else:
                # past a committed site, room for its release to be seen and the new mission sent
                after = 1.0 + self._lead.upload_lead_vehicle_s(u.clock_rate())
                tau_start, committed = start_and_committed(ar, open_here, lead, after_s=after)
            cap = dict(u.state.capacity_left)
            for s in committed:
                site = self.problem.site(s)
                cap[site.demand_type] = max(0, cap.get(site.demand_type, 0) - 1)
                demand += self.problem.vehicle(uid).success_rate_at(s) * site.value
            self._committed[uid] = committed
            committed_all.update(committed)
            x, y, v, h = ar.state_at(tau_start) if ar.route.trajectory is not None else self._straight_start(u, lead)
            rest = tuple(s for s in open_here if s not in committed)
            starts[uid] = UavStart(
                uid, (x, y), v, h, cap, u.state.endurance_left_s - (tau_start - ar.tau_s),
                deviation_time_s=deviation_time_s(self.options.navigation, ar.deviation_time_s, tau_start),
                pinned_sequence=rest if u.state.pinned else None,
            )
            warm[uid] = rest
            leads[uid] = tau_start - ar.tau_s
        open_sites = tuple(s.id for s in self.problem.sites
                           if s.id not in delivered and s.id not in self.cancelled and s.id not in committed_all)
        return ResidualInput(self.problem, starts, open_sites, demand), warm, leads

    def _straight_start(self, u: _Uav, lead_s: float) -> tuple[float, float, float, float]:
        """(x_m, y_m, airspeed_m_s, heading_from_east_rad) ``lead_s`` vehicle seconds ahead of a UAV whose
        route has no trajectory: one a replan left without sites, whose mission flies straight home.

        Read from its telemetry, carried on along its course (its ground speed, within its airspeed
        bounds, stands in for the airspeed); without telemetry yet, its start state. (The next replan
        once asked the route's trajectory for it, and the operation's thread died on it.)
        """
        veh = self.problem.vehicle(u.state.uav_id)
        st = u.state
        vx, vy = st.ground_velocity_m_s
        if st.xy_m is None or not (math.isfinite(vx) and math.isfinite(vy)):
            return veh.start_xy_m[0], veh.start_xy_m[1], veh.start_speed_m_s, veh.start_heading_rad
        heading = math.atan2(vy, vx) if math.hypot(vx, vy) > 0.5 else st.course_from_east_rad
        if not math.isfinite(heading):
            heading = veh.start_heading_rad
        lo, hi = veh.speed_bounds_m_s
        step = max(0.0, lead_s)
        return (st.xy_m[0] + vx * step, st.xy_m[1] + vy * step, min(max(math.hypot(vx, vy), lo), hi), heading)

    def _replan(self, triggers: list[Trigger], *, improve: bool = False) -> None:
        """Replan and switch the affected vehicles; ``improve``: a search that switches only if clearly better."""
        t_trigger = time.monotonic()
        reason = "; ".join(f"{t.kind.value}: {t.reason}" for t in triggers)
        opts = self.options.replan
        # the search takes its budget: start where the UAVs will be once it is done
        inp, warm, leads = self._residual(opts.budget_s if improve else 0.0)
        # where each UAV was on its route then: the telemetry copy moves tau_s on while the search runs
        taus = {uid: r.tau_s for uid in inp.starts if (r := self._uavs[uid].route) is not None}
        self._known_deliveries = len(self.deliveries)
        before = self._makespan_now()
        result = self._compute(replan, inp, warm, replace(opts, mode="search") if improve else opts,
                               yield_to_requests=improve)
        base = {"reason": reason, "triggers": [t.to_dict() for t in triggers], "compute_s": result.compute_s,
                "makespan_before_s": before, "mode": "search" if improve else opts.mode}
        if improve:
            why = None
            lost = [uid for uid in inp.starts if self._lost_meanwhile(uid)]
            if lost:
                # its plan gives sites to a UAV that is gone: the loss's repair (next tick) plans without it
                why = f"{', '.join(lost)} went silent during the search: its plan is stale"
            elif result.compute_s > opts.budget_s + 0.5 * self._lead.default_wall_s:
                # its starts were placed one budget ahead: the UAVs are past them now
                why = f"the search took {result.compute_s:.1f} s, past its {opts.budget_s:g} s budget: its plan is stale"
            elif result.status != ReplanStatus.REPLANNED or result.plan is None or not self._better(result.plan, leads, taus):
                why = "the search found nothing clearly better"
            if why is not None:
                self.replans.append({**base, "status": "KEPT", "latency_s": time.monotonic() - t_trigger,
                                     "makespan_after_s": before, "why": why})
                return
        if result.status == ReplanStatus.NOTHING_LEFT:
            self._send_home_idle(inp, reason)
            committed = {uid: list(c) for uid, c in self._committed.items() if c}
            # the sites still to serve are all committed to the missions in flight: a replan, with nothing to change
            self.replans.append({**base, "status": "NOTHING_LEFT", "latency_s": time.monotonic() - t_trigger,
                                 "makespan_after_s": before, "committed": committed})
            return
        if result.status == ReplanStatus.INFEASIBLE or result.plan is None:
            self._emit(EventKind.INFEASIBLE, f"INFEASIBLE: {result.reason}; the vehicles keep their missions",
                       {**base, "status": "INFEASIBLE", "why": result.reason, "open_sites": list(inp.open_sites)})
            self.replans.append({**base, "status": "INFEASIBLE", "latency_s": time.monotonic() - t_trigger,
                                 "makespan_after_s": before})
            return
        plan = result.plan
        changed = [uid for uid, seq in result.sequences.items() if seq != warm.get(uid) or self._route_has_cancelled(uid)]
        uploads = self._switch_all(plan, changed, inp, leads, learn=not improve)
        latency = time.monotonic() - t_trigger
        if not improve:
            self._improve_due = self.options.improve and opts.mode == "repair"
        after = self._makespan_now()
        rec = {**base, "status": "REPLANNED", "latency_s": latency, "makespan_after_s": after,
               "sequences": {k: list(v) for k, v in result.sequences.items()}, "uploads": uploads, "changed": changed}
        with self._lock:
            self.replans.append(rec)
            self.plan = plan
        # the event (stored, replayed to every stream) carries the new routes' shapes, so a page can draw
        # each replan after a reload; the snapshot's record does not, to keep every GET small
        paths = {uid: _path_xy_m(plan.vehicle(uid).route) for uid in changed}
        self._emit(EventKind.REPLAN, f"replanned in {latency:.2f} s ({reason}): makespan {before:.1f} → {after:.1f} s",
                   {**rec, "paths_xy_m": paths})

    def _lost_meanwhile(self, uid: str) -> bool:
        """Whether a UAV of a search's residual is no longer flying or would be called lost now (the loop's check comes later)."""
        u = self._uavs[uid]
        if u.state.phase != UavPhase.FLYING:
            return True
        return self._lost_reason(u) is not None

    def _better(self, plan: Plan, leads: dict[str, float], taus: dict[str, float]) -> bool:
        """Whether ``plan`` ends clearly sooner than the current routes flown on from the same starts.

        ``taus``: where on its route each UAV was when the residual was built (its start lies ``leads`` on).
        """
        left = 0.0
        for uid, tau in taus.items():
            r = self._uavs[uid].route
            if r is not None:
                left = max(left, r.route.total_time_s - (tau + leads[uid]))
        return plan.makespan_s < left - max(1.0, 0.01 * left)

    def _route_has_cancelled(self, uid: str) -> bool:
        r = self._uavs[uid].route
        return r is not None and any(s in self.cancelled for s in r.open_sites())

    def _switch_all(self, plan: Plan, changed: list[str], inp: ResidualInput, leads: dict[str, float], *,
                    learn: bool) -> dict[str, Any]:
        if not changed:
            return {}
        missions = {uid: build_mission(plan, uid, self.options.mission) for uid in changed}
        t0_wall = time.monotonic()
        self._switching = set(changed)
        try:
            with ThreadPoolExecutor(max_workers=len(changed)) as pool:
                results = self._wait_copying([pool.submit(self._switch, uid, missions[uid], plan, inp, leads[uid],
                                                          t0_wall if learn else None) for uid in changed])
        finally:
            self._switching = set()
        return dict(zip(changed, results, strict=True))

    def _switch(self, uid: str, mission: Mission, plan: Plan, inp: ResidualInput, lead_s: float,
                learn_from: float | None) -> dict[str, Any]:
        """Replace one vehicle's mission in flight, the way its autopilot needs it; the result for the log.

        ``learn_from``: the monotonic time the replan's wall lag is counted from, when this switch's
        lag should teach the lead (a quick repair's; a search's lag holds its budget on purpose).
        """
        u = self._uavs[uid]
        t0_v = self._residual_vehicle_s.get(uid, u.state.vehicle_time_s)
        origin = (t0_v if math.isfinite(t0_v) else 0.0) + lead_s
        silent_s = u.state.heartbeat_age_s
        waited_v, waited_wall, unreleased, upload_v = 0.0, 0.0, list[str](), math.nan
        if silent_s > 2.0:
            # a heartbeat wait would only delay the others' switch; the loss check will decide on it
            res = {"status": "LINK_ERROR", "reason": f"no heartbeat for {silent_s:.1f} s: not sent", "verified": False,
                   "elapsed_s": 0.0}
        else:
            t_wait = time.monotonic()
            waited_v, unreleased = self._await_start(u, origin)
            waited_wall = time.monotonic() - t_wait
            upload_v = self._vehicle_time_now(u)
            if self._interrupted():
                return self._not_switched(uid, "the operation was stopped or aborted before the upload: not sent")
            self._mark_switching(u, mission, plan.vehicle(uid).route, inp.starts[uid].deviation_time_s, origin)
            res = self._upload(u, mission)
        if res["verified"] and self._interrupted():
            # it holds the new mission (checkpointed as switching), not made current: a reattach adopts
            # it, an abort's RTL follows; a set-current now could land after that RTL
            return self._not_switched(uid, "uploaded, but the operation was stopped or aborted: not made current",
                                      res)
        if not res["verified"]:
            with self._lock:
                u.switching = None  # the protocol leaves the old mission in place after a refusal
                u.state.pinned = True
            self._emit(EventKind.UPLOAD, f"{uid} refused the new mission ({res['status']}: {res['reason']}); it keeps its old one",
                       {"uav_id": uid, **res})
            # the loop waits for every switch to finish, so the trigger is safe to add from here
            self._trigger(TriggerKind.UPLOAD_REFUSED, f"{uid} kept its old mission; plan the others around it", uav_id=uid)
            return res
        uploaded_wall = time.time()
        self._drain(u)  # releases made under the old mission while the new one was computed and sent
        # Where the vehicle is now, not where it was when the replan began (a whole compute time ago,
        # hundreds of metres at speed), placed on the new route near its schedule.
        new_route = ActiveRoute(plan.vehicle(uid).route, origin_vehicle_s=origin, deviation_time_s=inp.starts[uid].deviation_time_s)
        route_s = self._route_time_now(u, new_route)
        done = {d.site_id for d in self.deliveries[self._known_deliveries:] if d.uav_id == uid}
        first = first_item(mission, new_route.route, done, route_s, self._local)
        current_ok, detail = True, ""
        try:
            # ArduPilot keeps flying its cached old target until told; PX4 took the item marked current
            # already and a generic autopilot restarted at the first item: the command makes all agree.
            assert u.monitor is not None
            ack = u.monitor.command_long(MAV_CMD_DO_SET_MISSION_CURRENT, float(first))
            current_ok, detail = ack.accepted, ack.name
        except LinkError as exc:
            current_ok, detail = False, str(exc)
        switch_wall = time.time() if mission.has_home_item else uploaded_wall
        effect_v = self._vehicle_time_now(u)
        lag_v = effect_v - t0_v
        if learn_from is not None:
            # the lead covers compute and upload, not the wait for the start it chose
            with self._lock:
                self._lead.record(lag_v - waited_v, time.monotonic() - learn_from - waited_wall,
                                  effect_v - upload_v)
        with self._lock:
            u.switching = None
            u.missions.append((switch_wall, mission))
            u.route = new_route
            if route_s is not None:
                u.route.tau_s = max(0.0, route_s)
            released = {d.site_id for d in self.deliveries[self._known_deliveries:] if d.uav_id == uid}
            released |= {d.site_id for d in self.deliveries if d.within_eps}
            u.route.done = {s for s in u.route.route.sequence if s in released}
        # lead_s: where the new route starts (vehicle s after the trigger); lag_s: when it took effect;
        # late_s: how far past its start the vehicle was then (> 0: it had to join the new route under way)
        res = {**res, "current_seq": first, "current_set": current_ok, "current_detail": detail, "lead_s": lead_s,
               "lag_s": lag_v if math.isfinite(lag_v) else None, "late_s": route_s, "waited_s": waited_v,
               "waited_wall_s": waited_wall,
               "committed": list(self._committed.get(uid, ()))}
        self._emit(EventKind.UPLOAD, f"{uid}: new mission of {len(mission.items)} items {res['status']}, current item {first}"
                   + ("" if current_ok else f" (set-current failed: {detail})"), {"uav_id": uid, **res})
        for site in unreleased:
            self._trigger(TriggerKind.DELIVERY_MISSED, f"site {site}: left to {uid}'s old mission, but no release was seen "
                          "before the new one took over", uav_id=uid, site_id=site)
        return res

    def _not_switched(self, uid: str, reason: str, res: dict[str, Any] | None = None) -> dict[str, Any]:
        out = {**(res or {"status": "NOT_SENT", "elapsed_s": 0.0}), "reason": reason, "verified": False,
               "interrupted": True}
        if res is None:
            with self._lock:
                self._uavs[uid].switching = None
        self._emit(EventKind.UPLOAD, f"{uid}: {reason}", {"uav_id": uid, **out})
        return out

    def _mark_switching(self, u: _Uav, mission: Mission, route: RouteResult, deviation_s: float, origin_v: float) -> None:
        """Record the mission about to be uploaded, for a checkpoint before the vehicle holds it.

        A service that dies mid-upload finds at its next start a vehicle holding either mission;
        with this it knows the new one too, and the route it flies (its start at vehicle time ``origin_v``).
        """
        with self._lock:
            u.switching = (mission, route, {"origin_vehicle_s": origin_v, "deviation_time_s": deviation_s})
        if self._on_change is not None:
            self._on_change()

    def _await_start(self, u: _Uav, origin_v: float) -> tuple[float, list[str]]:
        """Hold a new mission back until the old one has released its committed sites and the vehicle nears the start.

        The new route starts at vehicle time ``origin_v``; it is sent one expected upload time before
        that, so that it takes over where it begins (sent early, a vehicle would cut across to its
        first item; the old mission flies the way there as planned). Bounded by the time the vehicle
        needs to reach the start, with 2 s of slack. Returns the vehicle seconds waited and the
        committed sites whose release was not seen.
        """
        assert u.monitor is not None
        uid = u.state.uav_id
        committed = self._committed.get(uid, ())
        rate = max(u.clock_rate(), 1e-3)
        send_at_v = origin_v - self._lead.upload_lead_vehicle_s(rate)
        begin_v = self._vehicle_time_now(u)
        deadline = time.monotonic() + max(0.0, origin_v - begin_v) / rate + 2.0
        pending = list(committed)
        while True:
            self._drain(u)
            released = {d.site_id for d in self.deliveries[self._known_deliveries:] if d.uav_id == uid}
            pending = [s for s in committed if s not in released]
            now_v = self._vehicle_time_now(u)
            if ((not pending and now_v >= send_at_v) or time.monotonic() >= deadline
                    or u.monitor.state().heartbeat_age_s > 2.0 or self._interrupted()):
                return max(0.0, now_v - begin_v), pending
            time.sleep(0.02)

    def _vehicle_time_now(self, u: _Uav) -> float:
        """The vehicle's clock at its latest position report (fresh from the link, not the loop's copy)."""
        assert u.monitor is not None
        t = u.monitor.state().time_boot_s
        return t if math.isfinite(t) else u.state.vehicle_time_s

    def _route_time_now(self, u: _Uav, route: ActiveRoute) -> float | None:
        """Where the vehicle is on ``route`` now (route seconds; < 0: before its start), from fresh telemetry."""
        assert u.monitor is not None
        s = u.monitor.state()
        if not (math.isfinite(s.lat_deg) and math.isfinite(s.time_boot_s)):
            return None
        tr = route.route.trajectory
        scheduled = s.time_boot_s - route.origin_vehicle_s
        if tr is None or len(tr.t_s) == 0 or scheduled < 0:
            return scheduled  # not at the new start yet: every item of it lies ahead
        probe = ActiveRoute(route.route, origin_vehicle_s=route.origin_vehicle_s)
        return probe.follow(self._local(s.lat_deg, s.lon_deg), s.time_boot_s)

    def _send_home_idle(self, inp: ResidualInput, reason: str) -> None:
        """No open site: UAVs still flying towards cancelled sites are sent home."""
        for uid in list(inp.starts):
            # a UAV whose old mission still has committed sites to serve flies on to them
            if self._route_has_cancelled(uid) and not self._committed.get(uid):
                u = self._uavs[uid]
                try:
                    assert u.monitor is not None
                    u.monitor.command_long(MAV_CMD_NAV_RETURN_TO_LAUNCH)
                except LinkError as exc:
                    self._emit(EventKind.ERROR, f"{uid} did not accept RTL: {exc}")
                    continue
                with self._lock:
                    u.state.phase, u.state.phase_reason = UavPhase.DONE, "nothing left to serve: sent home"
        self._emit(EventKind.REPLAN, f"nothing left to plan ({reason})", {"status": "NOTHING_LEFT", "reason": reason})

    def _makespan_now(self) -> float:
        """When the last UAV is expected home, in operation time, from where each flying UAV is on its route."""
        ends = []
        for u in self._uavs.values():
            if u.state.phase == UavPhase.FLYING and u.route is not None:
                ends.append(u.state.flight_time_s + max(0.0, u.route.route.total_time_s - u.route.tau_s))
            elif u.state.phase == UavPhase.DONE:
                ends.append(u.state.home_time_s if u.state.home_time_s is not None else u.state.flight_time_s)
        return max(ends, default=self.time_s)

    # -- reporting --------------------------------------------------------------------------------
    def _summary(self) -> dict[str, Any]:
        delivered = sorted({d.site_id for d in self.deliveries if d.within_eps})
        sites = [s.id for s in self.problem.sites if s.id not in self.cancelled]
        return {"delivered": delivered, "missed": sorted(set(sites) - set(delivered)), "sites_total": len(sites),
                "replans": len(self.replans), "makespan_s": self._makespan_now()}

    def snapshot(self) -> dict[str, Any]:
        """The operation's state as JSON-ready data (for the REST service and the CLI)."""
        with self._lock:
            return {
                "time_s": self.time_s,
                "finished": self.finished.is_set(),
                "uavs": {uid: {**u.state.to_dict(),
                               "sequence": list(u.route.route.sequence) if u.route else [],
                               "open_sites": list(u.route.open_sites()) if u.route else [],
                               "route_tau_s": u.route.tau_s if u.route else None}
                         for uid, u in self._uavs.items()},
                "sites": [{"id": s.id, "x_m": s.xy_m[0], "y_m": s.xy_m[1], "type": s.demand_type, "value": s.value,
                           "cancelled": s.id in self.cancelled} for s in self.problem.sites],
                "deliveries": [d.to_dict() for d in self.deliveries],
                "wind": self.wind_report(),
                **self._summary(),
                "replans": list(self.replans),  # every record (the summary's count is len of it)
            }
