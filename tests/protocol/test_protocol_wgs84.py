"""WGS84 geodesy: our formulas against known points, their own inverses, and pymap3d's."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from protocol import wgs84

origins = st.tuples(st.floats(-85, 85), st.floats(-180, 180), st.floats(-500, 5000))
offsets = st.tuples(st.floats(-300e3, 300e3), st.floats(-300e3, 300e3), st.floats(-3e3, 20e3))


def test_the_ellipsoid_is_wgs84() -> None:
    a_m, f, b_m, e2 = wgs84.A_M, wgs84.F, wgs84.B_M, wgs84.E2
    assert a_m == 6_378_137.0 and 1.0 / f == pytest.approx(298.257_223_563)
    assert b_m == pytest.approx(6_356_752.314_245, abs=1e-6)
    assert e2 == pytest.approx(6.694_379_990_14e-3, rel=1e-11)


def test_known_points_of_the_ellipsoid() -> None:
    equator = wgs84._to_ecef(0.0, 0.0, 0.0)
    assert equator == pytest.approx((wgs84.A_M, 0.0, 0.0), abs=1e-9)
    pole = wgs84._to_ecef(90.0, 0.0, 0.0)
    assert pole == pytest.approx((0.0, 0.0, wgs84.B_M), abs=1e-6)
    assert wgs84._from_ecef(0.0, 0.0, wgs84.B_M + 10.0) == pytest.approx(
        (90.0, 0.0, 10.0), abs=1e-9
    )
    assert wgs84._from_ecef(0.0, -wgs84.A_M - 5.0, 0.0) == pytest.approx(
        (0.0, -90.0, 5.0), abs=1e-9
    )


def test_the_origin_and_its_up_axis() -> None:
    origin = (32.0, 118.8, 30.0)
    assert wgs84.enu_to_geodetic(0.0, 0.0, 0.0, origin) == pytest.approx(origin, abs=1e-9)
    assert wgs84.enu_to_geodetic(0.0, 0.0, 250.0, origin) == pytest.approx(
        (32.0, 118.8, 280.0), abs=1e-9
    )
    assert wgs84.geodetic_to_enu(*origin, origin) == pytest.approx((0.0, 0.0, 0.0), abs=1e-9)
    east, north, _ = wgs84.geodetic_to_enu(32.0, 118.81, 30.0, origin)
    # a hundredth of a degree east: that arc of the parallel, of radius (N + h) cos(lat)
    sin_lat = math.sin(math.radians(32.0))
    n = wgs84.A_M / math.sqrt(1.0 - wgs84.E2 * sin_lat**2)
    arc = (n + 30.0) * math.cos(math.radians(32.0)) * math.radians(0.01)
    assert east == pytest.approx(arc, abs=1e-3) and abs(north) < 0.1


@settings(max_examples=300, deadline=None)
@given(origins, offsets)
def test_enu_round_trips_within_a_micrometre(
    origin: tuple[float, float, float], offset: tuple[float, float, float]
) -> None:
    lat, lon, alt = wgs84.enu_to_geodetic(*offset, origin)
    assert wgs84.geodetic_to_enu(lat, lon, alt, origin) == pytest.approx(offset, abs=1e-6)


@settings(max_examples=300, deadline=None)
@given(origins, offsets)
def test_the_same_conversions_as_pymap3d(
    origin: tuple[float, float, float], offset: tuple[float, float, float]
) -> None:
    """The library we used before: within 1e-12 degrees and a micrometre."""
    pymap3d = pytest.importorskip("pymap3d", reason="pymap3d (the test extra) is not installed")
    lat, lon, alt = wgs84.enu_to_geodetic(*offset, origin)
    ref = pymap3d.enu2geodetic(*offset, *origin)
    assert abs(lat - float(ref[0])) < 1e-12
    assert abs((lon - float(ref[1]) + 180.0) % 360.0 - 180.0) < 1e-12
    assert alt == pytest.approx(float(ref[2]), abs=1e-6)
    back = pymap3d.geodetic2enu(lat, lon, alt, *origin)
    assert wgs84.geodetic_to_enu(lat, lon, alt, origin) == pytest.approx(
        tuple(float(v) for v in back), abs=1e-6
    )
