"""Options of the lower level (frozen and hashable, so worker processes can key caches on them)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from gcs_planner.margins import max_step_s

TRANSCRIPTIONS = ("unicycle", "paper-flat")
# How the unicycle transcription integrates the position over a step: in closed form, or by RK4
# with substeps (the method before, kept as the baseline)
INTEGRATIONS = ("exact", "rk4")

# Chosen by the K study in docs/trajectory.md: the 5-site robust total time changes by < 0.2 % past it.
DEFAULT_K = 12


@dataclass(frozen=True)
class TrajectoryOptions:
    """How one route is planned.

    ``deterministic`` plans with γ = 0 but keeps the mean wind μ in the nominal dynamics (the paper's
    deterministic baseline). ``refine`` runs the damped time–margin iteration of §4.3 after the
    single pass. ``K`` is the number of control intervals per segment (None: :data:`DEFAULT_K`).
    ``transcription`` picks the NLP: "unicycle" (limits hold everywhere) or "paper-flat" (the paper's
    flat double integrator with node-only limits, kept as a baseline; see :mod:`.flat`).

    ``turn_reserve`` and ``start_turn_reserve`` are fractions r of the vehicle's turn-rate limits the
    plan leaves to the autopilot's guidance, on the whole route and on its first segment (start →
    first site): the plan turns at most (1 − r)·ω. A guidance that joins the path with a heading
    error cannot take it back while the path already turns at the full limit (docs/trajectory.md,
    "Turn-rate reserve"); the replanner sets ``start_turn_reserve`` for routes that start in flight.
    0 is the paper's model (the limit itself).
    """

    deterministic: bool = False
    refine: bool = False
    K: int | None = None
    margin_method: str = "exact"
    margin_options: tuple[tuple[str, Any], ...] = ()
    # §4.3: damping κ, the cap on the initial margins and the cap kept during the iteration (× ε)
    kappa: float = 0.5
    caps: tuple[float, float] = (0.9, 0.95)
    refine_tol_margin_m: float = 0.1
    refine_tol_time_s: float = 0.05
    refine_max_iterations: int = 10
    # the unicycle's position over a step: "exact" (closed form) or "rk4" (the baseline)
    integration: str = "exact"
    # with integration "rk4": Runge–Kutta substeps per control interval (None: enough that no substep
    # turns more than ~0.2 rad at the turn-rate limit on the initial guess's grid)
    rk4_substeps: int | None = None
    sample_dt_s: float = 0.5  # spacing of the dense trajectory samples (nodes are always included)
    ipopt_tol: float = 1e-7
    ipopt_max_iter: int = 600
    ipopt_options: tuple[tuple[str, Any], ...] = ()
    # a later stage starts IPOPT from the previous stage's multipliers too (False: primal point only,
    # the baseline; about half the robust stage's iterations, docs/assignment.md)
    warm_multipliers: bool = True
    max_wall_time_s: float | None = None
    check_rel_tol: float = 0.01
    transcription: str = "unicycle"
    turn_reserve: float = 0.0
    start_turn_reserve: float = 0.0

    def turn_rate_bounds_rad_s(self, bounds: tuple[float, float], segment: int) -> tuple[float, float]:
        """The turn-rate bounds (rad/s) the plan may use on ``segment`` (0: start → first site)."""
        keep = 1.0 - max(self.turn_reserve, self.start_turn_reserve if segment == 0 else 0.0)
        return bounds[0] * keep, bounds[1] * keep

    @property
    def k(self) -> int:
        return DEFAULT_K if self.K is None else int(self.K)

    @property
    def max_step_s(self) -> float | None:
        """The longest control interval (s) the margin method is valid for (None: any length).

        The method's registry entry says (:func:`gcs_planner.margins.max_step_s`); e.g. the
        ``independent`` margin is proved only for steps of at most its ``step_s``, so a robust route
        planned with it keeps every step that short. A deterministic route has no margin to protect.
        """
        if self.deterministic:
            return None
        return max_step_s(self.margin_method, dict(self.margin_options))

    def to_dict(self) -> dict[str, Any]:
        return {
            "deterministic": self.deterministic,
            "refine": self.refine,
            "K": self.k,
            "margin_method": self.margin_method,
            "kappa": self.kappa,
            "caps": list(self.caps),
            "transcription": self.transcription,
            "integration": self.integration,
            "turn_reserve": self.turn_reserve,
            "start_turn_reserve": self.start_turn_reserve,
        }
