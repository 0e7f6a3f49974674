"""The two-stage robust method (paper §4) and its refinement (§4.3), over any :class:`Transcription`.

Stage 1 plans the nominal route (γ = 0, mean wind kept) and gives arrival times T̂_i. The single pass
plans again with ε − γ(T̂_i, δ) and falls back to an exact pass where that radius is not positive
(§4.2); the refinement instead iterates γ ← κ·γ + (1 − κ)·γ(T_k), capped at a fraction of ε.
Each function returns a :class:`Solved` route or the :class:`StageFailure` that stopped it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gcs_planner.margins import margin
from gcs_planner.trajectory._casadi import SolveOutcome
from gcs_planner.trajectory.result import SolverStats
from gcs_planner.trajectory.transcription import RouteSpec, Transcription


@dataclass(frozen=True, eq=False)
class Solved:
    """A solution ``w`` and the margins it was planned with (per site, in sequence order)."""

    w: np.ndarray
    gammas_m: np.ndarray
    fallback: np.ndarray  # bool per site: the margin fell back (§4.2) or was held at its cap (§4.3)
    notes: tuple[str, ...]  # why, per site ("" where it did not)


@dataclass(frozen=True)
class StageFailure:
    """The stage that found no solution, and what the solver said."""

    stage: str  # "nominal stage", "robust stage", "refinement iteration 2", …
    outcome: SolveOutcome


@dataclass
class StageLog:
    """What every stage cost, in order (the route's :class:`SolverStats`)."""

    stages: list[str] = field(default_factory=list)
    iterations: list[int] = field(default_factory=list)
    wall_time_s: list[float] = field(default_factory=list)
    starts: int = 0

    def record(self, stage: str, outcome: SolveOutcome) -> None:
        self.stages.append(stage)
        self.iterations.append(outcome.iterations)
        self.wall_time_s.append(outcome.wall_time_s)
        self.starts += outcome.starts

    def stats(self, k: int) -> SolverStats:
        return SolverStats(tuple(self.stages), tuple(self.iterations), tuple(self.wall_time_s), self.starts, k)


def margins_at(route: RouteSpec, times_s: np.ndarray) -> np.ndarray:
    """γ(T, δ) (m) of the route's margin method at each accumulated time in ``times_s``."""
    opts = route.options
    kwargs = dict(opts.margin_options)
    disturbance, delta = route.problem.disturbance, route.problem.delta
    # A start in flight under dead reckoning carries the error grown since the last fix.
    t0 = route.vehicle.deviation_time_s
    return np.array([margin(float(T) + t0, delta, disturbance, opts.margin_method, **kwargs) for T in times_s])


def solve_route(tr: Transcription, log: StageLog) -> Solved | StageFailure:
    """The nominal stage, then (unless deterministic) the single pass or the refinement."""
    route = tr.route
    n = len(route.sequence)
    nominal = tr.solve(np.full(n, route.eps_m), tr.cold_starts())
    log.record("nominal", nominal)
    if nominal.w is None:
        return StageFailure("nominal stage", nominal)
    if route.options.deterministic:
        return Solved(nominal.w, np.zeros(n), np.zeros(n, dtype=bool), ("",) * n)
    if route.options.refine:
        return refine(tr, nominal.w, log)
    return single_pass(tr, nominal.w, log)


def single_pass(tr: Transcription, nominal_w: np.ndarray, log: StageLog) -> Solved | StageFailure:
    """§4.1–4.2: margins at the nominal arrival times; where γ ≥ ε the path passes through the site."""
    route = tr.route
    eps = route.eps_m
    t_hat = tr.arrival_times(nominal_w)
    g_hat = margins_at(route, t_hat)
    fallback = eps - g_hat <= 0.0
    notes = tuple(
        (
            f"γ(T̂ = {t_hat[i]:.1f} s) = {g:.1f} m ≥ ε = {eps:g} m: margin set to ε, "
            "the nominal path passes through the site (§4.2)"
        )
        if fallback[i]
        else ""
        for i, g in enumerate(g_hat)
    )
    gammas = np.where(fallback, eps, g_hat)
    res = tr.solve(eps - gammas, tr.warm_starts(nominal_w))
    log.record("robust", res)
    if res.w is None:
        return StageFailure("robust stage", res)
    return Solved(res.w, gammas, fallback, notes)


def refine(tr: Transcription, nominal_w: np.ndarray, log: StageLog) -> Solved | StageFailure:
    """§4.3: the damped time–margin iteration from the nominal arrival times, margins capped at ε·caps."""
    route, opts = tr.route, tr.route.options
    eps = route.eps_m
    cap0, cap1 = opts.caps
    gammas = np.minimum(margins_at(route, tr.arrival_times(nominal_w)), cap0 * eps)
    w = nominal_w
    prev_t = None
    for it in range(1, opts.refine_max_iterations + 1):
        res = tr.solve(eps - gammas, tr.warm_starts(w))
        log.record(f"refine-{it}", res)
        if res.w is None:
            return StageFailure(f"refinement iteration {it}", res)
        w = res.w
        t_k = tr.arrival_times(w)
        g_tilde = margins_at(route, t_k)
        g_next = np.minimum(opts.kappa * gammas + (1.0 - opts.kappa) * g_tilde, cap1 * eps)
        converged = np.max(np.abs(g_next - gammas)) < opts.refine_tol_margin_m and (
            prev_t is not None and np.max(np.abs(t_k - prev_t)) < opts.refine_tol_time_s
        )
        if converged or it == opts.refine_max_iterations:
            return Solved(w, gammas, *_held_at_cap(route, gammas, g_tilde, t_k))
        gammas, prev_t = g_next, t_k
    raise AssertionError("unreachable: the last iteration returns")  # refine_max_iterations ≥ 1


def _held_at_cap(
    route: RouteSpec, gammas: np.ndarray, g_tilde: np.ndarray, t_k: np.ndarray
) -> tuple[np.ndarray, tuple[str, ...]]:
    """Sites whose margin the cap held below the margin their arrival time needs, and why."""
    opts = route.options
    cap = min(opts.caps) * route.eps_m - 1e-9
    held = (g_tilde > gammas + opts.refine_tol_margin_m) & (gammas >= cap)
    notes = tuple(
        f"γ(T = {t_k[i]:.1f} s) = {g_tilde[i]:.1f} m exceeds the cap; margin held at {gammas[i]:.1f} m (§4.3)"
        if held[i]
        else ""
        for i in range(len(gammas))
    )
    return held, notes
