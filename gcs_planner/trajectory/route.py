"""The lower level's entry point: one UAV, one site sequence → minimum-time robust trajectory.

:class:`RoutePlanner` checks the options and the route, picks the :class:`Transcription` the options
name, runs the two-stage method of :mod:`.robust` and returns a :class:`RouteResult`. Every returned
route with an ok status has passed :func:`~gcs_planner.trajectory.check.check_route`, and every
outcome — failure included — is a status in the result; only bad input raises.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from gcs_planner.errors import InputError
from gcs_planner.model import Problem
from gcs_planner.trajectory.flat import PaperFlatTranscription
from gcs_planner.trajectory.options import INTEGRATIONS, TRANSCRIPTIONS, TrajectoryOptions
from gcs_planner.trajectory.result import RouteResult, RouteStatus, SolverStats
from gcs_planner.trajectory.robust import StageFailure, StageLog, margin_basis, nominal_stage, solve_route
from gcs_planner.trajectory.transcription import RouteSpec, Transcription
from gcs_planner.trajectory.unicycle import UnicycleTranscription

# past a few hundred steps per segment the NLP takes minutes to build and solve, and the K study
# shows no gain beyond K ≈ 40
MAX_K = 200

TRANSCRIPTION_CLASSES: dict[str, type[Transcription]] = {
    cls.name: cls for cls in (UnicycleTranscription, PaperFlatTranscription)
}


def check_options(options: TrajectoryOptions) -> None:
    """Raise :class:`InputError` naming the first option that is out of range."""
    if not 1 <= options.k <= MAX_K:
        raise InputError(f"K must be between 1 and {MAX_K} steps per segment, got {options.K}")
    if not 0.0 < options.kappa < 1.0:
        raise InputError(f"the damping κ must lie in (0, 1), got {options.kappa}")
    if not all(0.0 < c < 1.0 for c in options.caps):
        raise InputError(f"the margin caps must be fractions of ε in (0, 1), got {options.caps}")
    if isinstance(options.refine_max_iterations, bool) or not (
        isinstance(options.refine_max_iterations, int) and options.refine_max_iterations >= 1
    ):
        # with no iteration the refined margins would be reported on the unmargined nominal path
        raise InputError(
            f"refine_max_iterations must be a whole number of at least 1, got {options.refine_max_iterations!r}"
        )
    if not (options.refine_tol_margin_m > 0.0 and options.refine_tol_time_s > 0.0):
        raise InputError(
            "the refinement tolerances must be positive, got "
            f"{options.refine_tol_margin_m} m and {options.refine_tol_time_s} s"
        )
    if options.sample_dt_s <= 0.0:
        raise InputError(f"sample_dt_s must be positive, got {options.sample_dt_s}")
    if options.transcription not in TRANSCRIPTIONS:
        raise InputError(
            f"unknown transcription {options.transcription!r}; choose one of {', '.join(TRANSCRIPTIONS)}"
        )
    if options.integration not in INTEGRATIONS:
        raise InputError(f"unknown integration {options.integration!r}; choose one of {', '.join(INTEGRATIONS)}")
    for name in ("turn_reserve", "start_turn_reserve"):
        r = getattr(options, name)
        if not (isinstance(r, int | float) and 0.0 <= r < 1.0):
            raise InputError(f"{name} is a fraction of the turn-rate limit in [0, 1), got {r!r}")
        if r > 0.0 and options.transcription != "unicycle":
            # the flat baseline is kept as the paper wrote it, at the vehicle's own limits
            raise InputError(f"{name} needs the unicycle transcription, not {options.transcription!r}")


def route_spec(problem: Problem, vehicle_id: str, sequence: Sequence[str], options: TrajectoryOptions) -> RouteSpec:
    """The route of ``vehicle_id`` through ``sequence``; raises :class:`InputError` if it cannot be flown.

    Unknown UAV or site, a site twice, a site whose demand type the UAV does not carry, or a bare
    string instead of a list of site ids.
    """
    veh = problem.vehicle(vehicle_id)
    if isinstance(sequence, str):
        raise InputError(f"the sequence must be a list of site ids, got the string {sequence!r}")
    seq = tuple(str(s) for s in sequence)
    seen: set[str] = set()
    for s in seq:
        site = problem.site(s)
        if s in seen:
            raise InputError(f"site {s} appears twice in the sequence {','.join(seq)}")
        seen.add(s)
        if not veh.can_serve(site):
            raise InputError(
                f"UAV {veh.id} cannot serve site {s}: it carries no {site.demand_type!r} "
                f"(capacity {dict(veh.capacity)})"
            )
    xy = np.array([problem.site(s).xy_m for s in seq], dtype=float).T.reshape(2, len(seq))
    return RouteSpec(problem, veh, seq, xy, options)


class RoutePlanner:
    """Plans routes of one problem under one set of options.

    The compiled NLPs are cached per process (module level), so planners are cheap to make; each
    solve starts from its own cold guesses and warm-starts its later stages.

    Raises
    ------
    InputError
        An option out of range (K, κ, caps, refinement tolerances, sample spacing, transcription).
    """

    def __init__(self, problem: Problem, options: TrajectoryOptions = TrajectoryOptions()):
        check_options(options)
        self.problem = problem
        self.options = options

    def plan(self, vehicle_id: str, sequence: Sequence[str]) -> RouteResult:
        """Minimum-time route of ``vehicle_id`` through ``sequence`` and back to its start.

        Raises
        ------
        InputError
            See :func:`route_spec`; every solver outcome is a status in the result.
        """
        route = route_spec(self.problem, vehicle_id, sequence, self.options)
        opts = self.options
        robust = not opts.deterministic
        base: dict[str, Any] = {
            "vehicle_id": route.vehicle.id,
            "sequence": route.sequence,
            "robust": robust,
            "delta": self.problem.delta,
            "margin_method": opts.margin_method if robust else "none",
            "transcription": opts.transcription,
            "integration": opts.integration,
            "margin_basis": margin_basis(opts),
        }
        if not route.sequence:
            reason = "no sites: the UAV stays at its start"
            return RouteResult(RouteStatus.OPTIMAL, reason, total_time_s=0.0, solver=SolverStats(segments_k=opts.k), **base)
        tr = TRANSCRIPTION_CLASSES[opts.transcription](route)
        log = StageLog()
        solved = solve_route(tr, log)
        stats = log.stats(opts.k)
        if isinstance(solved, StageFailure):
            return _failure(solved, opts, base, stats)
        result = tr.result(solved.w, solved.gammas_m, solved.fallback, solved.notes, base, stats, solved.margin_times_s)
        broken = step_limit_finding(opts, result.steps.node_t_s) if result.ok and result.steps is not None else ""
        if broken:
            # the margins were computed under an assumption this grid does not meet: not a valid plan
            return replace(result, status=RouteStatus.STEP_BOUND_EXCEEDED, reason=broken, total_time_s=math.inf)
        return result


def _failure(failure: StageFailure, opts: TrajectoryOptions, base: dict[str, Any], stats: SolverStats) -> RouteResult:
    """The RouteResult of a stage that found no solution, with what the solver said."""
    stage, res = failure.stage, failure.outcome
    reason = {
        RouteStatus.INFEASIBLE: f"{stage}: IPOPT found the route locally infeasible from every start ({res.ipopt_status})",
        RouteStatus.TIME_LIMIT: f"{stage}: stopped during the solve: {res.ipopt_status}"
        if res.ipopt_status.startswith("User_Requested_Stop")
        else f"{stage}: stopped by the solver time limit of {opts.max_wall_time_s} s",
    }.get(res.status, f"{stage}: IPOPT failed from every start ({res.ipopt_status})")
    if opts.max_step_s is not None and res.status != RouteStatus.TIME_LIMIT:
        reason += (
            f"; the {opts.margin_method} margin caps every step at step_s = {opts.max_step_s:g} s, "
            f"so no segment may last longer than K × step_s = {opts.k * opts.max_step_s:g} s "
            "(raise K or step_s)"
        )
    return RouteResult(res.status, reason, total_time_s=math.inf, solver=stats, **base)


def step_limit_finding(options: TrajectoryOptions, node_t_s: np.ndarray) -> str:
    """Why a grid breaks the margin model's step assumption ("" when it does not)."""
    limit = options.max_step_s
    if limit is None or len(node_t_s) < 2:
        return ""
    longest = float(np.max(np.diff(node_t_s)))
    if longest <= limit * (1.0 + 1e-6):
        return ""
    return (
        f"the longest step is {longest:.3f} s but the {options.margin_method} margin holds only for "
        f"steps of at most step_s = {limit:g} s"
    )


