"""What the lower level returns: a status, the per-site arrivals and the sampled trajectory.

This is the contract between the lower level, the upper level, the mission builder, Monte Carlo
validation and the REST service; ``to_dict`` is the JSON the CLI and the API print.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

import numpy as np

from gcs_planner.trajectory.options import TrajectoryOptions


class RouteStatus(StrEnum):
    """How a route came out; ``reason`` beside it says why. Only OPTIMAL and FALLBACK_USED are ok."""

    OPTIMAL = "OPTIMAL"  # locally optimal, every margin as required
    FALLBACK_USED = "FALLBACK_USED"  # solved, but at least one site's margin fell back (§4.2): see arrivals
    INFEASIBLE = "INFEASIBLE"  # no trajectory meets the limits and waypoints (reason says which)
    SOLVER_FAILED = "SOLVER_FAILED"  # the NLP solver gave up on every start
    TIME_LIMIT = "TIME_LIMIT"  # stopped by the solver's time limit
    # the solver converged, but the re-flown solution breaks a limit, waypoint or start/end condition
    CHECK_FAILED = "CHECK_FAILED"
    # the solver converged, but a step is longer than the margin method is valid for (its step bound)
    STEP_BOUND_EXCEEDED = "STEP_BOUND_EXCEEDED"

    @property
    def ok(self) -> bool:
        return self in (RouteStatus.OPTIMAL, RouteStatus.FALLBACK_USED)


@dataclass(frozen=True)
class Arrival:
    """The nominal trajectory's state at the end of the segment that serves ``site``."""

    site: str
    time_s: float  # accumulated time T_i at arrival
    margin_m: float  # γ_i used by the robust constraint (0 in deterministic mode)
    distance_m: float  # nominal distance to the site at arrival
    radius_m: float  # ε − γ_i: the margin-adjusted delivery radius the nominal path had to meet
    nominal_xy_m: tuple[float, float]
    fallback: bool = False
    fallback_reason: str = ""
    # The accumulated times (s from the route's start) the margin rule read to give margin_m, one per
    # solve that set it: the stage-1 arrival time T̂_i for the single pass, each refinement solve's
    # arrival time for §4.3 (see RouteResult.margin_basis). Empty on a deterministic route and in
    # files written before they were recorded.
    margin_times_s: tuple[float, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        return {
            "site": self.site,
            "time_s": self.time_s,
            "margin_m": self.margin_m,
            "distance_m": self.distance_m,
            "radius_m": self.radius_m,
            "x_m": self.nominal_xy_m[0],
            "y_m": self.nominal_xy_m[1],
            "fallback": self.fallback,
            "fallback_reason": self.fallback_reason,
            "margin_times_s": list(self.margin_times_s),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Arrival:
        return cls(
            site=str(d["site"]),
            time_s=float(d["time_s"]),
            margin_m=float(d["margin_m"]),
            distance_m=float(d["distance_m"]),
            radius_m=float(d["radius_m"]),
            nominal_xy_m=(float(d["x_m"]), float(d["y_m"])),
            fallback=bool(d.get("fallback", False)),
            fallback_reason=str(d.get("fallback_reason", "")),
            margin_times_s=tuple(float(t) for t in d.get("margin_times_s") or ()),
        )


MARGIN_SCHEMES = ("single-pass", "refine")


@dataclass(frozen=True)
class MarginBasis:
    """How a robust route's margins γ_i were computed, so that a reader can compute them again.

    With each arrival's :attr:`Arrival.margin_times_s` and the scenario (disturbance, δ, the vehicle's
    deviation time at the start), this gives every γ_i and fallback flag
    (:func:`gcs_planner.trajectory.robust.replay_margins`).

    Attributes
    ----------
    scheme : str
        "single-pass" (§4.1–4.2: γ(T̂_i, δ), ε where that reaches ε) or "refine" (§4.3's damped iteration).
    method_options : tuple of (str, value)
        The margin method's options (the method itself is :attr:`RouteResult.margin_method`).
    kappa : float
        §4.3's damping κ (refine only).
    caps : (float, float)
        §4.3's caps on the first and the later margins, as fractions of ε (refine only).
    tol_margin_m : float
        The refinement's margin tolerance (m), which decides which sites were held at the cap.
    tol_time_s, max_iterations : float, int
        The refinement's time tolerance (s) and its most solves: with the rest, what a reader needs
        to repeat the refinement.
    """

    scheme: str = "single-pass"
    method_options: tuple[tuple[str, Any], ...] = ()
    # The refinement's defaults are TrajectoryOptions' own, so a plan file that leaves a field out
    # reads as the options that planned it would have written it.
    kappa: float = TrajectoryOptions.kappa
    caps: tuple[float, float] = TrajectoryOptions.caps
    tol_margin_m: float = TrajectoryOptions.refine_tol_margin_m
    tol_time_s: float = TrajectoryOptions.refine_tol_time_s
    max_iterations: int = TrajectoryOptions.refine_max_iterations

    def to_dict(self) -> dict[str, Any]:
        return {
            "scheme": self.scheme,
            "method_options": dict(self.method_options),
            "kappa": self.kappa,
            "caps": list(self.caps),
            "tol_margin_m": self.tol_margin_m,
            "tol_time_s": self.tol_time_s,
            "max_iterations": self.max_iterations,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> MarginBasis:
        default = cls()
        caps = d.get("caps", default.caps)
        if str(d.get("scheme")) not in MARGIN_SCHEMES or len(caps) != 2:
            raise ValueError(f"margin_basis: scheme must be one of {', '.join(MARGIN_SCHEMES)} with two caps, got {d!r}")
        return cls(
            scheme=str(d["scheme"]),
            method_options=tuple(sorted(dict(d.get("method_options") or {}).items())),
            kappa=float(d.get("kappa", default.kappa)),
            caps=(float(caps[0]), float(caps[1])),
            tol_margin_m=float(d.get("tol_margin_m", default.tol_margin_m)),
            tol_time_s=float(d.get("tol_time_s", default.tol_time_s)),
            max_iterations=int(d.get("max_iterations", default.max_iterations)),
        )


TRAJECTORY_FIELDS = (
    "t_s",
    "x_m",
    "y_m",
    "vx_m_s",
    "vy_m_s",
    "ax_m_s2",
    "ay_m_s2",
    "speed_m_s",
    "tangential_accel_m_s2",
    "turn_rate_rad_s",
)


@dataclass(frozen=True, eq=False)
class Trajectory:
    """The nominal trajectory sampled densely (local east/north metres; airspeed vector, not ground speed)."""

    t_s: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    vx_m_s: np.ndarray  # airspeed vector; ground velocity = airspeed + mean wind μ
    vy_m_s: np.ndarray
    ax_m_s2: np.ndarray
    ay_m_s2: np.ndarray
    speed_m_s: np.ndarray
    tangential_accel_m_s2: np.ndarray
    turn_rate_rad_s: np.ndarray

    def to_dict(self) -> dict[str, list[float]]:
        return {k: np.asarray(getattr(self, k), dtype=float).tolist() for k in TRAJECTORY_FIELDS}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Trajectory:
        return cls(**{k: np.asarray(d[k], dtype=float) for k in TRAJECTORY_FIELDS})


@dataclass(frozen=True, eq=False)
class StepGrid:
    """The transcription's time grid, what Monte Carlo needs to replay the open-loop controls.

    ``node_t_s[k]`` is the time of node k (node 0 = start); ``arrival_node[i]`` is the node at which
    the i-th site of the sequence is reached. Over each interval the deviation from the nominal path
    grows by Δt·(ξ − μ) (paper eq. 70).
    """

    node_t_s: np.ndarray
    arrival_node: tuple[int, ...]

    @property
    def dt_s(self) -> np.ndarray:
        return np.diff(self.node_t_s)

    def to_dict(self) -> dict[str, Any]:
        return {"node_t_s": np.asarray(self.node_t_s, dtype=float).tolist(), "arrival_node": list(self.arrival_node)}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> StepGrid:
        return cls(np.asarray(d["node_t_s"], dtype=float), tuple(int(i) for i in d["arrival_node"]))


@dataclass(frozen=True)
class SolverStats:
    """What planning a route cost, stage by stage (IPOPT iterations, wall time s, starts tried)."""

    stages: tuple[str, ...] = ()  # e.g. ("nominal", "robust", "refine-1")
    iterations: tuple[int, ...] = ()  # IPOPT iterations per stage
    wall_time_s: tuple[float, ...] = ()  # per stage
    starts: int = 1  # initial guesses tried
    segments_k: int = 0  # steps per segment (K)
    detail: str = ""

    def to_dict(self) -> dict[str, Any]:
        return {
            "stages": list(self.stages),
            "iterations": list(self.iterations),
            "wall_time_s": list(self.wall_time_s),
            "total_wall_time_s": float(sum(self.wall_time_s)),
            "starts": self.starts,
            "K": self.segments_k,
            "detail": self.detail,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> SolverStats:
        return cls(
            tuple(d.get("stages", ())),
            tuple(int(i) for i in d.get("iterations", ())),
            tuple(float(x) for x in d.get("wall_time_s", ())),
            int(d.get("starts", 1)),
            int(d.get("K", 0)),
            str(d.get("detail", "")),
        )


@dataclass(frozen=True, eq=False)
class RouteResult:
    """One UAV's planned route: status and reason, arrivals, sampled trajectory, step grid, solver cost.

    Attributes
    ----------
    status : RouteStatus
        OPTIMAL or FALLBACK_USED when flyable (:attr:`ok`); otherwise what went wrong.
    reason : str
        Why, in words a person can act on (the stage, the solver's code, the checker's findings).
    total_time_s : float
        Flight time back to the start (s); ``math.inf`` unless ok.
    arrivals : tuple of Arrival
        Per site in sequence order: time (s), margin γ (m), radius ε − γ (m), nominal distance (m).
    trajectory, steps : Trajectory, StepGrid
        The dense samples (local east/north m, airspeed m/s, …) and the control grid (node times s).
    robust, delta, margin_method, transcription, integration : bool, float, str, str, str
        How it was planned ("none" as margin method when deterministic).
    margin_basis : MarginBasis or None
        The margin rule and its options, so the margins can be computed again (None: deterministic).
    violations : tuple of str
        The independent check's findings kept for the paper-flat baseline (empty otherwise).
    """

    status: RouteStatus
    reason: str
    vehicle_id: str
    sequence: tuple[str, ...]
    total_time_s: float  # math.inf when not ok
    arrivals: tuple[Arrival, ...] = ()
    trajectory: Trajectory | None = None
    steps: StepGrid | None = None
    solver: SolverStats = field(default_factory=SolverStats)
    robust: bool = True
    delta: float = 0.1
    margin_method: str = "exact"
    # "unicycle" (the default) or "paper-flat" (the paper's node-constrained baseline)
    transcription: str = "unicycle"
    # the unicycle's position integration, "exact" or "rk4" (TrajectoryOptions.integration)
    integration: str = "exact"
    # the independent check's findings, kept (not turned into a failure) for the paper-flat baseline
    violations: tuple[str, ...] = ()
    # how the margins were computed (None: deterministic, or a file written before it was recorded)
    margin_basis: MarginBasis | None = None

    @property
    def ok(self) -> bool:
        return self.status.ok

    def to_dict(self, *, include_trajectory: bool = True) -> dict[str, Any]:
        out: dict[str, Any] = {
            "vehicle": self.vehicle_id,
            "status": self.status.value,
            "reason": self.reason,
            "sequence": list(self.sequence),
            "total_time_s": self.total_time_s if self.ok else None,
            "robust": self.robust,
            "delta": self.delta,
            "margin_method": self.margin_method,
            "transcription": self.transcription,
            "integration": self.integration,
            "violations": list(self.violations),
            "margin_basis": None if self.margin_basis is None else self.margin_basis.to_dict(),
            "arrivals": [a.to_dict() for a in self.arrivals],
            "solver": self.solver.to_dict(),
        }
        if include_trajectory:
            out["trajectory"] = None if self.trajectory is None else self.trajectory.to_dict()
            out["steps"] = None if self.steps is None else self.steps.to_dict()
        return out

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> RouteResult:
        total = d.get("total_time_s")
        return cls(
            status=RouteStatus(d["status"]),
            reason=str(d.get("reason", "")),
            vehicle_id=str(d["vehicle"]),
            sequence=tuple(str(s) for s in d["sequence"]),
            total_time_s=float("inf") if total is None else float(total),
            arrivals=tuple(Arrival.from_dict(a) for a in d.get("arrivals", ())),
            trajectory=Trajectory.from_dict(d["trajectory"]) if d.get("trajectory") else None,
            steps=StepGrid.from_dict(d["steps"]) if d.get("steps") else None,
            solver=SolverStats.from_dict(d.get("solver", {})),
            robust=bool(d.get("robust", True)),
            delta=float(d.get("delta", 0.1)),
            margin_method=str(d.get("margin_method", "exact")),
            transcription=str(d.get("transcription", "unicycle")),
            # files written before the closed form was the default were integrated by RK4
            integration=str(d.get("integration", "rk4")),
            violations=tuple(str(v) for v in d.get("violations", ())),
            margin_basis=MarginBasis.from_dict(d["margin_basis"]) if d.get("margin_basis") else None,
        )
