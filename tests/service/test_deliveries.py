"""The service's delivery reports judge a release as the live operation does: the reported position against ε.

A miss the vehicle states of itself is kept beside it and never decides (the emulator states the one
it believes; a real autopilot states whatever it states).
"""

from __future__ import annotations

import math

from hypothesis import given
from hypothesis import strategies as st

from gcs_planner.geodesy import local_to_geodetic
from gcs_planner.operation import judge_release
from gcs_planner.service.deliveries import DeliveryTracker, SiteTarget

ORIGIN = (34.25, 108.95, 400.0)
SITE = SiteTarget(site="a", waypoint_seq=4, release_seq=5, xy_m=(-400.0, 300.0), epsilon_m=50.0)
offsets = st.floats(-150.0, 150.0, allow_nan=False)


def _latlon(x_m: float, y_m: float) -> tuple[float, float]:
    lat, lon = local_to_geodetic(x_m, y_m, ORIGIN)
    return float(lat), float(lon)


@given(dx=offsets, dy=offsets, stated=st.none() | st.floats(0.0, 500.0))
def test_a_release_is_judged_by_its_reported_position_not_by_what_the_vehicle_states(dx, dy, stated):
    tracker = DeliveryTracker("uav1", ORIGIN, (SITE,))
    tracker.on_position(*_latlon(SITE.xy_m[0] + dx, SITE.xy_m[1] + dy))
    text = "Payload released item 5 wp 4" + ("" if stated is None else f": miss {stated:.1f} m (radius 40.0 m)")
    [rec] = tracker.on_text(text)
    j = judge_release(SITE.xy_m, (rec["x_m"], rec["y_m"]), SITE.epsilon_m)
    assert math.isclose(rec["miss_distance_m"], math.hypot(dx, dy), abs_tol=0.05)
    assert rec["miss_distance_m"] == rec["position_miss_m"] == j.miss_m
    assert rec["within_radius"] == j.within_eps
    assert rec["reported_miss_m"] == (None if stated is None else round(stated, 1))  # logged, never the judge


def test_a_reached_item_is_judged_at_the_position_reported_with_it():
    tracker = DeliveryTracker("uav1", ORIGIN, (SITE,))
    tracker.on_position(*_latlon(-405.0, 298.0))  # passes close to the site first
    [rec] = tracker.on_reached(4, *_latlon(-400.0, 380.0))  # completes the item 80 m off
    assert rec["source"] == "reached" and not rec["within_radius"]
    assert math.isclose(rec["miss_distance_m"], 80.0, abs_tol=0.05)
    assert tracker.on_reached(4) == []  # once per site
