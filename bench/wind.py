"""Wind from flight data: the white vs the correlated margin under Gauss–Markov gusts, and the estimator.

    python bench/wind.py --only margins   [--samples 100000]   # per-T and 5-site-plan success, τ ∈ {0, 5, 20, 60} s
    python bench/wind.py --only coverage  [--windows 100]      # estimator vs known truth, synthetic windows

Margins: Table 4 set 3 (Σc, tr = 1.2 m²/s, box [1, 5] × [2.5, 5.5]), δ = 0.1. The gust is the
validation module's ``correlated`` (Ornstein–Uhlenbeck) family, stationary covariance Σc/(2τ), so
its long-run intensity is Σc for every τ; τ = 0 is the paper's white Gaussian. Three margins:

- ``white``: ``exact`` with the true long-run intensity Σc (the paper's model, intensity known);
- ``white-fitted``: ``exact`` with Σc read off the samples' variance as if they were white at the 1 s
  telemetry interval, Σc = Σ_w·1 s (what the white model makes of measured wind);
- ``correlated``: Σc·(T − τ(1 − e^{−T/τ})).

Timings are not the point here; the machine is shared, so none are quoted.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import replace

import numpy as np

from gcs_planner.margins import margin
from gcs_planner.model import Disturbance, problem_from_scenario
from gcs_planner.scenario import load_scenario
from gcs_planner.trajectory import TrajectoryOptions, plan_route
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


def coverage(windows: int) -> None:
    from scipy.signal import lfilter

    from gcs_planner.wind import InsufficientWindData, WindSamples, estimate_wind

    sigma_w = np.array([[0.09, 0.02], [0.02, 0.04]])
    mean = np.array([3.0, -2.0])
    root = np.linalg.cholesky(sigma_w)
    print(f"\n### Estimator vs known truth, {windows} synthetic Gauss–Markov windows each, confidence 0.95\n")
    print("| τ s | samples × h s | refused | covered (of returned) | |μ̂ − μ| median m/s | τ̂ median s | τ⁺ median s | γ_Σ median |")
    print("|---|---|---|---|---|---|---|---|")
    for tau, n, h in [(0.0, 60, 1.0), (5.0, 60, 1.0), (5.0, 600, 0.1), (5.0, 300, 1.0), (20.0, 600, 1.0), (60.0, 600, 1.0)]:
        rng = np.random.default_rng(int(tau * 10) + n)
        refused, covered, err_mu, taus, tau_hi, gam = 0, 0, [], [], [], []
        for _ in range(windows):
            a = math.exp(-h / tau) if tau > 0 else 0.0
            z = rng.standard_normal((n, 2))
            if a > 0:
                z[0] /= math.sqrt(1 - a * a)
            x = mean + lfilter([math.sqrt(1 - a * a)], [1, -a], z, axis=0) @ root.T
            try:
                e = estimate_wind(WindSamples(np.arange(n) * h, x))
            except InsufficientWindData:
                refused += 1
                continue
            d = mean - e.mu
            ok = (np.linalg.eigvalsh(np.array(e.mean_uncertainty_m2_s2) - np.outer(d, d)).min() >= -1e-12
                  and np.linalg.eigvalsh(e.covariance_factor * e.sigma_w - sigma_w).min() >= 0
                  and e.correlation_time_hi_s >= tau)
            covered += bool(ok)
            err_mu.append(float(np.hypot(*d)))
            taus.append(e.correlation_time_s)
            tau_hi.append(e.correlation_time_hi_s)
            gam.append(e.covariance_factor)
        got = windows - refused
        print(f"| {tau:g} | {n} × {h:g} | {refused} | {covered}/{got} | {_med(err_mu)} | {_med(taus)} | {_med(tau_hi)} | {_med(gam)} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--only", choices=("margins", "coverage"), default=None)
    ap.add_argument("--samples", type=int, default=100_000)
    ap.add_argument("--windows", type=int, default=100)
    args = ap.parse_args()
    if args.only in (None, "margins"):
        per_time(args.samples)
        per_plan(args.samples)
    if args.only in (None, "coverage"):
        coverage(args.windows)


if __name__ == "__main__":
    main()
