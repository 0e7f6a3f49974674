"""Wind from flight data: the white vs the correlated margin under Gauss–Markov gusts, and the estimator.

    python bench/wind.py --only margins   [--samples 100000]   # per-T and 5-site-plan success, τ ∈ {0, 5, 20, 60} s
    python bench/wind.py --only coverage  [--windows 100]      # estimator vs known truth, synthetic windows
    python bench/wind.py --only emulator  [--seeds 100] [--window-s 60]   # estimate vs the emulator's true wind
    python bench/wind.py --only live-shift [--flights 10] [--speedup 8] [--shift-at 20] [--first-seed 0]   # shift → wind replan
    python bench/wind.py --only flights   [--windows 50] [--flights 5] [--window-s 300] [--tau 5]
                                          # plans made from the estimate, flown in the same wind
    python bench/wind.py --only emulator-margins [--flights 300]  # white vs correlated, flown, τ ∈ {0, 5, 20, 60} s

Margins: Table 4 set 3 (Σc, tr = 1.2 m²/s, box [1, 5] × [2.5, 5.5]), δ = 0.1. The gust is the
validation module's ``correlated`` (Ornstein–Uhlenbeck) family, stationary covariance Σc/(2τ), so
its long-run intensity is Σc for every τ; τ = 0 is the paper's white Gaussian. Three margins:

- ``white``: ``exact`` with the true long-run intensity Σc (the paper's model, intensity known);
- ``white-fitted``: ``exact`` with Σc read off the samples' variance as if they were white at the 1 s
  telemetry interval, Σc = Σ_w·1 s (what the white model makes of measured wind);
- ``correlated``: Σc·(T − τ(1 − e^{−T/τ})).

Live shift: the paper's two-UAV 12-site plan (each UAV able to carry all 12, no demand floor: bench/live.py's),
flown as a live operation (:func:`gcs_planner.operation.trial.fly_trial`, GNSS, emulator at ``--speedup``,
position telemetry at 2 Hz of vehicle time); the true mean wind shifts to ``--shift`` at ``--shift-at``
mission seconds and nobody tells the operation. Per flight: the vehicle seconds from the shift to the
check that fired (the end of the window it estimated) and to the trigger, the wall seconds from the
trigger to the new missions in effect, the WIND_ESTIMATE triggers before and after the shift, the
window the firing estimate used. The margin timings elsewhere are not the point; the shift's wall
times are on a shared 2-core machine, so pessimistic.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import replace
from typing import Any

import numpy as np

from gcs_planner.margins import margin
from gcs_planner.model import Disturbance, problem_from_scenario
from gcs_planner.scenario import load_scenario
from gcs_planner.trajectory import RouteStatus, TrajectoryOptions, plan_route
from gcs_planner.trajectory.result import StepGrid
from gcs_planner.validation import MonteCarloOptions, run_monte_carlo
from gcs_planner.validation.montecarlo import sample_arrival_deviations

TAUS_S = (0.0, 5.0, 20.0, 60.0)
TIMES_S = (2.0, 5.0, 10.0, 30.0, 60.0, 120.0, 300.0)
DELTA = 0.1
TELEMETRY_INTERVAL_S = 1.0


def _with(d: Disturbance, *, tau: float | None = None, sigma_c: np.ndarray | None = None) -> Disturbance:
    out = d
    if tau is not None:
        out = replace(out, correlation_time_s=tau)
    if sigma_c is not None:
        out = replace(out, covariance_m2_s=((sigma_c[0, 0], sigma_c[0, 1]), (sigma_c[1, 0], sigma_c[1, 1])))
    return out


def _models(d: Disturbance, tau: float) -> dict[str, tuple[str, Disturbance]]:
    sigma_w = d.sigma / (2.0 * tau) if tau > 0 else d.sigma / TELEMETRY_INTERVAL_S
    return {
        "white": ("exact", d),
        "white-fitted": ("exact", _with(d, sigma_c=sigma_w * TELEMETRY_INTERVAL_S)),
        "correlated": ("correlated", _with(d, tau=tau)),
    }


def per_time(samples: int) -> None:
    d = problem_from_scenario(load_scenario("paper-single-uav-5-sites")).disturbance
    grid = StepGrid(node_t_s=np.array([0.0, *TIMES_S]), arrival_node=tuple(range(1, len(TIMES_S) + 1)))
    print(f"### Success P(‖η(T)‖ ≤ γ(T)) at δ = {DELTA} (1 − δ = {1 - DELTA:.2f}), {samples} paths each; γ in m\n")
    print("| τ s | T s | white γ | success | white-fitted γ | success | correlated γ | success |")
    print("|---|---|---|---|---|---|---|---|")
    for tau in TAUS_S:
        rng = np.random.default_rng(int(tau) + 1)
        if tau > 0:
            dev, _ = sample_arrival_deviations(grid, d, samples, rng, noise="correlated", correlation_time_s=tau)
        else:
            dev, _ = sample_arrival_deviations(grid, d, samples, rng, noise="gaussian")
        dist = np.hypot(dev[..., 0], dev[..., 1])
        for i, t in enumerate(TIMES_S):
            cells = []
            for method, dist_model in _models(d, tau).values():
                g = margin(t, DELTA, dist_model, method)
                cells.append(f"{g:.2f} | {np.mean(dist[:, i] <= g):.5f}")
            print(f"| {tau:g} | {t:g} | " + " | ".join(cells) + " |")


def per_plan(samples: int) -> None:
    problem = problem_from_scenario(load_scenario("paper-single-uav-5-sites"))
    seq = ("1", "2", "3", "4", "5")
    print(f"\n### 5-site plan (paper template, K = 16, δ = {DELTA}): all five sites within ε = 50 m, {samples} paths\n")
    print("| τ s | margin | plan time s | margins at sites m | all-sites success |")
    print("|---|---|---|---|---|")
    for tau in TAUS_S:
        for name, (method, dist_model) in _models(problem.disturbance, tau).items():
            if name == "white-fitted" and tau == 0:
                continue
            p = replace(problem, disturbance=dist_model, _site_index={})
            route = plan_route(p, "uav1", seq, TrajectoryOptions(K=16, margin_method=method))
            if not route.ok:
                print(f"| {tau:g} | {name} | {route.status.value}: {route.reason} | | |")
                continue
            truth = _with(problem.disturbance, tau=tau)
            opts = MonteCarloOptions(
                samples=samples, noise="correlated" if tau > 0 else "gaussian", seed=int(tau),
                correlation_time_s=tau if tau > 0 else None, disturbance=truth,
            )
            mc = run_monte_carlo([route], p, opts)
            margins = " / ".join(f"{a.margin_m:.1f}" for a in route.arrivals)
            print(f"| {tau:g} | {name} | {route.total_time_s:.2f} | {margins} | {float(mc.all_success().mean()):.5f} |")


def _med(v: list[float]) -> str:
    return f"{np.median(v):.3g}" if v else "–"


COVERAGE_CASES = (  # τ s, samples, h s, sensor noise m/s (1σ per axis, white)
    (0.0, 60, 1.0, 0.0), (2.0, 60, 1.0, 0.0), (5.0, 60, 1.0, 0.0), (0.0, 60, 1.0, 0.3), (5.0, 300, 1.0, 0.0),
    (5.0, 300, 1.0, 0.3), (20.0, 600, 1.0, 0.0), (20.0, 600, 1.0, 0.3), (60.0, 600, 1.0, 0.0),
)


def _window(rng: np.random.Generator, tau: float, n: int, h: float, noise: float, root: np.ndarray, mean: np.ndarray) -> np.ndarray:
    from scipy.signal import lfilter

    a = math.exp(-h / tau) if tau > 0 else 0.0
    z = rng.standard_normal((n, 2))
    if a > 0:
        z[0] /= math.sqrt(1 - a * a)
    return mean + lfilter([math.sqrt(1 - a * a)], [1, -a], z, axis=0) @ root.T + noise * rng.standard_normal((n, 2))


def _coverage_case(windows: int, tau: float, n: int, h: float, noise: float, known: bool) -> str:
    from gcs_planner.model import gauss_markov_time_s
    from gcs_planner.wind import InsufficientWindData, WindSamples, estimate_wind

    sigma_w, mean = np.array([[0.09, 0.02], [0.02, 0.04]]), np.array([3.0, -2.0])
    rng = np.random.default_rng(int(tau * 10) + n + int(noise * 10))
    refused, covered, s_covered, err_mu, err_cov, taus, taus_all, tau_hi = 0, 0, 0, [], [], [], [], []
    for _ in range(windows):
        x = _window(rng, tau, n, h, noise, np.linalg.cholesky(sigma_w), mean)
        try:
            e = estimate_wind(WindSamples(np.arange(n) * h, x), sensor_noise_m_s=noise if known else None)
        except InsufficientWindData as exc:
            refused += 1
            if hasattr(exc, "correlation_time_s"):
                taus_all.append(exc.correlation_time_s)
            continue
        d = mean - e.mu
        ok = (np.linalg.eigvalsh(np.array(e.mean_uncertainty_m2_s2) - np.outer(d, d)).min() >= -1e-12
              and np.linalg.eigvalsh(e.gust_covariance_hi_m2_s2 - sigma_w).min() >= 0
              and e.correlation_time_hi_s >= tau)
        covered += bool(ok)
        dist = e.disturbance()
        s_ok = True
        for t in (10.0, 60.0, 300.0):
            true = (2 * sigma_w * tau * gauss_markov_time_s(t, tau) if tau > 0 else sigma_w * h * t) + t * t * np.outer(d, d)
            s_ok &= bool(np.linalg.eigvalsh(dist.deviation_second_moment_m2(t) - true).min() >= 0)
        s_covered += s_ok
        err_mu.append(float(np.hypot(*d)))
        err_cov.append(float(np.linalg.norm(e.sigma_w - np.eye(2) * noise**2 - sigma_w) / np.linalg.norm(sigma_w)))
        taus.append(e.correlation_time_s)
        taus_all.append(e.correlation_time_s)
        tau_hi.append(e.correlation_time_hi_s)
    got = windows - refused
    return (f"| {tau:g} | {n} × {h:g} | {noise:g} | {'yes' if known else 'no'} | {refused} | {covered}/{got} | {s_covered}/{got} | "
            f"{_med(err_mu)} | {_med(err_cov)} | {_med(taus)} | {_med(taus_all)} | {_med(tau_hi)} |")


def coverage(windows: int) -> None:
    print(f"\n### Estimator vs known truth, {windows} synthetic Gauss–Markov windows each, confidence 0.95\n")
    print("Σ_w = [[0.09, 0.02], [0.02, 0.04]] m²/s², μ = (3, −2) m/s, plus white sensor noise; `covered`: μ in the mean set,")
    print("Σ_w ⪯ γ_Σ·Σ̂ − R and τ ≤ τ⁺; `S(T) covered`: the set's second-moment bound ⪰ the true one at T = 10, 60, 300 s.")
    print("Errors of the returned windows; `τ̂ all` over every window, the refused ones' fit included.\n")
    print("| τ s | samples × h s | noise m/s | noise known | refused | covered | S(T) covered | ‖μ̂ − μ‖ median m/s "
          "| ‖Σ̂ − R − Σ_w‖/‖Σ_w‖ median | τ̂ median s (returned) | τ̂ median s (all) | τ⁺ median s |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for tau, n, h, noise in COVERAGE_CASES:
        for known in (False, True):
            print(_coverage_case(windows, tau, n, h, noise, known), flush=True)


def _sensor_noise_per_axis_m_s(airspeed_m_s: float) -> float:
    """1σ per axis of one wind sample from the emulator's default sensors (sim.sensors.SensorNoise).

    The airspeed noise lies along the heading and the yaw noise across it (V·σ_ψ); a flight that
    turns through every heading shares each equally between east and north, the GNSS velocity noise
    is per axis: σ² = (σ_V² + (V·σ_ψ)²)/2 + σ_vg².
    """
    return math.sqrt((0.3**2 + (airspeed_m_s * math.radians(1.0)) ** 2) / 2 + 0.1**2)


def _square_items(origin: tuple[float, float, float], side_m: float = 1500.0) -> list:
    import pymap3d

    from sim.mission import MissionItem

    items = []
    for seq, (e, n) in enumerate([(side_m, 0.0), (side_m, side_m), (0.0, side_m), (0.0, 0.0)] * 3):
        lat, lon, _ = pymap3d.enu2geodetic(e, n, 0.0, *origin)
        items.append(MissionItem(seq, 6, 16, 0, 1, 0.0, 40.0, 0.0, 0.0, round(lat * 1e7), round(lon * 1e7), 100.0))
    return items


def emulator(seeds: int, window_s: float) -> None:
    """One UAV flies a square in the emulator (speed-up 200, GNSS, default sensor noise) for window_s simulated s.

    The mission is loaded into the airframe directly (no MAVLink transfer: that is bench/upload.py's
    subject); physics, gusts, sensors and the recorded telemetry are the emulator's own.
    """
    from gcs_planner.wind import InsufficientWindData, estimate_wind, samples_from_flight_log
    from sim import Emulator, Origin, VehicleConfig, WindConfig

    origin = (34.25, 108.95, 400.0)
    uav = VehicleConfig("uav1", 1, start_speed_m_s=18.0, airspeed_m_s=(12.0, 25.0), turn_rate_rad_s=(-0.3, 0.3),
                        tangential_accel_m_s2=(-3.0, 3.0), autopilot="px4")
    cases = [
        ("white, held 1 s", WindConfig(mean_m_s=(3.0, -2.0), covariance_m2_s=((0.6, 0.1), (0.1, 0.4)), gust_hold_s=1.0)),
        ("Gauss–Markov τ = 5 s", WindConfig(mean_m_s=(3.0, -2.0), covariance_m2_s=((0.6, 0.1), (0.1, 0.4)), correlation_time_s=5.0)),
    ]
    noise_m_s = _sensor_noise_per_axis_m_s(18.0)
    print(f"\n### Estimate vs the emulator's true wind, {window_s:g} s of flight of one UAV, {seeds} seeds, confidence 0.95\n")
    print("Truth: μ = (3, −2) m/s, long-run intensity Σc = [[0.6, 0.1], [0.1, 0.4]] m²/s. `covered`: the set's")
    print("second-moment bound ⪰ the true accumulated covariance at T = 10, 60 and 300 s and μ in the mean set.\n")
    print("| wind | sensor noise known | refused | covered (of returned) | |μ̂ − μ| median (p90) m/s | tr Σ̂c / tr Σc median | τ̂ median s | γ(300 s) set / true, median |")
    print("|---|---|---|---|---|---|---|---|")
    for name, wind in cases:
        rows: dict[bool, dict[str, Any]] = {k: {"refused": 0, "covered": 0, "mu": [], "ratio": [], "tau": [], "gam": []} for k in (False, True)}
        truth_d = Disturbance(tuple(wind.mean_m_s), wind.covariance_m2_s, (-20.0, -20.0), (20.0, 20.0),
                              correlation_time_s=wind.correlation_time_s)
        for seed in range(seeds):
            log = _fly_square(Emulator, VehicleConfig, Origin, uav, wind, origin, seed, window_s)
            for known in (False, True):
                r = rows[known]
                try:
                    e = estimate_wind(samples_from_flight_log(log), sensor_noise_m_s=noise_m_s if known else None)
                except InsufficientWindData:
                    r["refused"] += 1
                    continue
                d = e.disturbance()
                ok = True
                for t in (10.0, 60.0, 300.0):
                    tau = wind.correlation_time_s
                    true = wind.sigma * (t - tau * (1 - math.exp(-t / tau)) if tau > 0 else t)
                    ok &= bool(np.linalg.eigvalsh(d.deviation_second_moment_m2(t) - true).min() >= 0)
                dm = np.array(wind.mean_m_s) - e.mu
                ok &= bool(np.linalg.eigvalsh(np.array(e.mean_uncertainty_m2_s2) - np.outer(dm, dm)).min() >= -1e-12)
                r["covered"] += ok
                r["mu"].append(float(np.hypot(*dm)))
                r["ratio"].append(float(np.trace(e.intensity_m2_s) / np.trace(wind.sigma)))
                r["tau"].append(e.correlation_time_s)
                r["gam"].append(margin(300.0, DELTA, d, "correlated") / margin(300.0, DELTA, truth_d, "correlated"))
        for known, r in rows.items():
            got = seeds - r["refused"]
            p90 = f"{np.percentile(r['mu'], 90):.3f}" if r["mu"] else "–"
            print(f"| {name} | {'yes' if known else 'no'} | {r['refused']} | {r['covered']}/{got} | {_med(r['mu'])} ({p90}) | "
                  f"{_med(r['ratio'])} | {_med(r['tau'])} | {_med(r['gam'])} |")


def _fly_square(Emulator: Any, VehicleConfig: Any, Origin: Any, uav: Any, wind: Any, origin: tuple[float, float, float],
                seed: int, window_s: float) -> dict[str, Any]:
    import time

    with Emulator([uav], wind=wind, origin=Origin(*origin), speedup=200.0, navigation="gnss", seed=seed) as emu:
        v = emu.vehicle("uav1")
        with v._lock:  # the bench drives the airframe directly; the vehicle thread runs its physics
            v.flight.load_mission(_square_items(origin))
            v.flight.arm()
            v.flight.set_mode("AUTO")
        start = v.flight.time_s
        while v.flight.time_s - start < window_s + 1.0:
            time.sleep(0.02)
        return dict(v.flight_log)


def live_shift(flights: int, speedup: float, shift_at_s: float, shift_m_s: tuple[float, float], first_seed: int = 0) -> None:
    import statistics
    import tempfile
    from pathlib import Path

    from live import spare_capacity_plan  # bench/live.py: the plan its UAV-loss runs fly

    from gcs_planner.operation.trial import TrialEvents, fly_trial

    plan = spare_capacity_plan(40.0, Path(tempfile.gettempdir()) / "gcs-planner-bench-live-spare-capacity-plan.json")
    events = TrialEvents(kinds=("wind-shift",), wind_at_s=shift_at_s, wind_mean_m_s=shift_m_s)
    rows: list[dict[str, Any]] = []
    print(f"### Wind shift to {shift_m_s} m/s at {shift_at_s:g} s → WIND_ESTIMATE replan ({flights} flights, "
          f"speed-up {speedup:g})\n")
    print("| seed | checked at − shift s | trigger − shift s | window s | replan | trigger → missions wall s "
          "| wind triggers before / after | sites within ε |")
    print("|---|---|---|---|---|---|---|---|")
    for seed in range(first_seed, first_seed + flights):
        op = fly_trial(plan, events, seed=seed, closed_loop=True, speedup=speedup)
        trig = [e for e in op.events if e.kind.value == "TRIGGER" and e.data["kind"] == "WIND_ESTIMATE"]
        before = [t for t in trig if t.time_s < shift_at_s]
        after = [t for t in trig if t.time_s >= shift_at_s]
        rec: dict[str, Any] = {"seed": seed, "before": len(before), "after": len(after),
                               "hits": len({d.site_id for d in op.deliveries if d.within_eps})}
        if after:
            first = after[0]
            rec["checked_s"] = first.data["detail"]["time_s"] - shift_at_s
            rec["trigger_s"] = first.time_s - shift_at_s
            rec["window_s"] = round(first.data["detail"]["window_s"])
            dur = [e for e in op.events if e.kind.value in ("REPLAN", "INFEASIBLE") and "WIND_ESTIMATE" in e.data.get("reason", "")]
            rec["status"] = dur[0].data.get("status", dur[0].kind.value) if dur else "-"
            rec["latency_s"] = dur[0].data.get("latency_s") if dur else None
        rows.append(rec)
        lat = rec.get("latency_s")
        print(f"| {seed} | {rec.get('checked_s', math.nan):.1f} | {rec.get('trigger_s', math.nan):.1f} | "
              f"{rec.get('window_s') or '-'} | {rec.get('status', 'none')} | {'-' if lat is None else f'{lat:.2f}'} | "
              f"{rec['before']} / {rec['after']} | {rec['hits']}/{len(plan.problem().sites)} |", flush=True)
    fired = [r for r in rows if "trigger_s" in r]
    if fired:
        lats = [r["latency_s"] for r in fired if r.get("latency_s") is not None]
        print(f"\nfired in {len(fired)}/{flights}; median shift → check {statistics.median(r['checked_s'] for r in fired):.1f} s, "
              f"→ trigger {statistics.median(r['trigger_s'] for r in fired):.1f} s (vehicle); trigger → missions "
              f"{statistics.median(lats) if lats else math.nan:.2f} s wall; flights with more than one wind trigger: "
              f"{sum(r['after'] > 1 for r in rows)}; false alarms before the shift: {sum(r['before'] for r in rows)}")


def _wilson_lo(k: int, n: int, z: float = 1.96) -> float:
    """Lower end of the 95 % Wilson interval of a success rate k/n."""
    if n == 0:
        return float("nan")
    p = k / n
    c = p + z * z / (2 * n)
    r = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return (c - r) / (1 + z * z / n)


def _flown(plan: Any, route: Any, flights: list[tuple[int, tuple[float, float]]], ctx: dict[str, Any]) -> tuple[int, int, int]:
    """(deliveries within ε, all-sites-within-ε flights, deliveries) over ``flights`` = [(seed, believed μ)]."""
    import wind_flights as wf

    eps = ctx["eps"]
    within = all_ok = total = 0
    for seed, mean in flights:
        misses = [m for m, _dev in wf.fly(plan, ctx["uav"], ctx["origin"], ctx["wind"], mean, seed)]
        ok = [m <= eps for m in misses] + [False] * (len(route.arrivals) - len(misses))
        within += sum(ok)
        all_ok += all(ok)
        total += len(ok)
    return within, all_ok, total


def _flight_row(name: str, counts: tuple[int, int, int], flights: int, routes: list[Any], extra: str) -> str:
    within, all_ok, total = counts
    times = [r.total_time_s for r in routes]
    last = [r.arrivals[-1].margin_m for r in routes]
    fell = sum(r.status == RouteStatus.FALLBACK_USED for r in routes)
    return (f"| {name} | {extra} | {len(routes)} ({fell}) | {flights} | {within}/{total} = {within / max(total, 1):.4f} "
            f"| {all_ok}/{flights} = {all_ok / max(flights, 1):.4f} (≥ {_wilson_lo(all_ok, flights):.3f}) "
            f"| {_med(times)} | {_med(last)} |")


def _flight_context(tau: float) -> dict[str, Any]:
    import wind_flights as wf

    from sim import setup_from_scenario

    sc = load_scenario("paper-single-uav-5-sites")
    problem = problem_from_scenario(sc)
    setup = setup_from_scenario(sc.model_dump(mode="json"))
    return {"sc": sc.model_dump(mode="json"), "problem": problem, "uav": setup.vehicles[0], "origin": setup.origin,
            "wind": wf.truth_wind(problem.disturbance, tau), "eps": problem.vehicle("uav1").delivery_radius_m,
            "truth": _with(problem.disturbance, tau=tau)}


def flights(windows: int, per_window: int, window_s: float, tau: float, baselines: bool = True) -> None:
    """Plans made from a window's estimate, flown (dead reckoning) in the wind the window measured."""
    import wind_flights as wf

    from gcs_planner.wind import InsufficientWindData, estimate_wind, samples_from_flight_log

    ctx = _flight_context(tau)
    problem, truth, mu = ctx["problem"], ctx["truth"], ctx["truth"].mean_m_s
    noise_m_s = _sensor_noise_per_axis_m_s(ctx["uav"].start_speed_m_s)
    n = windows * per_window
    print(f"\n### Plans from a {window_s:g} s window's estimate (confidence 0.95, sensor noise {noise_m_s:.2f} m/s known), "
          f"flown in the same wind: τ = {tau:g} s, δ = {DELTA}, ε = {ctx['eps']:g} m, {windows} windows × {per_window} flights\n")
    print("| plan | margin | routes (fell back) | flights | deliveries within ε | flights with all 5 within ε (95 % lower) | plan time median s | margin at site 5 median m |")
    print("|---|---|---|---|---|---|---|---|")
    seeds = [(s, mu) for s in range(n)]
    for name, method, dist in (("true wind", "correlated", truth), ("true wind, paper's white margin", "exact", _with(truth, tau=0.0)))[: 2 * baselines]:
        route = wf.route_for(problem, dist, method)
        print(_flight_row(name, _flown(wf.as_plan(route, ctx["sc"]), route, seeds, ctx), n, [route], method))
    est_routes: dict[str, list[Any]] = {"correlated": [], "exact": []}
    counts = {k: [0, 0, 0] for k in est_routes}
    refused = 0
    for w in range(windows):
        log = wf.record_window(ctx["uav"], ctx["origin"], ctx["wind"], window_s, w)
        try:
            est = estimate_wind(samples_from_flight_log(log), sensor_noise_m_s=noise_m_s)
        except InsufficientWindData:
            refused += 1
            continue
        white = _with(est.disturbance(), tau=0.0, sigma_c=est.sigma_w * TELEMETRY_INTERVAL_S)
        for method, dist in (("correlated", est.disturbance()), ("exact", white)):
            route = wf.route_for(problem, dist, method)
            est_routes[method].append(route)
            got = _flown(wf.as_plan(route, ctx["sc"]), route, [(10 * n + w * per_window + k, est.mean_m_s) for k in range(per_window)], ctx)
            counts[method] = [a + b for a, b in zip(counts[method], got, strict=True)]
    flown = (windows - refused) * per_window
    print(_flight_row(f"estimate ({refused} of {windows} windows refused)", tuple(counts["correlated"]), flown, est_routes["correlated"], "correlated"))  # type: ignore[arg-type]
    print(_flight_row("estimate, paper's white margin (Σc = Σ̂·1 s)", tuple(counts["exact"]), flown, est_routes["exact"], "exact"))  # type: ignore[arg-type]


