"""The autopilot profiles: one per flavour, found from a HEARTBEAT, and what the builder does with them."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

sys.path.insert(0, str(Path(__file__).parents[1] / "mission"))
from plans import make_plan  # noqa: E402

from gcs_planner.autopilots import (  # noqa: E402
    FAMILIES,
    KINDS,
    MODE_FLAG_CUSTOM_MODE_ENABLED,
    PROFILES,
    SPEED_TYPE_AIRSPEED,
    SPEED_TYPE_GROUNDSPEED,
    Param2Rule,
    mav_type_of,
    profile_for,
    profile_from_heartbeat,
)
from gcs_planner.errors import InputError  # noqa: E402
from gcs_planner.mission import Mission, MissionOptions, build_mission  # noqa: E402
from gcs_planner.mission._items import CMD_DO_CHANGE_SPEED, CMD_NAV_WAYPOINT, FRAME_GLOBAL  # noqa: E402


@pytest.mark.parametrize("family", FAMILIES)
@pytest.mark.parametrize("kind", KINDS)
def test_a_heartbeat_names_the_profile_it_came_from(family, kind):
    p = profile_for(family, kind)
    assert profile_from_heartbeat(p.mav_autopilot, mav_type_of(kind)) is p
    assert p.first_mission_seq == (1 if p.home_at_seq0 else 0)
    assert p.wpl_home_line == ("item" if p.home_at_seq0 else "added")


def test_the_five_flavours_the_project_knows():
    names = {p.name for p in PROFILES.values()}
    assert {"arduplane", "arducopter", "px4-fixed-wing", "px4-multicopter", "generic"} <= names
    assert profile_for("ardupilot", "plane").param2 == Param2Rule.WHOLE_METRES
    assert profile_for("ardupilot", "copter").param2 == Param2Rule.IGNORED
    assert profile_for("px4", "plane").param2 == Param2Rule.LOWER_BOUND
    assert profile_for("px4", "copter").param2 == Param2Rule.HONOURED
    assert profile_from_heartbeat(99, 1).family == "generic"  # an unknown autopilot flies as generic
    assert profile_from_heartbeat(12, 13).name == "px4-multicopter"  # a hexarotor is a copter


@pytest.mark.parametrize("bad", [("apm", "plane"), ("px4", "boat")])
def test_an_unknown_flavour_is_named(bad):
    with pytest.raises(InputError, match=bad[0] if bad[0] == "apm" else "boat"):
        profile_for(*bad)


def _heartbeat_custom_mode(profile, params):
    """What a vehicle of this profile reports after DO_SET_MODE with ``params`` (the spec's encoding)."""
    if profile.modes.encoding == "px4":
        return (int(params[1]) << 16) | (int(params[2]) << 24), 0
    if profile.modes.encoding == "ardupilot":
        assert params[0] == MODE_FLAG_CUSTOM_MODE_ENABLED
        return int(params[1]), 0
    return 0, int(params[0])


@given(st.sampled_from(sorted(PROFILES)), st.data())
def test_set_mode_and_the_heartbeat_name_agree(name, data):
    p = PROFILES[name]
    names = list(p.modes.custom or p.modes.base_flags)
    mode = data.draw(st.sampled_from(names))
    custom, base = _heartbeat_custom_mode(p, p.modes.set_mode_params(mode))
    assert p.modes.name(base, custom) == mode


def test_generic_modes_are_base_mode_flags_not_px4_numbers():
    g = profile_for("generic")
    assert g.modes.custom == {}
    assert g.modes.name(4 | 128, 0) == "AUTO"
    with pytest.raises(InputError, match="mode 'RTL'"):
        g.modes.set_mode_params("RTL")


@pytest.mark.parametrize(("family", "kind"), [("ardupilot", "plane"), ("ardupilot", "copter"), ("px4", "plane"), ("px4", "copter"), ("generic", "plane")])
def test_the_builder_follows_the_profile(family, kind):
    plan = make_plan()  # the scenario says generic; the profile decides
    m = build_mission(plan, "uav1", profile=profile_for(family, kind))
    assert (m.autopilot, m.vehicle_kind) == (family, kind)
    assert (m.items[0].frame == FRAME_GLOBAL and m.items[0].command == CMD_NAV_WAYPOINT) == m.profile.home_at_seq0
    speeds = [it for it in m.items if it.command == CMD_DO_CHANGE_SPEED]
    assert {it.param1 for it in speeds} == {float(m.profile.speed_type)}
    assert (m.profile.param2_warning("uav1") is None) == (not any("acceptance radius" in w or "finish line" in w for w in m.warnings))
    assert Mission.from_dict(m.to_dict()).profile is m.profile


def test_a_copter_is_commanded_its_planned_ground_speed():
    plan = make_plan(speeds_m_s=(20.0, 20.0, 30.0, 30.0, 15.0, 15.0))
    traj = plan.vehicle("uav1").route.trajectory
    t, x, y = (np.asarray(v, float) for v in (traj.t_s, traj.x_m, traj.y_m))
    flown = np.hypot(np.diff(x), np.diff(y)) / np.diff(t)  # the planned speed over ground per step
    ground = build_mission(plan, "uav1", profile=profile_for("px4", "copter"))
    air = build_mission(plan, "uav1", profile=profile_for("px4", "plane"))
    g = [it for it in ground.items if it.command == CMD_DO_CHANGE_SPEED]
    a = [it for it in air.items if it.command == CMD_DO_CHANGE_SPEED]
    assert {it.param1 for it in g} == {SPEED_TYPE_GROUNDSPEED} and {it.param1 for it in a} == {SPEED_TYPE_AIRSPEED}
    assert sorted({round(it.param2, 1) for it in g}) == sorted({round(float(v), 1) for v in flown})


def test_a_release_the_profile_cannot_run_is_refused():
    from dataclasses import replace

    no_servo = replace(profile_for("px4", "plane"), release_commands=("gripper",))
    with pytest.raises(InputError, match="no 'servo' release"):
        build_mission(make_plan(), "uav1", MissionOptions(release="servo"), profile=no_servo)
    assert math.isfinite(build_mission(make_plan(), "uav1", profile=no_servo).items[0].param2)


def test_profile_names_literal_lists_every_profile():
    from typing import get_args

    from gcs_planner.autopilots import PROFILES, ProfileName

    assert set(get_args(ProfileName)) == set(PROFILES)
