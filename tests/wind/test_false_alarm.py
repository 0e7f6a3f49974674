"""The wind trigger's gust test in the planned wind, drawn as the emulator draws it and read through its sensors.

The live trials' false alarms (docs/wind.md, "False alarms of the gust test") came from yaw noise: a
wind sample's error across the track is V·σ_ψ (0.87 m/s at 50 m/s for 1°), white, and larger than
the template's gusts along its plan's thin axis. The baseline lower bound (the major axis's signal
share times Σ̂) counted it as gusts there; the lag-1 bound does not see white noise at all.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from gcs_planner.model import Disturbance
from gcs_planner.wind import check_wind, estimate_wind, wind_samples
from gcs_planner.wind.samples import InsufficientWindData
from sim.config import WindConfig
from sim.sensors import SensorNoise, Sensors
from sim.wind import GustProcess

# the paper-two-uav-12-sites template's disturbance: its intensity has a thin axis (eigenvalues 1.08, 0.12)
SIGMA_C = ((0.6, 0.48), (0.48, 0.6))
PLANNED = Disturbance((0.0, 0.0), SIGMA_C, (-2.0, -1.5), (2.0, 1.5))
STEP_S, SAMPLE_EVERY = 0.05, 10  # the emulator's physics step; telemetry at 2 Hz of vehicle time


def _window(seed: int, *, seconds: float, airspeed_m_s: float, mean_m_s=(0.0, 0.0), scale: float = 1.0) -> object:
    """Samples of one window: the emulator's gust process, a turning flight, the emulator's sensors."""
    rng = np.random.default_rng(seed)
    sigma = tuple(tuple(scale * x for x in row) for row in SIGMA_C)
    lo = (mean_m_s[0] - 2.0 * math.sqrt(scale), mean_m_s[1] - 1.5 * math.sqrt(scale))
    hi = (mean_m_s[0] + 2.0 * math.sqrt(scale), mean_m_s[1] + 1.5 * math.sqrt(scale))
    gusts = GustProcess(WindConfig(mean_m_s, sigma, lo, hi), STEP_S, rng)
    n = round(seconds / (STEP_S * SAMPLE_EVERY))
    wind = gusts.winds(n * SAMPLE_EVERY)[::SAMPLE_EVERY]
    sensors = Sensors(SensorNoise(), rng)
    t = np.arange(n) * STEP_S * SAMPLE_EVERY
    turn = 0.15 * np.sign(np.sin(2 * math.pi * t / 40.0))  # turns of 0.15 rad/s, left and right
    heading = rng.uniform(0, 2 * math.pi) + np.cumsum(turn) * STEP_S * SAMPLE_EVERY
    rows = [sensors.read(airspeed_m_s=airspeed_m_s, heading_east_ccw_rad=float(h), turn_rate_ccw_rad_s=float(w),
                         roll_rad=0.0, pitch_rad=0.0, gnss=True, flying=True,
                         ground_velocity_en_m_s=(airspeed_m_s * math.cos(h) + wk[0], airspeed_m_s * math.sin(h) + wk[1]))
            for h, w, wk in zip(heading, turn, wind, strict=True)]
    return wind_samples(t, [r.ground_velocity_en_m_s for r in rows], [r.airspeed_m_s for r in rows],
                        [r.yaw_from_north_rad for r in rows])


def _verdicts(gust_lower: str, seeds: range, **kw) -> tuple[int, int]:
    outside = checked = 0
    for s in seeds:
        try:
            est = estimate_wind(_window(s, **kw), confidence=0.95)
        except InsufficientWindData:
            continue
        checked += 1
        outside += check_wind(est, PLANNED, horizon_s=75.0, gust_lower=gust_lower).outside
    return outside, checked


@pytest.mark.parametrize(("gust_lower", "most_outside"), [("lag", 1), ("share", None)])
def test_the_planned_wind_in_turns_at_speed_is_inside_at_the_designed_rate(gust_lower, most_outside):
    # 30 s windows at 50 m/s (9 of 16 support an estimate): β = 0.05 per window allows about 0.5 OUTSIDE;
    # the baseline gave 3 of 9
    outside, checked = _verdicts(gust_lower, range(16), seconds=30.0, airspeed_m_s=50.0)
    assert checked >= 6
    if most_outside is not None:
        assert outside <= most_outside, f"{outside} of {checked} planned-wind windows OUTSIDE"
    else:
        assert outside >= 2, "the baseline was expected to read the yaw noise as gusts"


def test_a_shifted_mean_is_still_found():
    outside, checked = _verdicts("lag", range(4), seconds=30.0, airspeed_m_s=50.0, mean_m_s=(3.0, -2.0))
    assert checked >= 2 and outside == checked
