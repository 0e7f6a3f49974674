"""Registered vehicles: one telemetry watcher per vehicle, uploads, and deliveries from telemetry.

Each vehicle gets a watcher thread that keeps a :class:`~gcs_planner.link.VehicleMonitor` connected
(reconnecting while the vehicle is silent), feeds its events to the delivery trackers of the uploads
flying on it, and stores every delivery as soon as it is known. Signing keys are read from their
reference when needed and never kept in a row, a response or a log line.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, field
from typing import Any

from sqlalchemy.engine import Engine
from sqlmodel import select

from gcs_planner.errors import ConflictError, InputError, LinkError, UploadError
from gcs_planner.geodesy import geodetic_to_local
from gcs_planner.link import UploadResult, UploadStatus, UploadTarget, VehicleMonitor, upload_plan
from gcs_planner.plan import Plan
from gcs_planner.service import logs
from gcs_planner.service.db import DeliveryRow, PlanRow, Session, UploadRow, VehicleRow
from gcs_planner.service.deliveries import DeliveryTracker, targets_for
from gcs_planner.service.keys import resolve_signing_key
from gcs_planner.service.settings import Settings


@dataclass
class _Flight:
    upload_id: str
    plan_id: str
    tracker: DeliveryTracker
    row_ids: dict[str, str] = field(default_factory=dict)  # site → delivery row id


class _Watcher:
    """Keeps one vehicle's monitor connected and turns its telemetry into state and deliveries."""

    def __init__(self, fleet: Fleet, row: VehicleRow):
        self.fleet = fleet
        self.vehicle_id = row.id
        self.name = row.name
        self.connection = row.connection
        self.system_id = row.system_id
        self.signing_key_ref = row.signing_key_ref
        self.monitor: Any = None
        self.flight: _Flight | None = None
        self.origin: tuple[float, float, float] | None = None
        self.uav_id: str | None = None
        self.error = ""
        self.version = 0
        self.deliveries: list[dict[str, Any]] = []
        self.connected = threading.Event()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"watch {row.name}", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=3.0)
        if self.monitor is not None:
            self.monitor.stop()

    def state(self) -> dict[str, Any]:
        out: dict[str, Any] = {"vehicle_id": self.vehicle_id, "name": self.name, "uav_id": self.uav_id, "alive": False}
        if self.monitor is None:
            out["detail"] = self.error or "waiting for a heartbeat"
            return out
        s = self.monitor.state()
        out.update(
            alive=bool(s.connected),
            armed=bool(s.armed),
            mode=self.monitor.mode_name(),
            autopilot=self.monitor.profile.name,
            heartbeat_age_s=None if math.isinf(s.heartbeat_age_s) else round(s.heartbeat_age_s, 2),
            mission_seq=s.mission_current if s.mission_current >= 0 else None,
            last_reached=s.last_reached if s.last_reached >= 0 else None,
        )
        if math.isfinite(s.lat_deg):
            out.update(lat_deg=s.lat_deg, lon_deg=s.lon_deg, relative_alt_m=s.relative_alt_m, ground_speed_m_s=s.ground_speed_m_s)
            if self.origin is not None:
                e, n = geodetic_to_local(s.lat_deg, s.lon_deg, self.origin)
                out.update(x_m=round(float(e), 2), y_m=round(float(n), 2))
        return out

    def _connect(self) -> bool:
        try:
            key = resolve_signing_key(self.signing_key_ref, self.fleet.settings)
            self.monitor = VehicleMonitor(
                self.connection, self.system_id, signing_key=key, heartbeat_timeout_s=2.0,
                lost_after_s=self.fleet.settings.telemetry_timeout_s,
            ).start()
        except (LinkError, InputError) as exc:
            self.error = str(exc)
            return False
        self.error = ""
        self.connected.set()
        logs.info("vehicle link up", connection=self.connection, system_id=self.system_id)
        return True

    def _run(self) -> None:
        with logs.log_ids(vehicle_id=self.vehicle_id):
            while not self._stop.is_set() and self.monitor is None:
                if not self._connect():
                    self._stop.wait(1.0)
            last_pos: tuple[float, float] | None = None
            while not self._stop.is_set():
                try:
                    ev = self.monitor.events.get(timeout=0.05)
                except Exception:  # queue.Empty: nothing new, look at the position
                    ev = None
                s = self.monitor.state()
                flight = self.flight
                found: list[dict[str, Any]] = []
                if flight is not None and math.isfinite(s.lat_deg) and (s.lat_deg, s.lon_deg) != last_pos:
                    last_pos = (s.lat_deg, s.lon_deg)
                    found += flight.tracker.on_position(s.lat_deg, s.lon_deg)
                if ev is not None:
                    if ev.kind == "heartbeat_lost":
                        logs.warning("vehicle link lost", detail=ev.text)
                    elif ev.kind == "heartbeat_back":
                        logs.info("vehicle link back")
                    if flight is not None:
                        if ev.kind == "reached" and ev.seq is not None:
                            found += flight.tracker.on_reached(ev.seq, ev.lat_deg, ev.lon_deg)
                        elif ev.kind == "statustext":
                            found += flight.tracker.on_text(ev.text)
                if found and flight is not None:
                    for rec in found:
                        self._store(flight, rec)
                self.version += 1

    def _store(self, flight: _Flight, rec: dict[str, Any]) -> None:
        with Session(self.fleet.engine) as s:
            row_id = flight.row_ids.get(rec["site_id"])
            row = s.get(DeliveryRow, row_id) if row_id else None
            if row is None:
                row = DeliveryRow(upload_id=flight.upload_id, plan_id=flight.plan_id, vehicle_id=self.vehicle_id, **rec)
            else:
                for k, v in rec.items():
                    setattr(row, k, v)
            s.add(row)
            s.commit()
            s.refresh(row)
            flight.row_ids[rec["site_id"]] = row.id
            out = row.model_dump(mode="json")
        self.deliveries = [d for d in self.deliveries if d["id"] != out["id"]] + [out]
        with logs.log_ids(upload_id=flight.upload_id, plan_id=flight.plan_id):
            logs.info(
                "delivery", uav_id=rec["uav_id"], site_id=rec["site_id"], source=rec["source"],
                miss_distance_m=round(rec["miss_distance_m"], 2), within_radius=rec["within_radius"],
            )


