"""Wind samples from flight telemetry: ground velocity − air velocity (airspeed along the heading).

A fixed-wing vehicle measures its ground velocity (GNSS) and its airspeed along its heading; the
difference is the wind it flies in. Only samples of a flying vehicle say anything about the wind: on
the ground the airspeed is ~0 and the difference reads as calm, so such samples are dropped and a log
with none left is refused. Frames: east/north metres per second; the heading is from north,
clockwise (MAVLink's ATTITUDE.yaw), so the air velocity is V·(sin ψ, cos ψ).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from gcs_planner.errors import InputError

# A fixed-wing UAV below this airspeed is not flying (on the launcher, on the ground, or no pitot).
MIN_FLYING_AIRSPEED_M_S = 3.0


class InsufficientWindData(InputError):
    """Telemetry cannot support a wind estimate: too few samples, NaN fields, a vehicle standing still."""


@dataclass(frozen=True, eq=False)
class WindSamples:
    """Wind measured along a flight: ``wind_en_m_s[k]`` (east, north) at ``time_s[k]``.

    ``dropped_not_flying`` counts the telemetry samples left out because the vehicle was not flying.
    """

    time_s: np.ndarray
    wind_en_m_s: np.ndarray
    source: str = "telemetry"
    dropped_not_flying: int = 0

    def __len__(self) -> int:
        return int(self.time_s.size)

    @property
    def duration_s(self) -> float:
        return float(self.time_s[-1] - self.time_s[0]) if self.time_s.size else 0.0


def _column(values: Any, name: str, n: int | None, width: int = 1) -> np.ndarray:
    try:
        arr = np.asarray(values, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InsufficientWindData(f"{name} must be numbers, got {type(values).__name__}: {exc}") from exc
    shape_ok = arr.ndim == 1 if width == 1 else (arr.ndim == 2 and arr.shape[1] == width)
    if not shape_ok:
        want = "a list of numbers" if width == 1 else f"a list of [{', '.join(['x'] * width)}] rows"
        raise InsufficientWindData(f"{name} must be {want}, got shape {arr.shape}")
    if n is not None and arr.shape[0] != n:
        raise InsufficientWindData(f"{name} has {arr.shape[0]} samples but time_s has {n}")
    return arr


def _refuse_non_finite(arr: np.ndarray, name: str, time_s: np.ndarray) -> None:
    bad = ~np.isfinite(arr) if arr.ndim == 1 else ~np.all(np.isfinite(arr), axis=1)
    if np.any(bad):
        first = int(np.flatnonzero(bad)[0])
        at = f"t = {time_s[first]:g} s" if math.isfinite(time_s[first]) else f"index {first}"
        raise InsufficientWindData(
            f"NaN telemetry: {int(bad.sum())} of {bad.size} samples have a non-finite {name} (first at {at})"
        )


def wind_samples(
    time_s: Sequence[float] | np.ndarray,
    ground_velocity_en_m_s: Sequence[Sequence[float]] | np.ndarray,
    airspeed_m_s: Sequence[float] | np.ndarray,
    heading_from_north_rad: Sequence[float] | np.ndarray,
    *,
    source: str = "telemetry",
    min_airspeed_m_s: float = MIN_FLYING_AIRSPEED_M_S,
) -> WindSamples:
    """Wind samples ξ_k = v_ground,k − V_k·(sin ψ_k, cos ψ_k) from one vehicle's telemetry.

    Parameters
    ----------
    time_s : (n,) sample times, strictly increasing (any epoch).
    ground_velocity_en_m_s : (n, 2) ground velocity, east and north (GLOBAL_POSITION_INT vy, vx).
    airspeed_m_s : (n,) true airspeed (VFR_HUD.airspeed).
    heading_from_north_rad : (n,) heading, clockwise from north (ATTITUDE.yaw).
    min_airspeed_m_s : samples below this airspeed are a vehicle not flying and are dropped.

    Raises
    ------
    InsufficientWindData
        Empty or ragged input, a non-finite field (named, with the first time it happens), time not
        increasing, or no sample at flying airspeed.
    """
    t = _column(time_s, "time_s", None)
    n = t.size
    if n == 0:
        raise InsufficientWindData("no telemetry samples: the flight log holds no positions with airspeed and heading")
    vg = _column(ground_velocity_en_m_s, "ground_velocity_en_m_s", n, width=2)
    va = _column(airspeed_m_s, "airspeed_m_s", n)
    psi = _column(heading_from_north_rad, "heading_from_north_rad", n)
    for arr, name in ((t, "time_s"), (vg, "ground velocity"), (va, "airspeed"), (psi, "heading")):
        _refuse_non_finite(arr, name, t)
    if n > 1 and np.any(np.diff(t) <= 0):
        k = int(np.flatnonzero(np.diff(t) <= 0)[0])
        raise InsufficientWindData(f"time_s must increase strictly; sample {k + 1} (t = {t[k + 1]:g} s) is not after the one before")
    flying = va >= min_airspeed_m_s
    if not np.any(flying):
        raise InsufficientWindData(
            f"the vehicle is standing still: none of {n} samples has an airspeed of at least "
            f"{min_airspeed_m_s:g} m/s (largest {float(va.max()):.2f} m/s); the wind is ground velocity − "
            "air velocity and needs the vehicle flying"
        )
    air = np.stack([va * np.sin(psi), va * np.cos(psi)], axis=1)
    wind = (vg - air)[flying]
    return WindSamples(
        time_s=t[flying], wind_en_m_s=wind, source=source, dropped_not_flying=int(n - flying.sum())
    )


def samples_from_flight_log(log: dict[str, Any], *, min_airspeed_m_s: float = MIN_FLYING_AIRSPEED_M_S) -> WindSamples:
    """Wind samples from a flight log: the emulator's (``positions``) or a recorded telemetry log (``telemetry``).

    A ``telemetry`` log has rows ``{"time_s", "ground_velocity_en_m_s": [e, n], "airspeed_m_s",
    "heading_from_north_rad"}`` (what ``gcs-plan wind estimate --from … --save`` writes). An emulator
    log's ``positions`` rows carry what the vehicle *believed* (its navigation solution: the same a
    ground station is told) with the airspeed and the paper-convention heading (from east,
    counter-clockwise); the ground velocity is the believed track differenced between rows. The
    rows' true ``wind_m_s`` is never read here (it is the truth an estimate is held against).
    """
    if not isinstance(log, dict):
        raise InsufficientWindData(f"a flight log must be a JSON object, got {type(log).__name__}")
    vid = str(log.get("vehicle_id", "vehicle"))
    if isinstance(log.get("telemetry"), list):
        rows = log["telemetry"]
        try:
            return wind_samples(
                [r["time_s"] for r in rows],
                [r["ground_velocity_en_m_s"] for r in rows],
                [r["airspeed_m_s"] for r in rows],
                [r["heading_from_north_rad"] for r in rows],
                source=f"telemetry log of {vid}",
                min_airspeed_m_s=min_airspeed_m_s,
            )
        except (KeyError, TypeError) as exc:
            raise InsufficientWindData(f"telemetry rows need time_s, ground_velocity_en_m_s, airspeed_m_s, heading_from_north_rad: missing {exc}") from None
    rows = log.get("positions")
    if not isinstance(rows, list):
        raise InsufficientWindData("the flight log has neither 'telemetry' nor 'positions' rows")
    if len(rows) < 2:
        raise InsufficientWindData(f"the flight log of {vid} has {len(rows)} position rows; a wind estimate needs many more")
    try:
        t = np.array([r["time_s"] for r in rows], dtype=float)
        xy = np.array([r["believed_xy_m"] for r in rows], dtype=float)
        va = np.array([r["airspeed_m_s"] for r in rows], dtype=float)
        heading_east_ccw = np.array([r["heading_rad"] for r in rows], dtype=float)
    except (KeyError, TypeError, ValueError) as exc:
        raise InsufficientWindData(f"position rows need time_s, believed_xy_m, airspeed_m_s, heading_rad: {exc}") from None
    # Central rows: the velocity over [t_k, t_{k+1}] is attributed to its midpoint, with the mean of
    # the airspeed and heading at its ends (headings averaged as unit vectors: they wrap).
    dt = np.diff(t)
    with np.errstate(divide="ignore", invalid="ignore"):
        vg = np.diff(xy, axis=0) / dt[:, None]
    mid_t = 0.5 * (t[1:] + t[:-1])
    mid_va = 0.5 * (va[1:] + va[:-1])
    c = np.cos(heading_east_ccw[1:]) + np.cos(heading_east_ccw[:-1])
    s = np.sin(heading_east_ccw[1:]) + np.sin(heading_east_ccw[:-1])
    heading_from_north = np.pi / 2 - np.arctan2(s, c)
    return wind_samples(mid_t, vg, mid_va, heading_from_north, source=f"flight log of {vid}", min_airspeed_m_s=min_airspeed_m_s)
