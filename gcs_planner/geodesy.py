"""Local east/north metres about a scenario's origin ↔ WGS-84 latitude/longitude, in one place.

The planner works in a tangent plane at the origin (x = east, y = north, paper convention); MAVLink,
telemetry and ground stations speak latitude/longitude. Positions are ground footprints: points of the
plane at the origin's height (up = 0), the flying height travels separately as relative altitude.
pymap3d does the geodesy; nothing else in gcs_planner calls it. (sim/ keeps its own call: it never
imports gcs_planner.)
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import pymap3d

__all__ = ["Origin", "geodetic_to_local", "local_to_geodetic"]

Origin = tuple[float, float, float]  # lat_deg, lon_deg, alt_m (the scenario's origin)
Coordinate = float | npt.NDArray[np.float64]


def local_to_geodetic(east_m: Coordinate, north_m: Coordinate, origin: Origin) -> tuple[Coordinate, Coordinate]:
    """Latitude and longitude (deg) of local points (m east and north of ``origin``, up = 0).

    Parameters
    ----------
    east_m, north_m : float or ndarray
        Local coordinates in metres (arrays of one shape, or scalars).
    origin : (lat_deg, lon_deg, alt_m)
        The tangent point of the local frame.

    Returns
    -------
    lat_deg, lon_deg : float or ndarray
        Shaped like the inputs.
    """
    lat0, lon0, h0 = origin
    up_m = np.zeros(np.shape(east_m))
    lat, lon, _ = pymap3d.enu2geodetic(east_m, north_m, up_m, lat0, lon0, h0)
    return lat, lon


def geodetic_to_local(lat_deg: Coordinate, lon_deg: Coordinate, origin: Origin) -> tuple[Coordinate, Coordinate]:
    """East and north (m) of points at the origin's height, in the local frame of ``origin``.

    Parameters
    ----------
    lat_deg, lon_deg : float or ndarray
        WGS-84 latitude and longitude in degrees.
    origin : (lat_deg, lon_deg, alt_m)
        The tangent point of the local frame.

    Returns
    -------
    east_m, north_m : float or ndarray
        Shaped like the inputs.
    """
    lat0, lon0, h0 = origin
    east, north, _ = pymap3d.geodetic2enu(lat_deg, lon_deg, h0, lat0, lon0, h0)
    return east, north
