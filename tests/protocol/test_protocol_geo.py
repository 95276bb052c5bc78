"""Grid <-> ENU <-> WGS84: exact to the cell, millimetres in metres."""

from __future__ import annotations

import random
from dataclasses import replace

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from protocol.geo import (
    CellLookup,
    GridGeo,
    _en_to_latlon,
    deg_to_e7,
    e7_to_deg,
    scenario_geo,
)
from scenarios import load_scenario

PAPER = GridGeo(
    origin_lat_deg=32.0,
    origin_lon_deg=118.8,
    origin_alt_m=30.0,
    cell_size_x_m=1000.0,
    cell_size_y_m=1000.0,
    n_cells_x=100,
    n_cells_y=100,
)

grids = st.builds(
    GridGeo,
    origin_lat_deg=st.floats(-70, 70),
    origin_lon_deg=st.floats(-179, 179),
    origin_alt_m=st.floats(-100, 3000),
    cell_size_x_m=st.floats(10, 2000),
    cell_size_y_m=st.floats(10, 2000),
    n_cells_x=st.integers(1, 120),
    n_cells_y=st.integers(1, 120),
)


@st.composite
def grid_and_cell(draw: st.DrawFn) -> tuple[GridGeo, int, int]:
    grid = draw(grids)
    return grid, draw(st.integers(0, grid.n_cells_x - 1)), draw(st.integers(0, grid.n_cells_y - 1))


def test_cell_centre_convention() -> None:
    assert PAPER.cell_to_enu(0, 0) == (500.0, 500.0)
    assert PAPER.cell_to_enu(3, 7) == (3500.0, 7500.0)
    assert PAPER.cell_to_km(99, 0) == (99.5, 0.5)
    assert PAPER.width_m == 100_000.0 and PAPER.height_m == 100_000.0


def test_origin_is_south_west_corner() -> None:
    lat, lon = PAPER.km_to_latlon(0.0, 0.0)
    assert lat == pytest.approx(32.0, abs=1e-12) and lon == pytest.approx(118.8, abs=1e-12)
    north_east = PAPER.cell_to_latlon(99, 99)
    assert north_east.lat_deg > 32.0 and north_east.lon_deg > 118.8
    east = PAPER.cell_to_latlon(99, 0)
    assert east.lon_deg > 118.8 + 0.9  # ~1.06 deg of longitude per 100 km at 32 N


def test_enu_to_cell_bounds_and_clamping() -> None:
    assert PAPER.enu_to_cell(0.0, 0.0) == CellLookup(0, 0, True)
    assert PAPER.enu_to_cell(999.999, 1000.0) == CellLookup(0, 1, True)
    assert PAPER.enu_to_cell(-0.001, 500.0) == CellLookup(0, 0, False)
    assert PAPER.enu_to_cell(100_000.0, 500.0) == CellLookup(99, 0, False)
    assert PAPER.enu_to_cell(5e6, -5e6) == CellLookup(99, 0, False)


def test_altitude_does_not_change_the_cell() -> None:
    lat, lon = PAPER.cell_to_latlon(90, 90)
    east_m, north_m = PAPER.cell_to_enu(90, 90)
    up_m = PAPER.geodetic_to_enu(lat, lon, 30.0).up_m
    assert up_m < -500.0  # the surface falls away below the tangent plane
    assert PAPER.km_to_geodetic(90.5, 90.5, alt_m=500.0).alt_m == 500.0
    assert PAPER.geodetic_to_km(lat, lon) == pytest.approx((90.5, 90.5), abs=1e-9)
    assert PAPER.latlon_to_en(lat, lon) == pytest.approx((east_m, north_m), abs=1e-6)


@settings(deadline=None)
@given(grid_and_cell())
def test_cell_round_trips_are_exact(case: tuple[GridGeo, int, int]) -> None:
    grid, ix, iy = case
    assert grid.latlon_to_cell(*grid.cell_to_latlon(ix, iy)) == (ix, iy, True)
    assert grid.e7_to_cell(*grid.cell_to_e7(ix, iy)) == (ix, iy, True)
    assert grid.km_to_cell(*grid.cell_to_km(ix, iy)) == (ix, iy, True)
    assert grid.enu_to_cell(*grid.cell_to_enu(ix, iy)) == (ix, iy, True)


