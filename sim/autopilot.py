"""The emulated vehicle's own autopilot knowledge per flavour (mode numbers and how commands set them).

The emulator keeps this copy because it must not import the planner; it speaks each flavour as that
autopilot does: ArduPlane's mode numbers (``Plane::Number``), PX4's main/sub modes packed into
HEARTBEAT.custom_mode (``px4_custom_mode.h``; DO_SET_MODE takes them in param2/param3, each cast to
a byte by the commander), and for a generic autopilot no custom modes at all, only the standard
MAV_MODE_FLAG bits of base_mode.
"""

from __future__ import annotations

import math
import struct

from sim._mavlink import dialect as d

G_M_S2 = 9.80665

ARDUPLANE_MODES = {"MANUAL": 0, "CIRCLE": 1, "STABILIZE": 2, "FBWA": 5, "AUTO": 10, "RTL": 11, "LOITER": 12, "GUIDED": 15}
_ARDUPLANE_BY_NUMBER = {v: k for k, v in ARDUPLANE_MODES.items()}
# ArduCopter's Mode::Number (mode.h); the vehicle's MANUAL (disarmed on the launcher) is STABILIZE
ARDUCOPTER_MODES = {"MANUAL": 0, "AUTO": 3, "GUIDED": 4, "LOITER": 5, "RTL": 6, "CIRCLE": 7}
_ARDUCOPTER_BY_NUMBER = {v: k for k, v in ARDUCOPTER_MODES.items()}


def _ardupilot_modes(kind: str) -> tuple[dict[str, int], dict[int, str]]:
    if kind == "copter":
        return ARDUCOPTER_MODES, _ARDUCOPTER_BY_NUMBER
    return ARDUPLANE_MODES, _ARDUPLANE_BY_NUMBER


def mav_type(kind: str) -> int:
    """HEARTBEAT.type of a vehicle of this kind (what a ground station builds its mission for)."""
    return d.MAV_TYPE_QUADROTOR if kind == "copter" else d.MAV_TYPE_FIXED_WING
PX4_MAIN_MANUAL, PX4_MAIN_AUTO = 1, 4
_PX4_SUB = {"LOITER": 3, "AUTO": 4, "RTL": 5}
_PX4_SUB_BY_NUMBER = {v: k for k, v in _PX4_SUB.items()}
# Modes the vehicle flies; the generic base-mode flags say AUTO for every automatic one.
_AUTOMATIC = ("AUTO", "RTL", "LOITER")
_GENERIC_AUTO = d.MAV_MODE_FLAG_AUTO_ENABLED | d.MAV_MODE_FLAG_GUIDED_ENABLED | d.MAV_MODE_FLAG_STABILIZE_ENABLED

AUTOPILOT_IDS = {
    "generic": d.MAV_AUTOPILOT_GENERIC,
    "px4": d.MAV_AUTOPILOT_PX4,
    "ardupilot": d.MAV_AUTOPILOT_ARDUPILOTMEGA,
}


def heartbeat_mode(autopilot: str, mode: str, armed: bool, kind: str = "plane") -> tuple[int, int]:
    """(base_mode, custom_mode) a HEARTBEAT of this flavour carries in ``mode``."""
    base = d.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0
    if autopilot == "generic":
        # MAV_MODE_AUTO_* / MAV_MODE_MANUAL_*: manual input is always enabled on a generic vehicle
        base |= d.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED | (_GENERIC_AUTO if mode in _AUTOMATIC else 0)
        return base, 0
    base |= d.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    if mode in _AUTOMATIC:
        base |= _GENERIC_AUTO
    if autopilot == "ardupilot":
        return base, _ardupilot_modes(kind)[0].get(mode, 0)
    if mode in _PX4_SUB:
        return base, (PX4_MAIN_AUTO << 16) | (_PX4_SUB[mode] << 24)
    return base, PX4_MAIN_MANUAL << 16


