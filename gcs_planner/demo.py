"""`gcs-plan demo`: the whole chain on the paper's two-UAV scenario, against emulated vehicles.

Plan the scenario, start one emulated vehicle per UAV in this process, upload each UAV's mission over
MAVLink (pymavlink or MAVSDK), read it back, arm, switch to AUTO, start, and let the vehicles fly at
high speed-up in stochastic wind under dead-reckoning navigation (no satellite fix), so each
delivery lands where the integrated gusts push it. The report puts every site's planned arrival and
margin next to the true miss distance the vehicle recorded; ``flights`` repeats the flight with fresh
wind, and ``compare_deterministic`` flies the margin-free plan in the same wind beside it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

from gcs_planner.assignment import PlannerOptions, plan_problem
from gcs_planner.errors import InputError, LinkError, UploadError
from gcs_planner.link import UploadTarget, VehicleMonitor, upload_plan
from gcs_planner.mission import build_mission
from gcs_planner.model import problem_from_scenario
from gcs_planner.plan import Plan
from gcs_planner.scenario import load_scenario
from sim import Emulator, setup_from_scenario

Say = Callable[[str], None]


@dataclass(frozen=True)
class DemoOptions:
    template: str = "paper-two-uav-12-sites"
    backend: Literal["pymavlink", "mavsdk"] = "pymavlink"
    flights: int = 1
    compare_deterministic: bool = False
    speedup: float = 20.0
    seed: int = 0
    budget_s: float = 40.0
    navigation: Literal["gnss", "dead-reckoning"] = "dead-reckoning"
    executor: str | None = "inline"
    wind_estimate: bool = False

    def __post_init__(self) -> None:
        problems = []
        if not 1 <= self.flights <= 1000:
            problems.append(f"flights must be 1..1000, got {self.flights}")
        if not 1.0 <= self.speedup <= 200.0:
            problems.append(f"speedup must be 1..200, got {self.speedup:g}")
        if not self.budget_s > 0:
            problems.append(f"budget_s must be positive, got {self.budget_s:g}")
        if self.wind_estimate and self.navigation != "gnss":
            problems.append(
                "wind_estimate needs navigation gnss: under dead reckoning the vehicles do not measure their "
                "ground velocity, so there is no wind to estimate"
            )
        if self.backend not in ("pymavlink", "mavsdk"):
            problems.append(f"backend must be pymavlink or mavsdk, got {self.backend!r}")
        if problems:
            raise InputError("demo options: " + "; ".join(problems))


@dataclass
class FlightRecord:
    flight: int
    seed: int
    deliveries: list[dict[str, Any]] = field(default_factory=list)  # one per site: uav, site, planned, margin, miss
    wind: dict[str, Any] = field(default_factory=dict)  # wind_estimate / wind_true, with --wind-estimate

    @property
    def all_within(self) -> bool:
        return bool(self.deliveries) and all(d["within_radius"] for d in self.deliveries)


def plan_for_demo(options: DemoOptions, *, deterministic: bool, say: Say) -> Plan:
    sc = load_scenario(options.template)
    problem = problem_from_scenario(sc)
    kind = "deterministic (no margins)" if deterministic else f"robust (δ = {problem.delta:g})"
    say(f"planning {sc.name}: {len(sc.sites)} sites, {len(sc.fleet)} UAVs, {kind} …")
    t0 = time.perf_counter()
    plan = plan_problem(
        problem,
        PlannerOptions(deterministic=deterministic, budget_s=options.budget_s, executor=options.executor, seed=options.seed),
        scenario=sc,
    )
    say(f"  {plan.status.value} in {time.perf_counter() - t0:.1f} s: makespan {plan.makespan_s:.2f} s")
    if not plan.ok:
        raise InputError(f"the {kind} plan is {plan.status.value}: {plan.reason}; nothing to fly")
    return plan


def fly(
    plan: Plan, options: DemoOptions, *, flight: int, say: Say, via: Callable[[Any], None] | None = None
) -> FlightRecord:
    """One flight of every UAV of the plan on fresh emulated vehicles; returns the true deliveries.

    ``via(emulator)``, when given, uploads and starts the missions instead (the demo's service does it
    over its REST API, so that its page follows the flight).
    """
    seed = options.seed + 1000 * flight
    setup = setup_from_scenario(plan.scenario)
    # what the vehicles will fly, for counting deliveries; the uploads build each for its own autopilot
    missions = {v.vehicle_id: build_mission(plan, v.vehicle_id) for v in plan.vehicles if v.route.ok}
    rec = FlightRecord(flight, seed)
    emu = Emulator(
        list(setup.vehicles), wind=setup.wind, origin=setup.origin, speedup=options.speedup,
        navigation=options.navigation, seed=seed,
    )
    with emu:
        monitors = []
        try:
            if via is not None:
                via(emu)
            if via is None:
                targets = [UploadTarget(uav, "udpout:{}:{}".format(*emu.endpoints[uav]), backend=options.backend) for uav in missions]  # type: ignore[arg-type]
                results = upload_plan(plan, targets, timeout_s=30.0)
                for res in results:
                    if res.verified:
                        say(f"  {res.uav_id}: {res.items} items uploaded over {options.backend} ({res.profile}) and verified in {res.elapsed_s:.2f} s")
                    else:
                        say(f"  {res.uav_id}: upload {res.status.value}: {res.reason}")
                failed = [r for r in results if not r.verified]
                if failed:
                    # every vehicle was tried; the demo cannot fly a fleet with a missing mission
                    raise UploadError("; ".join(f"{r.uav_id}: upload {r.status.value}: {r.reason}" for r in failed))
            for uav, mission in ({} if via is not None else missions).items():
                host, port = emu.endpoints[uav]
                mon = VehicleMonitor(f"udpout:{host}:{port}", mission.system_id).start()
                monitors.append(mon)
                mon.arm()
                mon.set_mode_auto()
                mon.start_mission()
            longest_s = max(v.route.total_time_s for v in plan.vehicles if v.route.ok)
            deadline = time.monotonic() + 3.0 * longest_s / options.speedup + 30.0
            want = {uav: len(m.deliveries) for uav, m in missions.items()}
            while time.monotonic() < deadline:
                if all(len(emu.vehicle(uav).deliveries) >= n for uav, n in want.items()):
                    break
                time.sleep(0.1)
        finally:
            for mon in monitors:
                mon.stop()
        for uav, mission in missions.items():
            by_seq = {note.seq: note for note in mission.deliveries}
            eps = plan.problem().vehicle(uav).delivery_radius_m
            got = {by_seq[d.waypoint_seq].site: d for d in emu.vehicle(uav).deliveries if d.waypoint_seq in by_seq}
            for note in mission.deliveries:
                d = got.get(note.site)
                # from the site: the vehicle's miss is from its waypoint, which a flavour's placement may
                # put at the release point or ahead of it (DeliveryNote.placement)
                site_xy = plan.problem().site(note.site).xy_m
                miss = math.dist(d.true_xy_m, site_xy) if d is not None else math.inf
                rec.deliveries.append({
                    "uav": uav, "site": note.site, "planned_arrival_s": note.arrival_time_s, "margin_m": note.margin_m,
                    "radius_m": eps, "true_miss_m": miss if d is not None else None,
                    "believed_miss_m": math.dist(d.believed_xy_m, site_xy) if d is not None else None,
                    "within_radius": bool(miss <= eps), "released": d is not None,
                })
        if options.wind_estimate:
            rec.wind = wind_report({uav: emu.vehicle(uav).flight_log for uav in missions}, setup.wind)
    return rec


def wind_report(logs: dict[str, dict[str, Any]], truth: Any) -> dict[str, Any]:
    """``wind_estimate`` (from the longest window's recorded telemetry) and ``wind_true`` (the emulator's wind).

    Each ``{"mean_m_s", "covariance_m2_s", "tau_s", "samples"}``, the estimate also ``"confidence"``;
    ``covariance_m2_s`` is the long-run intensity Σc both ways. A refused window gives ``{"error": reason}``.
    """
    from gcs_planner.wind import InsufficientWindData, estimate_wind, samples_from_flight_log

    uav = max(logs, key=lambda u: len(logs[u].get("telemetry", [])))
    log = logs[uav]
    true_rows = [p["wind_m_s"] for p in log.get("positions", [])]
    wind_true = {
        "mean_m_s": [float(x) for x in truth.mean_m_s],
        "covariance_m2_s": [[float(x) for x in row] for row in truth.covariance_m2_s],
        "tau_s": float(truth.correlation_time_s),
        "samples": len(true_rows),
    }
    try:
        est = estimate_wind(samples_from_flight_log(log))
        s = est.summary()
        estimate: dict[str, Any] = {k: s[k] for k in ("mean_m_s", "covariance_m2_s", "tau_s", "samples", "confidence")}
    except InsufficientWindData as exc:
        estimate = {"error": str(exc)}
    return {"wind_estimate": estimate, "wind_true": wind_true, "wind_vehicle": uav}


def success_rates(flights: list[FlightRecord]) -> dict[str, Any]:
    sites: dict[str, list[bool]] = {}
    for f in flights:
        for d in f.deliveries:
            sites.setdefault(d["site"], []).append(d["within_radius"])
    return {
        "per_site": {s: sum(v) / len(v) for s, v in sites.items()},
        "all_sites": sum(f.all_within for f in flights) / len(flights) if flights else math.nan,
        "flights": len(flights),
    }


def run_demo(options: DemoOptions = DemoOptions(), *, say: Say = print, service: Any = None) -> dict[str, Any]:
    """Plan, fly and report; ``service`` (a running service handle) also receives plans and vehicles."""
    plans = {"robust": plan_for_demo(options, deterministic=False, say=say)}
    if options.compare_deterministic:
        plans["deterministic"] = plan_for_demo(options, deterministic=True, say=say)
    plan_ids = {k: service.add_plan(p) for k, p in plans.items()} if service is not None else {}
    flights: dict[str, list[FlightRecord]] = {k: [] for k in plans}
    t0 = time.perf_counter()
    for i in range(options.flights):
        for kind, plan in plans.items():
            say(f"flight {i + 1}/{options.flights} ({kind} plan, wind seed {options.seed + 1000 * i}) …")
            try:
                via = (lambda emu, pid=plan_ids[kind]: service.upload_and_start(emu, pid)) if service is not None else None
                rec = fly(plan, options, flight=i, say=say, via=via)
            except LinkError as exc:
                raise LinkError(f"flight {i + 1} ({kind}): {exc}") from exc
            flights[kind].append(rec)
            ok = sum(d["within_radius"] for d in rec.deliveries)
            say(f"  {ok}/{len(rec.deliveries)} deliveries within ε")
    delta = plans["robust"].problem().delta
    return {
        "template": options.template,
        "backend": options.backend,
        "navigation": options.navigation,
        "speedup": options.speedup,
        "delta": delta,
        "target_success_rate": 1.0 - delta,
        "fly_wall_time_s": time.perf_counter() - t0,
        "plans": {
            k: {
                "status": p.status.value, "makespan_s": p.makespan_s, "demand_fulfilled": p.demand_fulfilled,
                "demand_required": p.demand_required,
                "vehicles": [{"uav": v.vehicle_id, "sequence": list(v.sequence), "total_time_s": v.route.total_time_s}
                             for v in p.vehicles],
            }
            for k, p in plans.items()
        },
        "flights": {
            k: [{"flight": f.flight, "seed": f.seed, "deliveries": f.deliveries, **f.wind} for f in fs] for k, fs in flights.items()
        },
        "success": {k: success_rates(fs) for k, fs in flights.items()},
    }


class DemoService:
    """The REST service and page on a loopback port for the demo's flights (``--serve``)."""

    def __init__(self, *, host: str = "127.0.0.1", port: int = 8000, database_url: str | None = None):
        import secrets
        import socket
        import tempfile
        import threading

        import uvicorn
        from pydantic import SecretStr

        from gcs_planner.service import Settings, create_app  # FastAPI only when the page is asked for

        self.key = secrets.token_urlsafe(18)
        if database_url is None:
            self._tmp = tempfile.TemporaryDirectory(prefix="gcs-demo-")
            database_url = f"sqlite:///{self._tmp.name}/demo.db"
        settings = Settings(
            database_url=database_url, api_keys=(SecretStr(self.key),), executor="inline", log_json=False, log_level="WARNING"
        )
        sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            sock.bind((host, port))
        except OSError as exc:
            raise InputError(f"cannot listen on {host}:{port}: {exc.strerror}") from exc
        self.url = f"http://{host}:{sock.getsockname()[1]}"
        self._server = uvicorn.Server(uvicorn.Config(create_app(settings), log_level="warning"))
        self._thread = threading.Thread(target=self._server.run, kwargs={"sockets": [sock]}, daemon=True)
        self._thread.start()
        deadline = time.monotonic() + 30
        while not self._server.started:
            if time.monotonic() > deadline or not self._thread.is_alive():
                raise InputError("the demo's service did not start")
            time.sleep(0.05)
        self._vehicles: list[str] = []

    def _client(self) -> Any:
        import httpx

        return httpx.Client(base_url=self.url, headers={"X-API-Key": self.key}, timeout=60.0)

    def add_plan(self, plan: Plan) -> str:
        with self._client() as c:
            sid = c.post("/api/scenarios", json=plan.scenario)
            sid.raise_for_status()
            r = c.post("/api/plans", params={"scenario_id": sid.json()["id"]}, json=plan.to_dict())
            r.raise_for_status()
            return str(r.json()["id"])

    def page_url(self, plan_id: str | None = None) -> str:
        return f"{self.url}/#key={self.key}" + (f"&plan={plan_id}" if plan_id else "")

    def upload_and_start(self, emu: Any, plan_id: str) -> None:
        with self._client() as c:
            for vid in self._vehicles:
                c.delete(f"/api/vehicles/{vid}")
            self._vehicles = []
            for uav, (host, port) in emu.endpoints.items():
                r = c.post("/api/vehicles", json={"name": uav, "connection": f"udpout:{host}:{port}",
                                                  "system_id": emu.vehicle(uav).config.system_id})
                r.raise_for_status()
                self._vehicles.append(r.json()["id"])
            deadline = time.monotonic() + 20
            while not all(c.get(f"/api/vehicles/{v}").json()["link"].get("alive") for v in self._vehicles):
                if time.monotonic() > deadline:
                    raise LinkError("the emulated vehicles sent no heartbeat to the service")
                time.sleep(0.1)
            r = c.post("/api/uploads", json={"plan_id": plan_id, "start": True})
            if r.status_code != 201:
                raise UploadError(f"upload through the service failed: {r.json().get('detail', r.text)}")

    def stop(self) -> None:
        self._server.should_exit = True
        self._thread.join(timeout=15)
