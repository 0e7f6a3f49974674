"""An operation's checkpoint: everything it needs to carry on after its ground station restarts.

What is kept: the problem as it stands (sites added or re-valued, the disturbance in force), the
cancelled sites, the plan as currently flown and, per UAV, its link, phase, capacity left, the route
it flies (with where on it the vehicle was), the missions it holds (and one being uploaded), the
deliveries with their release positions, the triggers not yet replanned, the replans done, and the
number of events logged (the next event's sequence number) and of operator requests taken
(``requests_taken``: the requests numbered from there on are the caller's to store and give back to
:meth:`~gcs_planner.operation.Operation.restore`). What is not: telemetry (re-read from the vehicles
at reattach).

:func:`dump_checkpoint` takes the operation's lock only to copy references; the routes, missions
and plans (immutable, and the bulk of it) are serialised outside it, each once, by a cache keyed
by identity — so a checkpoint at every event costs little more than what changed.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from gcs_planner.errors import InputError
from gcs_planner.mission import Mission
from gcs_planner.model import Problem, problem_from_scenario
from gcs_planner.operation.replan import problem_scenario
from gcs_planner.operation.state import ActiveRoute, Delivery, UavPhase, UavState, VehicleLink
from gcs_planner.operation.triggers import Trigger
from gcs_planner.scenario import parse_scenario
from gcs_planner.trajectory.result import RouteResult

if TYPE_CHECKING:
    from gcs_planner.operation.live import Operation, _Uav

CHECKPOINT_FORMAT = "gcs-planner/operation-checkpoint"
CHECKPOINT_VERSION = 1
MISSIONS_KEPT = 2  # the one in effect and the one before (ArduPilot flies its cached target until set-current)


class SerialCache:
    """Serialised forms of immutable objects by identity (the object is held, so its id is not reused)."""

    def __init__(self) -> None:
        self._done: dict[int, tuple[object, Any]] = {}
        self._used: set[int] = set()

    def get(self, obj: Any, dump: Callable[[Any], Any]) -> Any:
        key = id(obj)
        self._used.add(key)
        hit = self._done.get(key)
        if hit is not None and hit[0] is obj:
            return hit[1]
        out = dump(obj)
        self._done[key] = (obj, out)
        return out

    def prune(self) -> None:
        """Forget what the last checkpoint did not use (replaced routes, old missions)."""
        self._done = {k: v for k, v in self._done.items() if k in self._used}
        self._used = set()


def _num(v: float | None) -> float | None:
    return v if v is not None and math.isfinite(v) else None


def _float(v: Any, default: float = math.nan) -> float:
    return default if v is None else float(v)


def dump_checkpoint(op: Operation, cache: SerialCache) -> dict[str, Any]:
    """The operation's checkpoint as JSON-ready data (``seq``: how many events it accounts for)."""
    with op._lock:
        uavs = {uid: _uav_refs(u) for uid, u in op._uavs.items()}
        head = {
            "seq": op._next_seq, "time_s": op.time_s, "finished": op.finished.is_set(),
            "plan": op.plan, "problem": op.problem, "cancelled": sorted(op.cancelled),
            "deliveries": [d.to_dict() for d in op.deliveries], "pending": [t.to_dict() for t in (*op._in_replan, *op._pending)],
            "replans": list(op.replans), "lead": op._lead.to_dict(), "known_deliveries": op._known_deliveries,
            "improve_due": op._improve_due,
            "requests_taken": op.requests_taken, "next_request_id": op._next_request_id,
            "wind": {**op._wind_watch.running_state(), "last_check_s": _num(op._last_wind_check_s),
                     "checks": op._wind_checks},
        }
        window_s = op.options.wind.window_s
    out = {"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION, **head,
           "plan": cache.get(head["plan"], lambda p: p.to_dict(include_trajectory=False)),
           "problem": cache.get(head["problem"], problem_scenario),
           "uavs": {uid: _dump_uav(refs, cache, window_s) for uid, refs in uavs.items()}}
    cache.prune()
    return out


