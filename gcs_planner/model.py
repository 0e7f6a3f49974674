"""The numerical core's view of a planning problem: frozen dataclasses of plain numbers.

Built once from a validated :class:`~gcs_planner.scenario.Scenario` by :func:`problem_from_scenario`;
nothing below this layer sees pydantic. Conventions: ``xy`` is local east/north metres, headings are
from east counter-clockwise (the paper's), units are in the names.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from gcs_planner.autopilots import AutopilotFamily
from gcs_planner.errors import InputError

if TYPE_CHECKING:
    from gcs_planner.scenario.schema import DisturbanceSpec, Scenario

Terminal = Literal["position", "state"]
Autopilot = AutopilotFamily  # the scenario's autopilot per UAV; what it means: gcs_planner.autopilots


@dataclass(frozen=True)
class Site:
    """A relief site: position (local east/north m), demand type χ_n and value V_n."""

    id: str
    xy_m: tuple[float, float]
    demand_type: str
    value: float


def gauss_markov_time_s(time_s: float, correlation_time_s: float) -> float:
    """T − τ(1 − e^{−T/τ}): the time that, times Σc, gives a Gauss–Markov gust's accumulated covariance.

    A first-order gust of correlation time τ and stationary covariance Σc/(2τ) accumulates over T the
    deviation covariance Σc·(T − τ(1 − e^{−T/τ})); it is T for τ = 0 (white, the paper's T·Σc) and
    tends to T²/(2τ) for τ ≫ T (a gust frozen over the whole interval). Computed without cancellation.
    """
    if time_s <= 0.0:
        return 0.0
    if correlation_time_s <= 0.0:
        return float(time_s)
    x = time_s / correlation_time_s
    if x < 1e-4:
        # τ·(x − 1 + e^{−x}) by its series: the closed form loses every digit to cancellation here.
        return correlation_time_s * x * x * (0.5 - x / 6.0 + x * x / 24.0)
    return correlation_time_s * (x + math.expm1(-x))


_ZERO2 = ((0.0, 0.0), (0.0, 0.0))


@dataclass(frozen=True)
class Disturbance:
    """Wind ξ: mean μ (m/s), white-noise intensity Σc (m²/s), support box [lo, hi] per axis (m/s).

    ``correlation_time_s`` τ: the gusts' Gauss–Markov correlation time (0 = white, the paper's model).
    ``mean_uncertainty_m2_s2`` M: a bound (μ_true − μ)(μ_true − μ)ᵀ ⪯ M on how far the true mean may
    lie from ``mean_m_s`` (zero when the mean is known; an estimate from flight data sets it).
    """

    mean_m_s: tuple[float, float]
    covariance_m2_s: tuple[tuple[float, float], tuple[float, float]]
    support_lo_m_s: tuple[float, float]
    support_hi_m_s: tuple[float, float]
    correlation_time_s: float = 0.0
    mean_uncertainty_m2_s2: tuple[tuple[float, float], tuple[float, float]] = _ZERO2

    @classmethod
    def calm(cls) -> Disturbance:
        return cls((0.0, 0.0), ((0.0, 0.0), (0.0, 0.0)), (0.0, 0.0), (0.0, 0.0))

    @property
    def is_calm(self) -> bool:
        return not np.any(self.sigma) and not np.any(self.mean_uncertainty) and self.mean_m_s == (0.0, 0.0)

    @property
    def mu(self) -> np.ndarray:
        return np.array(self.mean_m_s, dtype=float)

    @property
    def sigma(self) -> np.ndarray:
        return np.array(self.covariance_m2_s, dtype=float)

    @property
    def mean_uncertainty(self) -> np.ndarray:
        return np.array(self.mean_uncertainty_m2_s2, dtype=float)

    def deviation_second_moment_m2(self, time_s: float) -> np.ndarray:
        """Bound on E[ηηᵀ] of the position deviation from the nominal path after ``time_s`` seconds.

        Σc·(T − τ(1 − e^{−T/τ})) for the gusts plus T²·M for a mean that may be off by up to M.
        For τ = 0 and M = 0 it is the paper's T·Σc (eq. 74).
        """
        t = max(float(time_s), 0.0)
        return self.sigma * gauss_markov_time_s(t, self.correlation_time_s) + t * t * self.mean_uncertainty

    @property
    def radius_m_s(self) -> tuple[float, float]:
        """Paper eq. 76: r = max(|ξmin − μ|, |ξmax − μ|) per axis, the deviation's box half-width per second."""
        return tuple(  # type: ignore[return-value]
            max(abs(lo - m), abs(hi - m))
            for lo, hi, m in zip(self.support_lo_m_s, self.support_hi_m_s, self.mean_m_s, strict=True)
        )


