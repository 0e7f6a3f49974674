"""The seam of the lower level: a route to plan (:class:`RouteSpec`) and the interface every method
that transcribes it into an NLP implements (:class:`Transcription`).

The two-stage robust method and the refinement (:mod:`.robust`) only ever talk to a
:class:`Transcription`: it solves for given waypoint radii from given starts, says when each site is
reached, and turns a solution into a checked :class:`RouteResult`. The unicycle transcription
(:mod:`.unicycle`) and the paper's flat one (:mod:`.flat`) are its implementations; a new one is a
subclass registered in :data:`gcs_planner.trajectory.route.TRANSCRIPTION_CLASSES` and named in
:data:`gcs_planner.trajectory.options.TRANSCRIPTIONS`.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any, ClassVar

import numpy as np

from gcs_planner.model import Problem, Vehicle
from gcs_planner.trajectory._casadi import Guess, SolveOutcome, WarmStart
from gcs_planner.trajectory.check import check_route
from gcs_planner.trajectory.options import TrajectoryOptions
from gcs_planner.trajectory.result import Arrival, RouteResult, RouteStatus, SolverStats, StepGrid, Trajectory


@dataclass(frozen=True, eq=False)
class RouteSpec:
    """One (problem, vehicle, sequence) under one set of options: what does not change between stages.

    ``sites_xy_m`` is 2 × N (local east/north metres), in the order of ``sequence``.
    """

    problem: Problem
    vehicle: Vehicle
    sequence: tuple[str, ...]
    sites_xy_m: np.ndarray
    options: TrajectoryOptions

    @property
    def eps_m(self) -> float:
        """The vehicle's delivery radius ε (m)."""
        return self.vehicle.delivery_radius_m

    @property
    def mu(self) -> np.ndarray:
        """The mean wind μ (m/s, east/north), kept in the nominal dynamics."""
        return self.problem.disturbance.mu

    # Where the route ends (the return leg's target and, for terminal "state", the end state): one
    # place, so every transcription and guess agrees; the vehicle's home (its start state unless the
    # route starts in flight, as a replan's does).
    @property
    def return_xy_m(self) -> tuple[float, float]:
        """The position (local east/north m) the route returns to."""
        return self.vehicle.return_xy_m

    @property
    def return_speed_m_s(self) -> float:
        """The airspeed (m/s) a terminal-"state" route ends at."""
        return self.vehicle.return_speed_m_s

    @property
    def return_heading_rad(self) -> float:
        """The heading (rad from east, counter-clockwise) a terminal-"state" route ends at."""
        return self.vehicle.return_heading_rad

    def with_k(self, k: int) -> RouteSpec:
        """The same route on K = ``k`` steps per segment (a coarse solve's grid)."""
        return replace(self, options=replace(self.options, K=k))


