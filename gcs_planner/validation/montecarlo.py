"""Monte Carlo replay of a plan's open-loop controls under sampled wind (paper §5.1, Tables 5–10).

The nominal path was planned with the mean wind μ. Flying the same controls under the true wind ξ,
the position at node k is the nominal one plus the integrated wind deviation (paper eq. 70):

    p_true(t_k) = p_nom(t_k) + Σ_{j<k} Δt_j·(ξ_j − μ)

so a replay needs only the transcription's time grid, the nominal arrival points and the sites — no
integration of the vehicle model. Three families of ξ, all with per-step mean μ and covariance Σc/Δt_j
(so the deviation at accumulated time T has covariance T·Σc, eq. 74):

- ``gaussian``: ξ_j ~ N(μ, Σc/Δt_j), independent steps — the paper's model. Sums of independent
  Gaussians are Gaussian, so the deviation is sampled per arrival interval directly (exact in
  distribution, and what makes 10⁵ paths cheap); ``replay="steps"`` draws every step instead.
- ``bounded``: ξ_j = μ + (Σc/Δt_j)^½·u_j with u_j uniform on [−√3, √3]² (or ±1 per axis, "two-point"),
  both of identity covariance, clipped inside the support box Λ. Where the box is too small for the
  step's variance the clip bites and lowers the variance; the report says how often it did.
- ``correlated``: a first-order (Ornstein–Uhlenbeck) gust with time constant τ and stationary
  covariance Σc/(2τ), so its integral over T has covariance Σc·(T − τ(1 − e^{−T/τ})) → T·Σc for
  T ≫ τ: the same long-run intensity as the white model, but with memory. Sampled exactly per
  arrival interval (the gust state and its integral are jointly Gaussian).

Each UAV gets its own independent wind sample path. All randomness comes from one explicit
``numpy.random.Generator``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from gcs_planner.errors import InputError
from gcs_planner.model import Disturbance, Problem
from gcs_planner.trajectory.result import RouteResult, StepGrid

if TYPE_CHECKING:
    from gcs_planner.plan import Plan

Noise = Literal["gaussian", "bounded", "correlated"]
NOISES: tuple[str, ...] = ("gaussian", "bounded", "correlated")
BOUNDED_SHAPES: tuple[str, ...] = ("uniform", "two-point")
REPLAYS: tuple[str, ...] = ("auto", "steps", "segments")
PERCENTILES: tuple[int, ...] = (5, 25, 50, 75, 90, 95, 99)
MAX_DISTANCE_PERCENTILES: tuple[int, ...] = (90, 95, 98)
# Used for "correlated" when neither the options nor the scenario give τ: ArduPilot SITL's SIM_WIND_TC.
DEFAULT_CORRELATION_TIME_S = 5.0

ProgressFn = Callable[[float, str], None]


@dataclass(frozen=True)
class MonteCarloOptions:
    """How a plan is replayed.

    ``disturbance`` replaces the plan's own wind for the replay (the plan was still flown with the
    controls planned for its own mean wind; a different mean adds a drift). ``memory_budget_mb`` caps
    the per-chunk sample array of the step-wise replay.
    """

    samples: int = 100_000
    noise: str = "gaussian"
    seed: int = 0
    replay: str = "auto"
    bounded_shape: str = "uniform"
    correlation_time_s: float | None = None
    disturbance: Disturbance | None = None
    memory_budget_mb: float = 64.0

    def __post_init__(self) -> None:
        if isinstance(self.samples, bool) or not isinstance(self.samples, int) or self.samples < 1:
            raise InputError(f"samples must be a positive whole number of paths, got {self.samples!r}")
        if self.noise not in NOISES:
            raise InputError(f"noise must be one of {', '.join(NOISES)}, got {self.noise!r}")
        if self.replay not in REPLAYS:
            raise InputError(f"replay must be one of {', '.join(REPLAYS)}, got {self.replay!r}")
        if self.replay == "segments" and self.noise == "bounded":
            raise InputError(
                "the bounded noise has no closed form per interval; use replay='steps' or 'auto'"
            )
        if self.bounded_shape not in BOUNDED_SHAPES:
            raise InputError(
                f"bounded_shape must be one of {', '.join(BOUNDED_SHAPES)}, got {self.bounded_shape!r}"
            )
        tau = self.correlation_time_s
        if tau is not None and not (math.isfinite(tau) and tau > 0):
            raise InputError(f"correlation_time_s must be a positive number of seconds, got {tau!r}")
        if not (math.isfinite(self.memory_budget_mb) and self.memory_budget_mb > 0):
            raise InputError(f"memory_budget_mb must be positive, got {self.memory_budget_mb!r}")

    def to_dict(self) -> dict[str, Any]:
        return {
            "samples": self.samples,
            "noise": self.noise,
            "seed": self.seed,
            "replay": self.replay,
            "bounded_shape": self.bounded_shape,
            "correlation_time_s": self.correlation_time_s,
        }


@dataclass(frozen=True, eq=False)
class RouteSamples:
    """Sampled arrival distances of one UAV's route: ``distances_m[path, i]`` for the i-th site."""

    vehicle_id: str
    sites: tuple[str, ...]
    distances_m: np.ndarray
    radius_m: float  # ε
    margins_m: tuple[float, ...]
    arrival_times_s: tuple[float, ...]
    nominal_distances_m: tuple[float, ...]
    clipped_fraction: float = 0.0  # bounded noise: share of step draws the support clip changed

    @property
    def success(self) -> np.ndarray:
        return self.distances_m <= self.radius_m


