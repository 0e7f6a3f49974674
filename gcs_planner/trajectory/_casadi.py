"""The CasADi/IPOPT adapter of the lower level: solver options, the per-process solver cache, the
multi-start loop and the one map from IPOPT's return codes to :class:`RouteStatus`.

Every transcription builds its own ``nlpsol`` through :func:`build_nlpsol` (its structure is its
own business) and solves it through :func:`solve_from_starts`, so a new transcription inherits the
statuses, the time limit, the stop from outside and the start-by-start fallback without copying them.

A solve in progress can be stopped from its own thread's :func:`stop_solves_when` condition (a
cancel event, a deadline): every compiled solver carries an IPOPT intermediate callback that asks the
condition at each iteration and ends the solve with ``User_Requested_Stop``. IPOPT's own
``max_wall_time`` cannot do this: it is fixed when the solver is compiled (and is part of the solver
cache key), while the time left and the cancel belong to each call.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Hashable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

import casadi as ca
import numpy as np

from gcs_planner.trajectory.options import TrajectoryOptions
from gcs_planner.trajectory.result import RouteStatus

_K = TypeVar("_K", bound=Hashable)
_V = TypeVar("_V")

# IPOPT's return_status strings, as CasADi reports them, and what they mean for a route
_OK = frozenset({"Solve_Succeeded", "Solved_To_Acceptable_Level"})
_TIME = frozenset({"Maximum_WallTime_Exceeded", "Maximum_CpuTime_Exceeded"})
_INFEASIBLE = frozenset({"Infeasible_Problem_Detected"})
# One IPOPT solve at a time in a process. Two threads in one compiled solver (an operation's repair
# beside the search it interrupted, two operations of one service) crash the interpreter with a
# segmentation fault, and a solver's stats() are its last call's; processes (the pool, Dask workers)
# each have their own lock, so parallel planning loses nothing.
_IPOPT_LOCK = threading.Lock()
_STOPPED = "User_Requested_Stop"  # what IPOPT answers when the intermediate callback asks it to stop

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
    # the converged start's multipliers (bounds, constraints), for a later stage's warm start
    lam_x: np.ndarray | None = None
    lam_g: np.ndarray | None = None


@dataclass(frozen=True, eq=False)
class WarmStart:
    """A previous stage's solution and multipliers: a :data:`Guess` (it returns ``w``) that a
    transcription may also hand to IPOPT's warm start (:data:`WARM_START_OPTIONS`)."""

    w: np.ndarray
    lam_x: np.ndarray
    lam_g: np.ndarray

    def __call__(self) -> np.ndarray:
        return self.w


# IPOPT from a converged neighbour's primal-dual point: its multipliers taken as given and the barrier
# started small. A cold start resets μ to 0.1 and pushes the point off its active bounds, so the
# robust stage took 41 iterations (K = 6) / 57 (K = 12) from the nominal solution; warm, 20 / 23, at
# the same optimum within 1e-4 relative (16 random routes of the 12-site template, docs/assignment.md).
WARM_START_OPTIONS: tuple[tuple[str, Any], ...] = (("ipopt.mu_init", 1e-4), ("ipopt.warm_start_init_point", "yes"))


def warm_options(solver_options: tuple[tuple[str, Any], ...]) -> tuple[tuple[str, Any], ...]:
    """``solver_options`` with :data:`WARM_START_OPTIONS` (the warm solver's part of a cache key)."""
    return tuple(sorted({**dict(solver_options), **dict(WARM_START_OPTIONS)}.items()))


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


StopCondition = Callable[[], str | None]  # why the current solve must stop now, or None to go on

_STOP = threading.local()  # .condition: this thread's StopCondition; .reason: why it last stopped


@contextmanager
def stop_solves_when(condition: StopCondition | None) -> Iterator[None]:
    """Within the block, every IPOPT solve of this thread stops at the iteration ``condition`` gives a reason.

    The solve then ends as a TIME_LIMIT outcome whose ``ipopt_status`` carries that reason, and no
    further start is tried. Solves in other threads (and other processes) are not affected.
    """
    previous = getattr(_STOP, "condition", None)
    _STOP.condition = condition
    try:
        yield
    finally:
        _STOP.condition = previous


def stop_requested() -> str | None:
    """Why this thread's solves must stop now (its :func:`stop_solves_when` condition), or None.

    Long work between IPOPT iterations (building an initial guess) asks this too, so a stop is not
    held up by it.
    """
    condition = getattr(_STOP, "condition", None)
    why = condition() if condition is not None else None
    if why is not None:
        _STOP.reason = why
    return why


def deadline_or_cancel(cancel: threading.Event | None, deadline_perf_s: float | None) -> StopCondition:
    """A :data:`StopCondition`: ``cancel`` set, or ``time.perf_counter()`` past ``deadline_perf_s``."""

    def condition() -> str | None:
        if cancel is not None and cancel.is_set():
            return "cancelled"
        if deadline_perf_s is not None and time.perf_counter() > deadline_perf_s:
            return "the time budget ran out"
        return None

    return condition


