"""What each autopilot flavour is, in one place: the facts the mission builder, the link, the service
and the CLI need about ArduPlane, ArduCopter, PX4 fixed-wing, PX4 multicopter and a generic vehicle.

A flavour is a *family* (the scenario's ``autopilot``: generic, px4, ardupilot; the HEARTBEAT's
MAV_AUTOPILOT) and a *kind* (plane or copter; the HEARTBEAT's MAV_TYPE). Every rule below is what that
autopilot's source does (ArduPilot: AP_Mission, ArduPlane/commands_logic.cpp ``verify_nav_wp``,
ArduCopter/mode_auto.cpp, GCS_MAVLink; PX4: navigator.cpp ``get_acceptance_radius``,
mission_block.cpp, mavlink_mission.cpp), so a rule lives here once and nowhere else.

This module imports nothing from the rest of the package: every layer may read it. The emulator
(``sim/``) keeps its own vehicle-side copy because it must not import the planner.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum
from typing import Literal

from gcs_planner.errors import InputError

AutopilotFamily = Literal["generic", "px4", "ardupilot"]
# The profiles by name (PROFILES' keys), for a request that names one
ProfileName = Literal["arduplane", "arducopter", "px4-fixed-wing", "px4-multicopter", "generic", "generic-copter"]
VehicleKind = Literal["plane", "copter"]
FAMILIES: tuple[AutopilotFamily, ...] = ("generic", "px4", "ardupilot")
KINDS: tuple[VehicleKind, ...] = ("plane", "copter")

# MAV_AUTOPILOT, as HEARTBEATs report it
MAV_AUTOPILOT_GENERIC = 0
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_AUTOPILOT_INVALID = 8
MAV_AUTOPILOT_PX4 = 12
FAMILY_CODES: dict[str, int] = {"generic": MAV_AUTOPILOT_GENERIC, "ardupilot": MAV_AUTOPILOT_ARDUPILOTMEGA, "px4": MAV_AUTOPILOT_PX4}

# MAV_TYPE
MAV_TYPE_FIXED_WING = 1
MAV_TYPE_QUADROTOR = 2
# Rotorcraft airframes (coaxial, helicopter, hexa, octo, tri, dodeca, deca); VTOL types fly their
# missions as planes and count as planes here.
_COPTER_TYPES = frozenset({2, 3, 4, 13, 14, 15, 29, 35})

# MAV_MODE_FLAG
MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MODE_FLAG_AUTO_ENABLED = 4
MODE_FLAG_GUIDED_ENABLED = 8
MODE_FLAG_STABILIZE_ENABLED = 16
MODE_FLAG_MANUAL_INPUT_ENABLED = 64
MODE_FLAG_SAFETY_ARMED = 128

# A lead point's radius is the autopilot's switch distance at the planned ground speed times this:
# a gust that raises the ground speed must not lift the switch distance above param2.
LEAD_RADIUS_FACTOR = 1.1

# DO_CHANGE_SPEED param1 (SPEED_TYPE)
SPEED_TYPE_AIRSPEED = 0
SPEED_TYPE_GROUNDSPEED = 1


class Param2Rule(StrEnum):
    """How the autopilot treats NAV_WAYPOINT param2 (the acceptance radius)."""

    HONOURED = "honoured"  # reached within param2 (PX4 multicopter, generic)
    WHOLE_METRES = "whole_metres"  # ArduPlane: one byte, 0-255 m; 0 means its turn distance from WP_RADIUS
    LOWER_BOUND = "lower_bound"  # PX4 fixed-wing: raised to the controller's turn distance when larger
    IGNORED = "ignored"  # ArduCopter: WPNAV_RADIUS decides


class Completion(StrEnum):
    """When a NAV_WAYPOINT counts as reached (what the emulator models per flavour)."""

    RADIUS = "radius"  # inside the acceptance radius
    RADIUS_OR_FINISH_LINE = "radius_or_finish_line"  # ArduPlane: or past the line through it, square to the leg
    RADIUS_OR_TURN_DISTANCE = "radius_or_turn_distance"  # PX4 FW: inside max(param2, L1 turn distance)
    # The project's generic vehicle (its emulator): inside param2 or past the finish line, and a waypoint
    # whose circle holds the previous waypoint completes level with that one (no turn back for it).
    RADIUS_OR_ABEAM_PREVIOUS = "radius_or_abeam_previous"


class DeliveryPlacement(StrEnum):
    """Where the builder puts a delivery's NAV_WAYPOINT so that the release (the DO command after it,
    which every flavour runs the moment the waypoint completes) happens where the plan arrives.

    The plan's path only touches the ε − γ_i circle at its arrival point, so a waypoint at the site
    releases where the plan says only under a rule that completes on entering the circle without
    steering for the site; the other rules need the waypoint where their completion test fires at the
    arrival point (docs/emulator.md, "Releases vs param2 and ε per flavour").
    """

    # At the site, param2 = ε − γ_i, an approach point inside the circle before it (the generic vehicle)
    SITE = "site"
    # At the release point (the nominal arrival moved inside the circle), param2 = the slack left to
    # ε − γ_i: the autopilot flies the planned path through it and completes there, inside its radius
    # or at its finish line (ArduPlane), when its target reaches it (ArduCopter), inside param2 (PX4 MC)
    RELEASE_POINT = "release_point"
    # Ahead of the release point on the leg, by the acceptance radius the autopilot will use, sent as
    # param2 (PX4 fixed-wing: max(param2, the controller's switch distance)): the circle is entered at
    # the release point
    LEAD_POINT = "lead_point"


class MissionReplace(StrEnum):
    """What the vehicle does when a new mission is uploaded while it flies one in AUTO.

    The live-operations work owns this behaviour (emulator and link side); ``UNSPECIFIED`` marks a
    profile whose rule has not been read from the autopilot's source yet.
    """

    UNSPECIFIED = "unspecified"


@dataclass(frozen=True)
class Modes:
    """A flavour's mode numbers: how HEARTBEAT.custom_mode spells them and how DO_SET_MODE sets them."""

    encoding: Literal["ardupilot", "px4", "base"]
    # name → custom_mode as the HEARTBEAT carries it (PX4: main << 16 | sub << 24; base: 0)
    custom: dict[str, int]
    # name → MAV_MODE_FLAG bits of base_mode for a vehicle without custom modes (generic)
    base_flags: dict[str, int]

    def name(self, base_mode: int, custom_mode: int) -> str:
        """The mode a HEARTBEAT reports, by name (``'AUTO'``, ``'RTL'``, …; the number when unknown)."""
        if self.encoding == "base":
            for name, flags in self.base_flags.items():
                if flags and base_mode & flags == flags:
                    return name
            return "MANUAL"
        for name, value in self.custom.items():
            if value == custom_mode:
                return name
        if self.encoding == "px4":
            return f"PX4 {(custom_mode >> 16) & 0xFF}/{(custom_mode >> 24) & 0xFF}"
        return str(custom_mode)

    def set_mode_params(self, name: str) -> tuple[float, ...]:
        """param1.. of MAV_CMD_DO_SET_MODE that switch to mode ``name``."""
        if self.encoding == "base":
            if name not in self.base_flags:
                raise InputError(f"mode {name!r} is not one of {', '.join(self.base_flags)}")
            return (float(self.base_flags[name]),)
        if name not in self.custom:
            raise InputError(f"mode {name!r} is not one of {', '.join(self.custom)}")
        value = self.custom[name]
        if self.encoding == "px4":
            # PX4 takes main mode in param2 and the AUTO sub-mode in param3
            return (float(MODE_FLAG_CUSTOM_MODE_ENABLED), float((value >> 16) & 0xFF), float((value >> 24) & 0xFF))
        return (float(MODE_FLAG_CUSTOM_MODE_ENABLED), float(value))