@settings(deadline=None)
@given(
    grids,
    st.floats(-0.2, 1.2),
    st.floats(-0.2, 1.2),
    st.floats(-500, 5000),
)
def test_metre_round_trips_within_a_millimetre(
    grid: GridGeo, fx: float, fy: float, up_m: float
) -> None:
    east_m, north_m = fx * grid.width_m, fy * grid.height_m
    # 3-D: ENU -> WGS84 -> ENU
    point = grid.enu_to_geodetic(east_m, north_m, up_m)
    back = grid.geodetic_to_enu(*point)
    assert back == pytest.approx((east_m, north_m, up_m), abs=1e-3)
    # horizontal: east/north -> lat/lon -> east/north
    assert grid.latlon_to_en(*grid.en_to_latlon(east_m, north_m)) == pytest.approx(
        (east_m, north_m), abs=1e-3
    )
    # planner km -> lat/lon/alt -> km
    x_km, y_km = east_m / 1000.0, north_m / 1000.0
    geo = grid.km_to_geodetic(x_km, y_km)
    assert geo.alt_m == grid.origin_alt_m
    assert grid.geodetic_to_km(geo.lat_deg, geo.lon_deg) == pytest.approx((x_km, y_km), abs=1e-6)


@given(st.integers(-1_800_000_000, 1_800_000_000))
def test_e7_helpers_round_trip(e7: int) -> None:
    assert deg_to_e7(e7_to_deg(e7)) == e7


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("origin_lat_deg", 90.0),
        ("origin_lon_deg", 200.0),
        ("cell_size_x_m", 0.0),
        ("cell_size_y_m", -1.0),
        ("n_cells_x", 0),
        ("n_cells_y", 70000),
    ],
)
def test_bad_grid_names_the_field(field: str, value: float) -> None:
    kwargs = {
        "origin_lat_deg": 0.0,
        "origin_lon_deg": 0.0,
        "origin_alt_m": 0.0,
        "cell_size_x_m": 1.0,
        "cell_size_y_m": 1.0,
        "n_cells_x": 1,
        "n_cells_y": 1,
        field: value,
    }
    with pytest.raises(ValueError, match=f"GridGeo.{field}"):
        GridGeo(**kwargs)  # type: ignore[arg-type]


def test_a_remembered_lat_lon_is_the_solved_one_and_is_not_solved_again() -> None:
    south = replace(PAPER, origin_lat_deg=-32.0)
    first = PAPER.en_to_latlon(12_345.5, 67_890.25)
    before = _en_to_latlon.cache_info()
    again = PAPER.en_to_latlon(12_345.5, 67_890.25)
    assert again == first == PAPER._solve_latlon(12_345.5, 67_890.25)
    assert _en_to_latlon.cache_info().hits == before.hits + 1
    assert south.en_to_latlon(12_345.5, 67_890.25).lat_deg < 0  # keyed by the grid too


def test_a_cell_s_deg_e7_are_its_solved_centre_rounded() -> None:
    geo = scenario_geo(load_scenario("paper"))
    rng = random.Random(14)
    corners = [(0, 0), (geo.n_cells_x - 1, 0), (0, geo.n_cells_y - 1)]
    cells = [*corners, (geo.n_cells_x - 1, geo.n_cells_y - 1), (-1, geo.n_cells_y)]
    cells += [(rng.randrange(geo.n_cells_x), rng.randrange(geo.n_cells_y)) for _ in range(50)]
    for ix, iy in cells:
        solved = geo.cell_to_latlon(ix, iy)
        assert geo.cell_to_e7(ix, iy) == (deg_to_e7(solved.lat_deg), deg_to_e7(solved.lon_deg))