@dataclass(frozen=True)
class Vehicle:
    """A UAV: start state (m, m/s, rad from east), limits on airspeed (m/s), tangential acceleration
    (m/s²) and turn rate (rad/s), capacity per demand type, endurance (s), delivery radius ε (m)."""

    id: str
    system_id: int
    start_xy_m: tuple[float, float]
    start_speed_m_s: float
    start_heading_rad: float
    speed_bounds_m_s: tuple[float, float]
    accel_bounds_m_s2: tuple[float, float]
    turn_rate_bounds_rad_s: tuple[float, float]
    capacity: tuple[tuple[str, int], ...]
    max_duration_s: float = math.inf
    success_rate: tuple[tuple[str, float], ...] = ()
    success_rate_default: float = 1.0
    cruise_alt_m: float = 100.0
    delivery_radius_m: float = 50.0
    autopilot: Autopilot = "generic"
    # (x_m, y_m, speed_m_s, heading_rad) the route ends at; None: the start state. A replan in flight
    # starts where the UAV is and still ends at its launch point.
    home: tuple[float, float, float, float] | None = None
    # how long the navigation error has been growing at the start (dead reckoning since the last fix)
    deviation_time_s: float = 0.0

    @property
    def return_xy_m(self) -> tuple[float, float]:
        return self.start_xy_m if self.home is None else (self.home[0], self.home[1])

    @property
    def return_speed_m_s(self) -> float:
        return self.start_speed_m_s if self.home is None else self.home[2]

    @property
    def return_heading_rad(self) -> float:
        return self.start_heading_rad if self.home is None else self.home[3]

    @property
    def start_velocity_m_s(self) -> tuple[float, float]:
        return (
            self.start_speed_m_s * math.cos(self.start_heading_rad),
            self.start_speed_m_s * math.sin(self.start_heading_rad),
        )

    def capacity_for(self, demand_type: str) -> int:
        return dict(self.capacity).get(demand_type, 0)

    def can_serve(self, site: Site) -> bool:
        return self.capacity_for(site.demand_type) > 0

    def success_rate_at(self, site_id: str) -> float:
        return dict(self.success_rate).get(site_id, self.success_rate_default)


@dataclass(frozen=True)
class Problem:
    """Everything the planner needs: sites, fleet, wind, δ, the terminal condition and V_min.

    ``origin`` (lat_deg, lon_deg, alt_m) anchors the local frame; ``terminal`` is "position" (return
    to the start point) or "state" (also the start velocity).
    """

    name: str
    origin: tuple[float, float, float]  # lat_deg, lon_deg, alt_m (AMSL)
    sites: tuple[Site, ...]
    vehicles: tuple[Vehicle, ...]
    disturbance: Disturbance
    delta: float
    terminal: Terminal
    required_demand: float = 0.0
    _site_index: dict[str, Site] = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        self._site_index.update({s.id: s for s in self.sites})

    def site(self, site_id: str) -> Site:
        try:
            return self._site_index[str(site_id)]
        except KeyError:
            raise InputError(f"unknown site {site_id!r}; sites: {', '.join(s.id for s in self.sites)}") from None

    def vehicle(self, vehicle_id: str) -> Vehicle:
        for v in self.vehicles:
            if v.id == str(vehicle_id):
                return v
        raise InputError(f"unknown UAV {vehicle_id!r}; fleet: {', '.join(v.id for v in self.vehicles)}")

    def deterministic(self) -> Problem:
        """The same problem with no disturbance: margins 0, mean wind 0."""
        return replace(self, disturbance=Disturbance.calm(), _site_index={})


def disturbance_from_spec(d: DisturbanceSpec) -> Disturbance:
    """The validated scenario block (:class:`~gcs_planner.scenario.DisturbanceSpec`) as plain numbers."""
    return Disturbance(
        mean_m_s=(float(d.mean_m_s[0]), float(d.mean_m_s[1])),
        covariance_m2_s=(
            (float(d.covariance_m2_s[0][0]), float(d.covariance_m2_s[0][1])),
            (float(d.covariance_m2_s[1][0]), float(d.covariance_m2_s[1][1])),
        ),
        support_lo_m_s=(d.support_m_s.x.min, d.support_m_s.y.min),
        support_hi_m_s=(d.support_m_s.x.max, d.support_m_s.y.max),
        correlation_time_s=d.correlation_time_s,
        mean_uncertainty_m2_s2=(
            (float(d.mean_uncertainty_m2_s2[0][0]), float(d.mean_uncertainty_m2_s2[0][1])),
            (float(d.mean_uncertainty_m2_s2[1][0]), float(d.mean_uncertainty_m2_s2[1][1])),
        ),
    )


