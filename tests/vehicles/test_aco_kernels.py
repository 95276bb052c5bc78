"""The compiled HAPF-ACO rules (`vehicles._aco`) compute numpy's bits, not merely close ones.

Each oracle below is the whole-array numpy form the rule had before it was
compiled (release 0.2: `vehicles.aco_maps` and `vehicles.aco` in numpy); the
stored HAPF-ACO runs were recorded with those, so equal bits keep them valid.
"""

from __future__ import annotations

import copy
import pickle

import numpy as np
import numpy.typing as npt
import pytest

import gcs.sim
from gcs.sim import simulate
from protocol.states import Planner
from scenarios import Scenario, load_scenario
from scenarios.grid import disc_offsets, km_to_cell
from scenarios.model import Area
from scenarios.priors import scenario_priors
from vehicles import _aco, _kernels, aco, iapf
from vehicles.aco import (
    AcoPlanner,
    best_tier,
    cell_distances_km,
    disc_mass,
    heuristic,
    power_code,
    select,
    tpm_attraction,
    transition_probabilities,
)
from vehicles.aco_maps import (
    disc_looks,
    look_powers,
    pheromone_update,
    tpm_predict,
    tpm_update,
)
from vehicles.airframe import INFEASIBLE, SEPARATION_RULES, UNIT_DIRECTIONS, conflict_reach_km
from vehicles.knowledge import NO_GOAL, Snapshot, SwarmKnowledge
from vehicles.step import decide_by_rank

Floats = npt.NDArray[np.float64]
Ints = npt.NDArray[np.int64]
Bools = npt.NDArray[np.bool_]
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


def attraction_oracle(
    tpm: Floats,
    blocked: npt.NDArray[np.bool_],
    cells: Ints,
    *,
    threshold: float = AC.attraction_threshold,
    range_km: float = AC.attraction_range_km,
) -> Floats:
    src = np.flatnonzero((tpm > threshold) & ~blocked)
    if src.size == 0:
        return np.zeros((cells.shape[0], 2))
    sx, sy = np.unravel_index(src, tpm.shape)
    dx_km = (sx[None, :] - cells[:, 0:1]) * AREA.cell_km_x
    dy_km = (sy[None, :] - cells[:, 1:2]) * AREA.cell_km_y
    d_km = np.hypot(dx_km, dy_km)
    act = (d_km > 0.0) & (d_km <= range_km + 1e-9)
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


def best_tier_oracle(tier: Ints) -> Bools:
    lowest = tier.min(axis=1, keepdims=True)
    best: Bools = (tier == lowest) & (tier < INFEASIBLE)
    return best


def heuristic_oracle(mass: Floats, move_unit: Floats, force: Floats, epsilon: float) -> Floats:
    mag = np.linalg.norm(force, axis=-1, keepdims=True)
    f_hat = force / np.where(mag > 0.0, mag, 1.0)
    cos = np.clip(np.einsum("uck,uk->uc", move_unit, f_hat), -1.0, 1.0)
    eta: Floats = (epsilon + mass) * (epsilon + 0.5 * (1.0 + cos))
    return eta


def probabilities_oracle(
    tau: Floats, eta: Floats, feasible: Bools, alpha: float, beta: float
) -> Floats:
    weight = np.where(feasible, tau**alpha * eta**beta, 0.0)
    total = weight.sum(axis=1, keepdims=True)
    uniform = feasible / np.maximum(feasible.sum(axis=1, keepdims=True), 1)
    out: Floats = np.where(total > 0.0, weight / np.where(total > 0.0, total, 1.0), uniform)
    return out


def select_oracle(p: Floats, draws: Floats, q0: float) -> Ints:
    exploit = np.argmax(p, axis=1)
    cdf = np.cumsum(p, axis=1)
    roulette = (cdf <= draws[:, 1:2]).sum(axis=1)
    last = p.shape[1] - 1 - np.argmax(p[:, ::-1] > 0.0, axis=1)
    roulette = np.minimum(roulette, last)
    chosen: Ints = np.where(draws[:, 0] < q0, exploit, roulette).astype(np.int64)
    return chosen