@dataclass(frozen=True, eq=False)
class MonteCarloResult:
    """Every sampled arrival distance of a plan, and the statistics the paper tabulates."""

    routes: tuple[RouteSamples, ...]
    options: MonteCarloOptions
    disturbance: Disturbance
    correlation_time_s: float | None
    wall_time_s: float
    skipped: tuple[str, ...] = field(default=())  # UAVs without a flyable route

    @property
    def samples(self) -> int:
        return self.options.samples

    def all_success(self) -> np.ndarray:
        ok = np.ones(self.samples, dtype=bool)
        for r in self.routes:
            ok &= r.success.all(axis=1)
        return ok

    def max_distance_m(self) -> np.ndarray:
        """Per path, the largest arrival distance over every site of the plan."""
        if not self.routes:
            return np.zeros(self.samples)
        return np.max(np.concatenate([r.distances_m for r in self.routes], axis=1), axis=1)

    def report(self) -> dict[str, Any]:
        n = self.samples
        sites = [
            _site_stats(r, i) | {"vehicle": r.vehicle_id} for r in self.routes for i in range(len(r.sites))
        ]
        vehicles = []
        for r in self.routes:
            vehicles.append(
                {
                    "id": r.vehicle_id,
                    "sequence": list(r.sites),
                    "overall_success_rate": float(r.success.all(axis=1).mean()),
                    "sites": [_site_stats(r, i) for i in range(len(r.sites))],
                    "max_distance": _max_stats(r.distances_m.max(axis=1)) if r.sites else None,
                    "support_clipped_fraction": r.clipped_fraction,
                }
            )
        all_d = np.concatenate([r.distances_m.ravel() for r in self.routes]) if self.routes else np.zeros(0)
        all_ok = (
            np.concatenate([r.success.ravel() for r in self.routes]) if self.routes else np.zeros(0, bool)
        )
        violations = int(all_ok.size - all_ok.sum())
        d = self.disturbance
        return {
            "samples": n,
            "noise": self.options.noise,
            "seed": self.options.seed,
            "options": self.options.to_dict(),
            "correlation_time_s": self.correlation_time_s,
            "disturbance": {
                "mean_m_s": list(d.mean_m_s),
                "covariance_m2_s": [list(row) for row in d.covariance_m2_s],
                "support_lo_m_s": list(d.support_lo_m_s),
                "support_hi_m_s": list(d.support_hi_m_s),
            },
            "overall_success_rate": float(self.all_success().mean()),
            "sites": sites,
            "all_sites": {
                "observations": n,
                "arrivals": int(all_d.size),
                "mean_m": _f(all_d.mean()) if all_d.size else None,
                "std_m": _f(all_d.std(ddof=1)) if all_d.size > 1 else None,
                "min_m": _f(all_d.min()) if all_d.size else None,
                "max_m": _f(all_d.max()) if all_d.size else None,
                "median_m": _f(np.median(all_d)) if all_d.size else None,
                "violations": violations,
                "violation_rate": violations / all_ok.size if all_ok.size else 0.0,
            },
            "max_distance": _max_stats(self.max_distance_m()) if self.routes else None,
            "vehicles": vehicles,
            "skipped_vehicles": list(self.skipped),
            "wall_time_s": self.wall_time_s,
        }


