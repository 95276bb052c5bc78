"""Algorithm 1 (the search map) line by line, and the partition of Sect. 2.3.1."""

from __future__ import annotations

import numpy as np

from gcs.cs.partition import make_partition
from gcs.cs.search_map import SearchMap
from scenarios.grid import cells_in_circles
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


def reference_update(
    s: np.ndarray, uav: np.ndarray, offsets: np.ndarray, mask: np.ndarray, m: SearchMap
) -> None:
    """Algorithm 1's UPDATE written out with numpy, line by line, for the compiled one."""
    s *= m.tau  # line 5
    s[(s > 0.0) & (s < m.infimum)] = m.infimum  # lines 6-8
    for x, y in (uav[:, None, :] + offsets[None, :, :]).reshape(-1, 2):
        if 0 <= x < s.shape[0] and 0 <= y < s.shape[1] and not mask[x, y]:
            s[x, y] = 1.0  # lines 10-12
    s[mask] = m.gamma  # lines 17-21


def test_compiled_update_equals_algorithm_1_bit_for_bit() -> None:
    area = Area(size_km_x=20.0, size_km_y=15.0, cells_x=40, cells_y=30)
    m = SearchMap(area, infimum=0.05, tau=0.93, gamma=0.3, radius_km=1.3)
    rng = np.random.default_rng(5)
    threats = (ThreatSpec(id=1, centre_km=(6.0, 7.0), radius_km=2.0),)
    expected = np.zeros((40, 30))
    for step in range(60):
        known = threats if step >= 20 else ()
        uav = rng.integers(0, [40, 30], size=(7, 2))
        m.update(uav, np.zeros((0, 2), dtype=np.int64), known)
        mask = cells_in_circles(
            area, [(6.0, 7.0)] if known else [], [2.0] if known else [], strict=False
        )
        reference_update(expected, uav, m._offsets, mask, m)
        assert m.values.tobytes() == expected.tobytes(), step


def test_block_sums_add_columns_then_rows_in_order() -> None:
    """eq. (12)'s sums, compiled, in the order of the loop they replace (x, then y)."""
    from scenarios import _grid

    rng = np.random.default_rng(2)
    grid = rng.random((23, 17)) * 10.0 ** rng.integers(-8, 8, size=(23, 17))
    x_edges = np.array([0, 3, 10, 23], dtype=np.int64)
    y_edges = np.array([0, 7, 8, 17], dtype=np.int64)
    out = np.empty(9)
    _grid.block_sums(grid, x_edges, y_edges, out)
    for r in range(3):
        for c in range(3):
            total = 0.0
            for y in range(y_edges[r], y_edges[r + 1]):
                col = 0.0
                for x in range(x_edges[c], x_edges[c + 1]):
                    col = col + float(grid[x, y])
                total = total + col
            assert out[r * 3 + c] == total, (r, c)
