"""The live loop's wind hook: the operation asks, the vehicles' recent telemetry answers.

:func:`wind_trigger_source` makes the zero-argument callable an operation's wind trigger polls
(``Callable[[], Disturbance | None]``): it estimates the wind from the longest recent window among
the vehicles and returns the estimate's ambiguity set only when :func:`~gcs_planner.wind.check_wind`
finds the flown wind *outside* the planned set at the estimate's confidence — so that noise never
replans, and a replan is sized by the set the data support, not by a point estimate.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, Protocol

from gcs_planner.model import Disturbance
from gcs_planner.wind.check import WindCheck, check_wind
from gcs_planner.wind.estimate import estimate_wind
from gcs_planner.wind.samples import InsufficientWindData, samples_from_flight_log


class WindLogSource(Protocol):
    """Anything that keeps a vehicle's recent wind telemetry (the link's VehicleMonitor does)."""

    def wind_log(self, window_s: float | None = None) -> dict[str, Any]: ...


def wind_trigger_source(
    sources: Sequence[WindLogSource],
    planned: Callable[[], Disturbance],
    *,
    window_s: float = 120.0,
    confidence: float = 0.95,
    tau_max_s: float | None = None,
    horizon_s: float = 600.0,
    on_check: Callable[[WindCheck], None] | None = None,
) -> Callable[[], Disturbance | None]:
    """A hook returning the estimated ambiguity set when the wind is outside ``planned()``, else None.

    ``planned`` is called each time (the plan's disturbance changes after a replan). Windows that
    cannot support an estimate (too short, no GNSS fix, a vehicle parked) give None; ``on_check``
    sees every verdict with its reason.
    """

    def hook() -> Disturbance | None:
        logs = [s.wind_log(window_s) for s in sources]
        logs = [log for log in logs if log.get("gnss_fix", True) and log.get("telemetry")]
        if not logs:
            return None
        log = max(logs, key=lambda lg: len(lg["telemetry"]))
        try:
            est = estimate_wind(samples_from_flight_log(log), confidence=confidence, tau_max_s=tau_max_s)
        except InsufficientWindData:
            return None
        verdict = check_wind(est, planned(), horizon_s=horizon_s)
        if on_check is not None:
            on_check(verdict)
        return est.disturbance() if verdict.outside else None

    return hook
