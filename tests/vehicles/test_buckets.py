"""The kernels' bucket grids (who is near whom): whatever the buckets' size, a query finds the
same points, so the fields and the conflict components are the same bits. A grid is
coarsened for a few points (`_kernels._coarse_side`); these check it against one bucket
and against the rule written out."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import pytest

from scenarios import load_scenario
from vehicles import _kernels
from vehicles.airframe import conflict_reach_km
from vehicles.iapf import kernel_params

SCENARIO = load_scenario("paper")
AREA = SCENARIO.area
IntArray = npt.NDArray[np.int64]


def _swarm(n: int, layout: str, seed: int) -> tuple[IntArray, npt.NDArray[np.uint8]]:
    gen = np.random.default_rng(seed)
    if layout == "uniform":
        cells = gen.integers(0, AREA.cells_x, size=(n, 2))
    elif layout == "clustered":  # a few knots of UAVs, as at the start edge
        centres = gen.integers(10, AREA.cells_x - 10, size=(3, 2))
        cells = centres[gen.integers(0, 3, n)] + gen.integers(-4, 5, size=(n, 2))
    else:  # along the borders and corners, where buckets clamp
        cells = gen.choice([0, 1, AREA.cells_x - 2, AREA.cells_x - 1], size=(n, 2))
    alive = (gen.random(n) < 0.85).astype(np.uint8)
    return np.ascontiguousarray(cells, dtype=np.int64), alive


def _components(cells: IntArray, alive: npt.NDArray[np.uint8], reach_km: float) -> list[int]:
    """Breadth-first over the live UAVs within reach of each other; -1 for the dead."""
    pos = (cells + 0.5) * AREA.cell_km_x
    d2 = ((pos[:, None, :] - pos[None, :, :]) ** 2).sum(axis=-1)
    linked = (d2 <= reach_km * reach_km) & (alive[:, None] > 0) & (alive[None, :] > 0)
    label = [-1] * len(cells)
    for s in range(len(cells)):
        if not alive[s] or label[s] >= 0:
            continue
        members, frontier = {s}, [s]
        while frontier:
            nxt = [int(j) for u in frontier for j in np.flatnonzero(linked[u]) if j not in members]
            members.update(nxt)
            frontier = nxt
        for m in members:
            label[m] = min(members)
    return label


LAYOUTS = ["uniform", "clustered", "borders"]


@pytest.mark.parametrize("layout", LAYOUTS)
@pytest.mark.parametrize("n", [1, 2, 7, 40, 300])
def test_conflict_components_are_the_rule_whatever_the_buckets(n: int, layout: str) -> None:
    reach = conflict_reach_km(SCENARIO.uavs.min_separation_km, AREA.cell_km_x)
    cells, alive = _swarm(n, layout, seed=n)
    want = _components(cells, alive, reach)
    seeds = np.arange(n, dtype=np.int64)
    for side_km in (reach, 2.5 * reach, AREA.size_km_x):  # the fine grid, coarser, one bucket
        nb = max(1, int(np.ceil(AREA.size_km_x / side_km)))
        out = np.empty(n, dtype=np.int64)
        _kernels.conflict_components(
            seeds, cells, alive, reach, AREA.cell_km_x, side_km, nb, nb, out
        )
        assert out.tolist() == want


@pytest.mark.parametrize("layout", LAYOUTS)
@pytest.mark.parametrize("n", [3, 40, 300])
def test_repulsion_is_the_same_bits_with_one_bucket(n: int, layout: str) -> None:
    cells, alive = _swarm(n, layout, seed=100 + n)
    chain = np.flatnonzero(alive).astype(np.int64)
    thr_km = np.array([t.centre_km for t in SCENARIO.threats], dtype=np.float64)
    thr_r = np.array([t.radius_km for t in SCENARIO.threats], dtype=np.float64)
    fine = kernel_params(SCENARIO)
    values = fine.as_dict()
    one = _kernels.IapfParams(
        **{**values, "uav_bucket_km": AREA.size_km_x, "uav_nbx": 1, "uav_nby": 1}
    )
    got = []
    for p in (fine, one):
        trp = np.empty((chain.shape[0], 2))
        urp = np.empty((chain.shape[0], 2))
        _kernels.repulsion_at(chain, cells, alive, thr_km, thr_r, p, trp, urp)
        got.append((trp.tobytes(), urp.tobytes()))
    assert got[0] == got[1]
    if n >= 40:  # UAVs near each other push: the test compares something
        assert np.count_nonzero(np.frombuffer(got[0][1])) > 0
