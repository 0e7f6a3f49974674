"""The operation's wind trigger over recorded telemetry (no sockets): windows, confirmation, the set in force."""

from __future__ import annotations

import numpy as np
import pytest
from wind_data import MEAN, gauss_markov

from gcs_planner.model import Disturbance
from gcs_planner.wind import WindCheckStatus, WindWatch, WindWatchOptions


def _planned(mean=MEAN) -> Disturbance:
    return Disturbance((float(mean[0]), float(mean[1])), ((0.4, 0.05), (0.05, 0.2)),
                       (float(mean[0]) - 3, float(mean[1]) - 3), (float(mean[0]) + 3, float(mean[1]) + 3),
                       correlation_time_s=2.0)


class _Recorded:
    """A vehicle's recorded wind telemetry (the monitor's ``wind_log``) from a known wind, 1 sample/s."""

    def __init__(self, wind: np.ndarray):
        n = len(wind)
        psi = np.linspace(0.0, 8.0, n)
        air = 20.0 * np.stack([np.sin(psi), np.cos(psi)], axis=1)
        self.rows = [{"time_s": float(k), "ground_velocity_en_m_s": list(air[k] + wind[k]), "airspeed_m_s": 20.0,
                      "heading_from_north_rad": float(psi[k])} for k in range(n)]

    def wind_log(self, window_s=None):
        rows = self.rows if window_s is None else [r for r in self.rows if r["time_s"] >= self.rows[-1]["time_s"] - window_s]
        return {"vehicle_id": "uav1", "gnss_fix": True, "telemetry": rows}


def _gm(n, mean, seed):
    return gauss_markov(n, 1.0, 2.0, np.random.default_rng(seed), mean=np.asarray(mean, dtype=float))


def test_it_fires_only_after_confirm_outside_verdicts_in_a_row():
    src = {"uav1": _Recorded(_gm(300, MEAN + np.array([4.0, 3.0]), 3))}
    watch = WindWatch(WindWatchOptions(window_s=300, confirm=2))
    first = watch.read(src, _planned())
    assert first.check is not None and first.check.outside and not first.fire and first.outside_in_row == 1
    second = watch.read(src, _planned())
    assert second.fire and "mean wind" in second.reason and second.used == "uav1"
    # the estimate's own set is the new disturbance: the same wind is inside it, nothing fires again
    new = second.estimate.disturbance()
    for _ in range(3):
        again = watch.read(src, new)
        assert again.check.status is WindCheckStatus.INSIDE and not again.fire, again.reason


def test_a_new_set_in_force_restarts_the_count():
    src = {"uav1": _Recorded(_gm(300, MEAN + np.array([4.0, 3.0]), 4))}
    watch = WindWatch(WindWatchOptions(window_s=300, confirm=2))
    assert watch.read(src, _planned()).outside_in_row == 1
    other = _planned(mean=MEAN + np.array([-3.0, 0.0]))
    r = watch.read(src, other)
    assert r.check.outside and r.outside_in_row == 1 and not r.fire  # the earlier verdict was against another set


def test_a_window_straddling_a_shift_falls_back_to_its_recent_part():
    # 100 s in the planned wind, then 110 s shifted: the step reads as a drift no 200 s window bounds
    wind = np.concatenate([_gm(100, MEAN, 5), _gm(110, MEAN + np.array([3.0, -2.0]), 6)])
    watch = WindWatch(WindWatchOptions(window_s=200, min_window_s=50, confirm=1))
    r = watch.read({"uav1": _Recorded(wind)}, _planned())
    assert r.fire, r.reason
    assert r.estimate.duration_s <= 101.0  # the 100 s window, after the shift
    assert r.estimate.mean_m_s == pytest.approx(tuple(MEAN + np.array([3.0, -2.0])), abs=0.4)


def test_no_estimate_is_no_verdict_and_says_why():
    short = {"uav1": _Recorded(_gm(12, MEAN, 7))}
    r = WindWatch().read(short, _planned())
    assert r.check is None and not r.fire and "too few wind samples" in r.reason
    assert r.to_dict()["status"] == "NO_ESTIMATE" and r.to_dict()["vehicles"]["uav1"]["refusal"]
    parked = {"uav2": type("P", (), {"wind_log": lambda self, w=None: {"gnss_fix": False, "telemetry": []}})()}
    assert "GNSS" in WindWatch().read(parked, _planned()).reason


@pytest.mark.parametrize(("kw", "field"), [
    ({"window_s": 0}, "window_s"), ({"check_s": float("nan")}, "check_s"), ({"confidence": 1.0}, "confidence"),
    ({"confirm": 0}, "confirm"), ({"tau_max_s": -1}, "tau_max_s"), ({"window_s": 10, "min_window_s": 20}, "min_window_s"),
])
def test_bad_options_are_refused_by_name(kw, field):
    with pytest.raises(ValueError, match=field):
        WindWatchOptions(**kw)


def test_windows_halve_down_to_the_shortest():
    assert WindWatchOptions(window_s=120, min_window_s=15).windows_s == (120, 60, 30, 15)
    assert WindWatchOptions(window_s=20, min_window_s=20).windows_s == (20,)
