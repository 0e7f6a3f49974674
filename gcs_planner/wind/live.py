"""The live loop's wind trigger: the operation asks, its vehicles' recent telemetry answers.

:class:`WindWatch` is the one home of "is the flown wind outside the planned set": each
:meth:`WindWatch.read` estimates the wind from the recent window of the vehicle with the most
telemetry (:meth:`~gcs_planner.link.VehicleMonitor.wind_log`), checks it against the disturbance in force (:func:`~gcs_planner.wind.check_wind`, at the estimate's
confidence) and says whether the trigger fires — only after ``confirm`` OUTSIDE verdicts in a row,
so that one unlucky window among the many a flight gives does not replan. The replan then takes the
estimate's ambiguity set as its disturbance, and the next checks compare against that set: a new
window of the same wind lies inside it (both sets hold the truth at their confidence), so a shifted
wind replans once, not at every poll. docs/wind.md and docs/operations.md say why and what it costs.

:func:`wind_trigger_source` wraps one watch as the zero-argument hook
(``Callable[[], Disturbance | None]``) for callers that only want the set when it fires.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

from gcs_planner.errors import InputError
from gcs_planner.model import Disturbance, disturbance_block
from gcs_planner.wind.check import GUST_LOWER_BOUNDS, WindCheck, check_wind
from gcs_planner.wind.estimate import MIN_SAMPLES, WindEstimate, estimate_wind
from gcs_planner.wind.samples import InsufficientWindData, samples_from_flight_log


class WindLogSource(Protocol):
    """Anything that keeps a vehicle's recent wind telemetry (the link's VehicleMonitor does)."""

    def wind_log(self, window_s: float | None = None) -> dict[str, Any]: ...


@dataclass(frozen=True)
class WindWatchOptions:
    """How an operation learns the wind from its vehicles.

    Attributes
    ----------
    enabled : bool
        Estimate and check at all (False: only the operator's ``set_wind`` changes the wind).
    window_s : float
        The last this many vehicle seconds of each vehicle's telemetry make one estimate. Longer
        windows give tighter sets, shorter ones see a change sooner.
    min_window_s : float
        When the full window is refused (typically: it straddles a change of the wind, which reads
        as a drift whose correlation time no window bounds), the recent half is tried, then its
        half, down to this length; the longest window that supports an estimate is the one used.
    confidence : float
        1 − β of every estimate's ambiguity set, in [0.5, 1).
    check_s : float
        Operation (vehicle) seconds between two checks; a check still running when the next is due
        is not doubled (an estimate of a 60 s window at 2 Hz takes about half a second of compute).
    confirm : int
        OUTSIDE verdicts in a row, on windows at least ``check_s`` apart, before the trigger fires.
    tau_max_s : float or None
        An outside bound on the gusts' correlation time (s); None: the data must bound it.
    gust_lower : str
        The gust test's lower bound (:func:`~gcs_planner.wind.check_wind`): "lag" (default) or
        "share", the baseline that reads sensor noise as gusts (docs/wind.md, "False alarms").
    """

    enabled: bool = True
    window_s: float = 60.0
    min_window_s: float = 15.0
    confidence: float = 0.95
    check_s: float = 5.0
    confirm: int = 2
    tau_max_s: float | None = None
    gust_lower: str = "lag"

    def __post_init__(self) -> None:
        problems = []
        for name in ("window_s", "min_window_s", "check_s"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                problems.append(f"{name} must be a positive number of seconds, got {v!r}")
        if not (isinstance(self.confidence, int | float) and 0.5 <= self.confidence < 1.0):
            problems.append(f"confidence must lie in [0.5, 1), got {self.confidence!r}")
        if not (isinstance(self.confirm, int) and not isinstance(self.confirm, bool) and self.confirm >= 1):
            problems.append(f"confirm must be a whole number >= 1, got {self.confirm!r}")
        t = self.tau_max_s
        if t is not None and not (isinstance(t, int | float) and math.isfinite(t) and t > 0):
            problems.append(f"tau_max_s must be a positive number of seconds, got {t!r}")
        if self.gust_lower not in GUST_LOWER_BOUNDS:
            problems.append(f"gust_lower must be one of {', '.join(GUST_LOWER_BOUNDS)}, got {self.gust_lower!r}")
        if not problems and self.min_window_s > self.window_s:
            problems.append(f"min_window_s ({self.min_window_s:g} s) must not exceed window_s ({self.window_s:g} s)")
        if problems:
            raise InputError("wind options: " + "; ".join(problems))

    @property
    def windows_s(self) -> tuple[float, ...]:
        """The windows tried, longest first: ``window_s`` halved down to ``min_window_s``."""
        out, w = [self.window_s], self.window_s / 2.0
        while w >= self.min_window_s - 1e-9:
            out.append(w)
            w /= 2.0
        return tuple(out)


@dataclass(frozen=True)
class VehicleWind:
    """One vehicle's estimate over the window, or why there is none (``refusal``)."""

    estimate: WindEstimate | None
    refusal: str | None = None

    def to_dict(self) -> dict[str, Any]:
        if self.estimate is None:
            return {"estimate": None, "refusal": self.refusal}
        return {"estimate": self.estimate.summary(), "refusal": None}


@dataclass(frozen=True)
class WindReading:
    """One check: the disturbance it was held against, the vehicles estimated, the verdict.

    ``vehicles`` holds the vehicle checked (``used``) and any tried before it whose window could
    not support an estimate (with the refusal).

    ``check`` is None when no vehicle's window supports an estimate (``reason`` says why);
    ``fire`` says the trigger fires now (``confirm`` OUTSIDE verdicts in a row), ``outside_in_row``
    how many there have been.
    """

    time_s: float
    planned: Disturbance
    vehicles: Mapping[str, VehicleWind]
    check: WindCheck | None
    reason: str
    used: str | None = None  # the vehicle whose estimate was checked
    outside_in_row: int = 0
    fire: bool = False

    @property
    def estimate(self) -> WindEstimate | None:
        return self.check.estimate if self.check is not None else None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: the planned block, the verdict (status, reason, reasons), the estimate used, per vehicle."""
        return {
            "time_s": self.time_s,
            "planned": disturbance_block(self.planned),
            "status": self.check.status.value if self.check is not None else "NO_ESTIMATE",
            "reason": self.reason,
            "check": self.check.to_dict() if self.check is not None else None,
            "vehicle_used": self.used,
            "window_s": self.estimate.duration_s if self.estimate is not None else None,
            "outside_in_row": self.outside_in_row,
            "fired": self.fire,
            "vehicles": {uid: v.to_dict() for uid, v in self.vehicles.items()},
        }


def estimate_from_source(source: WindLogSource, options: WindWatchOptions) -> VehicleWind:
    """One vehicle's estimate over the longest of the options' windows that supports one, or why none does."""
    return estimate_from_log(source.wind_log(options.window_s), options)


def estimate_from_log(log: dict[str, Any], options: WindWatchOptions) -> VehicleWind:
    """:func:`estimate_from_source` on a recorded telemetry log (``VehicleMonitor.wind_log``'s shape)."""
    ests, refusal = window_estimates(log, options)
    return VehicleWind(ests[0]) if ests else VehicleWind(None, refusal)


def window_estimates(log: dict[str, Any], options: WindWatchOptions) -> tuple[list[WindEstimate], str | None]:
    """The estimate of every window of ``options.windows_s`` that supports one (longest first) and the first refusal."""
    refusal: list[str] = []
    return list(_each_window(log, options, refusal)), (refusal[0] if refusal else None)


def _each_window(log: dict[str, Any], options: WindWatchOptions, refusal: list[str]) -> Iterator[WindEstimate]:
    """Estimates of the windows, longest first, made as they are asked for; refusals go to ``refusal``."""
    if not log.get("gnss_fix", True):
        refusal.append("no 3D GNSS fix reported: the ground velocity is not measured")
        return
    rows = log.get("telemetry") or []
    if not rows:
        refusal.append("no wind telemetry recorded yet (position, attitude and airspeed)")
        return
    windows = options.windows_s
    last_n = -1
    for w in windows:
        recent = [r for r in rows if r["time_s"] >= rows[-1]["time_s"] - w]
        if len(recent) == last_n:
            continue  # a log shorter than the window: the same rows again
        last_n = len(recent)
        try:
            yield estimate_wind(samples_from_flight_log({**log, "telemetry": recent}), confidence=options.confidence,
                                tau_max_s=options.tau_max_s)
        except InsufficientWindData as exc:
            refusal.append(f"{w:g} s window: {exc}" if len(windows) > 1 else str(exc))
            if len(recent) < MIN_SAMPLES:
                return  # shorter windows hold fewer still


@dataclass
class WindWatch:
    """The wind trigger's state across checks (see the module docstring).

    ``read`` is safe to call from a worker thread; the caller keeps the readings it wants to show.
    """

    options: WindWatchOptions = field(default_factory=WindWatchOptions)
    _outside_in_row: int = 0
    _last_planned: Disturbance | None = None

    def read(
        self, sources: Mapping[str, WindLogSource], planned: Disturbance, *, time_s: float = math.nan,
        horizon_s: float = 600.0,
    ) -> WindReading:
        """Estimate from the source with the longest recent telemetry, check it against ``planned``.

        The vehicles fly in one wind: checking each would test the same hypothesis several times
        over (more false alarms) and cost one estimate each (about a second apiece), so the vehicle
        with the most recent samples is estimated, and the next ones only when it cannot be. Every
        window of ``options.windows_s`` is checked: the verdict is the first OUTSIDE one, longest
        first, else the longest window's (the best supported). A window straddling a change of
        the wind averages the old wind with the new, and may still hold the old set; its recent
        part does not.
        """
        if planned != self._last_planned:
            self._outside_in_row = 0  # a new set: earlier verdicts were against another one
            self._last_planned = planned
        logs = {uid: src.wind_log(self.options.window_s) for uid, src in sources.items()}
        order = sorted(logs, key=lambda uid: -len(logs[uid].get("telemetry") or []))
        per: dict[str, VehicleWind] = {}
        used: str | None = None
        verdict: WindCheck | None = None
        for uid in order:
            refusal: list[str] = []
            for est in _each_window(logs[uid], self.options, refusal):
                v = check_wind(est, planned, horizon_s=horizon_s, gust_lower=self.options.gust_lower)
                if verdict is None:
                    verdict, used, per[uid] = v, uid, VehicleWind(est)
                if v.outside:
                    verdict = v
                    break  # shorter windows cannot take an OUTSIDE back: spare their compute
            if used is not None:
                break
            per[uid] = VehicleWind(None, refusal[0] if refusal else "no estimate")
        if verdict is None:
            self._outside_in_row = 0
            why = "; ".join(f"{uid}: {v.refusal}" for uid, v in per.items()) or "no vehicle is flying"
            return WindReading(time_s, planned, per, None, f"no wind estimate yet ({why})")
        self._outside_in_row = self._outside_in_row + 1 if verdict.outside else 0
        fire = self._outside_in_row >= self.options.confirm
        if fire:
            self._outside_in_row = 0
        return WindReading(time_s, planned, per, verdict, verdict.reason, used, self._outside_in_row, fire)


    def running_state(self) -> dict[str, Any]:
        """What the next verdict depends on besides the telemetry, JSON-ready (:meth:`restore` takes it back).

        ``outside_in_row``: OUTSIDE verdicts in a row so far; ``planned``: the disturbance block they
        were held against (None before any check).
        """
        planned = self._last_planned
        return {"outside_in_row": self._outside_in_row, "planned": None if planned is None else disturbance_block(planned)}

    def restore(self, state: Mapping[str, Any], planned: Disturbance) -> None:
        """Carry on from a :meth:`running_state`, if its verdicts were held against ``planned`` (else the count restarts).

        So a ground station restarted between two checks gives the verdict it would have given without the restart.
        """
        if state.get("planned") is not None and state["planned"] == disturbance_block(planned):
            self._outside_in_row = int(state.get("outside_in_row", 0))
            self._last_planned = planned


def wind_trigger_source(
    sources: Sequence[WindLogSource],
    planned: Callable[[], Disturbance],
    *,
    window_s: float = 120.0,
    confidence: float = 0.95,
    tau_max_s: float | None = None,
    horizon_s: float = 600.0,
    confirm: int = 1,
    min_window_s: float | None = None,
    on_check: Callable[[WindCheck], None] | None = None,
) -> Callable[[], Disturbance | None]:
    """A hook returning the estimated ambiguity set when the wind is outside ``planned()``, else None.

    ``planned`` is called each time (the plan's disturbance changes after a replan). Windows that
    cannot support an estimate (too short, no GNSS fix, a vehicle parked) give None; ``on_check``
    sees every verdict with its reason; ``min_window_s`` (default: ``window_s``, one window only) as
    in :class:`WindWatchOptions`. A thin caller of :class:`WindWatch`.
    """
    watch = WindWatch(WindWatchOptions(window_s=window_s, confidence=confidence, tau_max_s=tau_max_s, confirm=confirm,
                                       min_window_s=window_s if min_window_s is None else min_window_s))
    named = {f"source {i}": s for i, s in enumerate(sources)}

    def hook() -> Disturbance | None:
        reading = watch.read(named, planned(), horizon_s=horizon_s)
        if reading.check is not None and on_check is not None:
            on_check(reading.check)
        return reading.estimate.disturbance() if reading.fire and reading.estimate is not None else None

    return hook