class _StopCheck(ca.Callback):  # type: ignore[misc]  # casadi has no type stubs
    """IPOPT's intermediate callback: a nonzero answer ends the solve (``User_Requested_Stop``)."""

    def __init__(self, name: str, n_x: int, n_g: int, n_p: int):
        ca.Callback.__init__(self)
        self._sizes = {"x": n_x, "lam_x": n_x, "g": n_g, "lam_g": n_g, "f": 1, "lam_p": n_p}
        self.construct(name, {})

    def get_n_in(self) -> int:
        return int(ca.nlpsol_n_out())

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return str(ca.nlpsol_out(i))

    def get_name_out(self, i: int) -> str:
        return "stop"

    def get_sparsity_in(self, i: int) -> Any:
        return ca.Sparsity.dense(self._sizes[str(ca.nlpsol_out(i))], 1)

    def eval(self, arg: Any) -> list[int]:
        return [0 if stop_requested() is None else 1]


# the callbacks must outlive their solvers, which hold them only as C++ references
_STOP_CHECKS: list[_StopCheck] = []


def build_nlpsol(name: str, nlp: dict[str, Any], solver_options: tuple[tuple[str, Any], ...]) -> Any:
    """``nlpsol(name, "ipopt", nlp)`` quiet (:func:`quiet_options`) and stoppable (:func:`stop_solves_when`)."""
    sizes = {k: int(nlp[k].numel()) if k in nlp else 0 for k in ("x", "g", "p")}
    check = _StopCheck(f"{name}_stop_{len(_STOP_CHECKS)}", sizes["x"], sizes["g"], sizes["p"])
    _STOP_CHECKS.append(check)
    return ca.nlpsol(name, "ipopt", nlp, {**quiet_options(solver_options), "iteration_callback": check})


def solver_args(w0: np.ndarray, p: np.ndarray, bounds: Bounds) -> dict[str, Any]:
    """IPOPT's arguments for one start: the guess clipped into the bounds."""
    lbx, ubx, lbg, ubg = bounds
    return {"x0": np.clip(w0, lbx, ubx), "p": p, "lbx": lbx, "ubx": ubx, "lbg": lbg, "ubg": ubg}


def solve_from_starts(solver: Any, starts: Sequence[SolverArgs | tuple[Any, SolverArgs]]) -> SolveOutcome:
    """IPOPT from each start in turn until one converges; IPOPT's return codes mapped to our statuses.

    A start is its arguments, or (another compiled solver, its arguments): a warm start runs on a
    solver compiled with :data:`WARM_START_OPTIONS`.

    A time limit or a stop from :func:`stop_solves_when` ends the loop (the budget is spent, or the
    caller gave up); every other failure tries the next start. INFEASIBLE only when every start
    reported local infeasibility, SOLVER_FAILED otherwise.
    """
    statuses: list[str] = []
    iters = 0
    wall = 0.0
    for n, start in enumerate(starts, start=1):
        run, make_args = start if isinstance(start, tuple) else (solver, start)
        args = make_args()
        why = stop_requested()  # asked after the guess: building it may be what took the time
        if why is not None:
            return SolveOutcome(RouteStatus.TIME_LIMIT, f"{_STOPPED} ({why})", None, iters, wall, n - 1)
        with _IPOPT_LOCK:
            t0 = time.perf_counter()  # the solve's own time, not the wait for the lock
            try:
                sol = run(**args)
            except RuntimeError as exc:  # CasADi raises on evaluation errors (NaN) in the callbacks
                statuses.append(f"casadi error: {exc}")
                wall += time.perf_counter() - t0
                continue
            stats = run.stats()
        wall += time.perf_counter() - t0
        iters += int(stats.get("iter_count", 0))
        status = str(stats.get("return_status", "unknown"))
        statuses.append(status)
        if status in _OK:
            return SolveOutcome(
                RouteStatus.OPTIMAL, status, np.asarray(sol["x"]).ravel(), iters, wall, n,
                np.asarray(sol["lam_x"]).ravel(), np.asarray(sol["lam_g"]).ravel(),
            )
        if status in _TIME:
            return SolveOutcome(RouteStatus.TIME_LIMIT, status, None, iters, wall, n)
        if status == _STOPPED:
            why = getattr(_STOP, "reason", "stopped")
            return SolveOutcome(RouteStatus.TIME_LIMIT, f"{status} ({why})", None, iters, wall, n)
    final = (
        RouteStatus.INFEASIBLE
        if statuses and all(s in _INFEASIBLE for s in statuses)
        else RouteStatus.SOLVER_FAILED
    )
    return SolveOutcome(final, "; ".join(statuses), None, iters, wall, len(statuses))
