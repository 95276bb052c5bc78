"""WGS84 geodesy: geodetic <-> Earth-centred (ECEF) <-> local east-north-up (ENU) metres.

The conversions `protocol.geo` maps cells to latitude and longitude with, on
the WGS84 ellipsoid (NIMA TR8350.2): heights above the ellipsoid, the local
tangent plane at an origin, angles in degrees. Each is a closed formula but
one: ECEF to geodetic latitude is Bowring's iteration on the reduced latitude
(B. R. Bowring, "Transformation from spatial to geographical coordinates",
Survey Review 23, 1976), a fixed `BOWRING_ITERATIONS` times, which is exact to
the last bits of a double for any point within tens of kilometres of the
surface (tests/protocol/test_protocol_wgs84.py holds it to pymap3d's
conversions, and to round trips, over the globe).

Why our own: the library we used (pymap3d) imports python-dateutil and its
time conversions with it into every ground station's and vehicle process's
start, for four formulas, and its scalar conversion goes through numpy.
"""

from __future__ import annotations

import math

A_M = 6_378_137.0
"""WGS84 semi-major axis."""
F = 1.0 / 298.257_223_563
"""WGS84 flattening."""
B_M = A_M * (1.0 - F)
"""WGS84 semi-minor axis."""
E2 = F * (2.0 - F)
"""First eccentricity squared."""
EP2 = E2 / (1.0 - E2)
"""Second eccentricity squared."""

BOWRING_ITERATIONS = 3
"""Bowring's iteration converges cubically: one step is within 0.1 mm of the surface, three
leave nothing for a double to tell."""

_RAD = math.pi / 180.0
_DEG = 180.0 / math.pi

Origin = tuple[float, float, float]
"""(latitude deg, longitude deg, height m) of a local frame's origin."""


def _to_ecef(lat_deg: float, lon_deg: float, alt_m: float) -> tuple[float, float, float]:
    """Geodetic to ECEF (x, y, z) metres."""
    lat, lon = lat_deg * _RAD, lon_deg * _RAD
    sin_lat, cos_lat = math.sin(lat), math.cos(lat)
    n = A_M / math.sqrt(1.0 - E2 * sin_lat * sin_lat)  # prime vertical radius of curvature
    r = (n + alt_m) * cos_lat
    return r * math.cos(lon), r * math.sin(lon), (n * (1.0 - E2) + alt_m) * sin_lat


def _from_ecef(x: float, y: float, z: float) -> tuple[float, float, float]:
    """ECEF metres to geodetic (lat deg, lon deg, height m): Bowring's iteration."""
    p = math.hypot(x, y)
    beta = math.atan2(A_M * z, B_M * p)  # the reduced latitude's first guess
    lat = beta
    for _ in range(BOWRING_ITERATIONS):
        sin_b, cos_b = math.sin(beta), math.cos(beta)
        lat = math.atan2(z + EP2 * B_M * sin_b**3, p - E2 * A_M * cos_b**3)
        beta = math.atan2((1.0 - F) * math.sin(lat), math.cos(lat))
    sin_lat, cos_lat = math.sin(lat), math.cos(lat)
    alt = p * cos_lat + z * sin_lat - A_M * math.sqrt(1.0 - E2 * sin_lat * sin_lat)
    return lat * _DEG, math.atan2(y, x) * _DEG, alt


def _frame(origin: Origin) -> tuple[float, float, float, float, tuple[float, float, float]]:
    """The ENU frame at `origin`: the sines and cosines of its latitude and longitude, and its
    ECEF position."""
    lat0, lon0 = origin[0] * _RAD, origin[1] * _RAD
    ecef = _to_ecef(*origin)
    return math.sin(lat0), math.cos(lat0), math.sin(lon0), math.cos(lon0), ecef


def enu_to_geodetic(east_m: float, north_m: float, up_m: float, origin: Origin) -> Origin:
    """A point of the ENU frame at `origin` as (lat deg, lon deg, height m)."""
    sin_lat0, cos_lat0, sin_lon0, cos_lon0, (x0, y0, z0) = _frame(origin)
    t = cos_lat0 * up_m - sin_lat0 * north_m  # the local vector rotated into ECEF
    x = x0 + cos_lon0 * t - sin_lon0 * east_m
    y = y0 + sin_lon0 * t + cos_lon0 * east_m
    z = z0 + sin_lat0 * up_m + cos_lat0 * north_m
    return _from_ecef(x, y, z)


def geodetic_to_enu(lat_deg: float, lon_deg: float, alt_m: float, origin: Origin) -> Origin:
    """A geodetic point as (east m, north m, up m) in the ENU frame at `origin`."""
    sin_lat0, cos_lat0, sin_lon0, cos_lon0, (x0, y0, z0) = _frame(origin)
    x, y, z = _to_ecef(lat_deg, lon_deg, alt_m)
    dx, dy, dz = x - x0, y - y0, z - z0
    t = cos_lon0 * dx + sin_lon0 * dy
    east = -sin_lon0 * dx + cos_lon0 * dy
    north = -sin_lat0 * t + cos_lat0 * dz
    return east, north, cos_lat0 * t + sin_lat0 * dz