def _px4(main: int, sub: int = 0) -> int:
    return (main << 16) | (sub << 24)


_ARDUPLANE_MODES = Modes(
    "ardupilot",
    {"MANUAL": 0, "CIRCLE": 1, "STABILIZE": 2, "FBWA": 5, "FBWB": 6, "CRUISE": 7, "AUTO": 10, "RTL": 11,
     "LOITER": 12, "TAKEOFF": 13, "GUIDED": 15},
    {},
)
_ARDUCOPTER_MODES = Modes(
    "ardupilot",
    {"STABILIZE": 0, "ACRO": 1, "ALT_HOLD": 2, "AUTO": 3, "GUIDED": 4, "LOITER": 5, "RTL": 6, "CIRCLE": 7,
     "LAND": 9, "BRAKE": 17},
    {},
)
# PX4 main modes (px4_custom_mode.h): MANUAL 1, ALTCTL 2, POSCTL 3, AUTO 4; AUTO sub-modes READY 1,
# TAKEOFF 2, LOITER 3, MISSION 4, RTL 5, LAND 6
_PX4_MODES = Modes(
    "px4",
    {"MANUAL": _px4(1), "ALTCTL": _px4(2), "POSCTL": _px4(3), "AUTO": _px4(4, 4), "LOITER": _px4(4, 3),
     "RTL": _px4(4, 5), "LAND": _px4(4, 6), "TAKEOFF": _px4(4, 2), "READY": _px4(4, 1)},
    {},
)
# A generic autopilot has no custom modes: the standard base-mode flags say it (MAV_MODE_AUTO_*).
_GENERIC_MODES = Modes(
    "base",
    {},
    {"AUTO": MODE_FLAG_AUTO_ENABLED, "GUIDED": MODE_FLAG_GUIDED_ENABLED, "STABILIZE": MODE_FLAG_STABILIZE_ENABLED,
     "MANUAL": MODE_FLAG_MANUAL_INPUT_ENABLED},
)


