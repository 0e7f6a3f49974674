"""Flying uploaded missions: waypoints within their radius in calm air, releases, dead reckoning drift."""

import math

import pytest
from sim_missions import square_mission

from sim import VehicleConfig, WindConfig

UAV = VehicleConfig("uav1", 1, start_speed_m_s=15.0, airspeed_m_s=(10.0, 30.0), turn_rate_rad_s=(-0.3, 0.3),
                    tangential_accel_m_s2=(-3.0, 3.0), start_heading_rad=0.0)
GUSTY = WindConfig(mean_m_s=(2.0, 1.0), covariance_m2_s=((0.6, 0.2), (0.2, 0.5)), support_lo_m_s=(0.0, -1.0), support_hi_m_s=(4.0, 3.0))


def _fly(emulator_factory, gcs_for, items, **kw):
    emu = emulator_factory([UAV], speedup=100.0, **kw)
    v = emu.vehicle("uav1")
    g = gcs_for(emu)
    g.connect()
    assert g.upload(items).result == 0
    assert g.command(400, 1) == 0
    assert g.command(300) == 0
    assert v.wait_until(lambda x: x.state["mission_complete"], 30.0), v.state
    return v, g


def test_calm_gnss_flight_reaches_every_waypoint_within_its_radius(emulator_factory, gcs_for):
    items = square_mission()
    v, g = _fly(emulator_factory, gcs_for, items)
    log = v.flight_log
    nav = [it for it in items if it["command"] == 16]
    reached = {r["seq"]: r for r in log["reached"]}
    assert set(reached) >= {it["seq"] for it in nav}
    for it in nav:
        assert reached[it["seq"]]["believed_distance_m"] <= it["param2"], it["seq"]
    assert len(log["deliveries"]) == 4
    for dlv in log["deliveries"]:
        assert dlv["miss_distance_m"] <= dlv["acceptance_radius_m"]
        assert dlv["waypoint_seq"] == dlv["release_seq"] - 1


def test_limits_hold_along_the_track(emulator_factory, gcs_for):
    v, _ = _fly(emulator_factory, gcs_for, square_mission())
    pos = v.positions
    assert len(pos) > 100
    for a, b in zip(pos, pos[1:], strict=False):
        dt = b.time_s - a.time_s
        dpsi = (b.heading_rad - a.heading_rad + math.pi) % (2 * math.pi) - math.pi
        assert abs(dpsi) <= 0.3 * dt + 1e-6
        assert -3.0 * dt - 1e-6 <= b.airspeed_m_s - a.airspeed_m_s <= 3.0 * dt + 1e-6
        assert 10.0 - 1e-9 <= b.airspeed_m_s <= 30.0 + 1e-9


def test_release_and_mission_events_are_announced(emulator_factory, gcs_for):
    v, g = _fly(emulator_factory, gcs_for, square_mission())
    texts, reached = [], []
    while (m := g.recv(["STATUSTEXT", "MISSION_ITEM_REACHED"], 0.3)) is not None:
        if m.get_type() == "STATUSTEXT":
            texts.append(m.text)
        else:
            reached.append(m.seq)
    assert sum("Payload released" in t for t in texts) == 4
    assert {0, 2, 4, 6} <= set(reached)


def test_dead_reckoning_drifts_from_belief_by_the_gusts_only(emulator_factory, gcs_for):
    v, _ = _fly(emulator_factory, gcs_for, square_mission(), wind=GUSTY, navigation="dead-reckoning", seed=5)
    pos = v.positions
    start = next(p for p in pos if p.airspeed_m_s > 0)
    r = (2.0, 2.0)  # the support box's largest distance from μ per axis
    drifted = 0.0
    for p in pos:
        t = p.time_s - start.time_s
        dx = p.true_xy_m[0] - p.believed_xy_m[0]
        dy = p.true_xy_m[1] - p.believed_xy_m[1]
        # the integrated gust stays inside the box of half-widths T·r (paper eq. 80)
        assert abs(dx) <= r[0] * (t + 1.0) and abs(dy) <= r[1] * (t + 1.0)
        drifted = max(drifted, math.hypot(dx, dy))
    assert drifted > 1.0
    for dlv in v.flight_log["deliveries"]:
        assert dlv["believed_miss_m"] <= dlv["acceptance_radius_m"] + 1e-6
        assert dlv["miss_distance_m"] != pytest.approx(dlv["believed_miss_m"], abs=1e-3)


def test_mean_wind_only_dead_reckoning_is_exact(emulator_factory, gcs_for):
    steady = WindConfig(mean_m_s=(3.0, -2.0), support_lo_m_s=(3.0, -2.0), support_hi_m_s=(3.0, -2.0))
    v, _ = _fly(emulator_factory, gcs_for, square_mission(), wind=steady, navigation="dead-reckoning")
    for p in v.positions:
        assert math.dist(p.true_xy_m, p.believed_xy_m) < 1e-6
    assert all(d.within_radius for d in v.deliveries)


def test_gnss_under_gusts_still_delivers_within_radius(emulator_factory, gcs_for):
    v, _ = _fly(emulator_factory, gcs_for, square_mission(), wind=GUSTY, seed=2)
    assert len(v.deliveries) == 4
    assert all(d.within_radius for d in v.deliveries)


def test_flight_log_is_written_as_json_on_stop(emulator_factory, gcs_for, tmp_path):
    import json

    v, _ = _fly(emulator_factory, gcs_for, square_mission(), log_dir=tmp_path)
    v.stop()
    data = json.loads((tmp_path / "uav1.json").read_text())
    assert len(data["deliveries"]) == 4 and data["positions"] and data["events"]
