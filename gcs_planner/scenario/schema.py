"""The scenario format: what an operator writes, what the REST API takes (pydantic v2).

Field names carry units. Positions are local east/north metres about ``origin``; headings are the
paper's convention (from east, counter-clockwise, radians). Cross-field rules (capacities, demand
reachability, ids) live in :mod:`gcs_planner.scenario.rules` so that every problem is reported at once
with the path of the field to fix.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationInfo, field_validator, model_validator
from pydantic_core import PydanticCustomError

from gcs_planner.autopilots import AutopilotFamily
from gcs_planner.scenario.presets import preset_data
from gcs_planner.scenario.rules import cross_field_problems

# Physical bounds: far beyond any relief UAV, near enough that every number stays meaningful. A site
# at x = 1e308 m passes "finite" and then makes the lower level build and solve a problem of absurd
# scale (minutes and gigabytes for a 5 s budget); a bound on the field refuses it, naming the field.
MAX_OFFSET_M = 500_000.0  # sites and start positions within 500 km of the origin
MAX_AIRSPEED_M_S = 150.0
MAX_ACCEL_M_S2 = 50.0  # about 5 g
MAX_TURN_RATE_RAD_S = 5.0
MAX_HEADING_RAD = 4 * math.pi
MAX_WIND_M_S = 80.0  # mean and support of the disturbance, per axis
MAX_WIND_INTENSITY_M2_S = 10_000.0  # entries of Σc (and of the mean's uncertainty, m²/s²)
MAX_CORRELATION_TIME_S = 3_600.0
MAX_SITE_VALUE = 1e9
MAX_RADIUS_M = 50_000.0
MAX_DURATION_S = 7 * 86_400.0
MAX_ALTITUDE_M = 20_000.0
MAX_CAPACITY = 10_000
MAX_SITES = 2_000
MAX_FLEET = 200

_KINEMATIC_LIMITS = {
    "airspeed_m_s": (MAX_AIRSPEED_M_S, "m/s"),
    "tangential_accel_m_s2": (MAX_ACCEL_M_S2, "m/s²"),
    "turn_rate_rad_s": (MAX_TURN_RATE_RAD_S, "rad/s"),
}

Finite = Annotated[float, Field(allow_inf_nan=False)]
Positive = Annotated[float, Field(gt=0, allow_inf_nan=False)]
Offset = Annotated[float, Field(ge=-MAX_OFFSET_M, le=MAX_OFFSET_M, allow_inf_nan=False)]
WindComponent = Annotated[float, Field(ge=-MAX_WIND_M_S, le=MAX_WIND_M_S, allow_inf_nan=False)]
Intensity = Annotated[float, Field(ge=-MAX_WIND_INTENSITY_M2_S, le=MAX_WIND_INTENSITY_M2_S, allow_inf_nan=False)]
Identifier = Annotated[str, Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.\-]+$")]


def _coerce_id(value: object) -> object:
    # YAML writes site 1 as an int; ids are strings everywhere else (JSON keys, CLI, MAVLink metadata).
    if isinstance(value, bool):
        return value
    if isinstance(value, int):
        return str(value)
    return value


class StrictModel(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True, populate_by_name=True)


class Interval(StrictModel):
    """A closed interval ``[min, max]``; written as a two-element list in files."""

    min: Finite
    max: Finite

    @model_validator(mode="before")
    @classmethod
    def _from_pair(cls, data: object) -> object:
        if isinstance(data, list | tuple):
            if len(data) != 2:
                raise ValueError(f"expected [min, max], got {len(data)} numbers")
            return {"min": data[0], "max": data[1]}
        return data

    @model_validator(mode="after")
    def _ordered(self) -> Interval:
        if self.min >= self.max:
            raise ValueError(f"lower bound {self.min:g} must be below upper bound {self.max:g}")
        return self

    def contains(self, value: float) -> bool:
        return self.min <= value <= self.max

    def within(self, limit: float, unit: str) -> Interval:
        """Itself, if inside [-limit, limit]; else a ValueError saying so (for a field validator)."""
        if self.min < -limit or self.max > limit:
            raise ValueError(f"[{self.min:g}, {self.max:g}] {unit} lies outside the physical bound ±{limit:g} {unit}")
        return self


class Origin(StrictModel):
    """Geodetic origin of the local east/north frame (WGS-84; altitude above mean sea level)."""

    lat_deg: Annotated[float, Field(ge=-90, le=90, allow_inf_nan=False)]
    lon_deg: Annotated[float, Field(ge=-180, le=180, allow_inf_nan=False)]
    alt_m: Annotated[float, Field(ge=-MAX_ALTITUDE_M, le=MAX_ALTITUDE_M, allow_inf_nan=False)] = 0.0


class SiteSpec(StrictModel):
    """A relief site: position in the local frame (m), demand type and value V_n."""

    id: Identifier
    x_m: Offset = Field(description="east of the origin, metres (within 500 km)")
    y_m: Offset = Field(description="north of the origin, metres (within 500 km)")
    type: Identifier = Field(description="demand type, one of the scenario's demand_types")
    value: Annotated[float, Field(ge=0, le=MAX_SITE_VALUE, allow_inf_nan=False)] = Field(
        1.0, description="urgency / demand value V_n"
    )

    _id = field_validator("id", mode="before")(_coerce_id)


class SupportBox(StrictModel):
    """Support set Λ of the disturbance (m/s), a box."""

    x: Interval
    y: Interval

    @field_validator("x", "y")
    @classmethod
    def _physical(cls, value: Interval) -> Interval:
        return value.within(MAX_WIND_M_S, "m/s")


class DisturbanceSpec(StrictModel):
    """Wind disturbance ξ: mean, white-noise intensity Σc, support box Λ (paper eq. 19–21)."""

    mean_m_s: tuple[WindComponent, WindComponent] = (0.0, 0.0)
    covariance_m2_s: tuple[tuple[Intensity, Intensity], tuple[Intensity, Intensity]] = Field(
        description="continuous-time intensity Σc: Cov of the deviation after T seconds is T·Σc (m²)"
    )
    support_m_s: SupportBox
    correlation_time_s: Annotated[float, Field(ge=0, le=MAX_CORRELATION_TIME_S, allow_inf_nan=False)] = Field(
        0.0,
        description="gust correlation time τ: the `correlated` margin, emulation and correlated Monte Carlo (0 = white)",
    )
    mean_uncertainty_m2_s2: tuple[tuple[Intensity, Intensity], tuple[Intensity, Intensity]] = Field(
        ((0.0, 0.0), (0.0, 0.0)),
        description="bound M on (μ_true − mean)(μ_true − mean)ᵀ (m²/s²) when the mean is an estimate; "
        "the `correlated` margin adds T²·M",
    )

    @model_validator(mode="after")
    def _consistent(self) -> DisturbanceSpec:
        (sxx, sxy), (syx, syy) = self.covariance_m2_s
        if not math.isclose(sxy, syx, rel_tol=1e-9, abs_tol=1e-12):
            raise ValueError(f"covariance_m2_s must be symmetric, got off-diagonal {sxy:g} and {syx:g}")
        eig = np.linalg.eigvalsh(np.array(self.covariance_m2_s, dtype=float))
        if eig.min() < -1e-12 * max(1.0, abs(eig.max())):
            raise ValueError(
                f"covariance_m2_s must be positive semi-definite, its eigenvalues are "
                f"{eig[0]:.4g} and {eig[1]:.4g}"
            )
        (mxx, mxy), (myx, myy) = self.mean_uncertainty_m2_s2
        if not math.isclose(mxy, myx, rel_tol=1e-9, abs_tol=1e-12) or mxx < 0 or myy < 0 or mxx * myy < mxy * mxy * (1 - 1e-9):
            raise ValueError(
                f"mean_uncertainty_m2_s2 must be a symmetric positive semi-definite matrix, got {self.mean_uncertainty_m2_s2}"
            )
        mx, my = self.mean_m_s
        if not self.support_m_s.x.contains(mx) or not self.support_m_s.y.contains(my):
            raise ValueError(
                f"mean_m_s ({mx:g}, {my:g}) lies outside the support box "
                f"x∈[{self.support_m_s.x.min:g}, {self.support_m_s.x.max:g}], "
                f"y∈[{self.support_m_s.y.min:g}, {self.support_m_s.y.max:g}]"
            )
        return self


def disturbance_preset(name: str) -> DisturbanceSpec:
    """The paper's disturbance set ``name`` (Tables 4 and 7), validated.

    Parameters
    ----------
    name : str
        ``paper-table4/1`` … ``paper-table7/12`` (:func:`~gcs_planner.scenario.presets.preset_names`).

    Raises
    ------
    ScenarioError
        Unknown name; the message lists the known ones.
    """
    return DisturbanceSpec.model_validate(preset_data(name))


class StartState(StrictModel):
    x_m: Offset = 0.0
    y_m: Offset = 0.0
    speed_m_s: Annotated[float, Field(gt=0, le=MAX_AIRSPEED_M_S, allow_inf_nan=False)] = Field(
        description="airspeed at the start"
    )
    heading_rad: Annotated[float, Field(ge=-MAX_HEADING_RAD, le=MAX_HEADING_RAD, allow_inf_nan=False)] = Field(
        0.0, description="from east, counter-clockwise (paper convention)"
    )
    deviation_time_s: Annotated[float, Field(ge=0, le=MAX_DURATION_S, allow_inf_nan=False)] = Field(
        0.0,
        description=(
            "time the navigation error has already been accumulating at the start (dead reckoning since the "
            "last position fix, for a start in flight); the margins count on from it"
        ),
    )


class HomeState(StrictModel):
    x_m: Offset = 0.0
    y_m: Offset = 0.0
    speed_m_s: Annotated[float, Field(gt=0, le=MAX_AIRSPEED_M_S, allow_inf_nan=False)] = Field(
        description="airspeed at home (the end state under terminal 'state')"
    )
    heading_rad: Annotated[float, Field(ge=-MAX_HEADING_RAD, le=MAX_HEADING_RAD, allow_inf_nan=False)] = Field(
        0.0, description="from east, counter-clockwise (paper convention)"
    )


class VehicleSpec(StrictModel):
    """A UAV: MAVLink system id, start state, kinematic limits, capacity per demand type, endurance."""

    id: Identifier
    system_id: Annotated[int, Field(ge=1, le=255)] = Field(description="MAVLink system id")
    start: StartState
    home: HomeState | None = Field(
        None, description="where the route ends when the start is a state in flight (a replan); none = the start"
    )
    airspeed_m_s: Interval
    tangential_accel_m_s2: Interval
    turn_rate_rad_s: Interval
    capacity: dict[Identifier, Annotated[int, Field(ge=0, le=MAX_CAPACITY)]] = Field(
        description="how many sites of each demand type this UAV can serve (0 = cannot serve)"
    )
    max_duration_s: Annotated[float, Field(gt=0, le=MAX_DURATION_S, allow_inf_nan=False)] | None = Field(
        None, description="endurance t_max; none = unlimited"
    )
    success_rate: dict[Identifier, Annotated[float, Field(ge=0, le=1, allow_inf_nan=False)]] = Field(
        default_factory=dict, description="per-site service success rate λ_mn; sites not listed use the default"
    )
    success_rate_default: Annotated[float, Field(ge=0, le=1, allow_inf_nan=False)] = 1.0
    cruise_alt_m: Annotated[float, Field(gt=0, le=MAX_ALTITUDE_M, allow_inf_nan=False)] = 100.0
    delivery_radius_m: Annotated[float, Field(gt=0, le=MAX_RADIUS_M, allow_inf_nan=False)] | None = Field(
        None, description="overrides the scenario's ε for this UAV"
    )
    autopilot: AutopilotFamily = "generic"

    _id = field_validator("id", mode="before")(_coerce_id)

    @field_validator("airspeed_m_s", "tangential_accel_m_s2", "turn_rate_rad_s")
    @classmethod
    def _physical(cls, value: Interval, info: ValidationInfo) -> Interval:
        limit, unit = _KINEMATIC_LIMITS[str(info.field_name)]
        return value.within(limit, unit)

    @field_validator("success_rate", mode="before")
    @classmethod
    def _site_keys(cls, value: object) -> object:
        if isinstance(value, dict):
            return {_coerce_id(k): v for k, v in value.items()}
        return value

    @model_validator(mode="after")
    def _bounds(self) -> VehicleSpec:
        if self.airspeed_m_s.min <= 0:
            raise ValueError(
                f"airspeed_m_s lower bound must be positive (a fixed-wing UAV stalls), got {self.airspeed_m_s.min:g}"
            )
        a = self.tangential_accel_m_s2
        if not (a.min < 0 < a.max):
            raise ValueError(
                f"tangential_accel_m_s2 must allow both braking and accelerating (min < 0 < max), "
                f"got [{a.min:g}, {a.max:g}]"
            )
        w = self.turn_rate_rad_s
        if not (w.min < 0 < w.max):
            raise ValueError(f"turn_rate_rad_s must allow turning both ways (min < 0 < max), got [{w.min:g}, {w.max:g}]")
        if not self.airspeed_m_s.contains(self.start.speed_m_s):
            raise ValueError(
                f"start.speed_m_s {self.start.speed_m_s:g} is outside airspeed_m_s "
                f"[{self.airspeed_m_s.min:g}, {self.airspeed_m_s.max:g}]"
            )
        if self.home is not None and not self.airspeed_m_s.contains(self.home.speed_m_s):
            raise ValueError(
                f"home.speed_m_s {self.home.speed_m_s:g} is outside airspeed_m_s "
                f"[{self.airspeed_m_s.min:g}, {self.airspeed_m_s.max:g}]"
            )
        return self


class MinDemand(StrictModel):
    """Minimum demand fulfilment V_min: an absolute value or a fraction of ΣV."""

    value: Annotated[float, Field(ge=0, le=MAX_SITES * MAX_SITE_VALUE, allow_inf_nan=False)] | None = None
    fraction: Annotated[float, Field(ge=0, le=1, allow_inf_nan=False)] | None = None

    @model_validator(mode="after")
    def _one(self) -> MinDemand:
        if (self.value is None) == (self.fraction is None):
            raise ValueError("give exactly one of value or fraction")
        return self


class Scenario(StrictModel):
    """A complete planning problem."""

    name: Identifier
    description: str = Field("", max_length=4000)
    origin: Origin
    delivery_radius_m: Annotated[float, Field(gt=0, le=MAX_RADIUS_M, allow_inf_nan=False)] = Field(
        description="ε: a delivery lands within this distance of the site"
    )
    violation_probability: Annotated[float, Field(gt=0, lt=1, allow_inf_nan=False)] = Field(
        0.1, description="δ: allowed probability of missing a site, for every wind distribution in the set"
    )
    min_demand: MinDemand | None = None
    demand_types: list[Identifier] = Field(min_length=1, max_length=100)
    sites: list[SiteSpec] = Field(min_length=1, max_length=MAX_SITES)
    disturbance: DisturbanceSpec | None = Field(None, description="none = calm (deterministic planning)")
    terminal: Literal["position", "state"] = Field(
        "position", description="return to the start position, or to the whole start state (also its velocity)"
    )
    fleet: list[VehicleSpec] = Field(min_length=1, max_length=MAX_FLEET)

    @model_validator(mode="before")
    @classmethod
    def _presets(cls, data: object) -> object:
        # A disturbance may be named (``paper-table7/8``) instead of written out.
        if isinstance(data, dict) and isinstance(data.get("disturbance"), str):
            data = {**data, "disturbance": disturbance_preset(data["disturbance"]).model_dump()}
        return data

    @model_validator(mode="after")
    def _cross_field(self) -> Scenario:
        problems = cross_field_problems(self)
        if problems:
            # One validator cannot raise several located errors, so the problems travel in ctx and the
            # loader (and the REST error handler) unpack them into one entry per field.
            raise PydanticCustomError(
                "scenario_rules",
                "{summary}",
                {"summary": "; ".join(str(p) for p in problems), "problems": [(p.path, p.message) for p in problems]},
            )
        return self

    def site_value_total(self) -> float:
        return float(sum(s.value for s in self.sites))

    def required_demand(self) -> float:
        """V_min in absolute terms (0 when the scenario sets none)."""
        if self.min_demand is None:
            return 0.0
        if self.min_demand.value is not None:
            return self.min_demand.value
        assert self.min_demand.fraction is not None
        return self.min_demand.fraction * self.site_value_total()
