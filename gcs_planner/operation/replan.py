"""The replanner: what is left of an operation, from each UAV's current state, planned again.

A replan is the ordinary bi-level planner on a *residual* problem:

- the sites still open (never released, or released farther than ε), minus cancelled ones, plus added ones;
- each UAV that can still fly, starting from the state it will be in when its new mission can take
  effect (the point on its current nominal trajectory one expected upload latency ahead), with the
  capacity and endurance it has left, ending at home (its launch state);
- lost UAVs removed; a UAV that refused its last new mission pinned to the sites it still flies;
- the demand rule V_min counted over what is already delivered (and what will be, before the new
  missions start) plus what the new plan serves;
- the margins restart at the new start under GNSS (a fix resets the navigation error) and carry the
  time already flown since the last fix under dead reckoning (the error keeps growing with it).

An infeasible residual problem is a status: the vehicles keep their missions.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from enum import StrEnum
from typing import Any, Literal

from gcs_planner.assignment import PlannerOptions, build_instance, plan_problem
from gcs_planner.assignment.planner import warm_routes
from gcs_planner.model import Disturbance, Problem, Site, Vehicle, scenario_dict_from_problem
from gcs_planner.plan import Plan
from gcs_planner.trajectory import TrajectoryOptions

Navigation = Literal["gnss", "dead-reckoning"]


@dataclass(frozen=True)
class UavStart:
    """Where a UAV's new route begins: the state it will be in when the new mission takes effect."""

    uav_id: str
    xy_m: tuple[float, float]
    speed_m_s: float
    heading_rad: float  # from east, counter-clockwise
    capacity_left: Mapping[str, int]
    endurance_left_s: float
    deviation_time_s: float = 0.0  # navigation error time already grown (dead reckoning)
    pinned_sequence: tuple[str, ...] | None = None  # a UAV that keeps its own mission


@dataclass(frozen=True)
class ResidualInput:
    """What is left of an operation, as the replanner's input.

    Attributes
    ----------
    problem : Problem
        The operation's current problem: sites as they stand now, the current disturbance.
    starts : Mapping[str, UavStart]
        Each UAV that can still fly, by id, with the state its new mission starts from.
    open_sites : tuple of str
        The sites to plan (a pinned UAV's sites included).
    delivered_demand : float
        Σ λ·V already delivered within ε, or committed to the current missions (value units).
    """

    problem: Problem  # the operation's current problem (sites as they stand now, current disturbance)
    starts: Mapping[str, UavStart]  # UAVs that can still fly, by id
    open_sites: tuple[str, ...]  # sites to plan (pinned UAVs' sites included)
    delivered_demand: float  # Σ λ V already delivered within ε (or committed to the current missions)


class ReplanStatus(StrEnum):
    """How a replan ended: a new plan, none admissible (the missions stand), or nothing left to plan."""

    REPLANNED = "REPLANNED"
    INFEASIBLE = "INFEASIBLE"  # no admissible plan; the vehicles keep their missions
    NOTHING_LEFT = "NOTHING_LEFT"  # no open site: nothing to plan


@dataclass(frozen=True)
class ReplanResult:
    """One replan's outcome.

    Attributes
    ----------
    status : ReplanStatus
        How it ended; ``reason`` says why in words.
    plan : Plan or None
        The new plan of the remaining work (None unless ``REPLANNED``).
    compute_s : float
        Wall time the replan took (s).
    sequences : dict of str to tuple of str
        Each UAV's new site order.
    """

    status: ReplanStatus
    reason: str
    plan: Plan | None
    compute_s: float
    sequences: dict[str, tuple[str, ...]] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {
            "status": self.status.value,
            "reason": self.reason,
            "compute_s": self.compute_s,
            "sequences": {k: list(v) for k, v in self.sequences.items()},
            "makespan_s": None if self.plan is None or not math.isfinite(self.plan.makespan_s) else self.plan.makespan_s,
        }


Mode = Literal["repair", "search"]


@dataclass(frozen=True)
class ReplanOptions:
    """How a replan searches.

    ``mode`` "repair": keep each UAV's remaining order and insert the open sites where they add least
    (one lower-level solve per UAV: fast enough to act on at once), falling back to the search when
    that breaks a constraint; "search": the bi-level search warm-started from the repair, within
    ``budget_s`` (5 s suffices for ≤ 12 sites; its final default-K check may run past it).
    ``executor`` as for plan_problem. ``start_turn_reserve`` / ``turn_reserve``: the fraction of each
    UAV's turn-rate limit its new route leaves to the guidance on its first segment / on all of it
    (:class:`~gcs_planner.trajectory.TrajectoryOptions`; docs/operations.md says why and what it costs).
    """

    budget_s: float = 5.0
    mode: Mode = "repair"
    executor: Any = "inline"
    deterministic: bool = False
    seed: int = 0
    start_turn_reserve: float = 0.2
    turn_reserve: float = 0.0