def rank_oracle(
    tpm: Floats,
    pheromone: Floats,
    cells: Ints,
    headings: Ints,
    tier: Ints,
    force: Floats,
    draws: Floats,
    alpha: float,
    beta: float,
) -> tuple[Floats, Floats, Floats]:
    """`AcoPlanner.rank` of release 0.2 from the candidates on: P, preference, |F|."""
    cx = np.clip(cells[..., 0], 0, AREA.cells_x - 1)
    cy = np.clip(cells[..., 1], 0, AREA.cells_y - 1)
    disc = disc_offsets(AREA, SCENARIO.sensor_radius_km)
    eta = heuristic_oracle(
        mass_oracle(tpm, cells, disc), UNIT_DIRECTIONS[headings], force, AC.epsilon
    )
    p = probabilities_oracle(pheromone[cx, cy], eta, best_tier_oracle(tier), alpha, beta)
    pick = select_oracle(p, draws, AC.q0)
    preference = 2.0 - p
    preference[np.arange(pick.shape[0]), pick] = 0.0
    return p, preference, np.linalg.norm(force, axis=-1)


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
    outside = some_cells(rng, 10, margin=8)  # beyond the distance table: hypot itself
    assert np.array_equal(
        tpm_attraction(AREA, tpm, blocked, outside, AC.k_att, 0.5, 150.0),
        attraction_oracle(tpm, blocked, outside, threshold=0.5, range_km=150.0),
    )
    disc = disc_offsets(AREA, SCENARIO.sensor_radius_km)
    candidates = some_cells(rng, 80, margin=1).reshape(10, 8, 2)  # one cell outside, too
    assert np.array_equal(disc_mass(tpm, candidates, disc), mass_oracle(tpm, candidates, disc))


@pytest.mark.parametrize("seed", range(3))
def test_the_force_is_numpys_bits_for_odd_maps_too(seed: int) -> None:
    """NaN, -0.0 and infinite cells, blocks of the scan with one source, UAVs on the edges
    and in the corners: the signs of the zero sums too."""
    rng = np.random.default_rng(700 + seed)
    tpm = a_tpm(rng) * (rng.random((AREA.cells_x, AREA.cells_y)) < 0.05)  # sparse sources
    tpm[rng.random(tpm.shape) < 0.01] = np.nan
    tpm[rng.random(tpm.shape) < 0.01] = -0.0
    tpm[3, 7] = np.inf
    blocked = rng.random(tpm.shape) < 0.05
    cells = np.concatenate([some_cells(rng, 6), [[0, 0], [0, 99], [99, 0], [99, 99], [50, 0]]])
    want = attraction_oracle(tpm, blocked, cells)
    distances = cell_distances_km(AREA.cells_x, AREA.cells_y, AREA.cell_km_x, AREA.cell_km_y)
    got = np.empty((cells.shape[0], 2))
    _aco.tpm_attraction(tpm, blocked.view(np.uint8), cells, AC.k_att, AC.attraction_threshold,
                        AC.attraction_range_km, AREA.cell_km_x, AREA.cell_km_y, distances,
                        got)  # fmt: skip
    assert np.array_equal(got, want, equal_nan=True)
    assert np.array_equal(np.signbit(got), np.signbit(want))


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


def some_candidates(rng: np.random.Generator, n: int) -> tuple[Ints, Ints, Ints]:
    """Cells (n, 8, 2) partly outside the area, headings (n, 8) and tiers (n, 8) with ties,
    rows of one tier and rows with none feasible."""
    cells = some_cells(rng, 8 * n, margin=1).reshape(n, 8, 2)
    headings = rng.integers(0, 8, (n, 8)).astype(np.int64)
    tier = rng.choice(np.array([0, 1, 2, 3, 4, 5, INFEASIBLE]), (n, 8)).astype(np.int64)
    tier[0] = 2
    tier[1] = INFEASIBLE
    return cells, headings, tier


def some_forces(rng: np.random.Generator, n: int) -> Floats:
    """Forces (n, 2) over many magnitudes, some zero, some along an axis or a diagonal."""
    force = rng.standard_normal((n, 2)) * 10.0 ** rng.integers(-8, 4, (n, 1))
    force[0] = 0.0
    force[1] = [3.0, 0.0]
    force[2] = [-2.5, 2.5]
    force[3] = [0.0, -1e-300]
    return force


