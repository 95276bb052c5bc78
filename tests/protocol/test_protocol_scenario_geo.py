"""The scenario's grid on the globe (`scenario_geo`): what the ground station sends comes back
exact (priors out, assignment points out, positions in)."""

from __future__ import annotations

from protocol.geo import scenario_geo
from scenarios import Scenario
from scenarios.grid import cell_centres_km, quantize_km
from scenarios.priors import scenario_priors


def test_the_grid_is_the_scenarios(paper: Scenario) -> None:
    geo = scenario_geo(paper)
    assert (geo.n_cells_x, geo.n_cells_y) == (paper.area.cells_x, paper.area.cells_y)
    assert geo.width_m == paper.area.size_km_x * 1000.0
    assert (geo.origin_lat_deg, geo.origin_lon_deg) == (paper.origin.lat_deg, paper.origin.lon_deg)


def test_an_assignment_point_maps_back_to_its_cell(paper: Scenario) -> None:
    geo = scenario_geo(paper)
    for cell in [(0, 0), (92, 52), (99, 99), (7, 82)]:
        lookup = geo.e7_to_cell(*geo.cell_to_e7(*cell))
        assert (lookup.ix, lookup.iy, lookup.in_bounds) == (*cell, True)


def test_priors_round_trip_to_the_simulators_float(paper: Scenario) -> None:
    geo = scenario_geo(paper)
    for p in scenario_priors(paper):
        x, y = geo.latlon_to_km(*geo.km_to_latlon(*p.position_km))
        assert (quantize_km(x), quantize_km(y)) == p.position_km


def test_cell_centres_round_trip_in_km(paper: Scenario) -> None:
    geo = scenario_geo(paper)
    centre = cell_centres_km(paper.area, [37, 61])
    x, y = geo.latlon_to_km(*geo.km_to_latlon(float(centre[0]), float(centre[1])))
    assert (quantize_km(x), quantize_km(y)) == (quantize_km(centre[0]), quantize_km(centre[1]))