def _margin_flights(ctx: dict[str, Any], route: Any, n: int, seed0: int) -> tuple[np.ndarray, np.ndarray]:
    """(n, sites) arrays of the true miss and of the deviation ‖true − believed‖ at each release (nan: none)."""
    import wind_flights as wf

    plan = wf.as_plan(route, ctx["sc"])
    miss = np.full((n, len(route.arrivals)), np.nan)
    dev = np.full_like(miss, np.nan)
    for k in range(n):
        got = wf.fly(plan, ctx["uav"], ctx["origin"], ctx["wind"], ctx["truth"].mean_m_s, seed0 + k)
        for i, (m, d) in enumerate(got[: miss.shape[1]]):
            miss[k, i], dev[k, i] = m, d
    return miss, dev


def emulator_margins(n: int, taus: tuple[float, ...] = TAUS_S) -> None:
    """White (``exact``) vs ``correlated`` plans flown in Gauss–Markov gusts: does ‖η‖ ≤ γ hold with 1 − δ?"""
    import wind_flights as wf

    print(f"\n### White vs correlated margins flown in the emulator's gusts: 5-site plan, δ = {DELTA}, dead reckoning, {n} flights each\n")
    print("`η ≤ γ`: the release's deviation ‖true − believed‖ within the site's margin, worst site (claim: ≥ 1 − δ);")
    print("`q90(η)/γ`: the deviation's 90th percentile over the margin at the first / last site (1: margin exactly")
    print("sized; < 1: over-covers — radius given away; > 1: under-covers).\n")
    print("| τ s | margin | plan time s | margins at sites m | η ≤ γ, worst site | q90(η)/γ site 1 / 5 | deliveries within ε | all 5 within ε |")
    print("|---|---|---|---|---|---|---|---|")
    for tau in taus:
        ctx = _flight_context(tau)
        for name, (method, dist) in _models(ctx["truth"], tau).items():
            if name == "white-fitted" and tau == 0:
                continue
            dist = _with(dist, tau=tau if method == "correlated" else 0.0)
            route = wf.route_for(ctx["problem"], dist, method)
            miss, dev = _margin_flights(ctx, route, n, 1000 * int(tau))
            gam = np.array([a.margin_m for a in route.arrivals])
            within_gamma = np.nanmin(np.mean(dev <= gam, axis=0))
            q90 = np.nanquantile(dev, 0.9, axis=0) / gam
            ok = miss <= ctx["eps"]  # nan (no release) counts as a miss
            margins = " / ".join(f"{g:.1f}" for g in gam)
            print(f"| {tau:g} | {name} | {route.total_time_s:.2f} | {margins} | {within_gamma:.3f} | {q90[0]:.2f} / {q90[-1]:.2f} | "
                  f"{int(ok.sum())}/{ok.size} | {np.mean(ok.all(axis=1)):.3f} (≥ {_wilson_lo(int(ok.all(axis=1).sum()), n):.3f}) |",
                  flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--only", choices=("margins", "coverage", "emulator", "live-shift", "flights", "emulator-margins"),
                    default=None)
    ap.add_argument("--first-seed", type=int, default=0, help="live-shift: the first flight's seed (to split a run)")
    ap.add_argument("--speedup", type=float, default=8.0)
    ap.add_argument("--shift-at", type=float, default=20.0)
    ap.add_argument("--shift", type=lambda v: tuple(float(x) for x in v.split(",")), default=(3.0, -2.0))
    ap.add_argument("--seeds", type=int, default=100)
    ap.add_argument("--window-s", type=float, default=60.0)
    ap.add_argument("--samples", type=int, default=100_000)
    ap.add_argument("--windows", type=int, default=100)
    ap.add_argument("--flights", type=int, default=None, help="flights: per window (flights, 5), per plan (emulator-margins, 300), in all (live-shift, 10)")
    ap.add_argument("--tau", type=float, default=5.0, help="the true gusts' correlation time for --only flights, s")
    ap.add_argument("--taus", type=float, nargs="+", default=list(TAUS_S), help="emulator-margins: the gusts' τ, s")
    ap.add_argument("--no-baselines", action="store_true", help="flights: skip the plans made from the true wind")
    args = ap.parse_args()
    if args.only in (None, "margins"):
        per_time(args.samples)
        per_plan(args.samples)
    if args.only in (None, "coverage"):
        coverage(args.windows)
    if args.only in (None, "emulator"):
        emulator(args.seeds, args.window_s)
    if args.only == "live-shift":  # flies the emulator for minutes: asked for by name only
        live_shift(args.flights or 10, args.speedup, args.shift_at, args.shift, args.first_seed)
    if args.only in (None, "flights"):
        flights(min(args.windows, 50), args.flights or 5, args.window_s if args.only == "flights" else 300.0, args.tau,
                baselines=not args.no_baselines)
    if args.only in (None, "emulator-margins"):
        emulator_margins(args.flights or 300, tuple(args.taus))


if __name__ == "__main__":
    main()
