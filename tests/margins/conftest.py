"""Problem factories shared by the margin tests."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from gcs_planner import load_scenario, problem_from_scenario
from gcs_planner.model import Disturbance


def paper_set3() -> Disturbance:
    """Table 4 parameter set 3, built by hand: mean (3, 4), box [1, 5] × [2.5, 5.5], ρ = 0.8."""
    return Disturbance((3.0, 4.0), ((0.6, 0.48), (0.48, 0.6)), (1.0, 2.5), (5.0, 5.5))


def _random_disturbance(rng: np.random.Generator) -> Disturbance:
    sx, sy = rng.uniform(0.1, 1.5, size=2)
    rho = rng.uniform(-0.95, 0.95)
    mean = rng.uniform(-5, 5, size=2)
    lo = mean - rng.uniform(0.1, 3.0, size=2)
    hi = mean + rng.uniform(0.1, 3.0, size=2)
    cov = ((sx * sx, rho * sx * sy), (rho * sx * sy, sy * sy))
    return Disturbance((float(mean[0]), float(mean[1])), cov, (float(lo[0]), float(lo[1])), (float(hi[0]), float(hi[1])))


@pytest.fixture(scope="package")
def set3() -> Disturbance:
    return paper_set3()


@pytest.fixture(scope="package")
def set3_from_template() -> Disturbance:
    sc = load_scenario("paper-single-uav-5-sites", disturbance="paper-table4/3")
    return problem_from_scenario(sc).disturbance


@pytest.fixture(scope="package")
def random_disturbance() -> Callable[[np.random.Generator], Disturbance]:
    """Σc with random scales and correlation, a random box around a random mean."""
    return _random_disturbance