@dataclass(frozen=True)
class AutopilotProfile:
    """One autopilot flavour: what a mission for it must look like and how to command it.

    Attributes
    ----------
    name : str
        ``arduplane``, ``arducopter``, ``px4-fixed-wing``, ``px4-multicopter`` or ``generic``.
    family, kind
        The scenario's ``autopilot`` and the mission's ``vehicle_kind``.
    mav_autopilot : int
        MAV_AUTOPILOT in its HEARTBEAT.
    home_at_seq0 : bool
        Seq 0 of the mission list is home (ArduPilot overwrites it with its own).
    first_mission_seq : int
        The first item a MISSION_START should begin at (1 past ArduPilot's home).
    param2 : Param2Rule
        How NAV_WAYPOINT's acceptance radius is honoured.
    param2_max_m, param2_step_m : float
        Largest radius stored and the step it is stored in (ArduPlane: 255 m, whole metres).
    completion : Completion
        When the autopilot counts a waypoint as reached.
    speed_type : int
        DO_CHANGE_SPEED param1 the autopilot flies the speed as (airspeed for planes, ground speed
        for copters: ArduCopter's WPNAV speed and PX4's MPC_XY_CRUISE are ground speeds).
    release_commands : tuple of str
        Payload release commands it runs in a mission (``gripper`` = DO_GRIPPER, ``servo`` = DO_SET_SERVO).
    modes : Modes
        Mode numbers.
    mission_replace : MissionReplace
        What a mid-flight mission replace does (filled by the live-operations work).
    wpl_home_line : str
        Line 0 of a ``QGC WPL 110`` file: ``item`` (the mission's own seq-0 home) or ``added`` (a home
        line written before the items and dropped on reading; QGroundControl takes line 0 as home).
    """

    name: str
    title: str
    family: AutopilotFamily
    kind: VehicleKind
    mav_autopilot: int
    home_at_seq0: bool
    param2: Param2Rule
    completion: Completion
    speed_type: int
    modes: Modes
    param2_max_m: float = math.inf
    param2_step_m: float = 0.0
    release_commands: tuple[str, ...] = ("gripper", "servo")
    mission_replace: MissionReplace = MissionReplace.UNSPECIFIED
    delivery: DeliveryPlacement = DeliveryPlacement.SITE
    # PX4 fixed-wing: the switch distance its position controller reports as acceptance radius, per
    # m/s of ground speed. L1 (fw_pos_control_l1): min(500 m, L1 distance), L1 = ζ·P/π·V_g, with the
    # defaults FW_L1_PERIOD 20 s and FW_L1_DAMPING 0.75: 4.77 s; NPFG (1.14+): min(500 m, 0.32·P·ζ·V_g)
    # with NPFG_PERIOD 10 s, NPFG_DAMPING 0.7: 2.24 s. The larger covers both: a param2 at least this
    # large is the radius PX4 uses.
    turn_distance_s: float = 0.0
    turn_distance_max_m: float = math.inf

    def approach_inset_m(self, placement: DeliveryPlacement | None = None, radius_m: float = 0.0) -> float:
        """How far inside the delivery circle the point the release is aimed at lies, in metres.

        With the waypoint at the site (``placement`` SITE) under ArduPlane's rule the delivery completes
        only inside param2 or abeam the site: the vehicle must be inside the circle when the approach
        point completes, or it turns for the site at its turn radius (hundreds of metres) and releases
        far away; 10 m covers the tracking error under the templates' gusts (8 m left 3 of 100
        releases far out). Where the waypoint is the release point itself and completes abeam it
        (ArduPlane's finish line), a deeper point kinks the planned path, which a vehicle in a max-rate
        turn cannot follow: 6 m (5-site plan, 10 gusty flights: 4 m left 11 of 50 releases up to 1 m
        beyond ε − γ_i, 6 m none; the 12-site plan does no better at 10 m). The generic rule: 4 m.
        The copters: 10 m. PX4 fixed-wing: 10 m or 0.4·``radius_m`` (the delivery radius ε − γ_i) if
        larger, because after its early switch it heads for the lead point on the tangent, outside the
        planned arc (5-site plan, 8 gusty flights: 10 m left 23 of 40 releases up to 2.9 m beyond
        ε − γ_i, 0.4·r none; the 12-site plan, whose radii are 24-31 m, 15 and 18 of 96 up to 16 m).
        docs/emulator.md, the releases table.
        """
        placement = self.delivery if placement is None else placement
        if self.completion == Completion.RADIUS_OR_ABEAM_PREVIOUS:
            return 4.0
        if self.completion == Completion.RADIUS_OR_FINISH_LINE and placement == DeliveryPlacement.RELEASE_POINT:
            return 6.0
        if placement == DeliveryPlacement.LEAD_POINT:
            return max(10.0, 0.4 * radius_m)
        return 10.0

    def acceptance_radius_m(self, param2_m: float, ground_speed_m_s: float) -> float:
        """The radius the autopilot will complete a NAV_WAYPOINT within, for param2 at this ground speed.

        PX4 fixed-wing (navigator ``Navigator::get_acceptance_radius``): param2 raised to the
        position controller's ``acceptance_radius`` (the L1/NPFG switch distance, at most 500 m) when
        that is larger; other flavours: param2 as stored (ArduPlane's whole metres).
        """
        if self.param2 == Param2Rule.LOWER_BOUND:
            return max(param2_m, min(self.turn_distance_s * max(ground_speed_m_s, 0.0), self.turn_distance_max_m))
        return param2_m

    @property
    def first_mission_seq(self) -> int:
        return 1 if self.home_at_seq0 else 0

    @property
    def wpl_home_line(self) -> Literal["item", "added"]:
        return "item" if self.home_at_seq0 else "added"

    def param2_warning(self, vehicle_id: str) -> str | None:
        """Why a delivery radius ε − γ_i may not be honoured by this autopilot, or None."""
        if self.param2 == Param2Rule.LOWER_BOUND:
            return (
                f"{vehicle_id}: {self.title} treats a waypoint's acceptance radius as a lower bound (it raises it "
                "to its position controller's switch distance), so each delivery waypoint is a lead point param2 "
                f"ahead of the release point, param2 = {self.turn_distance_s * LEAD_RADIUS_FACTOR:.2f} s of ground speed (the default "
                "L1 switch distance, FW_L1_PERIOD 20 s); a vehicle tuned for a longer one releases early"
            )
        if self.param2 == Param2Rule.IGNORED:
            return (
                f"{vehicle_id}: {self.title} ignores a waypoint's acceptance radius (it uses WPNAV_RADIUS), so the "
                "delivery radius ε − γ_i will not be honoured; set WPNAV_RADIUS at or below the smallest delivery radius"
            )
        if self.completion == Completion.RADIUS_OR_FINISH_LINE:
            return (
                f"{vehicle_id}: {self.title} also completes a waypoint when it crosses the waypoint's finish line, "
                "so each delivery waypoint is the release point itself (a vehicle blown off track releases abeam it); "
                "a delivery waypoint at the site would release wherever that line is crossed, possibly far outside"
            )
        return None


