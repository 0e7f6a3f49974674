"""Vehicle, wind and origin settings read from a scenario file (pyyaml), without the planner.

Only the fields the vehicles need are read: ``origin``, ``disturbance`` (written out; a preset name
needs the planner's table, so ``gcs-plan emulate`` resolves it and passes the dict) and ``fleet``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from sim.config import Origin, VehicleConfig, WindConfig
from sim.errors import EmulatorConfigError


@dataclass(frozen=True)
class EmulatorSetup:
    origin: Origin
    wind: WindConfig
    vehicles: tuple[VehicleConfig, ...]


def _get(data: Mapping[str, Any], key: str, where: str) -> Any:
    if not isinstance(data, Mapping):
        raise EmulatorConfigError(f"{where} must be a mapping, got {type(data).__name__}")
    if key not in data:
        raise EmulatorConfigError(f"{where}.{key} is missing")
    return data[key]


def _num(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise EmulatorConfigError(f"{where} must be a number, got {value!r}")
    return float(value)


def _interval(value: Any, where: str) -> tuple[float, float]:
    if isinstance(value, Mapping) and {"min", "max"} <= set(value):
        value = [value["min"], value["max"]]
    if not isinstance(value, list | tuple) or len(value) != 2:
        raise EmulatorConfigError(f"{where} must be [min, max], got {value!r}")
    return _num(value[0], f"{where}[0]"), _num(value[1], f"{where}[1]")


def wind_from_dict(dist: Any, where: str = "disturbance") -> WindConfig:
    if dist is None:
        return WindConfig.calm()
    if isinstance(dist, str):
        raise EmulatorConfigError(
            f"{where} is the preset name {dist!r}; python -m sim reads only written-out disturbances "
            f"(mean_m_s, covariance_m2_s, support_m_s). Run `gcs-plan emulate`, which resolves presets."
        )
    mean = _interval(dist.get("mean_m_s", [0.0, 0.0]), f"{where}.mean_m_s")
    cov = _get(dist, "covariance_m2_s", where)
    if not isinstance(cov, list | tuple) or len(cov) != 2:
        raise EmulatorConfigError(f"{where}.covariance_m2_s must be a 2x2 matrix, got {cov!r}")
    rows = tuple(_interval(r, f"{where}.covariance_m2_s[{i}]") for i, r in enumerate(cov))
    sup = _get(dist, "support_m_s", where)
    sx = _interval(_get(sup, "x", f"{where}.support_m_s"), f"{where}.support_m_s.x")
    sy = _interval(_get(sup, "y", f"{where}.support_m_s"), f"{where}.support_m_s.y")
    tau = _num(dist.get("correlation_time_s", 0.0), f"{where}.correlation_time_s")
    return WindConfig(
        mean_m_s=mean,
        covariance_m2_s=(rows[0], rows[1]),
        support_lo_m_s=(sx[0], sy[0]),
        support_hi_m_s=(sx[1], sy[1]),
        correlation_time_s=tau,
    )


def vehicle_from_dict(v: Any, index: int) -> VehicleConfig:
    where = f"fleet[{index}]"
    start = v.get("start", {}) if isinstance(v, Mapping) else {}
    try:
        return VehicleConfig(
            id=str(_get(v, "id", where)),
            system_id=int(_get(v, "system_id", where)),
            start_xy_m=(_num(start.get("x_m", 0.0), f"{where}.start.x_m"), _num(start.get("y_m", 0.0), f"{where}.start.y_m")),
            start_speed_m_s=_num(_get(start, "speed_m_s", f"{where}.start"), f"{where}.start.speed_m_s"),
            start_heading_rad=_num(start.get("heading_rad", 0.0), f"{where}.start.heading_rad"),
            airspeed_m_s=_interval(_get(v, "airspeed_m_s", where), f"{where}.airspeed_m_s"),
            tangential_accel_m_s2=_interval(_get(v, "tangential_accel_m_s2", where), f"{where}.tangential_accel_m_s2"),
            turn_rate_rad_s=_interval(_get(v, "turn_rate_rad_s", where), f"{where}.turn_rate_rad_s"),
            cruise_alt_m=_num(v.get("cruise_alt_m", 100.0), f"{where}.cruise_alt_m"),
            autopilot=str(v.get("autopilot", "generic")),  # type: ignore[arg-type]
        )
    except EmulatorConfigError as exc:
        msg = str(exc)
        raise EmulatorConfigError(msg if msg.startswith(where) else f"{where}: {msg}") from None


def setup_from_scenario(data: Any) -> EmulatorSetup:
    """Vehicles, wind and origin from a scenario mapping (as parsed from YAML/JSON)."""
    if not isinstance(data, Mapping):
        raise EmulatorConfigError(f"a scenario must be a mapping of fields, got {type(data).__name__}")
    o = _get(data, "origin", "scenario")
    origin = Origin(
        _num(_get(o, "lat_deg", "origin"), "origin.lat_deg"),
        _num(_get(o, "lon_deg", "origin"), "origin.lon_deg"),
        _num(o.get("alt_m", 0.0), "origin.alt_m"),
    )
    fleet = _get(data, "fleet", "scenario")
    if not isinstance(fleet, list) or not fleet:
        raise EmulatorConfigError("scenario.fleet must be a non-empty list of UAVs")
    vehicles = tuple(vehicle_from_dict(v, i) for i, v in enumerate(fleet))
    return EmulatorSetup(origin, wind_from_dict(data.get("disturbance")), vehicles)


def setup_from_scenario_file(path: str | Path) -> EmulatorSetup:
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise EmulatorConfigError(f"cannot read scenario {p}: {exc.strerror}") from exc
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise EmulatorConfigError(f"scenario {p} is not valid YAML/JSON: {exc}") from exc
    return setup_from_scenario(data)
