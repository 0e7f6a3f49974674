"""The figures an analyst expects (paper Figures 1–7, Table 11 as a plot, the risk–time curve).

Matplotlib on the Agg backend (no display needed); every figure is written as PNG and SVG, and every
axis carries its unit. Functions build a :class:`matplotlib.figure.Figure`; :func:`save_figure` writes it.
Figures are made with ``Figure(...)``, not pyplot: pyplot keeps a global list of open figures, so two
threads drawing at once (two requests to the service) would need a lock; a bare ``Figure`` needs none.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib

matplotlib.use("Agg")

import io  # noqa: E402

import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402

from gcs_planner.errors import InputError  # noqa: E402
from gcs_planner.margins import margin  # noqa: E402
from gcs_planner.model import Disturbance, Problem  # noqa: E402
from gcs_planner.trajectory.result import RouteResult  # noqa: E402
from gcs_planner.validation.montecarlo import MonteCarloOptions, MonteCarloResult, run_plan  # noqa: E402

if TYPE_CHECKING:
    from gcs_planner.plan import Plan

FORMATS: tuple[str, ...] = ("png", "svg")
_COLOURS = matplotlib.rcParams["axes.prop_cycle"].by_key()["color"]


def save_figure(fig: Figure, out_dir: str | Path, name: str, formats: Iterable[str] = FORMATS) -> list[Path]:
    """Write ``fig`` as ``out_dir/name.<fmt>`` for each format and close it; returns the paths."""
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create figure directory {str(out)!r}: {exc.strerror}") from exc
    paths = []
    for fmt in formats:
        path = out / f"{name}.{fmt}"
        fig.savefig(path, format=fmt, dpi=150, bbox_inches="tight")
        paths.append(path)
    return paths


def figure_png(fig: Figure, *, dpi: int = 110) -> bytes:
    """``fig`` as PNG bytes (thread-safe: the figure is not one of pyplot's)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
    return buf.getvalue()


def _subplots(*grid: int, figsize: tuple[float, float], **kw: Any) -> tuple[Figure, Any]:
    fig = Figure(figsize=figsize)
    return fig, fig.subplots(*grid, **kw)


def trajectories_figure(
    routes: Sequence[RouteResult], problem: Problem, *, title: str | None = None
) -> Figure:
    """Nominal paths per UAV with the sites, delivery circles (ε) and margin circles (ε − γ) (Figs 1, 4–6)."""
    fig, ax = _subplots(figsize=(7.5, 6.5))
    served = set()
    for k, route in enumerate(routes):
        colour = _COLOURS[k % len(_COLOURS)]
        veh = problem.vehicle(route.vehicle_id)
        traj = route.trajectory
        if traj is not None and route.ok:
            ax.plot(
                traj.x_m,
                traj.y_m,
                color=colour,
                lw=1.6,
                label=f"{route.vehicle_id} ({route.total_time_s:.2f} s)",
            )
        ax.plot(*veh.start_xy_m, marker="s", color=colour, ms=7, ls="none")
        for a in route.arrivals:
            site = problem.site(a.site)
            served.add(a.site)
            ax.add_patch(Circle(site.xy_m, veh.delivery_radius_m, fill=False, color="0.35", lw=0.9))
            if a.radius_m > 0 and a.margin_m > 0:
                ax.add_patch(Circle(site.xy_m, a.radius_m, fill=False, color=colour, lw=0.9, ls="--"))
            ax.plot(*a.nominal_xy_m, marker="x", color=colour, ms=6, ls="none")
    for site in problem.sites:
        ax.plot(*site.xy_m, marker="o", color="black" if site.id in served else "0.6", ms=5, ls="none")
        ax.annotate(site.id, site.xy_m, textcoords="offset points", xytext=(6, 6), fontsize=9)
    ax.plot([], [], color="0.35", lw=0.9, label="delivery radius ε")
    ax.plot([], [], color="0.35", lw=0.9, ls="--", label="margin-adjusted radius ε − γ")
    ax.plot([], [], marker="x", color="0.35", ls="none", label="nominal arrival")
    ax.set_xlabel("x (east) [m]")
    ax.set_ylabel("y (north) [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    ax.set_title(title or f"{problem.name}: nominal trajectories")
    return fig


def distance_boxplots_figure(result: MonteCarloResult, *, title: str | None = None) -> Figure:
    """Arrival-to-site distance per site, one panel per UAV, with ε drawn in (Figures 2–3)."""
    routes = [r for r in result.routes if r.sites]
    if not routes:
        raise InputError("the Monte Carlo result has no arrivals to plot")
    fig, axes = _subplots(
        1, len(routes), figsize=(max(5.0, 1.1 * sum(len(r.sites) for r in routes) + 2), 4.5), squeeze=False
    )
    for ax, r in zip(axes[0], routes, strict=True):
        ax.boxplot(
            [r.distances_m[:, i] for i in range(len(r.sites))],
            tick_labels=list(r.sites),
            whis=1.5,
            flierprops={"marker": ".", "markersize": 2, "alpha": 0.3},
        )
        ax.axhline(r.radius_m, color="tab:red", ls="--", lw=1, label=f"ε = {r.radius_m:g} m")
        ax.set_xlabel("site")
        ax.set_ylabel("distance at arrival [m]")
        ax.set_title(f"{r.vehicle_id}: {100 * r.success.all(axis=1).mean():.2f} % all sites")
        ax.grid(True, axis="y", alpha=0.3)
        ax.legend(loc="lower left", fontsize=8)
    fig.suptitle(title or f"Arrival distances, {result.samples} {result.options.noise} paths")
    fig.tight_layout()
    return fig


def kinematics_figure(routes: Sequence[RouteResult], problem: Problem) -> Figure:
    """Airspeed, tangential acceleration and turn rate over time with each UAV's bounds (Figure 7)."""
    flown = [r for r in routes if r.ok and r.trajectory is not None]
    if not flown:
        raise InputError("no flyable route with a sampled trajectory to plot")
    fig, axes = _subplots(3, 1, figsize=(8, 8), sharex=True)
    rows: list[tuple[str, str, str]] = [
        ("speed_m_s", "speed_bounds_m_s", "airspeed [m/s]"),
        ("tangential_accel_m_s2", "accel_bounds_m_s2", "tangential accel. [m/s²]"),
        ("turn_rate_rad_s", "turn_rate_bounds_rad_s", "turn rate [rad/s]"),
    ]
    for k, route in enumerate(flown):
        colour = _COLOURS[k % len(_COLOURS)]
        veh = problem.vehicle(route.vehicle_id)
        traj = route.trajectory
        if traj is None:
            continue
        for ax, (series, bounds, label) in zip(axes, rows, strict=True):
            ax.plot(traj.t_s, getattr(traj, series), color=colour, lw=1.3, label=route.vehicle_id)
            for b in getattr(veh, bounds):
                ax.axhline(b, color=colour, ls=":", lw=1)
            ax.set_ylabel(label)
            ax.grid(True, alpha=0.3)
    axes[0].plot([], [], color="0.3", ls=":", label="bounds")
    axes[0].legend(loc="best", fontsize=8)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle("States and controls")
    fig.tight_layout()
    return fig


def margins_figure(
    curves: Mapping[str, tuple[np.ndarray, np.ndarray]], *, delta: float, title: str | None = None
) -> Figure:
    """Margin γ against accumulated time, one curve per model (Table 11 as a plot)."""
    fig, ax = _subplots(figsize=(7, 4.5))
    for name, (times_s, gammas_m) in curves.items():
        ax.plot(times_s, gammas_m, marker="o", ms=3, lw=1.3, label=name)
    ax.set_xlabel("accumulated time T [s]")
    ax.set_ylabel("safety margin γ [m]")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=9)
    ax.set_title(title or f"Margin models, δ = {delta:g}")
    return fig


def margin_curves(
    disturbance: Disturbance, delta: float, times_s: Sequence[float], methods: Mapping[str, dict[str, Any]]
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """γ(T) for each ``{label: {"method": name, **options}}`` over ``times_s``."""
    t = np.asarray(times_s, dtype=float)
    out = {}
    for label, spec in methods.items():
        opts = dict(spec)
        method = str(opts.pop("method", label))
        out[label] = (t, np.array([margin(float(x), delta, disturbance, method, **opts) for x in t]))
    return out


def tradeoff_figure(rows: Sequence[Mapping[str, Any]], *, title: str | None = None) -> Figure:
    """Makespan and Monte Carlo all-sites success against δ (the risk–time trade-off).

    The deterministic (γ = 0) row, which has no δ, is drawn as horizontal reference lines.
    """
    ok = [r for r in rows if r.get("makespan_s") is not None and r.get("delta") is not None]
    if not ok:
        raise InputError("no feasible robust plan in the trade-off to plot")
    det = [r for r in rows if r.get("delta") is None and r.get("makespan_s") is not None]
    deltas = np.array([r["delta"] for r in ok])
    fig, ax = _subplots(figsize=(7, 4.5))
    ax.plot(deltas, [r["makespan_s"] for r in ok], marker="o", color="tab:blue", label="makespan")
    ax.set_xscale("log")
    ax.set_xlabel("violation probability δ")
    ax.set_ylabel("makespan [s]", color="tab:blue")
    ax.grid(True, alpha=0.3)
    ax2 = ax.twinx()
    ax2.plot(
        deltas,
        [100 * r["overall_success_rate"] for r in ok],
        marker="s",
        color="tab:green",
        label="all-sites success",
    )
    ax2.plot(deltas, [100 * (1 - r["delta"]) for r in ok], ls=":", color="tab:green", label="1 − δ")
    if det:
        ax.axhline(det[0]["makespan_s"], color="tab:blue", ls="--", lw=1, label="makespan, γ = 0")
    ax2.set_ylabel("Monte Carlo success, all sites [%]", color="tab:green")
    lines = ax.get_lines() + ax2.get_lines()
    ax.legend(lines, [str(line.get_label()) for line in lines], loc="center right", fontsize=8)
    ax.set_title(title or "Risk–time trade-off")
    return fig


PLAN_FIGURES: tuple[str, ...] = ("trajectories", "kinematics", "distances")


def plan_figure(plan: Plan, name: str, *, samples: int = 5_000, seed: int = 0) -> Figure:
    """One of :data:`PLAN_FIGURES` for a :class:`gcs_planner.plan.Plan`.

    Parameters
    ----------
    plan : Plan
        The plan; its scenario gives the limits and the wind.
    name : str
        ``trajectories`` (paths, sites, radii), ``kinematics`` (states against bounds) or
        ``distances`` (Monte Carlo arrival distances of ``samples`` paths from ``seed``).
    """
    if name not in PLAN_FIGURES:
        raise InputError(f"no figure {name!r}; figures: {', '.join(PLAN_FIGURES)}")
    routes = [v.route for v in plan.vehicles]
    problem = plan.problem()
    if name == "trajectories":
        return trajectories_figure(routes, problem, title=f"{problem.name}: {plan.status.value}")
    if name == "kinematics":
        return kinematics_figure([r for r in routes if r.ok], problem)
    result = run_plan(plan, MonteCarloOptions(samples=samples, seed=seed))
    return distance_boxplots_figure(result, title=f"{problem.name}: miss distances, {samples} samples")