def deviation_time_s(navigation: Navigation, carried_s: float, flown_s: float) -> float:
    """Navigation error time at a new start: 0 under GNSS (each fix resets it), else all time since the fix."""
    return 0.0 if navigation == "gnss" else carried_s + flown_s


def residual_problem(inp: ResidualInput) -> Problem:
    """The planning problem of what is left (see the module docstring); raises nothing for an empty pool."""
    base = inp.problem
    sites = tuple(base.site(s) for s in inp.open_sites)
    vehicles = []
    for v in base.vehicles:
        st = inp.starts.get(v.id)
        if st is None:
            continue
        home = v.home if v.home is not None else (*v.start_xy_m, v.start_speed_m_s, v.start_heading_rad)
        lo, hi = v.speed_bounds_m_s
        vehicles.append(
            replace(
                v,
                start_xy_m=st.xy_m,
                start_speed_m_s=min(max(st.speed_m_s, lo), hi),
                start_heading_rad=st.heading_rad,
                capacity=tuple(sorted((k, max(0, int(n))) for k, n in st.capacity_left.items())),
                max_duration_s=max(st.endurance_left_s, 1e-3),
                home=home,
                deviation_time_s=st.deviation_time_s,
                # the scenario refuses rates for sites it does not have
                success_rate=tuple((k, r) for k, r in v.success_rate if k in inp.open_sites),
            )
        )
    return Problem(
        name=base.name,
        origin=base.origin,
        sites=sites,
        vehicles=tuple(vehicles),
        disturbance=base.disturbance,
        delta=base.delta,
        terminal=base.terminal,
        required_demand=max(0.0, base.required_demand - inp.delivered_demand),
    )


def replan(
    inp: ResidualInput, warm: Mapping[str, Sequence[str]], options: ReplanOptions = ReplanOptions()
) -> ReplanResult:
    """Plan the residual problem, warm-started from ``warm`` (what is left of the current routes)."""
    t0 = time.perf_counter()
    if not inp.open_sites:
        return ReplanResult(ReplanStatus.NOTHING_LEFT, "no open site left", None, 0.0)
    if not inp.starts:
        return ReplanResult(
            ReplanStatus.INFEASIBLE, f"no UAV left to serve {len(inp.open_sites)} open site(s)", None, 0.0
        )
    problem = residual_problem(inp)
    pinned = {u: tuple(st.pinned_sequence) for u, st in inp.starts.items() if st.pinned_sequence is not None}
    warm_start = {u: tuple(s) for u, s in warm.items() if u in inp.starts}
    base = PlannerOptions(
        deterministic=options.deterministic, budget_s=options.budget_s, executor=options.executor,
        fixed_sequences=pinned, warm_start=warm_start, seed=options.seed,
        trajectory=TrajectoryOptions(start_turn_reserve=options.start_turn_reserve, turn_reserve=options.turn_reserve),
    )
    plan: Plan | None = None
    if options.mode == "repair":
        routes = warm_routes(build_instance(problem, pinned), warm_start)
        if routes is not None:
            fixed = {v.id: r for v, r in zip(problem.vehicles, routes, strict=True)}
            plan = plan_problem(problem, replace(base, fixed_sequences=fixed))
            if plan.ok:
                plan = replace(plan, reason=f"repair of the current routes: {plan.reason}")
    if plan is None or not plan.ok:
        left = max(0.1, options.budget_s - (time.perf_counter() - t0))
        plan = plan_problem(problem, replace(base, budget_s=left))
    compute = time.perf_counter() - t0
    if not plan.ok:
        return ReplanResult(ReplanStatus.INFEASIBLE, plan.reason, plan, compute)
    seqs = {v.vehicle_id: tuple(v.sequence) for v in plan.vehicles}
    return ReplanResult(ReplanStatus.REPLANNED, plan.reason, plan, compute, seqs)


def with_sites(problem: Problem, sites: Sequence[Site]) -> Problem:
    """The same problem over another list of sites (an operator added, cancelled or re-valued some)."""
    return replace(problem, sites=tuple(sites), _site_index={})


def with_disturbance(problem: Problem, disturbance: Disturbance) -> Problem:
    return replace(problem, disturbance=disturbance, _site_index={})


def problem_scenario(problem: Problem) -> dict[str, Any]:
    """A problem as a scenario file (the operation stores its current problem this way)."""
    return scenario_dict_from_problem(problem)


def vehicle_by_id(problem: Problem) -> dict[str, Vehicle]:
    return {v.id: v for v in problem.vehicles}