class Fleet:
    def __init__(self, engine: Engine, settings: Settings):
        self.engine = engine
        self.settings = settings
        self._lock = threading.Lock()
        self._watchers: dict[str, _Watcher] = {}
        with Session(engine) as s:
            existing = {r.name for r in s.exec(select(VehicleRow)).all()}
            for v in settings.vehicles:
                if v.name not in existing:
                    s.add(VehicleRow(**v.model_dump()))
            s.commit()
            rows = s.exec(select(VehicleRow)).all()
        for r in rows:
            self.watch(r)

    def watch(self, row: VehicleRow) -> None:
        with self._lock:
            if row.id in self._watchers:
                return
            w = _Watcher(self, row)
            self._watchers[row.id] = w
        w.start()

    def forget(self, vehicle_id: str) -> None:
        with self._lock:
            w = self._watchers.pop(vehicle_id, None)
        if w is not None:
            w.stop()

    def watcher(self, vehicle_id: str) -> _Watcher | None:
        with self._lock:
            return self._watchers.get(vehicle_id)

    def link_state(self, vehicle_id: str) -> dict[str, Any]:
        w = self.watcher(vehicle_id)
        return w.state() if w is not None else {}

    def close(self) -> None:
        with self._lock:
            ws = list(self._watchers.values())
            self._watchers.clear()
        for w in ws:
            w.stop()

    # -- uploads ------------------------------------------------------------------------------------

    def assign(self, db: Session, plan: Plan, mapping: dict[str, str] | None) -> dict[str, VehicleRow]:
        """Which registered vehicle flies which UAV of the plan (given, or by MAVLink system id)."""
        rows = db.exec(select(VehicleRow)).all()
        by_id = {r.id: r for r in rows}
        out: dict[str, VehicleRow] = {}
        for vp in plan.vehicles:
            if not vp.route.ok:
                continue
            if mapping is not None:
                if vp.vehicle_id not in mapping:
                    raise InputError(f"vehicles: no vehicle given for UAV {vp.vehicle_id}")
                row = by_id.get(mapping[vp.vehicle_id])
                if row is None:
                    raise InputError(f"vehicles.{vp.vehicle_id}: no registered vehicle {mapping[vp.vehicle_id]!r}")
            else:
                matches = [r for r in rows if r.system_id == vp.system_id]
                if not matches:
                    raise InputError(
                        f"UAV {vp.vehicle_id} has MAVLink system id {vp.system_id} and no registered vehicle has it; "
                        f"register one or map it in `vehicles`"
                    )
                row = matches[-1]
            if row.system_id != vp.system_id:
                raise InputError(
                    f"vehicles.{vp.vehicle_id}: vehicle {row.name} has system id {row.system_id}, the plan's UAV {vp.system_id}"
                )
            out[vp.vehicle_id] = row
        if not out:
            raise ConflictError("the plan has no flyable route to upload")
        return out

    def upload(self, plan_row: PlanRow, plan: Plan, assigned: dict[str, VehicleRow], *, start: bool) -> UploadRow:
        """Upload, verify and optionally start every UAV's mission; the row is stored whatever happens."""
        uavs = list(assigned)
        targets: list[UploadTarget] = []
        bad_keys: dict[str, str] = {}
        for uav in uavs:
            row = assigned[uav]
            try:
                key = resolve_signing_key(row.signing_key_ref, self.settings)
            except InputError as exc:  # the reference led somewhere when registered; not any more
                bad_keys[uav] = str(exc)
                continue
            targets.append(UploadTarget(uav, row.connection, backend=row.backend, signing_key=key))  # type: ignore[arg-type]
        by_uav = {
            r.uav_id: r
            for r in upload_plan(
                plan, targets, timeout_s=self.settings.link_timeout_s, heartbeat_timeout_s=min(5.0, self.settings.link_timeout_s)
            )
        }
        for uav, why in bad_keys.items():
            row = assigned[uav]
            by_uav[uav] = UploadResult.not_sent(UploadStatus.LINK_ERROR, why, backend=row.backend, connection=row.connection,
                                                system_id=row.system_id, uav_id=uav)
        missions = {uav: r.mission for uav, r in by_uav.items() if r.mission is not None}
        results: list[dict[str, Any]] = []
        for uav in uavs:
            row, up = assigned[uav], by_uav[uav]
            d = up.to_dict()
            d.pop("connection", None)
            with logs.log_ids(vehicle_id=row.id):
                if up.status == UploadStatus.LINK_ERROR:
                    logs.warning("upload failed", uav_id=uav, error=up.reason)
                else:
                    logs.info("mission uploaded", uav_id=uav, status=up.status.value, items=up.items, elapsed_s=round(up.elapsed_s, 3))
            results.append({**d, "uav_id": uav, "vehicle_id": row.id, "vehicle_name": row.name, "backend": row.backend,
                            "started": False, "error": None if up.verified else up.reason})
        verified = all(r["verified"] for r in results)
        with Session(self.engine) as s:
            up_row = UploadRow(plan_id=plan_row.id, verified=verified, results=results)
            s.add(up_row)
            s.commit()
            s.refresh(up_row)
        with logs.log_ids(upload_id=up_row.id, plan_id=plan_row.id):
            for r in results:
                if r["verified"]:
                    self._arm_tracker(assigned[r["uav_id"]], up_row.id, plan_row.id, plan, missions[r["uav_id"]])
            if verified and start:
                for r in results:
                    r["started"] = False
                    try:
                        self._start(assigned[r["uav_id"]], missions[r["uav_id"]])
                        r["started"] = True
                    except LinkError as exc:
                        r["error"] = f"uploaded and verified, but not started: {exc}"
                        logs.warning("mission start failed", uav_id=r["uav_id"], error=str(exc))
            with Session(self.engine) as s:
                stored = s.get(UploadRow, up_row.id)
                assert stored is not None
                stored.results = [dict(r) for r in results]
                stored.started = bool(start and verified and all(r["started"] for r in results))
                s.add(stored)
                s.commit()
                s.refresh(stored)
                s.expunge(stored)
            logs.info("upload finished", verified=verified, started=stored.started)
        failed = [r for r in results if not r["verified"] or (start and verified and not r["started"])]
        if failed:
            err = UploadError(
                "; ".join(f"{r['uav_id']} → {r['vehicle_name']}: {r.get('error') or r.get('status')}" for r in failed)
            )
            err.response_extra = {"upload_id": stored.id, "results": stored.results}  # type: ignore[attr-defined]
            raise err
        return stored

    def _arm_tracker(self, row: VehicleRow, upload_id: str, plan_id: str, plan: Plan, mission: Any) -> None:
        w = self.watcher(row.id)
        if w is None:
            return
        origin = plan.problem().origin
        w.origin = origin
        w.uav_id = mission.vehicle_id
        w.flight = _Flight(upload_id, plan_id, DeliveryTracker(mission.vehicle_id, origin, targets_for(plan, mission)))

    def _start(self, row: VehicleRow, mission: Any) -> None:
        w = self.watcher(row.id)
        if w is None or not w.connected.wait(timeout=self.settings.link_timeout_s):
            raise LinkError(f"no telemetry link to vehicle {row.name} at {row.connection}: {w.error if w else 'not watched'}")
        mon = w.monitor
        mon.arm()
        mon.set_mode_auto()
        mon.start_mission()
        logs.info("mission started", uav_id=mission.vehicle_id)