def problem_from_scenario(sc: Scenario) -> Problem:
    """The numerical problem of a validated scenario (pydantic stops here).

    Parameters
    ----------
    sc : Scenario
        From :func:`~gcs_planner.scenario.load_scenario` or :func:`~gcs_planner.scenario.parse_scenario`.

    Returns
    -------
    Problem
        Plain numbers in the same units (headings in rad from east); no disturbance means calm, V_min absolute.
    """
    dist = Disturbance.calm() if sc.disturbance is None else disturbance_from_spec(sc.disturbance)
    vehicles = tuple(
        Vehicle(
            id=v.id,
            system_id=v.system_id,
            start_xy_m=(v.start.x_m, v.start.y_m),
            start_speed_m_s=v.start.speed_m_s,
            start_heading_rad=v.start.heading_rad,
            speed_bounds_m_s=(v.airspeed_m_s.min, v.airspeed_m_s.max),
            accel_bounds_m_s2=(v.tangential_accel_m_s2.min, v.tangential_accel_m_s2.max),
            turn_rate_bounds_rad_s=(v.turn_rate_rad_s.min, v.turn_rate_rad_s.max),
            capacity=tuple(sorted(v.capacity.items())),
            max_duration_s=v.max_duration_s if v.max_duration_s is not None else math.inf,
            success_rate=tuple(sorted(v.success_rate.items())),
            success_rate_default=v.success_rate_default,
            cruise_alt_m=v.cruise_alt_m,
            delivery_radius_m=v.delivery_radius_m if v.delivery_radius_m is not None else sc.delivery_radius_m,
            autopilot=v.autopilot,
            home=None if v.home is None else (v.home.x_m, v.home.y_m, v.home.speed_m_s, v.home.heading_rad),
            deviation_time_s=v.start.deviation_time_s,
        )
        for v in sc.fleet
    )
    return Problem(
        name=sc.name,
        origin=(sc.origin.lat_deg, sc.origin.lon_deg, sc.origin.alt_m),
        sites=tuple(Site(s.id, (s.x_m, s.y_m), s.type, s.value) for s in sc.sites),
        vehicles=vehicles,
        disturbance=dist,
        delta=sc.violation_probability,
        terminal=sc.terminal,
        required_demand=sc.required_demand(),
    )


def scenario_dict_from_problem(problem: Problem) -> dict[str, Any]:
    """The scenario file (as a dict) of a problem built without one; the inverse of :func:`problem_from_scenario`.

    A plan keeps its scenario so that it stays self-contained; this writes one for a problem made in
    code. ``parse_scenario(scenario_dict_from_problem(p))`` gives back ``p``'s numbers.
    """
    eps = problem.vehicles[0].delivery_radius_m if problem.vehicles else 50.0
    d = problem.disturbance
    types = sorted({s.demand_type for s in problem.sites} | {k for v in problem.vehicles for k, _ in v.capacity})
    out: dict[str, Any] = {
        "name": problem.name,
        "origin": {"lat_deg": problem.origin[0], "lon_deg": problem.origin[1], "alt_m": problem.origin[2]},
        "delivery_radius_m": eps,
        "violation_probability": problem.delta,
        "demand_types": types,
        "sites": [
            {"id": s.id, "x_m": s.xy_m[0], "y_m": s.xy_m[1], "type": s.demand_type, "value": s.value}
            for s in problem.sites
        ],
        "terminal": problem.terminal,
        "fleet": [
            {
                "id": v.id,
                "system_id": v.system_id,
                "start": {
                    "x_m": v.start_xy_m[0],
                    "y_m": v.start_xy_m[1],
                    "speed_m_s": v.start_speed_m_s,
                    "heading_rad": v.start_heading_rad,
                    "deviation_time_s": v.deviation_time_s,
                },
                "home": None
                if v.home is None
                else {"x_m": v.home[0], "y_m": v.home[1], "speed_m_s": v.home[2], "heading_rad": v.home[3]},
                "airspeed_m_s": list(v.speed_bounds_m_s),
                "tangential_accel_m_s2": list(v.accel_bounds_m_s2),
                "turn_rate_rad_s": list(v.turn_rate_bounds_rad_s),
                "capacity": dict(v.capacity),
                "max_duration_s": None if math.isinf(v.max_duration_s) else v.max_duration_s,
                "success_rate": dict(v.success_rate),
                "success_rate_default": v.success_rate_default,
                "cruise_alt_m": v.cruise_alt_m,
                "delivery_radius_m": v.delivery_radius_m,
                "autopilot": v.autopilot,
            }
            for v in problem.vehicles
        ],
    }
    if problem.required_demand > 0:
        out["min_demand"] = {"value": problem.required_demand}
    if not d.is_calm:
        out["disturbance"] = disturbance_block(d)
    return out


def disturbance_block(d: Disturbance) -> dict[str, Any]:
    """A disturbance as a scenario's ``disturbance`` block (the inverse of :func:`disturbance_from_spec`).

    ``mean_uncertainty_m2_s2`` is written only when it is not zero.
    """
    out: dict[str, Any] = {
        "mean_m_s": list(d.mean_m_s),
        "covariance_m2_s": [list(r) for r in d.covariance_m2_s],
        "support_m_s": {
            "x": [d.support_lo_m_s[0], d.support_hi_m_s[0]],
            "y": [d.support_lo_m_s[1], d.support_hi_m_s[1]],
        },
        "correlation_time_s": d.correlation_time_s,
    }
    if np.any(d.mean_uncertainty):
        out["mean_uncertainty_m2_s2"] = [list(r) for r in d.mean_uncertainty_m2_s2]
    return out