def _f(x: Any) -> float:
    return float(x)


def _site_stats(r: RouteSamples, i: int) -> dict[str, Any]:
    d = r.distances_m[:, i]
    ok = d <= r.radius_m
    pct = np.percentile(d, PERCENTILES)
    out: dict[str, Any] = {
        "site": r.sites[i],
        "success_rate": float(ok.mean()),
        "violations": int(ok.size - ok.sum()),
        "mean_m": _f(d.mean()),
        "std_m": _f(d.std(ddof=1)) if d.size > 1 else 0.0,
        "min_m": _f(d.min()),
        "max_m": _f(d.max()),
        "median_m": _f(np.median(d)),
    }
    out.update({f"p{p}_m": _f(v) for p, v in zip(PERCENTILES, pct, strict=True)})
    # The paper's Table 10 "Range" is the 5 %–99 % spread, not max − min.
    out["range_m"] = _f(pct[-1] - pct[0])
    out["margin_m"] = r.margins_m[i]
    out["delivery_radius_m"] = r.radius_m
    out["time_s"] = r.arrival_times_s[i]
    out["nominal_distance_m"] = r.nominal_distances_m[i]
    return out


def _max_stats(m: np.ndarray) -> dict[str, Any]:
    pct = np.percentile(m, MAX_DISTANCE_PERCENTILES)
    return {
        "mean_m": _f(m.mean()),
        "std_m": _f(m.std(ddof=1)) if m.size > 1 else 0.0,
        **{f"p{p}_m": _f(v) for p, v in zip(MAX_DISTANCE_PERCENTILES, pct, strict=True)},
    }


# ---------------------------------------------------------------------------------------------------
# Sampling the deviation at the arrival nodes
# ---------------------------------------------------------------------------------------------------


def _sqrt_psd(s: np.ndarray) -> np.ndarray:
    """Symmetric square root; Σc may be singular (wind along one axis only), so no Cholesky."""
    w, v = np.linalg.eigh(0.5 * (s + s.T))
    return (v * np.sqrt(np.clip(w, 0.0, None))) @ v.T


def _check_grid(steps: StepGrid, what: str) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(steps.node_t_s, dtype=float)
    nodes = np.asarray(steps.arrival_node, dtype=int)
    if t.ndim != 1 or t.size < 1 or not np.all(np.isfinite(t)):
        raise InputError(f"{what}: the step grid's node times must be a non-empty list of finite seconds")
    if np.any(np.diff(t) < 0):
        raise InputError(f"{what}: the step grid's node times must not decrease")
    if nodes.size and (nodes.min() < 0 or nodes.max() >= t.size):
        raise InputError(f"{what}: an arrival node lies outside the step grid (0..{t.size - 1})")
    if np.any(np.diff(nodes) < 0):
        raise InputError(f"{what}: arrival nodes must be in visiting order")
    return t, nodes


def sample_arrival_deviations(
    steps: StepGrid,
    disturbance: Disturbance,
    n_paths: int,
    rng: np.random.Generator,
    *,
    noise: str = "gaussian",
    replay: str = "auto",
    bounded_shape: str = "uniform",
    correlation_time_s: float = DEFAULT_CORRELATION_TIME_S,
    memory_budget_mb: float = 64.0,
    on_chunk: Callable[[int], None] | None = None,
) -> tuple[np.ndarray, float]:
    """Deviation Σ_{j<k} Δt_j·(ξ_j − μ) at each arrival node, shape (n_paths, n_arrivals, 2) in metres.

    Parameters
    ----------
    steps : StepGrid
        The route's control grid (node times s, arrival nodes).
    disturbance : Disturbance
        The wind the paths are drawn from (μ m/s, Σc m²/s, support m/s).
    n_paths : int
        How many wind paths.
    rng : numpy.random.Generator
        The only source of randomness.
    noise, replay, bounded_shape : str
        Wind family (``gaussian``, ``bounded``, ``correlated``), replay mode, bounded step law.
    correlation_time_s : float
        τ (s) of the correlated family.
    memory_budget_mb : float
        Cap on one chunk's sample array (MB) in the step-wise replay.
    on_chunk : callable, optional
        ``on_chunk(paths_done)`` after each chunk of paths.

    Returns
    -------
    deviations_m : ndarray, shape (n_paths, n_arrivals, 2)
        East/north deviation at each arrival (m).
    clipped_fraction : float
        For the bounded family, the fraction of step draws the support clip changed (0 otherwise).
    """
    t, nodes = _check_grid(steps, "Monte Carlo")
    n_arr = nodes.size
    out = np.zeros((n_paths, n_arr, 2))
    if n_arr == 0:
        return out, 0.0
    root = _sqrt_psd(disturbance.sigma)
    arr_t = t[nodes] - t[0]
    seg_dt = np.diff(np.concatenate([[0.0], arr_t]))
    if noise == "correlated":
        _sample_ou(out, seg_dt, root, correlation_time_s, rng)
        if on_chunk:
            on_chunk(n_paths)
        return out, 0.0
    if noise == "gaussian" and replay in ("auto", "segments"):
        # Independent Gaussian steps sum to one Gaussian per arrival interval of covariance ΔT·Σc.
        z = rng.standard_normal((n_paths, n_arr, 2))
        np.cumsum((z @ root.T) * np.sqrt(seg_dt)[None, :, None], axis=1, out=out)
        if on_chunk:
            on_chunk(n_paths)
        return out, 0.0
    return _sample_steps(
        out, t, nodes, disturbance, root, rng, noise, bounded_shape, memory_budget_mb, on_chunk
    )


