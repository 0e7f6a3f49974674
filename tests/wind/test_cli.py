"""`gcs-plan wind estimate` on a flight log file and on a live emulated vehicle."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner
from wind_data import MEAN, gauss_markov

from gcs_planner.cli import app
from gcs_planner.scenario.schema import DisturbanceSpec
from sim import Rates, VehicleConfig, WindConfig

runner = CliRunner()


def _telemetry_log(n: int = 300, h: float = 1.0, tau: float = 3.0, seed: int = 1) -> dict:
    wind = gauss_markov(n, h, tau, np.random.default_rng(seed))
    psi = np.linspace(0.0, 6.0, n)
    air = 20.0 * np.stack([np.sin(psi), np.cos(psi)], axis=1)
    rows = [
        {"time_s": k * h, "ground_velocity_en_m_s": list(air[k] + wind[k]), "airspeed_m_s": 20.0, "heading_from_north_rad": float(psi[k])}
        for k in range(n)
    ]
    return {"vehicle_id": "uav1", "telemetry": rows}


@pytest.fixture
def log_file(tmp_path):
    path = tmp_path / "flight.json"
    path.write_text(json.dumps(_telemetry_log()))
    return path


def test_yaml_block_is_a_scenario_disturbance_with_n_tau_and_confidence(log_file):
    res = runner.invoke(app, ["wind", "estimate", str(log_file), "--confidence", "0.9"])
    assert res.exit_code == 0, res.output
    head = [line for line in res.stdout.splitlines() if line.startswith("#")]
    assert "n = 300 samples" in head[0] and "τ̂ =" in head[0] and "confidence 90%" in head[0]
    spec = DisturbanceSpec.model_validate(yaml.safe_load(res.stdout)["disturbance"])
    assert spec.mean_m_s == pytest.approx(tuple(MEAN), abs=0.15)
    assert spec.correlation_time_s > 0


def test_json_has_the_block_and_the_estimate(log_file):
    res = runner.invoke(app, ["wind", "estimate", str(log_file), "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert set(out) == {"disturbance", "wind_estimate"}
    est = out["wind_estimate"]
    assert est["samples"] == 300 and est["confidence"] == 0.95
    assert {"mean_m_s", "covariance_m2_s", "tau_s", "samples", "confidence"} <= set(est)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        ([], "give a FLIGHTLOG.json or --from"),
        (["missing.json"], "does not exist"),
        (["LOG", "--from", "udpout:127.0.0.1:1"], "one of the two"),
        (["LOG", "--save", "x.json"], "needs --from"),
        (["LOG", "--confidence", "1.5"], "confidence must lie in"),
    ],
)
def test_bad_requests_exit_2_naming_the_problem(log_file, args, message):
    args = [str(log_file) if a == "LOG" else a for a in args]
    res = runner.invoke(app, ["wind", "estimate", *args])
    assert res.exit_code == 2, res.output
    assert message in " ".join(res.output.split())


def test_a_dead_reckoning_or_standing_log_is_refused(tmp_path):
    log = _telemetry_log()
    log["navigation"] = "dead-reckoning"
    (tmp_path / "dr.json").write_text(json.dumps(log))
    res = runner.invoke(app, ["wind", "estimate", str(tmp_path / "dr.json")])
    assert res.exit_code == 2 and "dead reckoning" in res.output
    log = _telemetry_log()
    for r in log["telemetry"]:
        r["airspeed_m_s"] = 0.0
    (tmp_path / "still.json").write_text(json.dumps(log))
    res = runner.invoke(app, ["wind", "estimate", str(tmp_path / "still.json")])
    assert res.exit_code == 2 and "standing still" in res.output


def _mutated(rows: list[dict], what: str) -> list[dict]:
    if what == "short":
        return rows[:12]
    if what in ("nan", "null"):
        bad = dict(rows[40], airspeed_m_s=float("nan") if what == "nan" else None)
        return [*rows[:40], bad, *rows[41:]]
    raise AssertionError(what)


@pytest.mark.parametrize(
    ("what", "message"),
    [
        ("short", "too few wind samples: 12"),
        # json.dumps writes NaN and json.loads reads it back: a log from a broken sensor can hold it
        ("nan", "NaN telemetry: 1 of 300 samples have a non-finite airspeed (first at t = 40 s)"),
        ("null", "non-finite airspeed (first at t = 40 s)"),
    ],
)
def test_a_log_without_enough_or_finite_samples_exits_2_naming_it(tmp_path, what, message):
    log = _telemetry_log()
    log["telemetry"] = _mutated(log["telemetry"], what)
    (tmp_path / "bad.json").write_text(json.dumps(log))
    res = runner.invoke(app, ["wind", "estimate", str(tmp_path / "bad.json"), "--json"])
    assert res.exit_code == 2, res.output
    assert message in " ".join(res.output.split())
    assert "disturbance" not in res.stdout  # no block, so no margin of 0 to plan with


def test_stated_sensor_noise_larger_than_the_samples_is_refused(log_file):
    res = runner.invoke(app, ["wind", "estimate", str(log_file), "--sensor-noise", "3"])
    assert res.exit_code == 2, res.output
    assert "sensor_noise_m_s" in res.output and "larger than" in " ".join(res.output.split())


def test_from_a_live_vehicle(emulator_factory, tmp_path):
    sys.path.insert(0, str(Path(__file__).parents[1] / "mission"))
    from plans import make_plan

    from gcs_planner.link import VehicleMonitor, upload_mission
    from gcs_planner.mission import MissionOptions, build_mission

    uav = VehicleConfig("uav1", system_id=1, start_speed_m_s=20.0, airspeed_m_s=(10.0, 50.0), turn_rate_rad_s=(-0.1, 0.1))
    # white gusts held 0.5 s, sampled every simulated second (speed-up 20, 20 Hz of wall clock)
    wind = WindConfig(mean_m_s=(3.0, -2.0), covariance_m2_s=((0.2, 0.0), (0.0, 0.2)), gust_hold_s=0.5)
    emu = emulator_factory([uav], speedup=20.0, wind=wind, navigation="gnss", rates=Rates(position_hz=20.0))
    url = "udpout:{}:{}".format(*emu.endpoints["uav1"])
    mission = build_mission(make_plan(), "uav1", MissionOptions(waypoint_spacing_m=800.0))
    assert upload_mission(url, mission).verified
    with VehicleMonitor(url, 1) as mon:
        mon.arm()
        mon.set_mode_auto()
        mon.start_mission()
        time.sleep(0.5)
        saved = tmp_path / "window.json"
        # With an outside bound on τ: ~100 s of samples from a live, threaded emulator do not always bound
        # τ by themselves (refused in about one window in four at 60 s, docs/wind.md), and that refusal is
        # tested on recorded data; this test is about the live link, the window and the saved file.
        # A window the estimator refuses (exit 2, naming what it lacks) is listened to again, as an
        # operator would fly on: the vehicle's threads make no two windows alike.
        for _ in range(3):
            res = runner.invoke(app, ["wind", "estimate", "--from", url, "--duration", "5", "--tau-max", "30",
                                      "--json", "--save", str(saved)])
            if res.exit_code != 2:
                break
    assert res.exit_code == 0, res.output
    est = json.loads(res.stdout)["wind_estimate"]
    assert est["samples"] >= 40
    # gusts held 0.5 s: short, though a 100 s window has spread (0.5–1.0 s typical, 2.2 s seen once)
    assert est["tau_s"] < 5.0
    assert est["mean_m_s"] == pytest.approx([3.0, -2.0], abs=0.6)
    # the saved window estimates the same again from the file
    again = runner.invoke(app, ["wind", "estimate", str(saved), "--json"])
    assert json.loads(again.stdout)["wind_estimate"]["mean_m_s"] == est["mean_m_s"]