PROFILES: dict[str, AutopilotProfile] = {
    p.name: p
    for p in (
        AutopilotProfile(
            "arduplane", "ArduPlane", "ardupilot", "plane", MAV_AUTOPILOT_ARDUPILOTMEGA, True,
            Param2Rule.WHOLE_METRES, Completion.RADIUS_OR_FINISH_LINE, SPEED_TYPE_AIRSPEED, _ARDUPLANE_MODES,
            param2_max_m=255.0, param2_step_m=1.0, delivery=DeliveryPlacement.RELEASE_POINT,
        ),
        AutopilotProfile(
            "arducopter", "ArduCopter", "ardupilot", "copter", MAV_AUTOPILOT_ARDUPILOTMEGA, True,
            Param2Rule.IGNORED, Completion.RADIUS, SPEED_TYPE_GROUNDSPEED, _ARDUCOPTER_MODES,
            delivery=DeliveryPlacement.RELEASE_POINT,
        ),
        AutopilotProfile(
            "px4-fixed-wing", "PX4 fixed-wing", "px4", "plane", MAV_AUTOPILOT_PX4, False,
            Param2Rule.LOWER_BOUND, Completion.RADIUS_OR_TURN_DISTANCE, SPEED_TYPE_AIRSPEED, _PX4_MODES,
            delivery=DeliveryPlacement.LEAD_POINT, turn_distance_s=0.75 * 20.0 / math.pi, turn_distance_max_m=500.0,
        ),
        AutopilotProfile(
            "px4-multicopter", "PX4 multicopter", "px4", "copter", MAV_AUTOPILOT_PX4, False,
            Param2Rule.HONOURED, Completion.RADIUS, SPEED_TYPE_GROUNDSPEED, _PX4_MODES,
            delivery=DeliveryPlacement.RELEASE_POINT,
        ),
        AutopilotProfile(
            "generic", "generic autopilot", "generic", "plane", MAV_AUTOPILOT_GENERIC, False,
            Param2Rule.HONOURED, Completion.RADIUS_OR_ABEAM_PREVIOUS, SPEED_TYPE_AIRSPEED, _GENERIC_MODES,
        ),
        AutopilotProfile(
            "generic-copter", "generic autopilot (copter)", "generic", "copter", MAV_AUTOPILOT_GENERIC, False,
            Param2Rule.HONOURED, Completion.RADIUS_OR_ABEAM_PREVIOUS, SPEED_TYPE_GROUNDSPEED, _GENERIC_MODES,
        ),
    )
}


