"""The CasADi/IPOPT adapter of the lower level: solver options, the per-process solver cache, the
multi-start loop and the one map from IPOPT's return codes to :class:`RouteStatus`.

Every transcription builds its own ``nlpsol`` (its structure is its own business) but solves it
through :func:`solve_from_starts`, so a new transcription inherits the statuses, the time limit and
the start-by-start fallback without copying them.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Hashable, Sequence
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

import numpy as np

from gcs_planner.trajectory.options import TrajectoryOptions
from gcs_planner.trajectory.result import RouteStatus

_K = TypeVar("_K", bound=Hashable)
_V = TypeVar("_V")

# IPOPT's return_status strings, as CasADi reports them, and what they mean for a route
_OK = frozenset({"Solve_Succeeded", "Solved_To_Acceptable_Level"})
_TIME = frozenset({"Maximum_WallTime_Exceeded", "Maximum_CpuTime_Exceeded"})
_INFEASIBLE = frozenset({"Infeasible_Problem_Detected"})

Bounds = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]  # lbx, ubx, lbg, ubg
Guess = Callable[[], np.ndarray]  # an initial guess, made only if the starts before it failed
SolverArgs = Callable[[], dict[str, Any]]


@dataclass(frozen=True)
class SolveOutcome:
    """One stage's solve over its starts: the status, the solution (None unless converged), the cost."""

    status: RouteStatus
    ipopt_status: str  # the converged start's return code, or every start's codes joined by "; "
    w: np.ndarray | None
    iterations: int
    wall_time_s: float
    starts: int


def ipopt_options(options: TrajectoryOptions) -> tuple[tuple[str, Any], ...]:
    """The IPOPT options of ``options`` as a sorted, hashable tuple (part of a solver cache key)."""
    solver_options: dict[str, Any] = {
        # the monotone barrier update stalls in restoration on short turn-limited legs
        "ipopt.mu_strategy": "adaptive",
        "ipopt.tol": options.ipopt_tol,
        "ipopt.max_iter": options.ipopt_max_iter,
    }
    if options.max_wall_time_s is not None:
        solver_options["ipopt.max_wall_time"] = float(options.max_wall_time_s)
    solver_options.update(dict(options.ipopt_options))
    return tuple(sorted(solver_options.items()))


def quiet_options(solver_options: tuple[tuple[str, Any], ...]) -> dict[str, Any]:
    """``nlpsol`` options: IPOPT silent (no banner, no timing table), then the caller's own."""
    opts: dict[str, Any] = {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes"}
    opts.update(dict(solver_options))
    return opts


class SolverCache(Generic[_K, _V]):
    """Compiled solvers by structure, built on first use and kept for the process's life.

    Building an IPOPT solver costs far more than a solve, and process-pool workers plan many routes
    of the same shape; the lock keeps threads of one process from building a shape twice.
    """

    def __init__(self, build: Callable[[_K], _V]):
        self._build = build
        self._built: dict[_K, _V] = {}
        self._lock = threading.Lock()

    def get(self, key: _K) -> _V:
        """The solver for ``key``, built now if this process has not built it yet."""
        with self._lock:
            built = self._built.get(key)
            if built is None:
                built = self._built[key] = self._build(key)
            return built

    def clear(self) -> None:
        """Forget every solver (the next request rebuilds; the benchmark's no-cache baseline)."""
        with self._lock:
            self._built.clear()

    def __len__(self) -> int:
        return len(self._built)


def solver_args(w0: np.ndarray, p: np.ndarray, bounds: Bounds) -> dict[str, Any]:
    """IPOPT's arguments for one start: the guess clipped into the bounds."""
    lbx, ubx, lbg, ubg = bounds
    return {"x0": np.clip(w0, lbx, ubx), "p": p, "lbx": lbx, "ubx": ubx, "lbg": lbg, "ubg": ubg}


def solve_from_starts(solver: Any, starts: Sequence[SolverArgs]) -> SolveOutcome:
    """IPOPT from each start in turn until one converges; IPOPT's return codes mapped to our statuses.

    A time limit ends the loop (the budget is spent); every other failure tries the next start.
    INFEASIBLE only when every start reported local infeasibility, SOLVER_FAILED otherwise.
    """
    statuses: list[str] = []
    iters = 0
    wall = 0.0
    for n, make_args in enumerate(starts, start=1):
        args = make_args()
        t0 = time.perf_counter()
        try:
            sol = solver(**args)
        except RuntimeError as exc:  # CasADi raises on evaluation errors (NaN) in the callbacks
            statuses.append(f"casadi error: {exc}")
            wall += time.perf_counter() - t0
            continue
        wall += time.perf_counter() - t0
        stats = solver.stats()
        iters += int(stats.get("iter_count", 0))
        status = str(stats.get("return_status", "unknown"))
        statuses.append(status)
        if status in _OK:
            return SolveOutcome(RouteStatus.OPTIMAL, status, np.asarray(sol["x"]).ravel(), iters, wall, n)
        if status in _TIME:
            return SolveOutcome(RouteStatus.TIME_LIMIT, status, None, iters, wall, n)
    final = (
        RouteStatus.INFEASIBLE
        if statuses and all(s in _INFEASIBLE for s in statuses)
        else RouteStatus.SOLVER_FAILED
    )
    return SolveOutcome(final, "; ".join(statuses), None, iters, wall, len(statuses))