def _uav_refs(u: _Uav) -> dict[str, Any]:
    """What of one UAV goes in the checkpoint, copied under the operation's lock."""
    st = u.state
    r = u.route
    return {
        "link": {"connection": u.link.connection, "system_id": u.link.system_id},
        "state": {"phase": st.phase.value, "phase_reason": st.phase_reason, "capacity_left": dict(st.capacity_left),
                  "endurance_s": _num(st.endurance_s), "launched_vehicle_s": st.launched_vehicle_s,
                  "vehicle_time_s": _num(st.vehicle_time_s), "home_time_s": st.home_time_s, "pinned": st.pinned,
                  "mission_current": st.mission_current, "last_reached": st.last_reached,
                  "xy_m": None if st.xy_m is None else list(st.xy_m), "mode": st.mode, "armed": st.armed},
        "launched_wall": u.launched_wall,
        "route": None if r is None else (r.route, {"origin_vehicle_s": r.origin_vehicle_s, "deviation_time_s":
                                                   r.deviation_time_s, "tau_s": r.tau_s, "done": sorted(r.done)}),
        "missions": list(u.missions[-MISSIONS_KEPT:]),
        "switching": u.switching,
        "monitor": u.monitor, "wind_seed": u.wind_seed,
    }


def _wind_telemetry(refs: dict[str, Any], window_s: float) -> dict[str, Any] | None:
    """The UAV's recent wind telemetry (one window), compact: rows of [t, v_east, v_north, airspeed, heading]."""
    mon = refs.pop("monitor")
    log = mon.wind_log(window_s) if mon is not None else refs["wind_seed"]
    if not log or not log.get("telemetry"):
        return None
    rows = [[r["time_s"], *r["ground_velocity_en_m_s"], r["airspeed_m_s"], r["heading_from_north_rad"]]
            for r in log["telemetry"]]
    return {"gnss_fix": bool(log.get("gnss_fix", False)), "rows": rows}


def _wind_log(stored: dict[str, Any] | None) -> dict[str, Any] | None:
    """The monitor's ``wind_log`` shape of a checkpoint's compact wind telemetry."""
    if not stored:
        return None
    rows = [{"time_s": float(t), "ground_velocity_en_m_s": [float(ve), float(vn)], "airspeed_m_s": float(a),
             "heading_from_north_rad": float(h)} for t, ve, vn, a, h in stored["rows"]]
    return {"gnss_fix": bool(stored.get("gnss_fix", False)), "telemetry": rows}


def _dump_uav(refs: dict[str, Any], cache: SerialCache, window_s: float) -> dict[str, Any]:
    route = refs["route"]
    switching = refs["switching"]
    wind = _wind_telemetry(refs, window_s)
    refs.pop("wind_seed")
    return {
        **refs,
        "wind_telemetry": wind,
        "route": None if route is None else {"route": cache.get(route[0], RouteResult.to_dict), **route[1]},
        "missions": [[since, cache.get(m, Mission.to_dict)] for since, m in refs["missions"]],
        "switching": None if switching is None else {
            "mission": cache.get(switching[0], Mission.to_dict), "route": cache.get(switching[1], RouteResult.to_dict),
            **switching[2]},
    }


def check_checkpoint(ckpt: Any) -> dict[str, Any]:
    """``ckpt`` if it is a checkpoint this version reads; InputError naming what is wrong otherwise."""
    if not isinstance(ckpt, dict) or ckpt.get("format") != CHECKPOINT_FORMAT:
        raise InputError(f'not an operation checkpoint (expected "format": "{CHECKPOINT_FORMAT}")')
    if ckpt.get("version") != CHECKPOINT_VERSION:
        raise InputError(f"operation checkpoint version {ckpt.get('version')!r} is not supported "
                         f"(this is version {CHECKPOINT_VERSION})")
    missing = [k for k in ("seq", "plan", "problem", "uavs", "deliveries") if k not in ckpt]
    if missing:
        raise InputError(f"operation checkpoint lacks {', '.join(missing)}")
    return ckpt


