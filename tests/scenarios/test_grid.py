"""The grid geometry of `scenarios.grid` that the sensor, the metrics and the search map share."""

from __future__ import annotations

import numpy as np
import pytest

from scenarios.grid import cells_in_circles
from scenarios.model import Area

AREA = Area(size_km_x=10.0, size_km_y=7.5, cells_x=40, cells_y=25)


@pytest.mark.parametrize("strict", [True, False])
@pytest.mark.parametrize(
    ("centre", "radius_km"),
    [
        ((5.0, 3.0), 1.125),  # cell centres on the circle
        ((0.0, 0.0), 2.0),  # a corner
        ((9.9, 7.4), 0.3),
        ((-3.0, 4.0), 3.5),  # centre outside the area
        ((5.0, 3.75), 50.0),  # covers everything
        ((3.125, 2.85), 0.0),
        ((2.0, 2.0), -1.0),
        ((float("nan"), 2.0), 1.0),
    ],
)
def test_cells_in_circles_cuts_no_cell(
    centre: tuple[float, float], radius_km: float, strict: bool
) -> None:
    """Testing a circle's bounding box only gives the mask of testing every cell."""
    xs = (np.arange(AREA.cells_x) + 0.5) * AREA.cell_km_x
    ys = (np.arange(AREA.cells_y) + 0.5) * AREA.cell_km_y
    d2 = (xs[:, None] - centre[0]) ** 2 + (ys[None, :] - centre[1]) ** 2
    r2 = radius_km * radius_km
    whole = d2 < r2 if strict else d2 <= r2
    got = cells_in_circles(AREA, [centre], [radius_km], strict=strict)
    assert np.array_equal(got, whole)
