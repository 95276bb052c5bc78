"""The compiled HAPF-ACO rules (`vehicles._aco`) compute numpy's bits, not merely close ones.

Each oracle below is the whole-array numpy form the rule had before it was
compiled (release 0.2: `vehicles.aco_maps` and `vehicles.aco` in numpy); the
stored HAPF-ACO runs were recorded with those, so equal bits keep them valid.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import pytest

from scenarios import load_scenario
from scenarios.grid import disc_offsets
from scenarios.model import Area
from vehicles import _aco
from vehicles.aco import disc_mass, tpm_attraction
from vehicles.aco_maps import disc_looks, pheromone_update, tpm_predict, tpm_update

Floats = npt.NDArray[np.float64]
Ints = npt.NDArray[np.int64]
SCENARIO = load_scenario("paper")
AREA = SCENARIO.area
AC = SCENARIO.aco


def _box3(grid: Floats) -> Floats:
    rows = grid.copy()
    rows[1:, :] += grid[:-1, :]
    rows[:-1, :] += grid[1:, :]
    out = rows.copy()
    out[:, 1:] += rows[:, :-1]
    out[:, :-1] += rows[:, 1:]
    return out


def predict_oracle(tpm: Floats, diffusion: float) -> Floats:
    share = diffusion / 8.0
    kept = 1.0 - diffusion + share * (9.0 - _box3(np.ones(tpm.shape)))
    out: Floats = kept * tpm + share * (_box3(tpm) - tpm)
    return out


def looks_oracle(area: Area, cells: Ints, radius_km: float) -> Ints:
    looks = np.zeros(area.cells_x * area.cells_y, dtype=np.int64)
    pts = (cells[:, None, :] + disc_offsets(area, radius_km)[None, :, :]).reshape(-1, 2)
    ok = (pts[:, 0] >= 0) & (pts[:, 0] < area.cells_x) & (pts[:, 1] >= 0)
    ok &= pts[:, 1] < area.cells_y
    looks += np.bincount(pts[ok, 0] * area.cells_y + pts[ok, 1], minlength=looks.size)
    return looks.reshape(area.cells_x, area.cells_y)


def update_oracle(tpm: Floats, det: Ints, empty: Ints, p_detect: float, p_false: float) -> Floats:
    looked = (det > 0) | (empty > 0)
    n_d, n_e, p = det[looked], empty[looked], tpm[looked]
    powers = np.arange(int(max(n_d.max(initial=0), n_e.max(initial=0))) + 1)
    l_occupied = (p_detect**powers)[n_d] * ((1.0 - p_detect) ** powers)[n_e]
    l_empty = (p_false**powers)[n_d] * ((1.0 - p_false) ** powers)[n_e]
    num = l_occupied * p
    den = num + l_empty * (1.0 - p)
    out = tpm.copy()
    out[looked] = np.clip(np.where(den > 0.0, num / np.where(den > 0.0, den, 1.0), p), 0.0, 1.0)
    return out


def pheromone_oracle(pheromone: Floats, searched: npt.NDArray[np.bool_], skipped: int) -> Floats:
    tau = AC.tau0 + (1.0 - AC.rho) ** skipped * (pheromone - AC.tau0)
    relaxed = (1.0 - AC.rho) * tau + AC.rho * AC.tau0
    out: Floats = np.where(searched, np.maximum((1.0 - AC.xi) * relaxed, AC.tau_min), relaxed)
    return out


def attraction_oracle(tpm: Floats, blocked: npt.NDArray[np.bool_], cells: Ints) -> Floats:
    src = np.flatnonzero((tpm > AC.attraction_threshold) & ~blocked)
    if src.size == 0:
        return np.zeros((cells.shape[0], 2))
    sx, sy = np.unravel_index(src, tpm.shape)
    dx_km = (sx[None, :] - cells[:, 0:1]) * AREA.cell_km_x
    dy_km = (sy[None, :] - cells[:, 1:2]) * AREA.cell_km_y
    d_km = np.hypot(dx_km, dy_km)
    act = (d_km > 0.0) & (d_km <= AC.attraction_range_km + 1e-9)
    w = np.where(act, AC.k_att * tpm.ravel()[src][None, :] / np.where(act, d_km, 1.0), 0.0)
    return np.stack([(w * dx_km).sum(axis=1), (w * dy_km).sum(axis=1)], axis=-1)


def mass_oracle(grid: Floats, cells: Ints, offsets: Ints) -> Floats:
    margin = int(np.abs(offsets).max(initial=0)) + 1
    nx, ny = grid.shape
    padded = np.zeros((nx + 2 * margin, ny + 2 * margin))
    padded[margin : margin + nx, margin : margin + ny] = grid
    stride = ny + 2 * margin
    base = (cells[..., 0] + margin) * stride + (cells[..., 1] + margin)
    out: Floats = padded.ravel()[base[..., None] + (offsets[:, 0] * stride + offsets[:, 1])].sum(-1)
    return out


def a_tpm(rng: np.random.Generator) -> Floats:
    """A belief surface as the mission makes them: mostly small, some near 0, 1 or exactly so."""
    tpm = rng.random((AREA.cells_x, AREA.cells_y)) ** 3
    tpm[rng.random(tpm.shape) < 0.01] = 1.0
    tpm[rng.random(tpm.shape) < 0.01] = 0.0
    return tpm


def some_cells(rng: np.random.Generator, n: int, margin: int = 0) -> Ints:
    return rng.integers(-margin, AREA.cells_x + margin, (n, 2)).astype(np.int64)


@pytest.mark.parametrize("seed", range(6))
def test_the_maps_are_numpys_bits(seed: int) -> None:
    rng = np.random.default_rng(seed)
    tpm = a_tpm(rng)
    assert np.array_equal(tpm_predict(tpm, AC.diffusion), predict_oracle(tpm, AC.diffusion))
    twice = predict_oracle(predict_oracle(tpm, 0.3), 0.3)
    assert np.array_equal(tpm_predict(tpm, 0.3, times=2), twice)
    cells = some_cells(rng, 12, margin=3)  # discs partly outside the area too
    det = disc_looks(AREA, cells[:3], SCENARIO.sensor_radius_km)
    empty = disc_looks(AREA, cells[3:], SCENARIO.sensor_radius_km)
    assert np.array_equal(det, looks_oracle(AREA, cells[:3], SCENARIO.sensor_radius_km))
    assert np.array_equal(empty, looks_oracle(AREA, cells[3:], SCENARIO.sensor_radius_km))
    for p_d, p_f in ((AC.p_detect, AC.p_false), (1.0, 0.0), (0.7, 0.2)):
        got = tpm_update(tpm, det, empty, p_d, p_f)
        assert np.array_equal(got, update_oracle(tpm, det, empty, p_d, p_f), equal_nan=True)
    pheromone = 0.05 + rng.random(tpm.shape)
    searched = (det + empty) > 0
    for skipped in (0, 1, 4):
        got = pheromone_update(
            pheromone, searched, AC.tau0, AC.rho, AC.xi, AC.tau_min, skipped=skipped
        )
        assert np.array_equal(got, pheromone_oracle(pheromone, searched, skipped))


@pytest.mark.parametrize("seed", range(6))
def test_the_force_and_the_disc_masses_are_numpys_bits(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    tpm = a_tpm(rng)
    blocked = rng.random(tpm.shape) < 0.05
    cells = some_cells(rng, 10)
    assert np.array_equal(
        tpm_attraction(
            AREA,
            tpm,
            blocked,
            cells,
            AC.k_att,
            AC.attraction_threshold,
            AC.attraction_range_km,
        ),
        attraction_oracle(tpm, blocked, cells),
    )
    disc = disc_offsets(AREA, SCENARIO.sensor_radius_km)
    candidates = some_cells(rng, 80, margin=1).reshape(10, 8, 2)  # one cell outside, too
    assert np.array_equal(disc_mass(tpm, candidates, disc), mass_oracle(tpm, candidates, disc))


def test_no_source_no_force() -> None:
    tpm = np.zeros((AREA.cells_x, AREA.cells_y))
    cells = some_cells(np.random.default_rng(0), 3)
    got = tpm_attraction(AREA, tpm, tpm > 0, cells, 10.0, 0.1, 26.8)
    assert np.array_equal(got, np.zeros((3, 2)))


@pytest.mark.parametrize("n", [*range(0, 20), 127, 128, 129, 255, 256, 257, 1000, 4099])
def test_the_pairwise_sum_is_ndarray_sum(n: int) -> None:
    rng = np.random.default_rng(n)
    x = rng.standard_normal(n) * 10.0 ** rng.integers(-6, 7, n)
    assert _aco.pairwise_sum(x) == x.sum()
