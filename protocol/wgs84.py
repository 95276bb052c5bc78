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

Two forms of each: of floats (`math`) and of numpy arrays (element by element,
as `protocol.geo` solves every cell centre at once); they run the same formula
through the same steps.

Why our own: the library we used (pymap3d) imports python-dateutil and its
time conversions with it, 25 ms of every ground station's and vehicle
process's start, for four formulas; and its scalar conversion costs 0.1-0.3 ms
where this costs a few microseconds.
"""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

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

_SCALAR: Any = math
_ARRAY: Any = SimpleNamespace(
    sin=np.sin, cos=np.cos, sqrt=np.sqrt, atan2=np.arctan2, hypot=np.hypot
)

Origin = tuple[float, float, float]
"""(latitude deg, longitude deg, height m) of a local frame's origin."""


def _to_ecef(lat_deg: Any, lon_deg: Any, alt_m: Any, m: Any) -> tuple[Any, Any, Any]:
    """Geodetic to ECEF (x, y, z) metres."""
    lat, lon = lat_deg * _RAD, lon_deg * _RAD
    sin_lat, cos_lat = m.sin(lat), m.cos(lat)
    n = A_M / m.sqrt(1.0 - E2 * sin_lat * sin_lat)  # prime vertical radius of curvature
    r = (n + alt_m) * cos_lat
    return r * m.cos(lon), r * m.sin(lon), (n * (1.0 - E2) + alt_m) * sin_lat


def _from_ecef(x: Any, y: Any, z: Any, m: Any) -> tuple[Any, Any, Any]:
    """ECEF metres to geodetic (lat deg, lon deg, height m): Bowring's iteration."""
    p = m.hypot(x, y)
    beta = m.atan2(A_M * z, B_M * p)  # the reduced latitude's first guess
    for _ in range(BOWRING_ITERATIONS):
        sin_b, cos_b = m.sin(beta), m.cos(beta)
        lat = m.atan2(z + EP2 * B_M * sin_b**3, p - E2 * A_M * cos_b**3)
        beta = m.atan2((1.0 - F) * m.sin(lat), m.cos(lat))
    sin_lat, cos_lat = m.sin(lat), m.cos(lat)
    alt = p * cos_lat + z * sin_lat - A_M * m.sqrt(1.0 - E2 * sin_lat * sin_lat)
    return lat * _DEG, m.atan2(y, x) * _DEG, alt


def _frame(origin: Origin) -> tuple[float, float, float, float, tuple[float, float, float]]:
    """The ENU frame at `origin`: the sines and cosines of its latitude and longitude, and its
    ECEF position."""
    lat0, lon0 = origin[0] * _RAD, origin[1] * _RAD
    ecef = _to_ecef(origin[0], origin[1], origin[2], _SCALAR)
    return math.sin(lat0), math.cos(lat0), math.sin(lon0), math.cos(lon0), ecef


def _enu_to_geodetic(
    east: Any, north: Any, up: Any, origin: Origin, m: Any
) -> tuple[Any, Any, Any]:
    sin_lat0, cos_lat0, sin_lon0, cos_lon0, (x0, y0, z0) = _frame(origin)
    t = cos_lat0 * up - sin_lat0 * north  # the local vector rotated into ECEF
    x = x0 + cos_lon0 * t - sin_lon0 * east
    y = y0 + sin_lon0 * t + cos_lon0 * east
    z = z0 + sin_lat0 * up + cos_lat0 * north
    return _from_ecef(x, y, z, m)


def _geodetic_to_enu(
    lat_deg: Any, lon_deg: Any, alt_m: Any, origin: Origin, m: Any
) -> tuple[Any, Any, Any]:
    sin_lat0, cos_lat0, sin_lon0, cos_lon0, (x0, y0, z0) = _frame(origin)
    x, y, z = _to_ecef(lat_deg, lon_deg, alt_m, m)
    dx, dy, dz = x - x0, y - y0, z - z0
    t = cos_lon0 * dx + sin_lon0 * dy
    east = -sin_lon0 * dx + cos_lon0 * dy
    north = -sin_lat0 * t + cos_lat0 * dz
    up = cos_lat0 * t + sin_lat0 * dz
    return east, north, up


def enu_to_geodetic(east_m: float, north_m: float, up_m: float, origin: Origin) -> Origin:
    """A point of the ENU frame at `origin` as (lat deg, lon deg, height m)."""
    lat, lon, alt = _enu_to_geodetic(east_m, north_m, up_m, origin, _SCALAR)
    return float(lat), float(lon), float(alt)


def geodetic_to_enu(lat_deg: float, lon_deg: float, alt_m: float, origin: Origin) -> Origin:
    """A geodetic point as (east m, north m, up m) in the ENU frame at `origin`."""
    east, north, up = _geodetic_to_enu(lat_deg, lon_deg, alt_m, origin, _SCALAR)
    return float(east), float(north), float(up)


def enu_to_geodetic_arrays(
    east_m: FloatArray, north_m: FloatArray, up_m: FloatArray, origin: Origin
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """`enu_to_geodetic` of each element (arrays of one shape)."""
    east, north, up = (np.asarray(a, dtype=np.float64) for a in (east_m, north_m, up_m))
    lat, lon, alt = _enu_to_geodetic(east, north, up, origin, _ARRAY)
    return np.asarray(lat), np.asarray(lon), np.asarray(alt)
