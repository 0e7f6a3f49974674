"""`gcs-plan demo --wind-estimate`: the per-flight estimate beside the emulator's truth, in the issue's shape."""

from __future__ import annotations

import pytest
from test_cli import _telemetry_log

from gcs_planner.demo import DemoOptions, wind_report
from gcs_planner.errors import InputError
from sim import WindConfig

TRUTH = WindConfig(mean_m_s=(3.0, -2.0), covariance_m2_s=((0.6, 0.1), (0.1, 0.4)), correlation_time_s=3.0)


def test_estimate_and_truth_have_the_shape_the_issue_gives():
    log = _telemetry_log() | {"positions": [{"wind_m_s": [3.0, -2.0]}] * 299}
    short = _telemetry_log(n=40) | {"positions": []}
    out = wind_report({"uav1": log, "uav2": short}, TRUTH)
    assert out["wind_vehicle"] == "uav1"  # the longest window
    assert set(out["wind_estimate"]) == {"mean_m_s", "covariance_m2_s", "tau_s", "samples", "confidence"}
    assert set(out["wind_true"]) == {"mean_m_s", "covariance_m2_s", "tau_s", "samples"}
    assert out["wind_true"] == {"mean_m_s": [3.0, -2.0], "covariance_m2_s": [[0.6, 0.1], [0.1, 0.4]], "tau_s": 3.0, "samples": 299}
    assert out["wind_estimate"]["samples"] == 300 and out["wind_estimate"]["confidence"] == 0.95
    assert out["wind_estimate"]["mean_m_s"] == pytest.approx([3.0, -2.0], abs=0.15)


def test_a_refused_window_says_why():
    out = wind_report({"uav1": _telemetry_log(n=10)}, TRUTH)
    assert "too few wind samples" in out["wind_estimate"]["error"]


def test_dead_reckoning_has_nothing_to_estimate():
    with pytest.raises(InputError, match="wind_estimate needs navigation gnss"):
        DemoOptions(wind_estimate=True, navigation="dead-reckoning")