def some_probabilities(rng: np.random.Generator, n: int) -> Floats:
    """Rows of P as `transition_probabilities` makes them, with ties, zeros and an all-zero row."""
    weight = rng.random((n, 8)) * (rng.random((n, 8)) < 0.7)
    weight[:, 3] = np.where(rng.random(n) < 0.3, weight[:, 0], weight[:, 3])  # ties
    weight[0] = 0.0
    weight[1] = [0.25, 0.25, 0.25, 0.25, 0.0, 0.0, 0.0, 0.0]
    weight[2] = 1.0 / 3.0
    p: Floats = weight / np.maximum(weight.sum(axis=1, keepdims=True), 1e-300)
    return p


@pytest.mark.parametrize("seed", range(6))
def test_the_transition_rule_is_numpys_bits(seed: int) -> None:
    rng = np.random.default_rng(200 + seed)
    n = 64
    _, headings, tier = some_candidates(rng, n)
    assert np.array_equal(best_tier(tier), best_tier_oracle(tier))
    pair = rng.integers(0, 4, (n, 8)).astype(np.int64)
    tiers = np.empty((n, 8), dtype=np.int64)
    _aco.pair_tiers(pair, INFEASIBLE, tiers)
    assert np.array_equal(tiers, np.where(pair >= 3, INFEASIBLE, 2 * pair).astype(np.int64))
    mass = rng.random((n, 8)) * 10.0 ** rng.integers(-3, 2, (n, 8))
    move_unit = UNIT_DIRECTIONS[headings]
    force = some_forces(rng, n)
    got = heuristic(mass, move_unit, force, AC.epsilon)
    assert np.array_equal(got, heuristic_oracle(mass, move_unit, force, AC.epsilon))
    odd = rng.standard_normal((n, 8, 2)) * 3.0  # not unit: cos beyond [-1, 1], clipped
    assert np.array_equal(
        heuristic(mass, odd, force, AC.epsilon), heuristic_oracle(mass, odd, force, AC.epsilon)
    )
    tau = 0.05 + rng.random((n, 8))
    eta = mass + AC.epsilon
    feasible = best_tier_oracle(tier)
    for alpha, beta in ((1.0, 2.0), (0.5, 1.0), (1.5, 0.5), (2.0, 3.0), (1, 2)):
        got = transition_probabilities(tau, eta, feasible, alpha, beta)
        assert np.array_equal(got, probabilities_oracle(tau, eta, feasible, alpha, beta))
    tiny = np.full((n, 8), 1e-200)  # every weight underflows: uniform over the feasible
    assert np.array_equal(
        transition_probabilities(tiny, eta, feasible, 2.0, 2.0),
        probabilities_oracle(tiny, eta, feasible, 2.0, 2.0),
    )
    p = some_probabilities(rng, n)
    draws = rng.random((n, 2))
    draws[:4, 1] = [0.0, 0.25, 0.5, 0.9999999999999999]  # on a cumulative sum's edges
    for q0 in (0.0, AC.q0, 1.0):
        assert np.array_equal(select(p, draws, q0), select_oracle(p, draws, q0))
    nan = p.copy()
    nan[5, 3] = np.nan
    nan[6, 0] = np.nan
    assert np.array_equal(select(nan, draws, AC.q0), select_oracle(nan, draws, AC.q0))


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("exponents", [(1.0, 2.0), (0.5, 1.0), (2.0, 0.5), (1.5, 2.0), (1, 2)])
def test_the_ranking_of_the_planner_is_numpys_bits(
    seed: int, exponents: tuple[float, float]
) -> None:
    """`candidate_weights` + `acs_choose` (one call each per decision) against the numpy form."""
    rng = np.random.default_rng(300 + seed)
    n = 40
    tpm = a_tpm(rng)
    pheromone = 0.05 + rng.random(tpm.shape)
    cells, headings, tier = some_candidates(rng, n)
    force = some_forces(rng, n)
    draws = rng.random((n, 2))
    alpha, beta = exponents
    tau = np.empty((n, 8))
    eta = np.empty((n, 8))
    weight = np.empty((n, 8))
    magnitude = np.empty(n)
    codes = power_code(alpha), power_code(beta)
    fast = _aco.candidate_weights(
        tpm,
        pheromone,
        cells,
        headings,
        UNIT_DIRECTIONS,
        disc_offsets(AREA, SCENARIO.sensor_radius_km),
        force,
        AC.epsilon,
        *codes,
        tau,
        eta,
        weight,
        magnitude,
    )
    assert fast == (min(codes) > 0)
    if not fast:
        weight = np.ascontiguousarray(tau**alpha * eta**beta)
    p = np.empty((n, 8))
    preference = np.empty((n, 8))
    _aco.acs_choose(weight, tier, draws, AC.q0, INFEASIBLE, p, preference)
    want_p, want_preference, want_magnitude = rank_oracle(
        tpm, pheromone, cells, headings, tier, force, draws, alpha, beta
    )
    assert np.array_equal(p, want_p)
    assert np.array_equal(preference, want_preference)
    assert np.array_equal(magnitude, want_magnitude)


