"""What every search method shares: solution evaluation at a given K, the budget, progress, history."""

from __future__ import annotations

import math
import statistics
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

from gcs_planner.assignment.constraints import Instance, Routes, assignment_problems, endurance_problems
from gcs_planner.assignment.executor import RouteEvaluator, RouteKey
from gcs_planner.assignment.search import Key
from gcs_planner.assignment.surrogate import RouteEstimator
from gcs_planner.trajectory import RouteResult, TrajectoryOptions


@dataclass(frozen=True)
class ProgressEvent:
    """What a search reports as it goes: progress (0–1), the best makespan (s), solves so far."""

    fraction: float  # 0..1, of the time budget or of the work known
    best_makespan_s: float | None  # best admissible makespan so far (default-K or coarse, see message)
    exact_solves: int  # lower-level solves at the default K so far
    message: str


@dataclass
class Evaluated:
    """A solution evaluated by the lower level at one K: its routes' results and its key."""

    routes: Routes
    results: tuple[RouteResult, ...]
    key: Key  # (violation, makespan, Σ t)
    problems: tuple[str, ...]  # why it is not admissible ([] = admissible)

    @property
    def ok(self) -> bool:
        return not self.problems

    @property
    def makespan_s(self) -> float:
        return self.key[1]


@dataclass
class SearchContext:
    inst: Instance
    evaluator: RouteEvaluator
    estimator: RouteEstimator
    final_options: TrajectoryOptions  # the default-K options the plan is reported at
    coarse_options: TrajectoryOptions
    deadline: float  # time.perf_counter() value
    started: float
    progress: Callable[[ProgressEvent], None] | None = None
    history: list[tuple[float, float]] = field(default_factory=list)  # (wall s, best default-K makespan)
    coarse_history: list[tuple[float, float]] = field(default_factory=list)
    best_exact: float = math.inf
    # the best admissible solution at the coarse K: a cancelled search's plan when none was solved at the default K yet
    best_coarse_solution: Evaluated | None = None
    warm: tuple[tuple[str, ...], ...] | None = None  # routes to start the search from (a replan's)
    final_solutions: int = 3  # solutions the search re-solves at the default K when it ends (0: none)

    @property
    def best_coarse(self) -> float:
        """The best admissible makespan at the coarse K so far (inf before any)."""
        return math.inf if self.best_coarse_solution is None else self.best_coarse_solution.makespan_s

    @property
    def out_of_budget(self) -> bool:
        """Whether the search must stop now to leave its plan in hand by the deadline."""
        return time.perf_counter() >= self.search_deadline

    @property
    def search_deadline(self) -> float:
        """The deadline less :meth:`finish_reserve_s`: when the search itself must stop."""
        return self.deadline - self.finish_reserve_s()

    def finish_reserve_s(self) -> float:
        """Wall seconds kept back from the budget for what follows the search's last check: a batch
        sent just before it, then the default-K re-solve of the best few solutions.

        Estimated from the solves so far: their mean CPU time, scaled by the square of the K ratio (a
        48-site plan's default-K re-solves, K = 12 and refined, took 4.0x its K = 6 solves' mean), for
        the best solution's routes and about two more per other solution, spread over the workers;
        plus the mean wait for a batch. At most a quarter of the budget, so that a short one still searches
        (at 200 sites the plan came 3 s after a 300 s budget without it).
        """
        stats = self.evaluator.stats
        solves = sum(stats.solves.values())
        if solves == 0:
            return 0.0
        finals = 0.0
        if self.final_solutions > 0:
            per_route = stats.task_cpu_s / solves * max(1.0, self.final_options.k / self.coarse_options.k) ** 2
            routes = self.inst.n_vehicles + 2 * (self.final_solutions - 1)
            finals = per_route * math.ceil(routes / (self.evaluator.workers or 1))
        in_flight = stats.wait_s / max(1, len(stats.batches))
        return min(finals + in_flight, 0.25 * (self.deadline - self.started))

    @property
    def exact_solves(self) -> int:
        return self.evaluator.stats.count(self.final_options.k)

    @property
    def coarse_solves(self) -> int:
        return self.evaluator.stats.count(self.coarse_options.k) if self.coarse_options.k != self.final_options.k else 0

    def elapsed_s(self) -> float:
        return time.perf_counter() - self.started

    def report(self, message: str) -> None:
        if self.progress is None:
            return
        span = max(self.deadline - self.started, 1e-9)
        best = self.best_exact if math.isfinite(self.best_exact) else self.best_coarse
        self.progress(
            ProgressEvent(
                fraction=min(1.0, self.elapsed_s() / span),
                best_makespan_s=best if math.isfinite(best) else None,
                exact_solves=self.exact_solves,
                message=message,
            )
        )

    def surrogate(self, m: int, seq: tuple[str, ...]) -> float:
        return self.estimator.estimate(self.inst.vehicle_ids[m], seq)

    def route_key(self, m: int, seq: tuple[str, ...], options: TrajectoryOptions) -> RouteKey:
        return (self.inst.vehicle_ids[m], seq, options)

    def known(self, m: int, seq: tuple[str, ...], options: TrajectoryOptions) -> RouteResult | None:
        return self.evaluator.known(self.route_key(m, seq, options))

    def evaluate(
        self, solutions: Sequence[Routes], options: TrajectoryOptions, *, ahead: Sequence[Routes] = ()
    ) -> list[Evaluated]:
        """Solve every route of ``solutions`` (in parallel, cached) and score each solution.

        ``ahead``: solutions the search may evaluate next, whose routes idle workers may start on
        (:meth:`RouteEvaluator.evaluate`); nothing the search sees depends on them.
        """
        keys = [self.route_key(m, r, options) for routes in solutions for m, r in enumerate(routes)]
        later = [self.route_key(m, r, options) for routes in ahead for m, r in enumerate(routes)]
        self.evaluator.evaluate(keys, ahead=later)
        out = [self.score(routes, options) for routes in solutions]
        self.note(out, options)
        return out

    def note(self, evaluated: Sequence[Evaluated], options: TrajectoryOptions) -> None:
        """Record the best makespans among ``evaluated`` (scored at ``options``) in the histories."""
        now = self.elapsed_s()
        for ev in evaluated:
            if not ev.ok:
                continue
            if options.k == self.final_options.k and options == self.final_options:
                if ev.makespan_s < self.best_exact:
                    self.best_exact = ev.makespan_s
                    self.history.append((now, ev.makespan_s))
            elif ev.makespan_s < self.best_coarse:
                self.best_coarse_solution = ev
                self.coarse_history.append((now, ev.makespan_s))

    def prefetch(self, solutions: Sequence[Routes], options: TrajectoryOptions) -> None:
        """Have the workers start on ``solutions``' routes while this process works on, before the
        :meth:`evaluate` that asks for them (:meth:`RouteEvaluator.prefetch`)."""
        self.evaluator.prefetch([self.route_key(m, r, options) for routes in solutions for m, r in enumerate(routes)])

    def score(self, routes: Routes, options: TrajectoryOptions) -> Evaluated:
        results = tuple(self.evaluator.cache[self.route_key(m, r, options)] for m, r in enumerate(routes))
        problems = list(assignment_problems(self.inst, routes))
        for res in results:
            if not res.ok:
                problems.append(f"{res.vehicle_id} route {list(res.sequence)}: {res.status.value}: {res.reason}")
        times = [r.total_time_s for r in results]
        if all(math.isfinite(t) for t in times):
            problems.extend(endurance_problems(self.inst, times))
            key: Key = (float(len(problems)), max(times, default=0.0), float(sum(times)))
        else:
            key = (float(len(problems)), math.inf, math.inf)
        return Evaluated(routes, results, key, tuple(problems))

    def calibrated(self, options: TrajectoryOptions) -> Callable[[int, tuple[str, ...]], float]:
        """Route time at ``options`` when solved, else the surrogate scaled by the UAV's observed ratio.

        The ratio (lower-level time / surrogate) is the median over the routes of that UAV solved so
        far, which removes the surrogate's bias per vehicle while keeping its ranking.
        """
        ratios: dict[int, list[float]] = {}
        solved = self.evaluator.solved_at(options)
        index = {vid: m for m, vid in enumerate(self.inst.vehicle_ids)}
        for (vid, seq), res in solved.items():
            if res.ok and seq:
                m = index[vid]
                ratios.setdefault(m, []).append(res.total_time_s / max(self.surrogate(m, seq), 1e-9))
        pooled = [x for v in ratios.values() for x in v]
        default = statistics.median(pooled) if pooled else 1.0
        ratio = {m: statistics.median(v) if len(v) >= 3 else default for m, v in ratios.items()}

        ids = self.inst.vehicle_ids

        def cost(m: int, seq: tuple[str, ...]) -> float:
            res = solved.get((ids[m], seq))
            if res is not None:
                return res.total_time_s if res.ok else math.inf
            return self.surrogate(m, seq) * ratio.get(m, default)

        return cost

    def anchored(self, options: TrajectoryOptions, anchor: Routes) -> Callable[[int, tuple[str, ...]], float]:
        """Route time at ``options`` predicted from ``anchor``'s solved routes (a neighbour's cost).

        A neighbour changes one or two routes of ``anchor``; the surrogate's error on a route is
        largely shared with the route it was made from, so an unsolved route of UAV m costs its
        surrogate time scaled by the ratio (solved / surrogate) of ``anchor``'s route of m, where that
        one is solved, else :meth:`calibrated`'s per-UAV ratio. On the 12-site template's descents
        (144 neighbours, docs/assignment.md) the six that solved within 3 % of the incumbent were
        predicted within 5 % this way, against up to 17 % off by the per-UAV ratio.

        Parameters
        ----------
        options : TrajectoryOptions
            The lower level's options whose solves are read (the coarse K while searching).
        anchor : tuple of tuple of str
            The solution the neighbours are made from (its routes solved at ``options``).

        Returns
        -------
        callable
            (UAV index, sequence) → predicted route time (s); ``math.inf`` for a route that failed.
        """
        base = self.calibrated(options)
        local: dict[int, float] = {}
        for m, r in enumerate(anchor):
            res = self.known(m, r, options)
            if r and res is not None and res.ok:
                local[m] = res.total_time_s / max(self.surrogate(m, r), 1e-9)

        solved = self.evaluator.solved_at(options)
        ids = self.inst.vehicle_ids

        def cost(m: int, seq: tuple[str, ...]) -> float:
            res = solved.get((ids[m], seq))
            if res is not None:
                return res.total_time_s if res.ok else math.inf
            ratio = local.get(m)
            if ratio is None or not seq:
                return base(m, seq)
            return self.surrogate(m, seq) * ratio

        return cost


# IPOPT's tolerance of the screening solves: they only rank solutions, which the default-K re-solve
# (at the plan's own tolerance) confirms. 1e-5 against the default 1e-7 cut 16 template routes' K = 6
# CPU by 13 %, their times within 1.1e-8 relative (1e-4: 16 %, 4.9e-6).
COARSE_IPOPT_TOL = 1e-5


def coarse_options_for(final: TrajectoryOptions, coarse_k: int) -> TrajectoryOptions:
    """The screening solves' options: ``final`` at K = ``coarse_k``, unrefined (refinement moves times
    by well under the surrogate's error), at :data:`COARSE_IPOPT_TOL`; ``final`` itself (unrefined)
    where ``coarse_k`` is no coarser."""
    if coarse_k >= final.k:
        return replace(final, refine=False)
    return replace(final, K=coarse_k, refine=False, ipopt_tol=max(final.ipopt_tol, COARSE_IPOPT_TOL))