def profile_for(family: str, kind: str = "plane") -> AutopilotProfile:
    """The profile of an autopilot family and vehicle kind; InputError names what is wrong."""
    if family not in FAMILIES:
        raise InputError(f"autopilot must be one of {', '.join(FAMILIES)}, got {family!r}")
    if kind not in KINDS:
        raise InputError(f"vehicle kind must be one of {', '.join(KINDS)}, got {kind!r}")
    return next(p for p in PROFILES.values() if p.family == family and p.kind == kind)


def family_of(mav_autopilot: int) -> AutopilotFamily:
    """The family a HEARTBEAT's MAV_AUTOPILOT names (anything unknown flies as generic)."""
    return next((f for f in FAMILIES if FAMILY_CODES[f] == mav_autopilot), "generic")


def kind_of(mav_type: int) -> VehicleKind:
    """plane or copter from a HEARTBEAT's MAV_TYPE."""
    return "copter" if mav_type in _COPTER_TYPES else "plane"


def profile_from_heartbeat(mav_autopilot: int, mav_type: int) -> AutopilotProfile:
    """The profile of the vehicle that sent a HEARTBEAT with these fields."""
    return profile_for(family_of(mav_autopilot), kind_of(mav_type))


def mav_type_of(kind: str) -> int:
    """MAV_TYPE a ground-station file gives a vehicle of this kind."""
    return MAV_TYPE_QUADROTOR if kind == "copter" else MAV_TYPE_FIXED_WING


def profile_names() -> tuple[str, ...]:
    return tuple(PROFILES)