@pytest.mark.parametrize("exponent", [1.0, 2.0, 0.5])
def test_numpys_fast_powers_are_the_kernels(exponent: float) -> None:
    """`power_code`'s premise: numpy's `array ** e` for these e is exactly x, x * x, sqrt x."""
    rng = np.random.default_rng(7)
    x = rng.random(1000) * 10.0 ** rng.integers(-150, 150, 1000)
    want = {1.0: x, 2.0: x * x, 0.5: np.sqrt(x)}[exponent]
    assert power_code(exponent) > 0
    assert np.array_equal(x**exponent, want)
    assert power_code(1.5) == power_code(2) == 0


def plain_snapshot_maps(
    tpm: Floats,
    times: int,
    cells: Ints,
    det: Ints,
    empty: Ints,
    top: int,
    tau: Floats,
    factor: float,
) -> None:
    """`_aco.snapshot_maps` with the paper's constants, as `AcoPlanner.after_sensing` called it."""
    disc = disc_offsets(AREA, SCENARIO.sensor_radius_km)
    powers = look_powers(AC.p_detect, AC.p_false, top)
    _aco.snapshot_maps(tpm, times, AC.diffusion, cells, disc, det, empty, *powers, tau, factor,
                       True, AC.tau0, AC.rho, AC.xi, AC.tau_min)  # fmt: skip


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("times", [0, 1, 3])
def test_a_snapshot_of_both_maps_in_one_call_is_numpys_bits(seed: int, times: int) -> None:
    """`count_sensed_looks` + `snapshot_maps` (`AcoPlanner.after_sensing`) against the oracles."""
    rng = np.random.default_rng(400 + seed)
    tpm = a_tpm(rng)
    pheromone = 0.05 + rng.random(tpm.shape)
    cells = some_cells(rng, 12, margin=3)
    detected = rng.random(12) < 0.25
    det = np.zeros(tpm.shape, dtype=np.int64)
    empty = np.zeros(tpm.shape, dtype=np.int64)
    disc = disc_offsets(AREA, SCENARIO.sensor_radius_km)
    top = _aco.count_sensed_looks(cells, detected.view(np.uint8), disc, det, empty)
    want_det = looks_oracle(AREA, cells[detected], SCENARIO.sensor_radius_km)
    want_empty = looks_oracle(AREA, cells[~detected], SCENARIO.sensor_radius_km)
    assert np.array_equal(det, want_det)
    assert np.array_equal(empty, want_empty)
    assert top == max(want_det.max(), want_empty.max()) + 1
    want = tpm
    for _ in range(times):
        want = predict_oracle(want, AC.diffusion)
    want = update_oracle(want, want_det, want_empty, AC.p_detect, AC.p_false)
    skipped = int(rng.integers(0, 4))
    want_tau = pheromone_oracle(pheromone, (want_det + want_empty) > 0, skipped)
    got, tau = tpm.copy(), pheromone.copy()
    plain_snapshot_maps(got, times, cells, det, empty, top, tau, (1.0 - AC.rho) ** skipped)
    assert np.array_equal(got, want)
    assert np.array_equal(tau, want_tau)
    assert not det.any() and not empty.any()  # left zero for the next snapshot