def plan_route(
    problem: Problem,
    vehicle_id: str,
    sequence: Sequence[str],
    options: TrajectoryOptions = TrajectoryOptions(),
) -> RouteResult:
    """Minimum-time robust route of one UAV through one site order and back (paper §3.1, §3.2.6, §4).

    Parameters
    ----------
    problem : Problem
        Sites (local east/north m), fleet, disturbance, δ and terminal condition.
    vehicle_id : str
        The UAV that flies the route.
    sequence : sequence of str
        Site ids in visiting order (may be empty: the UAV stays at its start).
    options : TrajectoryOptions
        Deterministic or robust, refinement, K, margin method, transcription, solver limits.

    Returns
    -------
    RouteResult
        A status with its reason, per-site arrivals (time s, margin m, radius m), the sampled
        trajectory and the step grid; ``total_time_s`` is ``math.inf`` unless the status is ok.

    Raises
    ------
    InputError
        An unknown UAV or site, a repeated site, a site the UAV cannot serve, or an option out of range.
    """
    return RoutePlanner(problem, options).plan(vehicle_id, sequence)


def nominal_arrival_times(
    problem: Problem, vehicle_id: str, sequence: Sequence[str], options: TrajectoryOptions
) -> np.ndarray | None:
    """The stage-1 arrival times T̂_i (s) of a route: its nominal solve (γ = 0) from the cold starts.

    The single pass and the refinement both start from this solve, so it is what a reader of a plan
    solves again to check the times the margins were computed from (:attr:`Arrival.margin_times_s`).

    Parameters
    ----------
    problem : Problem
        The problem the route belongs to.
    vehicle_id : str
        The UAV that flies it.
    sequence : sequence of str
        Its sites in order (not empty).
    options : TrajectoryOptions
        The route's options (K, transcription and margin method: the method's step bound limits the
        nominal solve's steps as well).

    Returns
    -------
    ndarray or None
        T̂_i per site in sequence order; None when the nominal solve finds no solution.

    Raises
    ------
    InputError
        See :func:`route_spec`.
    """
    check_options(options)
    tr = TRANSCRIPTION_CLASSES[options.transcription](route_spec(problem, vehicle_id, sequence, options))
    nominal = nominal_stage(tr)
    return None if nominal.w is None else tr.arrival_times(nominal.w)
