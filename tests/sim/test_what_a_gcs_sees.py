"""What a ground station sees of the emulated vehicle: mode numbers, parameters, home, SYS_STATUS,
attitude and throttle, and release reports, each as the flavour's autopilot would send them."""

from __future__ import annotations

import math
import struct

import pytest
from gcs import d

from sim import VehicleConfig

UAV = dict(start_speed_m_s=15.0, airspeed_m_s=(10.0, 30.0), turn_rate_rad_s=(-0.3, 0.3), cruise_alt_m=100.0)


@pytest.mark.parametrize("autopilot", ["generic", "px4", "ardupilot"])
def test_parameters_use_the_encoding_the_vehicle_advertises(emulator_factory, gcs_for, autopilot):
    emu = emulator_factory([VehicleConfig("uav1", 1, autopilot=autopilot, **UAV)], speedup=20.0)
    g = gcs_for(emu)
    g.connect()
    assert g.command(d.MAV_CMD_REQUEST_MESSAGE, float(d.MAVLINK_MSG_ID_AUTOPILOT_VERSION)) == d.MAV_RESULT_ACCEPTED
    caps = g.recv("AUTOPILOT_VERSION", 2.0).capabilities
    g.conn.mav.param_request_read_send(target_system=1, target_component=1, param_id=b"SYSID_THISMAV", param_index=-1)
    pv = g.recv("PARAM_VALUE", 2.0)
    assert pv.param_type == d.MAV_PARAM_TYPE_INT32
    if caps & d.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE:
        # PX4: an integer's bytes travel in the float
        assert struct.unpack("<i", struct.pack("<f", pv.param_value))[0] == 1
        assert autopilot != "ardupilot"
    else:
        assert caps & d.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST and autopilot == "ardupilot"
        assert pv.param_value == 1.0


def test_get_home_position_and_a_sane_sys_status(emulator_factory, gcs_for):
    emu = emulator_factory([VehicleConfig("uav1", 1, autopilot="ardupilot", **UAV)], speedup=20.0)
    g = gcs_for(emu)
    g.connect()
    assert g.command(d.MAV_CMD_GET_HOME_POSITION) == d.MAV_RESULT_ACCEPTED
    home = g.recv("HOME_POSITION", 2.0)
    assert home is not None and home.latitude != 0
    st = g.recv("SYS_STATUS", 3.0)
    # no fence configured, and not in breach: healthy although not present (MAVProxy says "fence breach" otherwise)
    assert st.onboard_control_sensors_health & d.MAV_SYS_STATUS_GEOFENCE
    assert not st.onboard_control_sensors_present & d.MAV_SYS_STATUS_GEOFENCE
    assert st.onboard_control_sensors_health & st.onboard_control_sensors_present == st.onboard_control_sensors_present


@pytest.mark.parametrize("autopilot", ["generic", "px4", "ardupilot"])
def test_the_heartbeat_mode_is_the_flavours_own(emulator_factory, gcs_for, autopilot):
    emu = emulator_factory([VehicleConfig("uav1", 1, autopilot=autopilot, **UAV)], speedup=20.0)
    g = gcs_for(emu)
    g.connect()
    hb = g.recv("HEARTBEAT", 2.0)
    if autopilot == "generic":
        assert hb.custom_mode == 0 and not hb.base_mode & d.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        # ArduPlane's AUTO = 10 means nothing to a generic autopilot
        assert g.command(d.MAV_CMD_DO_SET_MODE, 1.0, 10.0) == d.MAV_RESULT_DENIED
    elif autopilot == "px4":
        assert hb.custom_mode >> 16 & 0xFF == 1  # MANUAL main mode
    else:
        assert hb.custom_mode == 0  # ArduPlane MANUAL


def test_an_arducopter_speaks_arducopter(emulator_factory, gcs_for):
    emu = emulator_factory([VehicleConfig("uav1", 1, autopilot="ardupilot", kind="copter", **UAV)], speedup=20.0)
    g = gcs_for(emu)
    g.connect()
    hb = g.recv("HEARTBEAT", 2.0)
    assert hb.type == d.MAV_TYPE_QUADROTOR and hb.custom_mode == 0  # STABILIZE
    assert g.command(d.MAV_CMD_DO_SET_MODE, 1.0, 10.0) == d.MAV_RESULT_DENIED  # ArduPlane's AUTO
    assert g.command(d.MAV_CMD_DO_SET_MODE, 1.0, 3.0) == d.MAV_RESULT_DENIED  # ArduCopter's AUTO: no mission yet
    assert g.command(d.MAV_CMD_DO_SET_MODE, 1.0, 6.0) == d.MAV_RESULT_ACCEPTED  # ArduCopter RTL (ArduPlane: FBWB)
    assert any(h.custom_mode == 6 for h in (g.recv("HEARTBEAT", 2.0) for _ in range(3)))


def test_attitude_and_throttle_follow_the_flight(emulator_factory, gcs_for):
    # a circle at the turn-rate limit: banked, and the throttle holds the commanded airspeed
    emu = emulator_factory([VehicleConfig("uav1", 1, autopilot="ardupilot", **UAV)], speedup=20.0)
    g = gcs_for(emu)
    g.connect()
    assert g.command(d.MAV_CMD_COMPONENT_ARM_DISARM, 1.0) == d.MAV_RESULT_ACCEPTED
    assert g.command(d.MAV_CMD_DO_SET_MODE, 1.0, 12.0) == d.MAV_RESULT_ACCEPTED  # ArduPlane LOITER
    rolls, throttles = [], []
    for _ in range(40):
        m = g.recv(["ATTITUDE", "VFR_HUD"], 1.0)
        if m is None:
            continue
        if m.get_type() == "ATTITUDE":
            rolls.append(m.roll)
        else:
            throttles.append(m.throttle)
    assert max(abs(r) for r in rolls) > math.radians(5.0)  # a loiter is flown banked
    assert len(set(throttles)) >= 1 and all(0 <= t <= 100 for t in throttles) and throttles != [50] * len(throttles)