class Transcription(ABC):
    """A method that turns a :class:`RouteSpec` into an NLP, solves it and samples the solution.

    Decision vectors ``w`` are the implementation's own; the rest of the lower level only passes
    them back. Subclasses set :attr:`name` and implement the four abstract methods.
    """

    name: ClassVar[str]
    # the independent check's findings: a failure (False) or kept in RouteResult.violations (True,
    # for a baseline whose point is to measure them)
    keeps_violations: ClassVar[bool] = False

    def __init__(self, route: RouteSpec):
        self.route = route

    @property
    def k(self) -> int:
        """Steps per segment (K)."""
        return self.route.options.k

    @abstractmethod
    def cold_starts(self) -> list[Guess]:
        """Initial guesses from nothing but the route, tried in order."""

    @abstractmethod
    def solve(self, radii_m: np.ndarray, guesses: Sequence[Guess]) -> SolveOutcome:
        """Minimum time with waypoint i within ``radii_m[i]`` metres of its site, from each guess in turn."""

    @abstractmethod
    def segment_times(self, w: np.ndarray) -> np.ndarray:
        """Each segment's duration T_i (s) in the solution ``w``."""

    @abstractmethod
    def sample(self, w: np.ndarray) -> tuple[np.ndarray, Trajectory, np.ndarray]:
        """The node times (s), the dense trajectory, and the sample index of every node."""

    def warm_starts(self, previous: SolveOutcome) -> list[Guess]:
        """A previous stage's solution first (with its multipliers when it has them), then the cold starts."""
        w = previous.w
        if w is None:
            return self.cold_starts()
        if self.route.options.warm_multipliers and previous.lam_x is not None and previous.lam_g is not None:
            return [WarmStart(w, previous.lam_x, previous.lam_g), *self.cold_starts()]
        return [lambda: w, *self.cold_starts()]

    def arrival_times(self, w: np.ndarray) -> np.ndarray:
        """Accumulated time T_i (s) at each site of the sequence."""
        return np.cumsum(self.segment_times(w))[: len(self.route.sequence)]

    def segment_time_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounds on each segment's duration; a segment's K equal steps must not exceed the margin's step."""
        segments, k = len(self.route.sequence) + 1, self.k
        t_hi = np.full(segments, 1e5)
        max_step_s = self.route.options.max_step_s
        if max_step_s is not None:
            t_hi = np.minimum(t_hi, k * max_step_s)
        return np.minimum(np.full(segments, 0.01 * k), t_hi), t_hi

    def result(
        self,
        w: np.ndarray,
        gammas: np.ndarray,
        fallback: np.ndarray,
        notes: Sequence[str],
        base: dict[str, Any],
        stats: SolverStats,
        margin_times_s: np.ndarray | None = None,
    ) -> RouteResult:
        """The solution as a RouteResult that has been through the independent check.

        ``margin_times_s`` (solves × sites) are the arrival times the margins were computed from,
        kept in each arrival so that a reader of the plan can compute the margins again.
        """
        node_t, traj, node_idx = self.sample(w)
        out = assemble_result(self.route, self.k, node_t, traj, node_idx, gammas, fallback, notes, base, stats)
        if margin_times_s is not None and margin_times_s.size:
            read = np.asarray(margin_times_s, dtype=float)
            out = replace(
                out,
                arrivals=tuple(
                    replace(a, margin_times_s=tuple(float(t) for t in read[:, i])) for i, a in enumerate(out.arrivals)
                ),
            )
        options = self.route.options
        findings = check_route(self.route.problem, self.route.vehicle.id, out, rel_tol=options.check_rel_tol)
        if not findings:
            return out
        if self.keeps_violations:
            return replace(
                out,
                reason=f"{out.reason}; the flown path breaks {len(findings)} limit(s) between nodes (see violations)",
                violations=tuple(findings),
            )
        return replace(
            out,
            status=RouteStatus.CHECK_FAILED,
            reason="solution failed the independent check: " + "; ".join(findings),
            total_time_s=math.inf,
        )


def assemble_result(
    route: RouteSpec,
    k: int,
    node_t: np.ndarray,
    traj: Trajectory,
    node_idx: np.ndarray,
    gammas: np.ndarray,
    fallback: np.ndarray,
    notes: Sequence[str],
    base: dict[str, Any],
    stats: SolverStats,
) -> RouteResult:
    """A solved grid as a RouteResult (arrivals, status, reason), before the independent check.

    ``node_idx[j]`` is the sample index of node j in ``traj``; the node ending segment i is (i + 1)·K.
    """
    eps = route.eps_m
    arrival_node = tuple((i + 1) * k for i in range(len(route.sequence)))
    arrivals = []
    for i, site_id in enumerate(route.sequence):
        j = node_idx[arrival_node[i]]
        xy = (float(traj.x_m[j]), float(traj.y_m[j]))
        site = route.sites_xy_m[:, i]
        arrivals.append(
            Arrival(
                site=site_id,
                time_s=float(node_t[arrival_node[i]]),
                margin_m=float(gammas[i]),
                distance_m=float(math.hypot(xy[0] - site[0], xy[1] - site[1])),
                radius_m=float(max(eps - gammas[i], 0.0)),
                nominal_xy_m=xy,
                fallback=bool(fallback[i]),
                fallback_reason=notes[i],
            )
        )
    if fallback.any():
        status = RouteStatus.FALLBACK_USED
        reason = "margin fell back at site(s) " + ", ".join(
            s for s, f in zip(route.sequence, fallback, strict=True) if f
        )
    else:
        status, reason = RouteStatus.OPTIMAL, "locally optimal"
    return RouteResult(
        status,
        reason,
        total_time_s=float(node_t[-1]),
        arrivals=tuple(arrivals),
        trajectory=traj,
        steps=StepGrid(node_t, arrival_node),
        solver=stats,
        **base,
    )


def uniform_node_times(segment_times_s: np.ndarray, k: int) -> np.ndarray:
    """Node times (s) of K equal steps per segment, from 0."""
    return np.concatenate([[0.0], np.cumsum(np.repeat(segment_times_s / k, k))])