def _sample_steps(
    out: np.ndarray,
    t: np.ndarray,
    nodes: np.ndarray,
    disturbance: Disturbance,
    root: np.ndarray,
    rng: np.random.Generator,
    noise: str,
    bounded_shape: str,
    memory_budget_mb: float,
    on_chunk: Callable[[int], None] | None,
) -> tuple[np.ndarray, float]:
    n_paths = out.shape[0]
    last = int(nodes[-1])
    dt = np.diff(t[: last + 1])  # steps after the last arrival (the way home) do not matter
    keep = dt > 0
    if not np.any(keep):
        return out, 0.0
    # Map each kept step to the arrival interval it belongs to (step j ends at node j + 1).
    step_end_node = np.arange(1, last + 1)
    interval = np.searchsorted(nodes, step_end_node, side="left")
    dt, interval = dt[keep], interval[keep]
    n_steps = dt.size
    lo = np.asarray(disturbance.support_lo_m_s) - disturbance.mu
    hi = np.asarray(disturbance.support_hi_m_s) - disturbance.mu
    per_path_bytes = n_steps * 2 * 8 * 3
    chunk = max(1, min(n_paths, int(memory_budget_mb * 2**20 // per_path_bytes)))
    starts = np.flatnonzero(np.diff(np.concatenate([[-1], interval])))  # first step of each interval
    present = interval[starts]
    clipped = 0
    scale = 1.0 / np.sqrt(dt)  # (Σc/Δt)^½ = Σc^½ / √Δt
    for a in range(0, n_paths, chunk):
        b = min(n_paths, a + chunk)
        if noise == "gaussian":
            u = rng.standard_normal((b - a, n_steps, 2))
        elif bounded_shape == "uniform":
            u = rng.uniform(-math.sqrt(3.0), math.sqrt(3.0), (b - a, n_steps, 2))
        else:
            u = rng.choice(np.array([-1.0, 1.0]), size=(b - a, n_steps, 2))
        dev = (u @ root.T) * scale[None, :, None]  # ξ_j − μ
        if noise == "bounded":
            clipped_dev = np.clip(dev, lo, hi)
            clipped += int(np.count_nonzero(np.any(clipped_dev != dev, axis=2)))
            dev = clipped_dev
        dev *= dt[None, :, None]
        per_interval = np.add.reduceat(dev, starts, axis=1)
        acc = np.zeros((b - a, out.shape[1], 2))
        acc[:, present, :] = per_interval
        np.cumsum(acc, axis=1, out=out[a:b])
        if on_chunk:
            on_chunk(b)
    return out, clipped / (n_paths * n_steps)


def _sample_ou(
    out: np.ndarray, seg_dt: np.ndarray, root: np.ndarray, tau: float, rng: np.random.Generator
) -> None:
    """Exact OU sampling: gust state z (unit-free, stationary variance 1/(2τ)) and its integral per interval."""
    n_paths, n_arr, _ = out.shape
    s = 1.0 / (2.0 * tau)
    z = rng.standard_normal((n_paths, 2)) * math.sqrt(s)
    acc = np.zeros((n_paths, 2))
    for i, h in enumerate(seg_dt):
        if h > 0:
            a = math.exp(-h / tau)
            v_zz = s * (1.0 - a * a)
            v_zi = s * tau * (1.0 - a) ** 2
            v_ii = 2.0 * s * tau * (h - 2.0 * tau * (1.0 - a) + 0.5 * tau * (1.0 - a * a))
            cov = np.array([[v_zz, v_zi], [v_zi, max(v_ii, 0.0)]])
            chol = _sqrt_psd(cov)
            e = rng.standard_normal((n_paths, 2, 2)) @ chol.T  # [..., axis, (z-noise, integral-noise)]
            integral = tau * (1.0 - a) * z + e[..., 1]
            z = a * z + e[..., 0]
            acc = acc + integral @ root.T
        out[:, i, :] = acc


# ---------------------------------------------------------------------------------------------------
# Routes and plans
# ---------------------------------------------------------------------------------------------------


def _correlation_time(options: MonteCarloOptions, disturbance: Disturbance) -> float:
    if options.correlation_time_s is not None:
        return float(options.correlation_time_s)
    if disturbance.correlation_time_s > 0:
        return float(disturbance.correlation_time_s)
    return DEFAULT_CORRELATION_TIME_S


def simulate_route(
    route: RouteResult,
    problem: Problem,
    options: MonteCarloOptions = MonteCarloOptions(),
    *,
    rng: np.random.Generator | None = None,
    planned_disturbance: Disturbance | None = None,
    on_chunk: Callable[[int], None] | None = None,
) -> RouteSamples:
    """Arrival distances of one route under sampled wind (the route must be flyable and carry its grid).

    Parameters
    ----------
    route : RouteResult
        An ok route with its step grid.
    problem : Problem
        The problem it was planned for (sites, ε, the planned wind).
    options : MonteCarloOptions
        Paths, wind family, seed, replay, a replacement wind.
    rng : numpy.random.Generator, optional
        Default: ``numpy.random.default_rng(options.seed)``.
    planned_disturbance : Disturbance, optional
        The wind the controls were planned for, when it differs from the problem's.
    on_chunk : callable, optional
        ``on_chunk(paths_done)`` after each chunk of paths.

    Returns
    -------
    RouteSamples
        Per-site arrival distances (m) of every path and the success per site.

    Raises
    ------
    InputError
        The route is not flyable, has no grid, or its grid does not match its arrivals.
    """
    what = f"route of {route.vehicle_id}"
    if not route.ok:
        raise InputError(f"{what} has status {route.status.value} ({route.reason}); there is nothing to fly")
    if route.steps is None:
        raise InputError(f"{what} carries no step grid; re-plan it or load a plan saved with its trajectory")
    if len(route.arrivals) != len(route.steps.arrival_node):
        raise InputError(
            f"{what}: {len(route.arrivals)} arrivals but {len(route.steps.arrival_node)} arrival nodes in its grid"
        )
    veh = problem.vehicle(route.vehicle_id)
    planned = planned_disturbance if planned_disturbance is not None else problem.disturbance
    actual = options.disturbance if options.disturbance is not None else planned
    rng = rng if rng is not None else np.random.default_rng(options.seed)
    dev, clipped = sample_arrival_deviations(
        route.steps,
        actual,
        options.samples,
        rng,
        noise=options.noise,
        replay=options.replay,
        bounded_shape=options.bounded_shape,
        correlation_time_s=_correlation_time(options, actual),
        memory_budget_mb=options.memory_budget_mb,
        on_chunk=on_chunk,
    )
    t = np.asarray(route.steps.node_t_s, dtype=float)
    arr_t = t[np.asarray(route.steps.arrival_node, dtype=int)] - t[0] if route.arrivals else np.zeros(0)
    # Flying the controls planned for mean μ_plan under mean μ drifts by (μ − μ_plan)·T.
    drift = actual.mu - planned.mu
    nominal = np.array([a.nominal_xy_m for a in route.arrivals], dtype=float).reshape(-1, 2)
    sites = np.array([problem.site(a.site).xy_m for a in route.arrivals], dtype=float).reshape(-1, 2)
    offset = nominal - sites + arr_t[:, None] * drift[None, :]
    true_offset = dev + offset[None, :, :]
    distances = np.hypot(true_offset[..., 0], true_offset[..., 1])
    return RouteSamples(
        vehicle_id=route.vehicle_id,
        sites=tuple(a.site for a in route.arrivals),
        distances_m=distances,
        radius_m=float(veh.delivery_radius_m),
        margins_m=tuple(float(a.margin_m) for a in route.arrivals),
        arrival_times_s=tuple(float(x) for x in arr_t),
        nominal_distances_m=tuple(float(x) for x in np.hypot(*(nominal - sites).T)),
        clipped_fraction=clipped,
    )


def run_monte_carlo(
    routes: Sequence[RouteResult],
    problem: Problem,
    options: MonteCarloOptions = MonteCarloOptions(),
    *,
    rng: np.random.Generator | None = None,
    progress: ProgressFn | None = None,
) -> MonteCarloResult:
    """Replay several routes of one problem; each UAV draws its own wind path from the same generator.

    Parameters
    ----------
    routes : sequence of RouteResult
        The routes; those not ok (or without sites) are skipped and listed in ``skipped``.
    problem : Problem
        The problem they were planned for.
    options : MonteCarloOptions
        Paths, wind family, seed, replay mode, a replacement wind.
    rng : numpy.random.Generator, optional
        Default: ``numpy.random.default_rng(options.seed)``; every result is reproducible from it.
    progress : callable, optional
        ``progress(fraction, message)`` as paths are flown (the CLI draws a bar from it).

    Returns
    -------
    MonteCarloResult
        Per-route samples, the wind used, wall time (s); ``report()`` gives the JSON summary.
    """
    rng = rng if rng is not None else np.random.default_rng(options.seed)
    actual = options.disturbance if options.disturbance is not None else problem.disturbance
    flyable = [r for r in routes if r.ok and r.arrivals]
    skipped = tuple(r.vehicle_id for r in routes if r not in flyable)
    total = max(1, options.samples * len(flyable))
    started = time.perf_counter()
    done = 0
    out = []
    for r in flyable:

        def on_chunk(paths: int, base: int = done, vid: str = r.vehicle_id) -> None:
            if progress is not None:
                progress((base + paths) / total, f"{vid}: {paths} of {options.samples} paths")

        out.append(simulate_route(r, problem, options, rng=rng, on_chunk=on_chunk))
        done += options.samples
    return MonteCarloResult(
        routes=tuple(out),
        options=options,
        disturbance=actual,
        correlation_time_s=_correlation_time(options, actual) if options.noise == "correlated" else None,
        wall_time_s=time.perf_counter() - started,
        skipped=skipped,
    )


def run_plan(
    plan: Plan,
    options: MonteCarloOptions = MonteCarloOptions(),
    *,
    rng: np.random.Generator | None = None,
    progress: ProgressFn | None = None,
) -> MonteCarloResult:
    """Replay every UAV route of a plan (the plan file carries its own scenario).

    Parameters
    ----------
    plan : Plan
        A plan with at least one flyable route.
    options : MonteCarloOptions
        Paths, wind family, seed, replay mode, a replacement wind.
    rng : numpy.random.Generator, optional
        Default: ``numpy.random.default_rng(options.seed)``; every result is reproducible from it.
    progress : callable, optional
        ``progress(fraction, message)`` as paths are flown (the CLI draws a bar from it).

    Returns
    -------
    MonteCarloResult

    Raises
    ------
    InputError
        The plan has no routes, or none is flyable.
    """
    if not plan.vehicles:
        raise InputError("the plan has no UAV routes to replay")
    if not any(v.route.ok and v.route.arrivals for v in plan.vehicles):
        raise InputError(f"the plan ({plan.status.value}: {plan.reason}) has no flyable route to replay")
    return run_monte_carlo(
        [v.route for v in plan.vehicles], plan.problem(), options, rng=rng, progress=progress
    )


def monte_carlo(
    plan: Plan,
    options: MonteCarloOptions = MonteCarloOptions(),
    *,
    rng: np.random.Generator | None = None,
    progress: ProgressFn | None = None,
) -> dict[str, Any]:
    """The Monte Carlo report of a plan: ``overall_success_rate``, ``sites``, ``vehicles``, … (JSON-ready).

    The parameters are :func:`run_plan`'s; this is ``run_plan(...).report()``: success rates
    (fractions), distance statistics (m) and the options used.
    """
    return run_plan(plan, options, rng=rng, progress=progress).report()
