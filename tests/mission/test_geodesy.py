"""Local east/north ↔ latitude/longitude (gcs_planner.geodesy): inverse of each other, right scale."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs_planner.geodesy import geodetic_to_local, local_to_geodetic

ORIGIN = (47.397742, 8.545594, 488.0)


def test_north_and_east_have_the_ellipsoids_scale():
    lat, lon = local_to_geodetic(0.0, 1000.0, (0.0, 0.0, 0.0))
    # a meridian degree at the equator is 110 574 m (WGS-84)
    assert lat == pytest.approx(1000.0 / 110_574.3, rel=1e-4) and abs(lon) < 1e-12
    lat, lon = local_to_geodetic(1000.0, 0.0, (0.0, 0.0, 0.0))
    assert lon == pytest.approx(1000.0 / 111_319.5, rel=1e-4) and abs(lat) < 1e-6


@settings(max_examples=60, deadline=None)
@given(
    st.floats(-20_000, 20_000),
    st.floats(-20_000, 20_000),
    st.floats(-70, 70),
    st.floats(-179, 179),
)
def test_the_two_directions_undo_each_other(east_m, north_m, lat0, lon0):
    origin = (lat0, lon0, 100.0)
    lat, lon = local_to_geodetic(east_m, north_m, origin)
    e, n = geodetic_to_local(lat, lon, origin)
    # a footprint of the tangent plane lies d²/2R below the origin's height, where it is re-read:
    # that moves it horizontally by about d³/2R² (1 mm at 4.3 km, the mission check allows 2 cm)
    d_m = math.hypot(east_m, north_m)
    assert math.hypot(float(e) - east_m, float(n) - north_m) <= d_m**3 / 6.3e6**2 + 1e-6


def test_arrays_keep_their_shape():
    east = np.array([0.0, 100.0, -250.0])
    north = np.array([10.0, 0.0, 3.0])
    lat, lon = local_to_geodetic(east, north, ORIGIN)
    assert np.shape(lat) == np.shape(lon) == (3,)
    e, n = geodetic_to_local(lat, lon, ORIGIN)
    assert np.allclose(e, east, atol=1e-3) and np.allclose(n, north, atol=1e-3)
