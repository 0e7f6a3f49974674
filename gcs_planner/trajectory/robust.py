"""The two-stage robust method (paper §4) and its refinement (§4.3), over any :class:`Transcription`.

Stage 1 plans the nominal route (γ = 0, mean wind kept) and gives arrival times T̂_i. The single pass
plans again with ε − γ(T̂_i, δ) and falls back to an exact pass where that radius is not positive
(§4.2); the refinement instead iterates γ ← κ·γ + (1 − κ)·γ(T_k), capped at a fraction of ε.
Each function returns a :class:`Solved` route or the :class:`StageFailure` that stopped it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gcs_planner.margins import margin
from gcs_planner.model import Problem, Vehicle
from gcs_planner.trajectory._casadi import SolveOutcome
from gcs_planner.trajectory.options import TrajectoryOptions
from gcs_planner.trajectory.result import MarginBasis, SolverStats
from gcs_planner.trajectory.transcription import RouteSpec, Transcription


@dataclass(frozen=True, eq=False)
class Solved:
    """A solution ``w`` and the margins it was planned with (per site, in sequence order)."""

    w: np.ndarray
    gammas_m: np.ndarray
    fallback: np.ndarray  # bool per site: the margin fell back (§4.2) or was held at its cap (§4.3)
    notes: tuple[str, ...]  # why, per site ("" where it did not)
    # solves × sites: the arrival times the margin rule read (Arrival.margin_times_s); 0 rows if none
    margin_times_s: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))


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
    return margins_for(route.problem, route.vehicle, opts.margin_method, opts.margin_options, times_s)


def margins_for(
    problem: Problem, vehicle: Vehicle, method: str, options: Sequence[tuple[str, Any]], times_s: np.ndarray
) -> np.ndarray:
    """γ(T, δ) (m) of ``method`` for ``vehicle`` at each accumulated time (s from its route's start)."""
    kwargs = dict(options)
    # A start in flight under dead reckoning carries the error grown since the last fix.
    t0 = vehicle.deviation_time_s
    return np.array(
        [margin(float(T) + t0, problem.delta, problem.disturbance, method, **kwargs) for T in times_s], dtype=float
    )


def margin_basis(options: TrajectoryOptions) -> MarginBasis | None:
    """The margin rule a route planned under ``options`` follows (None when deterministic)."""
    return None if options.deterministic else _basis_of(options)


def _basis_of(options: TrajectoryOptions) -> MarginBasis:
    return MarginBasis(
        scheme="refine" if options.refine else "single-pass",
        method_options=tuple(options.margin_options),
        kappa=options.kappa,
        caps=options.caps,
        tol_margin_m=options.refine_tol_margin_m,
        tol_time_s=options.refine_tol_time_s,
        max_iterations=options.refine_max_iterations,
    )


def _single_pass_margins(g_hat: np.ndarray, eps_m: float) -> tuple[np.ndarray, np.ndarray]:
    """§4.2: γ̂ where ε − γ̂ > 0, else ε (the path passes through the site); and where it fell back."""
    fallback = eps_m - g_hat <= 0.0
    return np.where(fallback, eps_m, g_hat), fallback


def _damped(gammas: np.ndarray, g_tilde: np.ndarray, basis: MarginBasis, eps_m: float) -> np.ndarray:
    """§4.3: one step γ ← κ·γ + (1 − κ)·γ(T_k), capped at the later cap × ε."""
    return np.minimum(basis.kappa * gammas + (1.0 - basis.kappa) * g_tilde, basis.caps[1] * eps_m)


def _held(gammas: np.ndarray, g_tilde: np.ndarray, basis: MarginBasis, eps_m: float) -> np.ndarray:
    """Sites whose margin the cap held below what their final arrival time needs (§4.3)."""
    cap = min(basis.caps) * eps_m - 1e-9
    return (g_tilde > gammas + basis.tol_margin_m) & (gammas >= cap)


def replay_margins(
    basis: MarginBasis,
    eps_m: float,
    times_s: np.ndarray,
    final_times_s: np.ndarray,
    gamma_at: Callable[[np.ndarray], np.ndarray],
) -> tuple[np.ndarray, np.ndarray]:
    """The margins and fallback flags a route's record gives, by the planner's own rule.

    Parameters
    ----------
    basis : MarginBasis
        The rule (single pass or refinement, κ, caps).
    eps_m : float
        The vehicle's delivery radius ε (m).
    times_s : ndarray, solves × sites
        The arrival times each margin-setting solve read (s from the route's start).
    final_times_s : ndarray
        The route's own arrival times (s); the refinement's held-at-cap test reads them.
    gamma_at : callable
        γ(T, δ) (m) at accumulated times from the route's start (:func:`margins_for`).

    Returns
    -------
    (ndarray, ndarray)
        γ_i (m) and the fallback flag per site, in sequence order.
    """
    if basis.scheme == "single-pass":
        return _single_pass_margins(gamma_at(times_s[0]), eps_m)
    gammas = np.minimum(gamma_at(times_s[0]), basis.caps[0] * eps_m)
    for t_k in times_s[1:]:
        gammas = _damped(gammas, gamma_at(t_k), basis, eps_m)
    return gammas, _held(gammas, gamma_at(final_times_s), basis, eps_m)


def nominal_stage(tr: Transcription) -> SolveOutcome:
    """Stage 1: every site within ε (γ = 0), from the cold starts; deterministic, so a reader can repeat it."""
    return tr.solve(np.full(len(tr.route.sequence), tr.route.eps_m), tr.cold_starts())


def solve_route(tr: Transcription, log: StageLog) -> Solved | StageFailure:
    """The nominal stage, then (unless deterministic) the single pass or the refinement."""
    route = tr.route
    n = len(route.sequence)
    nominal = nominal_stage(tr)
    log.record("nominal", nominal)
    if nominal.w is None:
        return StageFailure("nominal stage", nominal)
    if route.options.deterministic:
        return Solved(nominal.w, np.zeros(n), np.zeros(n, dtype=bool), ("",) * n)
    if route.options.refine:
        return refine(tr, nominal, log)
    return single_pass(tr, nominal, log)


def single_pass(tr: Transcription, nominal: SolveOutcome, log: StageLog) -> Solved | StageFailure:
    """§4.1–4.2: margins at the nominal arrival times; where γ ≥ ε the path passes through the site."""
    route = tr.route
    eps = route.eps_m
    assert nominal.w is not None  # solve_route returns before this on a failed nominal stage
    t_hat = tr.arrival_times(nominal.w)
    g_hat = margins_at(route, t_hat)
    gammas, fallback = _single_pass_margins(g_hat, eps)
    notes = tuple(
        (
            f"γ(T̂ = {t_hat[i]:.1f} s) = {g:.1f} m ≥ ε = {eps:g} m: margin set to ε, "
            "the nominal path passes through the site (§4.2)"
        )
        if fallback[i]
        else ""
        for i, g in enumerate(g_hat)
    )
    res = tr.solve(eps - gammas, tr.warm_starts(nominal))
    log.record("robust", res)
    if res.w is None:
        return StageFailure("robust stage", res)
    return Solved(res.w, gammas, fallback, notes, t_hat[np.newaxis, :])


def refine(tr: Transcription, nominal: SolveOutcome, log: StageLog) -> Solved | StageFailure:
    """§4.3: the damped time–margin iteration from the nominal arrival times, margins capped at ε·caps."""
    route, opts = tr.route, tr.route.options
    basis = _basis_of(opts)
    eps = route.eps_m
    assert nominal.w is not None  # solve_route returns before this on a failed nominal stage
    read = [tr.arrival_times(nominal.w)]  # the times the margins of the next solve came from
    gammas = np.minimum(margins_at(route, read[0]), basis.caps[0] * eps)
    previous = nominal
    prev_t = None
    for it in range(1, opts.refine_max_iterations + 1):
        res = tr.solve(eps - gammas, tr.warm_starts(previous))
        log.record(f"refine-{it}", res)
        if res.w is None:
            return StageFailure(f"refinement iteration {it}", res)
        previous = res
        w = res.w
        t_k = tr.arrival_times(w)
        g_tilde = margins_at(route, t_k)
        g_next = _damped(gammas, g_tilde, basis, eps)
        converged = np.max(np.abs(g_next - gammas)) < opts.refine_tol_margin_m and (
            prev_t is not None and np.max(np.abs(t_k - prev_t)) < opts.refine_tol_time_s
        )
        if converged or it == opts.refine_max_iterations:
            held = _held(gammas, g_tilde, basis, eps)
            return Solved(w, gammas, held, _held_notes(held, gammas, g_tilde, t_k), np.array(read))
        gammas, prev_t = g_next, t_k
        read.append(t_k)
    raise AssertionError("unreachable: the last iteration returns")  # refine_max_iterations ≥ 1


def _held_notes(held: np.ndarray, gammas: np.ndarray, g_tilde: np.ndarray, t_k: np.ndarray) -> tuple[str, ...]:
    """Why each held site's margin stayed below the margin its arrival time needs."""
    return tuple(
        f"γ(T = {t_k[i]:.1f} s) = {g_tilde[i]:.1f} m exceeds the cap; margin held at {gammas[i]:.1f} m (§4.3)"
        if held[i]
        else ""
        for i in range(len(gammas))
    )
