"""Local tangent plane around a home point, to and from WGS-84 latitude/longitude.

The world works in east/north/up metres around home; MAVLink speaks NED and degrees.
The plane uses the WGS-84 radii of curvature at home and is exactly invertible. Against an exact
ECEF east/north/up conversion it is off by about 0.9 m at 4 km from home, 8 m at 12 km and 12 m
at 15 km (an output review, thirty-fifth round): well under a search's 95 % radius, and the
companion and the SITL share this module, so they agree bit for bit. A real autopilot's local
frame (PX4: an azimuthal equidistant projection about its EKF origin) may differ by more at
range; the companion's lat/lon of an estimate is taken from home with this module.
"""

from __future__ import annotations

import math

import numpy as np

WGS84_A_M = 6378137.0
WGS84_F = 1.0 / 298.257223563
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)


def _radii_m(lat0_deg: float) -> tuple[float, float]:
    """Meridian (north) and prime-vertical (east) radii of curvature at lat0."""
    s = math.sin(math.radians(lat0_deg))
    w = math.sqrt(1.0 - WGS84_E2 * s * s)
    r_north = WGS84_A_M * (1.0 - WGS84_E2) / w**3
    r_east = WGS84_A_M / w
    return r_north, r_east


def geodetic_to_enu(lat_deg, lon_deg, alt_m, lat0_deg: float, lon0_deg: float, alt0_m: float = 0.0):
    """Latitude/longitude/altitude to (east, north, up) metres around (lat0, lon0, alt0)."""
    r_north, r_east = _radii_m(lat0_deg)
    cos0 = math.cos(math.radians(lat0_deg))
    north = np.radians(np.asarray(lat_deg, dtype=float) - lat0_deg) * r_north
    east = np.radians(np.asarray(lon_deg, dtype=float) - lon0_deg) * r_east * cos0
    up = np.asarray(alt_m, dtype=float) - alt0_m
    return np.stack([east, north, up], axis=-1)


def enu_to_geodetic(enu_m, lat0_deg: float, lon0_deg: float, alt0_m: float = 0.0):
    """(east, north, up) metres around (lat0, lon0, alt0) to (lat_deg, lon_deg, alt_m)."""
    enu = np.asarray(enu_m, dtype=float)
    r_north, r_east = _radii_m(lat0_deg)
    cos0 = math.cos(math.radians(lat0_deg))
    lat = lat0_deg + np.degrees(enu[..., 1] / r_north)
    lon = lon0_deg + np.degrees(enu[..., 0] / (r_east * cos0))
    alt = alt0_m + enu[..., 2]
    return lat, lon, alt


def enu_to_ned(enu):
    """Swap a vector (or array of vectors) between ENU and NED; the map is its own inverse."""
    a = np.asarray(enu, dtype=float)
    return np.stack([a[..., 1], a[..., 0], -a[..., 2]], axis=-1)


ned_to_enu = enu_to_ned


def geodetic_to_ned(lat_deg, lon_deg, alt_m, lat0_deg: float, lon0_deg: float, alt0_m: float = 0.0):
    return enu_to_ned(geodetic_to_enu(lat_deg, lon_deg, alt_m, lat0_deg, lon0_deg, alt0_m))


def ned_to_geodetic(ned_m, lat0_deg: float, lon0_deg: float, alt0_m: float = 0.0):
    return enu_to_geodetic(ned_to_enu(ned_m), lat0_deg, lon0_deg, alt0_m)


def dms_to_deg(deg: float, minutes: float, seconds: float) -> float:
    """31°35'18" -> 31.588333..."""
    sign = -1.0 if deg < 0 else 1.0
    return sign * (abs(deg) + minutes / 60.0 + seconds / 3600.0)