def decode_set_mode(autopilot: str, param1: float, param2: float, param3: float, kind: str = "plane") -> str | None:
    """The mode a MAV_CMD_DO_SET_MODE asks for, read the way this flavour reads it (None: refused).

    ArduPilot takes its mode number in param2 (custom-mode flag set); PX4 its main mode in param2 and
    AUTO sub-mode in param3 (also the packed HEARTBEAT form, which some ground stations send); a
    generic autopilot has no custom modes and reads the base-mode flags in param1.
    """
    base = int(param1)
    if autopilot == "generic":
        if base & d.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return None  # no custom modes: neither ArduPlane's numbers nor PX4's
        return "AUTO" if base & d.MAV_MODE_FLAG_AUTO_ENABLED else "MANUAL"
    if not base & d.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
        return None
    custom, sub = int(param2), int(param3)
    if autopilot == "ardupilot":
        return _ardupilot_modes(kind)[1].get(custom)
    if custom >= (1 << 16):
        return decode_custom_mode(autopilot, custom, kind=kind)
    if custom == PX4_MAIN_AUTO:
        return _PX4_SUB_BY_NUMBER.get(sub)
    return "MANUAL" if custom == PX4_MAIN_MANUAL else None


def decode_custom_mode(
    autopilot: str, custom_mode: int, base_mode: int = d.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, kind: str = "plane"
) -> str | None:
    """The mode a SET_MODE message (or a packed custom mode) asks for, in this flavour's encoding."""
    if autopilot == "generic":
        return decode_set_mode(autopilot, float(base_mode), 0.0, 0.0)
    if autopilot == "ardupilot":
        return _ardupilot_modes(kind)[1].get(custom_mode)
    main, sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
    if main == PX4_MAIN_AUTO:
        return _PX4_SUB_BY_NUMBER.get(sub)
    return "MANUAL" if main in (1, 2, 3, 7) else None


def bytewise_params(autopilot: str) -> bool:
    """Whether PARAM_VALUE carries an integer's bytes in its float (PX4) or the value cast to float (ArduPilot)."""
    return autopilot != "ardupilot"


def encode_param(autopilot: str, value: float, param_type: int) -> float:
    """The float PARAM_VALUE.param_value carries for ``value`` of MAV_PARAM_TYPE ``param_type``."""
    if param_type == d.MAV_PARAM_TYPE_REAL32 or not bytewise_params(autopilot):
        return float(value)
    return float(struct.unpack("<f", struct.pack("<i", int(value)))[0])


def decode_param(autopilot: str, raw: float, param_type: int) -> float:
    """The value a PARAM_SET means, read in this flavour's encoding."""
    if param_type == d.MAV_PARAM_TYPE_REAL32 or not bytewise_params(autopilot):
        return float(raw)
    return float(struct.unpack("<i", struct.pack("<f", raw))[0])


def attitude(airspeed_m_s: float, turn_rate_rad_s: float, climb_m_s: float) -> tuple[float, float]:
    """(roll, pitch) in radians of a coordinated turn and a climb: tan φ = V·ω/g, sin θ = climb/V."""
    roll = math.atan(airspeed_m_s * turn_rate_rad_s / G_M_S2)
    pitch = math.asin(max(-1.0, min(1.0, climb_m_s / max(airspeed_m_s, 1.0))))
    return roll, pitch


def throttle_percent(airspeed_m_s: float, speed_bounds_m_s: tuple[float, float], accel_m_s2: float, accel_max_m_s2: float) -> int:
    """A throttle that rises with airspeed and with the acceleration asked for (0-100 %)."""
    lo, hi = speed_bounds_m_s
    cruise = 30.0 + 40.0 * (airspeed_m_s - lo) / max(hi - lo, 1e-6)
    push = 30.0 * accel_m_s2 / accel_max_m_s2 if accel_max_m_s2 > 0 else 0.0
    return int(round(max(0.0, min(100.0, cruise + push))))
