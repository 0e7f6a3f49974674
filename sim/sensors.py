"""What the vehicle's sensors and its own wind estimator report: truth plus the noise a real one has.

A ground station that estimates the wind from ATTITUDE, VFR_HUD and GLOBAL_POSITION_INT, or that
reads the autopilot's own estimate (ArduPilot WIND #168, PX4 WIND_COV #231), must not be handed the
true wind. Noise levels (1σ, white per reading), as datasheets and SITL defaults put them:

- airspeed (pitot, VFR_HUD.airspeed): 0.3 m/s;
- heading (EKF yaw from magnetometer and GNSS, ATTITUDE.yaw): 1°;
- ground velocity (GNSS Doppler, GLOBAL_POSITION_INT vx/vy): 0.1 m/s per axis;
- roll and pitch (ATTITUDE): 0.5°, about the coordinated-turn bank and climb angle the airframe flies.

The autopilot's wind estimate is its EKF's wind state: here a first-order low-pass (time constant
``wind_filter_s``) of the noisy measured wind, reported with the filter's variance. Under dead
reckoning there is no ground-velocity measurement, so the estimator holds the forecast mean.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SensorNoise:
    """1σ sensor noise of one vehicle (0 everywhere: exact readings)."""

    airspeed_m_s: float = 0.3
    heading_rad: float = math.radians(1.0)
    ground_velocity_m_s: float = 0.1
    roll_rad: float = math.radians(0.5)  # roll and pitch
    wind_filter_s: float = 5.0

    def __post_init__(self) -> None:
        for name in ("airspeed_m_s", "heading_rad", "ground_velocity_m_s", "roll_rad"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"sensor noise {name} must be a finite number >= 0, got {v!r}")
        if not (math.isfinite(self.wind_filter_s) and self.wind_filter_s > 0):
            raise ValueError(f"wind_filter_s must be positive, got {self.wind_filter_s!r}")

    @classmethod
    def exact(cls) -> SensorNoise:
        return cls(0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Reading:
    """One telemetry tick's sensed state (frames: east/north, yaw from north clockwise, MAVLink roll)."""

    airspeed_m_s: float
    yaw_from_north_rad: float
    yawspeed_rad_s: float
    roll_rad: float
    pitch_rad: float
    ground_velocity_en_m_s: tuple[float, float]


class Sensors:
    """Draws readings from the airframe's true state; keeps the autopilot's wind estimate."""

    def __init__(self, noise: SensorNoise, rng: np.random.Generator):
        self.noise = noise
        self._rng = rng
        self._wind: tuple[float, float] | None = None
        self._wind_var_m2_s2 = 0.0
        self._wind_time_s: float | None = None

    def _n(self, sigma: float) -> float:
        return float(self._rng.normal(0.0, sigma)) if sigma > 0 else 0.0

    def read(
        self,
        *,
        airspeed_m_s: float,
        heading_east_ccw_rad: float,
        turn_rate_ccw_rad_s: float,
        roll_rad: float,
        pitch_rad: float,
        ground_velocity_en_m_s: tuple[float, float],
        gnss: bool,
        flying: bool,
    ) -> Reading:
        """A reading of the true state (roll and pitch as the airframe flies them, sim.autopilot.attitude).

        ``ground_velocity_en_m_s`` is what navigation believes (air + μ under dead reckoning), so the
        GNSS velocity noise is added only with GNSS.
        """
        nz = self.noise
        yaw = (math.pi / 2 - heading_east_ccw_rad + self._n(nz.heading_rad) + math.pi) % (2 * math.pi) - math.pi
        if not flying:
            return Reading(max(0.0, self._n(nz.airspeed_m_s)), yaw, 0.0, self._n(nz.roll_rad), self._n(nz.roll_rad), (0.0, 0.0))
        vg = ground_velocity_en_m_s
        if gnss:
            vg = (vg[0] + self._n(nz.ground_velocity_m_s), vg[1] + self._n(nz.ground_velocity_m_s))
        return Reading(
            airspeed_m_s=max(0.0, airspeed_m_s + self._n(nz.airspeed_m_s)),
            yaw_from_north_rad=yaw,
            yawspeed_rad_s=-turn_rate_ccw_rad_s,
            roll_rad=roll_rad + self._n(nz.roll_rad),
            pitch_rad=pitch_rad + self._n(nz.roll_rad),
            ground_velocity_en_m_s=vg,
        )

    def wind_estimate(self, reading: Reading, time_s: float, *, gnss: bool, forecast_m_s: tuple[float, float]) -> tuple[tuple[float, float], float]:
        """The autopilot's wind estimate (east, north m/s) and its variance (m²/s², both axes summed)."""
        if not gnss:
            self._wind, self._wind_time_s = forecast_m_s, time_s
            return forecast_m_s, 0.0
        v, psi = reading.airspeed_m_s, reading.yaw_from_north_rad
        measured = (
            reading.ground_velocity_en_m_s[0] - v * math.sin(psi),
            reading.ground_velocity_en_m_s[1] - v * math.cos(psi),
        )
        nz = self.noise
        meas_var = 2 * nz.ground_velocity_m_s**2 + nz.airspeed_m_s**2 + (v * nz.heading_rad) ** 2
        if self._wind is None or self._wind_time_s is None:
            self._wind, self._wind_var_m2_s2 = measured, meas_var
        else:
            a = 1.0 - math.exp(-max(time_s - self._wind_time_s, 0.0) / nz.wind_filter_s)
            w = self._wind
            self._wind = (w[0] + a * (measured[0] - w[0]), w[1] + a * (measured[1] - w[1]))
            # variance of an exponential average of white readings: a/(2 − a) of one reading's
            self._wind_var_m2_s2 = meas_var * a / (2.0 - a) if a > 0 else self._wind_var_m2_s2
        self._wind_time_s = time_s
        return self._wind, self._wind_var_m2_s2


def ardupilot_wind_fields(wind_en_m_s: tuple[float, float]) -> dict[str, float]:
    """WIND (#168) as ArduPlane fills it: direction the wind comes *from* (deg, −180…180), speed, speed_z.

    ArduPlane's send_wind: ``degrees(atan2f(-wind.y, -wind.x))`` with wind in NED (x north, y east).
    """
    east, north = wind_en_m_s
    return {"direction": math.degrees(math.atan2(-east, -north)), "speed": math.hypot(east, north), "speed_z": 0.0}


def px4_wind_cov_fields(wind_en_m_s: tuple[float, float], variance_m2_s2: float, time_usec: int, alt_amsl_m: float) -> dict[str, float | int]:
    """WIND_COV (#231) as PX4 fills it: wind_x north, wind_y east, var_horiz = var_north + var_east."""
    east, north = wind_en_m_s
    return {
        "time_usec": time_usec,
        "wind_x": north,
        "wind_y": east,
        "wind_z": 0.0,
        "var_horiz": variance_m2_s2,
        "var_vert": 0.0,
        "wind_alt": alt_amsl_m,
        "horiz_accuracy": 0.0,
        "vert_accuracy": 0.0,
    }
