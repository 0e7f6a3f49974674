"""The emulator's sensed telemetry: consistent ATTITUDE and VFR_HUD, the flavour's wind message, noise not truth.

A raw UDP ground side decodes with pymavlink's ardupilotmega dialect (a superset of common), so the
emulator's messages are checked against the definitions pymavlink ships, WIND (#168) included.
"""

from __future__ import annotations

import math
import socket
import time

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as apm
from sim_missions import square_mission

from sim import SensorNoise, VehicleConfig, WindConfig

WIND = WindConfig(mean_m_s=(3.0, -2.0), covariance_m2_s=((0.3, 0.0), (0.0, 0.3)), correlation_time_s=5.0)


def _uav(autopilot: str) -> VehicleConfig:
    return VehicleConfig("uav1", 1, start_speed_m_s=18.0, airspeed_m_s=(12.0, 25.0), turn_rate_rad_s=(-0.3, 0.3),
                         tangential_accel_m_s2=(-3.0, 3.0), autopilot=autopilot)


def _collect(emulator_factory, gcs_for, autopilot: str, noise: SensorNoise | None, seconds: float = 2.5):
    emu = emulator_factory([_uav(autopilot)], speedup=20.0, wind=WIND, sensor_noise=noise)
    v = emu.vehicle("uav1")
    g = gcs_for(emu)
    g.connect()
    items = square_mission()
    if autopilot == "ardupilot":
        items = [{**items[0], "seq": 0}] + [{**it, "seq": it["seq"] + 1} for it in items]
    assert g.upload(items).result == 0
    assert g.command(400, 1) == 0 and g.command(300) == 0
    g.close()
    # a raw ground side that decodes every message of the ardupilotmega dialect
    host, port = emu.endpoints["uav1"]
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.settimeout(0.2)
    mav = apm.MAVLink(None, srcSystem=254, srcComponent=190)
    mav.robust_parsing = True
    hb = apm.MAVLink(None, srcSystem=254, srcComponent=190).heartbeat_encode(6, 8, 0, 0, 0).pack(mav)
    got: dict[str, list] = {}
    deadline = time.monotonic() + seconds
    try:
        while time.monotonic() < deadline:
            sock.sendto(hb, (host, port))
            try:
                data = sock.recv(65535)
            except TimeoutError:
                continue
            for m in mav.parse_buffer(data) or []:
                got.setdefault(m.get_type(), []).append((m, v.flight.heading, v.flight.turn_rate_rad_s, v.flight.airspeed,
                                                          (v.flight.wind_x, v.flight.wind_y)))
    finally:
        sock.close()
    assert "BAD_DATA" not in got, got.get("BAD_DATA")
    return got


@pytest.mark.parametrize("autopilot", ["ardupilot", "px4"])
def test_exact_sensors_give_consistent_attitude_hud_and_position(emulator_factory, gcs_for, autopilot):
    got = _collect(emulator_factory, gcs_for, autopilot, SensorNoise.exact())
    banks = []
    for (att, heading, w, _va, _), (hud, *_rest) in zip(got["ATTITUDE"], got["VFR_HUD"], strict=False):
        yaw_true = (math.pi / 2 - heading + math.pi) % (2 * math.pi) - math.pi
        # telemetry and the sampled state are a few physics steps apart at speed-up 20
        assert abs((att.yaw - yaw_true + math.pi) % (2 * math.pi) - math.pi) < 0.2
        assert att.yawspeed == pytest.approx(-w, abs=0.31)
        assert hud.heading == round(math.degrees(att.yaw)) % 360
        assert 12.0 <= hud.airspeed <= 25.0
        if abs(att.yawspeed) > 0.05:
            banks.append((att.roll, att.yawspeed, hud.airspeed))
    assert banks, "the square mission has turns"
    for roll, yawspeed, va in banks:
        # coordinated turn: tan φ = V·ω/g, right turn (positive yaw rate) = right wing down (positive roll)
        assert math.tan(roll) == pytest.approx(va * yawspeed / 9.80665, rel=1e-3)


def test_the_ardupilot_flavour_sends_wind_168_from_its_noisy_sensors(emulator_factory, gcs_for):
    got = _collect(emulator_factory, gcs_for, "ardupilot", SensorNoise())
    assert "WIND" in got and "WIND_COV" not in got
    errors = []
    for m, *_rest, true_wind in got["WIND"]:
        # direction the wind comes FROM, ArduPlane's atan2(−east, −north), in degrees
        est = (-m.speed * math.sin(math.radians(m.direction)), -m.speed * math.cos(math.radians(m.direction)))
        errors.append(math.hypot(est[0] - true_wind[0], est[1] - true_wind[1]))
        assert -180.0 <= m.direction <= 180.0 and m.speed_z == 0.0
    # an estimate near the wind (3, −2) m/s, but not the truth itself
    assert np.median(errors) < 1.5
    assert max(errors) > 1e-3


def test_the_px4_flavour_sends_wind_cov_with_its_variance(emulator_factory, gcs_for):
    got = _collect(emulator_factory, gcs_for, "px4", SensorNoise())
    assert "WIND_COV" in got and "WIND" not in got
    for m, *_rest, true_wind in got["WIND_COV"][1:]:
        assert (m.wind_y, m.wind_x) != pytest.approx(true_wind, abs=1e-6)  # east, north: not the truth
        assert math.hypot(m.wind_y - 3.0, m.wind_x + 2.0) < 2.5
        assert 0.0 < m.var_horiz < 1.0
        assert m.wind_alt > 400.0


def test_sensor_noise_is_there_and_has_its_size(emulator_factory, gcs_for):
    got = _collect(emulator_factory, gcs_for, "px4", SensorNoise(airspeed_m_s=0.5))
    diffs = [hud.airspeed - va for hud, _h, _w, va, _t in got["VFR_HUD"]]
    assert len(diffs) >= 6
    assert 0.15 < float(np.std(diffs)) < 1.2


def test_bad_noise_is_refused():
    with pytest.raises(ValueError, match="airspeed_m_s"):
        SensorNoise(airspeed_m_s=-1.0)
