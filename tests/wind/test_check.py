"""The live loop's wind trigger: is the flown wind outside the set the plan was made for?"""

from __future__ import annotations

import numpy as np
import pytest
from wind_data import MEAN, SIGMA_W, gauss_markov

from gcs_planner.model import Disturbance
from gcs_planner.scenario.schema import DisturbanceSpec
from gcs_planner.wind import WindCheckStatus, WindSamples, check_wind, estimate_wind
from gcs_planner.wind.check import share_outside_support

TAU_S, H_S = 3.0, 0.5


def _planned(mean=MEAN, scale=1.0, tau=TAU_S) -> Disturbance:
    sigma_c = 2.0 * SIGMA_W * TAU_S * scale
    return Disturbance(
        (float(mean[0]), float(mean[1])),
        ((sigma_c[0, 0], sigma_c[0, 1]), (sigma_c[1, 0], sigma_c[1, 1])),
        (float(mean[0]) - 3, float(mean[1]) - 3),
        (float(mean[0]) + 3, float(mean[1]) + 3),
        correlation_time_s=tau,
    )


@pytest.fixture(scope="module")
def estimate():
    x = gauss_markov(1200, H_S, TAU_S, np.random.default_rng(8))
    return estimate_wind(WindSamples(np.arange(1200) * H_S, x))


def test_the_true_set_is_inside(estimate):
    check = check_wind(estimate, _planned())
    assert check.status is WindCheckStatus.INSIDE and not check.outside, check.reason
    assert "inside the planned set" in check.reason


def test_a_mean_shift_is_outside_and_says_so(estimate):
    check = check_wind(estimate, _planned(mean=MEAN + np.array([3.0, -2.0])))
    assert check.outside
    assert "mean wind" in check.reason and "from the planned" in check.reason


def test_stronger_gusts_than_planned_are_outside(estimate):
    check = check_wind(estimate, _planned(scale=0.1))
    assert check.outside and "gusts" in check.reason
    assert check.worst_spread_ratio > 1.0


def test_a_white_plan_of_the_same_intensity_is_inside(estimate):
    # T·Σc ⪰ Σc·(T − τ(1 − e^{−T/τ})) at every T: the white set holds the correlated wind
    assert not check_wind(estimate, _planned(tau=0.0)).outside


def test_samples_outside_the_planned_support(estimate):
    planned = _planned()
    share = share_outside_support(np.array([[100.0, 0.0], [3.0, -2.0]]), planned)
    assert share == 0.5
    assert check_wind(estimate, planned, samples_outside_share=share).outside


def test_the_printed_block_is_a_valid_scenario_disturbance(estimate):
    spec = DisturbanceSpec.model_validate(estimate.disturbance_block())
    assert spec.correlation_time_s == pytest.approx(estimate.correlation_time_hi_s, rel=1e-5)
    assert np.array(spec.mean_uncertainty_m2_s2) == pytest.approx(np.array(estimate.mean_uncertainty_m2_s2), rel=1e-5)


class _Recorded:
    """A vehicle's recorded wind telemetry (the monitor's ``wind_log``), here from a known wind."""

    def __init__(self, mean):
        rng = np.random.default_rng(21)
        wind = gauss_markov(600, 1.0, 2.0, rng, mean=np.asarray(mean))
        psi = np.linspace(0.0, 8.0, 600)
        air = 20.0 * np.stack([np.sin(psi), np.cos(psi)], axis=1)
        self.rows = [{"time_s": float(k), "ground_velocity_en_m_s": list(air[k] + wind[k]), "airspeed_m_s": 20.0,
                      "heading_from_north_rad": float(psi[k])} for k in range(600)]

    def wind_log(self, window_s=None):
        rows = self.rows if window_s is None else [r for r in self.rows if r["time_s"] >= self.rows[-1]["time_s"] - window_s]
        return {"vehicle_id": "uav1", "gnss_fix": True, "telemetry": rows}


def test_the_trigger_hook_answers_only_outside_the_planned_set():
    from gcs_planner.wind import wind_trigger_source

    planned = _planned(tau=2.0)
    verdicts = []
    calm = wind_trigger_source([_Recorded(MEAN)], lambda: planned, window_s=300, on_check=verdicts.append)
    assert calm() is None and verdicts[-1].status is WindCheckStatus.INSIDE
    shifted = wind_trigger_source([_Recorded(MEAN + np.array([4.0, 3.0]))], lambda: planned, window_s=300,
                                  on_check=verdicts.append)
    d = shifted()
    assert d is not None and verdicts[-1].outside and "mean wind" in verdicts[-1].reason
    assert d.mean_m_s == pytest.approx(tuple(MEAN + np.array([4.0, 3.0])), abs=0.2)
    # a window that cannot support an estimate is no answer, not a calm wind
    assert wind_trigger_source([_Recorded(MEAN)], lambda: planned, window_s=5)() is None