@pytest.mark.parametrize("shape", [(1, 1), (1, 6), (2, 3), (3, 1), (3, 3), (4, 7), (9, 2)])
def test_predict_on_small_grids_is_numpys_bits(shape: tuple[int, int]) -> None:
    """The vectorised loops (`aco_add3`, `aco_diffuse`) at every size of edge and interior."""
    tpm = np.random.default_rng(shape[0] * 10 + shape[1]).random(shape) ** 3
    assert np.array_equal(tpm_predict(tpm, 0.3), predict_oracle(tpm, 0.3))
    assert np.array_equal(
        tpm_predict(tpm, 0.2, times=3),
        predict_oracle(predict_oracle(predict_oracle(tpm, 0.2), 0.2), 0.2),
    )


def a_step_kernel(scenario: Scenario = SCENARIO) -> _aco.AcoStep:
    """What `AcoPlanner` binds for `scenario`."""
    disc = disc_offsets(scenario.area, scenario.sensor_radius_km)
    area = scenario.area
    return aco._step_kernel(
        scenario,
        disc,
        cell_distances_km(area.cells_x, area.cells_y, area.cell_km_x, area.cell_km_y),
    )


def test_the_bound_snapshot_is_count_and_snapshot_maps() -> None:
    """`AcoStep.snapshot`, several in a row on the same maps, as `count_sensed_looks` +
    `snapshot_maps` with the power tables of each count; a new map object is followed."""
    rng = np.random.default_rng(77)
    kernel = a_step_kernel()
    disc = disc_offsets(AREA, SCENARIO.sensor_radius_km)
    tpm, tau = a_tpm(rng), 0.05 + rng.random((AREA.cells_x, AREA.cells_y))
    want_tpm, want_tau = tpm.copy(), tau.copy()
    det = np.zeros(tpm.shape, dtype=np.int64)
    empty = np.zeros(tpm.shape, dtype=np.int64)
    for k in range(8):
        if k == 5:  # the caller's maps are new objects now
            tpm, tau = tpm.copy(), tau.copy()
        cells = some_cells(rng, int(rng.integers(0, 40)), margin=3)
        cells[: cells.shape[0] // 3] = cells[0] if cells.shape[0] else 0  # overlapping discs
        detected = np.asarray(rng.random(cells.shape[0]) < 0.3).view(np.uint8)
        times = int(rng.integers(0, 3))
        factor = (1.0 - AC.rho) ** int(rng.integers(0, 3))
        top = _aco.count_sensed_looks(cells, detected, disc, det, empty)
        plain_snapshot_maps(want_tpm, times, cells, det, empty, top, want_tau, factor)
        kernel.snapshot(tpm, times, cells, detected, tau, factor)
        assert np.array_equal(tpm, want_tpm), k
        assert np.array_equal(tau, want_tau), k
    with pytest.raises(ValueError, match="area"):
        kernel.snapshot(np.zeros((3, 3)), 0, cells, detected, np.zeros((3, 3)), 1.0)


def test_the_bound_step_is_aco_step_bit_for_bit(monkeypatch: pytest.MonkeyPatch) -> None:
    """Every decision of a run with conflicts: `AcoStep.decide` equals the plain `aco_step`
    with all its arguments, also after the knowledge's arrays change in place, for other
    chains (their work arrays) and for a planner copied or pickled mid-run."""
    calls = [0]

    def plain(
        planner: AcoPlanner, knowledge: SwarmKnowledge, chain: Ints, goals: Floats
    ) -> iapf.Decided:
        sc = planner.scenario
        ac, area = sc.aco, sc.area
        n = chain.shape[0]
        assert planner.tpm is not None
        w = {name: np.empty((n, 8)) for name in ("tau", "eta", "weight", "p", "pref")}
        out = iapf.Decided(
            cells=np.empty((n, 2), dtype=np.int64),
            headings=np.empty(n, dtype=np.int64),
            tier=np.empty(n, dtype=np.int64),
            field_magnitude=np.empty(n),
            assignment_state=np.empty(n, dtype=np.int64),
            mode=np.full(n, int(iapf.Mode.FIELD), dtype=np.int64),
        )
        alive = knowledge.alive.view(np.uint8)
        centres, radii = knowledge.threat_arrays()
        blocked, viable = knowledge.obstacle_flags()
        trp, urp = np.empty((n, 2)), np.empty((n, 2))
        _kernels.repulsion_at(
            chain, knowledge.cells, alive, centres, radii, planner._params, trp, urp
        )
        _aco.aco_step(
            chain, knowledge.cells, knowledge.headings, alive, goals, centres, radii,
            sc.arrival_radius_km, blocked, viable, sc.max_turn_steps,
            SEPARATION_RULES[sc.uavs.separation_rule], sc.uavs.min_separation_km,
            area.cell_km_x, conflict_reach_km(sc.uavs.min_separation_km, area.cell_km_x),
            knowledge.scratch, planner.tpm, planner.pheromone, planner._distances_km,
            ac.k_att, ac.attraction_threshold, ac.attraction_range_km, area.cell_km_y, trp, urp,
            UNIT_DIRECTIONS, disc_offsets(area, sc.sensor_radius_km), ac.epsilon,
            power_code(ac.alpha), power_code(ac.beta),
            np.ascontiguousarray(planner._uniforms(chain, knowledge.step)), ac.q0, INFEASIBLE,
            np.empty((n, 2), dtype=np.int64), np.empty((n, 2)),
            np.empty((n, 8, 2), dtype=np.int64), np.empty((n, 8), dtype=np.int64),
            np.empty((n, 8), dtype=np.int64), np.empty((n, 8), dtype=np.int64),
            np.empty((n, 8), dtype=np.uint8), w["tau"], w["eta"], w["weight"], w["p"], w["pref"],
            out.cells, out.headings, out.tier, out.field_magnitude, out.assignment_state,
        )  # fmt: skip
        return out

    class Checking(AcoPlanner):
        def decide(self, knowledge: SwarmKnowledge, chain: Ints, goals_km: Floats) -> iapf.Decided:
            pickled = object.__new__(AcoPlanner)  # the class is local: its state pickled
            pickled.__dict__.update(pickle.loads(pickle.dumps(self.__dict__)))
            copies = (copy.deepcopy(self), pickled)
            for rows in (np.ascontiguousarray(chain[1::3]), chain):
                want = plain(self, knowledge, rows, goals_km[: rows.shape[0]].copy())
                for planner in (self, *copies):
                    got = AcoPlanner.decide(
                        planner, knowledge, rows, goals_km[: rows.shape[0]].copy()
                    )
                    for name in DECIDED:
                        assert np.array_equal(getattr(got, name), getattr(want, name)), name
            calls[0] += 1
            return super().decide(knowledge, chain, goals_km)

    monkeypatch.setattr(gcs.sim, "make_planner", lambda name, sc, seed: Checking(sc, seed))
    scenario = load_scenario(
        "paper",
        uavs=20,
        steps=30,
        overrides=("uavs.separation_rule=snapshot", "uavs.min_separation_km=3.0"),
    )
    simulate(scenario, Planner.HAPF_ACO, 3)
    assert calls[0] == 30


def test_the_power_tables_are_shared_read_only() -> None:
    tables = look_powers(AC.p_detect, AC.p_false, 4)
    assert tables is look_powers(AC.p_detect, AC.p_false, 4)
    assert all(not t.flags.writeable for t in tables)
    assert np.array_equal(tables[1], (1.0 - AC.p_detect) ** np.arange(4))


def test_the_distance_table_is_hypot() -> None:
    table = cell_distances_km(AREA.cells_x, AREA.cells_y, 1.0, 0.7)
    a, b = np.indices(table.shape)
    assert np.array_equal(table, np.hypot(a * 1.0, b * 0.7))
    assert not table.flags.writeable


def test_the_acs_kernels_refuse_rows_that_are_not_8_candidates() -> None:
    with pytest.raises(ValueError, match="expected"):
        best_tier(np.zeros((2, 7), dtype=np.int64))
    with pytest.raises(ValueError, match="draws"):
        select(np.zeros((3, 8)), np.zeros((2, 2)), AC.q0)
    with pytest.raises(ValueError, match="heuristic"):
        heuristic(np.zeros((2, 8)), np.zeros((2, 7, 2)), np.zeros((2, 2)), AC.epsilon)


DECIDED = ("cells", "headings", "tier", "field_magnitude", "assignment_state", "mode")


def generic_decide(
    planner: AcoPlanner, knowledge: SwarmKnowledge, chain: Ints, goals_km: Floats
) -> tuple[iapf.Decided, Ints]:
    """What `onboard_step` does without `decide` (release_goals, rank, resolve), and the ACS
    pick of each UAV (its move before C_c)."""
    ranking = planner.rank(knowledge, chain, np.full_like(goals_km, np.nan))
    picks = np.take_along_axis(
        ranking.candidates.cells, ranking.preference.argmin(axis=1)[:, None, None], axis=1
    )[:, 0]
    return decide_by_rank(knowledge, chain, goals_km, planner=planner), picks


@pytest.mark.parametrize(
    ("rule", "uavs", "d_min_km", "alpha"),
    [
        ("step", 10, 1.0, 1.0),
        ("step", 30, 3.0, 1.0),
        ("snapshot", 30, 3.0, 1.0),
        ("step", 20, 3.0, 1.5),  # no fast path: `decide` takes the generic path itself
    ],
)
def test_decide_is_the_generic_path_bit_for_bit(
    rule: str, uavs: int, d_min_km: float, alpha: float, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Every decision of a run: `decide` (two compiled calls) equals release_goals + rank +
    resolve, on the whole swarm and on every other UAV alone, separation conflicts included."""
    seen = {"decisions": 0, "taken_by_cc": 0}  # C_c took the pick, or ruled a move out

    class Checking(AcoPlanner):
        def decide(self, knowledge: SwarmKnowledge, chain: Ints, goals_km: Floats) -> iapf.Decided:
            for rows in (chain, np.ascontiguousarray(chain[::2])):
                goals = goals_km[: rows.shape[0]].copy()
                want, picks = generic_decide(self, knowledge, rows, goals.copy())
                got = super().decide(knowledge, rows, goals)
                for name in DECIDED:
                    assert np.array_equal(getattr(got, name), getattr(want, name)), name
                    assert getattr(got, name).dtype == getattr(want, name).dtype, name
                seen["decisions"] += rows.shape[0]
                seen["taken_by_cc"] += int(np.any(got.cells != picks, axis=1).sum())
                _, tier = self.tiers(knowledge, rows)  # C_c in the tier ("snapshot")
                seen["taken_by_cc"] += int(np.any((tier % 2 == 1) & (tier < INFEASIBLE)))
            return super().decide(knowledge, chain, goals_km)

    def make(name: str, scenario: Scenario, seed: int) -> AcoPlanner:
        return Checking(scenario, seed)

    monkeypatch.setattr(gcs.sim, "make_planner", make)
    scenario = load_scenario(
        "paper",
        uavs=uavs,
        steps=40,
        overrides=(
            f"uavs.separation_rule={rule}",
            f"uavs.min_separation_km={d_min_km}",
            f"aco.alpha={alpha}",
        ),
    )
    simulate(scenario, Planner.HAPF_ACO, 5)
    assert seen["decisions"] == 40 * (uavs + (uavs + 1) // 2)
    if d_min_km > 1.0:
        assert seen["taken_by_cc"] > 0, "the test needs moves that C_c changed"


def test_decide_refuses_an_assignment_after_the_release_check() -> None:
    """As `rank`: a goal kept by the release check raises; one released (arrived) does not."""
    k = SwarmKnowledge(SCENARIO, SCENARIO.uavs.count, scenario_priors(SCENARIO))
    n = SCENARIO.uavs.count
    cells = np.array([[10 + 3 * u, 20] for u in range(n)], dtype=np.int64)
    k.absorb(
        Snapshot(
            step=0,
            cells=cells,
            headings=np.full(n, 2, dtype=np.int64),
            alive=np.ones(n, dtype=bool),
            goal_cells=np.full((n, 2), NO_GOAL),
            found=(),
        )
    )
    planner = AcoPlanner(SCENARIO, 0)
    planner.after_sensing(k, np.arange(n))
    chain = np.array([0], dtype=np.int64)
    with pytest.raises(ValueError, match="cloud server"):
        planner.decide(k, chain, np.array([[80.0, 80.0]]))
    here = ((cells[:1] + 0.5) * SCENARIO.area.cell_km_x).astype(np.float64)
    got = planner.decide(k, chain, here.copy())
    want, _ = generic_decide(planner, k, chain, here.copy())
    assert got.assignment_state[0] == want.assignment_state[0] == 2  # RELEASED_ARRIVED
    for name in DECIDED:
        assert np.array_equal(getattr(got, name), getattr(want, name)), name


def _knowledge_at_step_0() -> tuple[SwarmKnowledge, int]:
    """The paper's knowledge after snapshot 0, the UAVs in a row at y = 20."""
    n = SCENARIO.uavs.count
    k = SwarmKnowledge(SCENARIO, n, scenario_priors(SCENARIO))
    k.absorb(
        Snapshot(
            step=0,
            cells=np.array([[10 + 8 * u, 20] for u in range(n)], dtype=np.int64),
            headings=np.full(n, 2, dtype=np.int64),
            alive=np.ones(n, dtype=bool),
            goal_cells=np.full((n, 2), NO_GOAL),
            found=(),
        )
    )
    return k, n


def test_decisions_keep_their_own_arrays() -> None:
    """`decide` hands out rows of output blocks: a later decision, also past a block's 256
    rows, never writes into an earlier one's arrays, and each equals the generic path."""
    k, n = _knowledge_at_step_0()
    planner = AcoPlanner(SCENARIO, 0)
    planner.after_sensing(k, np.arange(n))
    chain = np.arange(n, dtype=np.int64)
    first = planner.decide(k, chain, np.full((n, 2), np.nan))
    kept = {name: getattr(first, name).copy() for name in DECIDED}
    want, _ = generic_decide(planner, k, chain, np.full((n, 2), np.nan))
    for _ in range(300):
        last = planner.decide(k, chain[::-1].copy(), np.full((n, 2), np.nan))
    for name in DECIDED:
        assert np.array_equal(getattr(first, name), kept[name]), name
        assert np.array_equal(kept[name], getattr(want, name)), name
        assert not np.shares_memory(getattr(first, name), getattr(last, name)), name


def test_the_snapshot_of_some_uavs_is_the_snapshot_of_their_cells() -> None:
    """`AcoStep.snapshot_sensed` of a subset (in any order, negative indices as numpy's)
    equals `AcoStep.snapshot` of those rows of the cells; an index beyond the UAVs raises."""
    k, n = _knowledge_at_step_0()
    sensed = np.array([3, -1, 0, 5], dtype=np.int64)
    planner = AcoPlanner(SCENARIO, 0)
    planner.after_sensing(k, sensed)
    prior_km = np.array([p.position_km for p in k.priors], dtype=np.float64)
    tpm = aco.initial_tpm(
        AREA,
        km_to_cell(AREA, prior_km.reshape(-1, 2)),
        SCENARIO.sensor_radius_km,
        AC.prior_mass,
        AC.background,
    )
    pheromone = np.full((AREA.cells_x, AREA.cells_y), AC.tau0)
    prior = tpm.copy()
    AcoPlanner(SCENARIO, 0)._kernel.snapshot(  # snapshot 0: no predict, nothing skipped
        tpm, 0, np.ascontiguousarray(k.cells[sensed]), np.zeros(4, np.uint8), pheromone, 1.0
    )
    assert planner.tpm is not None
    assert np.array_equal(planner.tpm, tpm)
    assert np.array_equal(planner.pheromone, pheromone)
    assert not np.array_equal(tpm, prior)  # the four discs were looked at
    with pytest.raises(IndexError, match="out of bounds"):
        AcoPlanner(SCENARIO, 0).after_sensing(k, np.array([n], dtype=np.int64))
