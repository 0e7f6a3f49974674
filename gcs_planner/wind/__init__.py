"""Wind from flight data: samples from telemetry, a Gauss–Markov fit and its confidence set.

``wind_samples(...)`` / ``samples_from_flight_log(log)`` → :class:`WindSamples`;
``estimate_wind(samples, confidence=0.95)`` → :class:`WindEstimate` (``.disturbance()`` is the
ambiguity set for the ``correlated`` margin); ``check_wind(estimate, planned)`` → :class:`WindCheck`
saying whether the flown wind lies outside the set a plan was made for; :class:`WindWatch` is a live
operation's wind trigger over its vehicles' monitors (``wind_trigger_source`` wraps it as a hook).
docs/wind.md derives it.
"""

from gcs_planner.wind.check import WindCheck, WindCheckStatus, check_wind
from gcs_planner.wind.estimate import (
    MIN_EFFECTIVE_SAMPLES,
    MIN_SAMPLES,
    UnboundedCorrelationTime,
    WindEstimate,
    estimate_wind,
)
from gcs_planner.wind.live import (
    VehicleWind,
    WindLogSource,
    WindReading,
    WindWatch,
    WindWatchOptions,
    wind_trigger_source,
)
from gcs_planner.wind.samples import (
    MIN_FLYING_AIRSPEED_M_S,
    InsufficientWindData,
    WindSamples,
    samples_from_flight_log,
    wind_samples,
)

__all__ = [
    "MIN_EFFECTIVE_SAMPLES",
    "MIN_FLYING_AIRSPEED_M_S",
    "MIN_SAMPLES",
    "InsufficientWindData",
    "UnboundedCorrelationTime",
    "WindCheck",
    "WindCheckStatus",
    "WindEstimate",
    "VehicleWind",
    "WindLogSource",
    "WindReading",
    "WindSamples",
    "WindWatch",
    "WindWatchOptions",
    "check_wind",
    "estimate_wind",
    "samples_from_flight_log",
    "wind_samples",
    "wind_trigger_source",
]
