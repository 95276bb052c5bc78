"""Algorithm 1 (the search map) line by line, and the partition of Sect. 2.3.1."""

from __future__ import annotations

import numpy as np

from gcs.cs.partition import make_partition
from gcs.cs.search_map import SearchMap
from scenarios.model import Area, ThreatSpec

AREA = Area(size_km_x=6.0, size_km_y=6.0, cells_x=6, cells_y=6)


def fresh() -> SearchMap:
    return SearchMap(AREA, infimum=0.1, tau=0.9, gamma=0.2, radius_km=1.0)


def test_initial_map_is_zero() -> None:
    assert (fresh().values == 0).all()  # line 2


def test_detect_range_is_stamped_to_one() -> None:
    m = fresh()
    m.update([[2, 2]], np.zeros((0, 2)), ())
    expected = np.zeros((6, 6))
    for c in [(2, 2), (1, 2), (3, 2), (2, 1), (2, 3)]:  # centres within 1 km of (2.5, 2.5)
        expected[c] = 1.0
    assert np.array_equal(m.values, expected)  # lines 9-12


def test_decay_then_infimum_and_never_searched_stays_zero() -> None:
    m = fresh()
    m.update([[2, 2]], np.zeros((0, 2)), ())
    m.update(np.zeros((0, 2)), np.zeros((0, 2)), ())
    assert np.isclose(m.values[2, 2], 0.9) and m.values[0, 0] == 0.0  # line 5
    for _ in range(21):
        m.update(np.zeros((0, 2)), np.zeros((0, 2)), ())
    # 0.9^22 ~ 0.098 < 0.1: raised to the infimum (lines 6-8); 0 stays 0
    assert np.isclose(m.values[2, 2], 0.1) and m.values[0, 0] == 0.0
    m.update(np.zeros((0, 2)), np.zeros((0, 2)), ())
    assert np.isclose(m.values[2, 2], 0.1)


def test_assigned_destination_is_stamped() -> None:
    m = fresh()
    m.update(np.zeros((0, 2)), [[5, 5]], ())
    assert m.values[5, 5] == 1.0 and m.values[4, 5] == 1.0 and m.values[4, 4] == 0.0  # 13-15


def test_known_threat_is_the_constant_gamma() -> None:
    m = fresh()
    m.update([[2, 2]], np.zeros((0, 2)), (ThreatSpec(id=1, centre_km=(2.5, 2.5), radius_km=1.0),))
    assert m.values[2, 2] == 0.2 and m.values[1, 2] == 0.2  # lines 17-21 after stamping
    assert m.values[4, 4] == 0.0


def test_partition_values_mean_and_sum() -> None:
    part = make_partition(AREA, 2)
    assert part.count == 4 and np.allclose(
        part.centres_km, [[1.5, 1.5], [4.5, 1.5], [1.5, 4.5], [4.5, 4.5]]
    )
    s = np.zeros((6, 6))
    s[3:, :3] = 1.0  # the south-east quarter (x >= 3, y < 3) is sub-area 1
    s[0, 5] = 0.9  # one cell of the north-west quarter, sub-area 2
    assert np.allclose(part.values(s, "sum"), [0.0, 9.0, 0.9, 0.0])  # eq. (12)
    assert np.allclose(part.values(s, "mean"), [0.0, 1.0, 0.1, 0.0])
    assert part.subarea_of((4, 1)) == 1 and part.subarea_of((0, 5)) == 2
    assert [tuple(c) for c in part.centre_cells] == [(1, 1), (4, 1), (1, 4), (4, 4)]
