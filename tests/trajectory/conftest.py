"""Problem factories for the lower-level tests: the paper templates and small hand-made problems."""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import pytest

from gcs_planner.model import Disturbance, Problem, Site, Vehicle, problem_from_scenario
from gcs_planner.scenario import load_scenario


def template(name: str) -> Problem:
    return problem_from_scenario(load_scenario(name))


def make_problem(
    sites_xy_m: list[tuple[float, float]],
    *,
    start_heading_rad: float = 0.0,
    start_speed_m_s: float = 10.0,
    speed_bounds_m_s: tuple[float, float] = (10.0, 50.0),
    accel_bounds_m_s2: tuple[float, float] = (-3.0, 3.0),
    turn_rate_bounds_rad_s: tuple[float, float] = (-0.1, 0.1),
    delivery_radius_m: float = 100.0,
    disturbance: Disturbance | None = None,
    terminal: str = "position",
    delta: float = 0.1,
) -> Problem:
    sites = tuple(Site(str(i + 1), xy, "relief", 1.0) for i, xy in enumerate(sites_xy_m))
    veh = Vehicle(
        id="uav1",
        system_id=1,
        start_xy_m=(0.0, 0.0),
        start_speed_m_s=start_speed_m_s,
        start_heading_rad=start_heading_rad,
        speed_bounds_m_s=speed_bounds_m_s,
        accel_bounds_m_s2=accel_bounds_m_s2,
        turn_rate_bounds_rad_s=turn_rate_bounds_rad_s,
        capacity=(("relief", 10),),
        delivery_radius_m=delivery_radius_m,
    )
    return Problem(
        name="test",
        origin=(0.0, 0.0, 0.0),
        sites=sites,
        vehicles=(veh,),
        disturbance=disturbance or Disturbance.calm(),
        delta=delta,
        terminal=terminal,  # type: ignore[arg-type]
    )


def paper_wind() -> Disturbance:
    """Table 4 parameter set 3."""
    return Disturbance((3.0, 4.0), ((0.6, 0.48), (0.48, 0.6)), (1.0, 2.5), (5.0, 5.5))


def with_vehicle(problem: Problem, **changes: object) -> Problem:
    veh = dataclasses.replace(problem.vehicles[0], **changes)  # type: ignore[arg-type]
    return dataclasses.replace(problem, vehicles=(veh, *problem.vehicles[1:]), _site_index={})


@pytest.fixture(scope="package")
def five_sites() -> Problem:
    return template("paper-single-uav-5-sites")


# --import-mode=importlib: tests reach the factories through fixtures, not imports
@pytest.fixture(scope="package")
def fx() -> SimpleNamespace:
    return SimpleNamespace(
        make_problem=make_problem, paper_wind=paper_wind, template=template, with_vehicle=with_vehicle
    )