def checkpoint_problem(ckpt: dict[str, Any]) -> Problem:
    """The operation's problem as the checkpoint stored it (sites added or re-valued, the wind in force)."""
    return problem_from_scenario(parse_scenario(ckpt["problem"], source="checkpoint.problem"))


def checkpoint_links(ckpt: dict[str, Any]) -> list[VehicleLink]:
    """The vehicle links as stored (no signing key: a checkpoint never holds one)."""
    return [VehicleLink(uid, str(u["link"]["connection"]), int(u["link"]["system_id"])) for uid, u in ckpt["uavs"].items()]


def load_checkpoint(op: Operation, ckpt: dict[str, Any]) -> None:
    """Put a checkpoint's state into ``op`` (built over the checkpoint's plan, problem and links)."""
    try:
        op.cancelled = {str(s) for s in ckpt.get("cancelled", ())}
        op.deliveries = [Delivery.from_dict(d) for d in ckpt["deliveries"]]
        op._pending = [Trigger.from_dict(t) for t in ckpt.get("pending", ())]
        op.replans = list(ckpt.get("replans", ()))
        op._lead.restore(ckpt.get("lead", {}))
        op._known_deliveries = int(ckpt.get("known_deliveries", len(op.deliveries)))
        op._improve_due = bool(ckpt.get("improve_due", False))
        op.requests_taken = int(ckpt.get("requests_taken", 0))
        op._next_request_id = max(op._next_request_id, int(ckpt.get("next_request_id", 0)), op.requests_taken)
        wind = ckpt.get("wind") or {}
        op._wind_watch.restore(wind, op.problem.disturbance)
        op._last_wind_check_s = _float(wind.get("last_check_s"), -math.inf)
        op._wind_checks = int(wind.get("checks", 0))
        op._next_seq = max(op._next_seq, int(ckpt["seq"]))
        if ckpt.get("finished"):  # it ended before the stop (its FINISHED is logged): not again
            op.finished.set()
        for uid, d in ckpt["uavs"].items():
            if uid in op._uavs:
                _load_uav(op._uavs[uid], d)
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"malformed operation checkpoint: {exc!r}") from exc


def _load_uav(u: _Uav, d: dict[str, Any]) -> None:
    s = d["state"]
    st: UavState = u.state
    st.phase, st.phase_reason = UavPhase(s["phase"]), str(s.get("phase_reason", ""))
    st.capacity_left = {str(k): int(v) for k, v in s["capacity_left"].items()}
    st.endurance_s = _float(s.get("endurance_s"), math.inf)
    st.launched_vehicle_s = None if s.get("launched_vehicle_s") is None else float(s["launched_vehicle_s"])
    st.vehicle_time_s = _float(s.get("vehicle_time_s"))
    st.home_time_s = None if s.get("home_time_s") is None else float(s["home_time_s"])
    st.pinned = bool(s.get("pinned", False))
    st.mission_current, st.last_reached = int(s.get("mission_current", -1)), int(s.get("last_reached", -1))
    st.xy_m = None if s.get("xy_m") is None else (float(s["xy_m"][0]), float(s["xy_m"][1]))
    st.mode, st.armed = str(s.get("mode", "")), bool(s.get("armed", False))
    u.launched_wall = None if d.get("launched_wall") is None else float(d["launched_wall"])
    r = d.get("route")
    if r is not None:
        u.route = ActiveRoute(RouteResult.from_dict(r["route"]), origin_vehicle_s=float(r["origin_vehicle_s"]),
                              deviation_time_s=float(r.get("deviation_time_s", 0.0)), tau_s=float(r.get("tau_s", 0.0)),
                              done={str(x) for x in r.get("done", ())})
    u.missions = [(float(since), Mission.from_dict(m)) for since, m in d.get("missions", ())]
    u.wind_seed = _wind_log(d.get("wind_telemetry"))
    sw = d.get("switching")
    if sw is not None:
        u.switching = (Mission.from_dict(sw["mission"]), RouteResult.from_dict(sw["route"]),
                       {k: v for k, v in sw.items() if k not in ("mission", "route")})
