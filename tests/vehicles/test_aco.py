"""The HAPF-ACO planner: transition rule, force, snapshots and whole seeded runs (vehicles.aco)."""

from __future__ import annotations

import copy

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import gcs.sim
from gcs.sim import RunResult, simulate
from protocol.states import Planner
from scenarios import Scenario, load_scenario
from scenarios.grid import disc_offsets
from scenarios.priors import scenario_priors
from vehicles import iapf
from vehicles.aco import (
    AcoPlanner,
    best_tier,
    heuristic,
    select,
    tpm_attraction,
    transition_probabilities,
)
from vehicles.airframe import INFEASIBLE, TURNS, UNIT_DIRECTIONS
from vehicles.knowledge import NO_GOAL, Snapshot, SwarmKnowledge
from vehicles.step import onboard_step

SHORT_STEPS = 60


@pytest.fixture(scope="module")
def short() -> Scenario:
    return load_scenario("paper", steps=SHORT_STEPS)


@pytest.fixture(scope="module")
def runs(short: Scenario) -> dict[int, RunResult]:
    """Seeded 60-iteration runs, shared by the determinism tests."""
    return {seed: simulate(short, Planner.HAPF_ACO, seed) for seed in (3, 4)}


def knowledge_at(
    scenario: Scenario,
    cells: list[tuple[int, int]],
    headings: list[int] | None = None,
    found: tuple[int, ...] = (),
) -> SwarmKnowledge:
    """A snapshot-0 knowledge with the UAVs at `cells` (the rest at the south-west corner)."""
    n = scenario.uavs.count
    k = SwarmKnowledge(scenario, n, scenario_priors(scenario))
    all_cells = np.array([*cells, *[(0, 0)] * (n - len(cells))], dtype=np.int64)
    h = np.array([*(headings or [2] * len(cells)), *[2] * (n - len(cells))], dtype=np.int64)
    k.absorb(
        Snapshot(
            step=0,
            cells=all_cells,
            headings=h,
            alive=np.arange(n) < len(cells),
            goal_cells=np.full((n, 2), NO_GOAL),
            found=found,
        )
    )
    return k


# -- the transition rule ---------------------------------------------------
feasible_rows = arrays(np.bool_, (5, 8), elements=st.booleans())
positive = arrays(np.float64, (5, 8), elements=st.floats(1e-3, 50.0))


@settings(max_examples=80, deadline=None)
@given(
    tau=positive,
    eta=positive,
    feasible=feasible_rows,
    ab=st.tuples(st.floats(0, 3), st.floats(0, 3)),
)
def test_transition_probabilities_sum_to_one_on_feasible_and_vanish_elsewhere(
    tau: np.ndarray, eta: np.ndarray, feasible: np.ndarray, ab: tuple[float, float]
) -> None:
    p = transition_probabilities(tau, eta, feasible, *ab)
    assert np.all(p[~feasible] == 0.0)
    assert np.all(p >= 0.0)
    sums = p.sum(axis=1)
    any_ok = feasible.any(axis=1)
    np.testing.assert_allclose(sums[any_ok], 1.0, rtol=1e-12)
    assert np.all(sums[~any_ok] == 0.0)


def test_transition_probabilities_by_hand() -> None:
    tau = np.array([[1.0, 0.5, 2.0, 1.0, 1.0, 1.0, 1.0, 1.0]])
    eta = np.array([[1.0, 2.0, 1.0, 9.0, 1.0, 1.0, 1.0, 1.0]])
    feasible = np.array([[True, True, True, False, False, False, False, False]])
    p = transition_probabilities(tau, eta, feasible, 1.0, 2.0)
    # weights tau eta^2: 1, 0.5 * 4 = 2, 2; the large eta of candidate 3 is infeasible
    np.testing.assert_allclose(p[0, :3], [0.2, 0.4, 0.4])
    assert p[0, 3:].sum() == 0.0


def test_transition_probabilities_fall_back_to_uniform_when_weights_underflow() -> None:
    tau = np.full((1, 8), 1e-200)
    feasible = np.array([[True, True, False, False, False, False, False, False]])
    p = transition_probabilities(tau, np.ones((1, 8)), feasible, 2.0, 1.0)
    np.testing.assert_allclose(p[0], [0.5, 0.5, 0, 0, 0, 0, 0, 0])


@settings(max_examples=80, deadline=None)
@given(
    weights=arrays(np.float64, (6, 8), elements=st.floats(0.0, 1.0)),
    draws=arrays(np.float64, (6, 2), elements=st.floats(0.0, 0.999999)),
    q0=st.floats(0.0, 1.0),
)
def test_select_never_takes_a_zero_probability_candidate(
    weights: np.ndarray, draws: np.ndarray, q0: float
) -> None:
    weights[:, 0] += 1e-3  # every row has a feasible candidate
    p = weights / weights.sum(axis=1, keepdims=True)
    pick = select(p, draws, q0)
    assert np.all(p[np.arange(6), pick] > 0.0)
    exploit = draws[:, 0] < q0
    np.testing.assert_array_equal(pick[exploit], np.argmax(p, axis=1)[exploit])


def test_select_roulette_follows_the_cumulative_distribution() -> None:
    p = np.tile([0.0, 0.25, 0.0, 0.75, 0, 0, 0, 0], (4, 1))
    draws = np.array([[0.99, 0.0], [0.99, 0.2499], [0.99, 0.25], [0.99, 0.999999]])
    np.testing.assert_array_equal(select(p, draws, q0=0.9), [1, 1, 3, 3])
    # exploiting takes the argmax; ties go to the first candidate in TURNS order (straight)
    flat = np.full((1, 8), 1 / 8)
    assert select(flat, np.array([[0.0, 0.5]]), q0=0.9)[0] == 0 and TURNS[0] == 0


def test_best_tier_keeps_only_the_lowest_available_tier() -> None:
    tier = np.array([[2, 0, 1, 0, 4, INFEASIBLE, 0, 5], [INFEASIBLE] * 8, [3, 2, 2, 4, 5, 5, 4, 3]])
    ok = best_tier(tier)
    np.testing.assert_array_equal(ok[0], tier[0] == 0)
    assert not ok[1].any()
    np.testing.assert_array_equal(ok[2], tier[2] == 2)


def test_heuristic_prefers_mass_and_the_force_direction() -> None:
    moves = UNIT_DIRECTIONS[np.array([[2, 3, 1, 4, 0, 5, 7, 6]])]  # north first
    north = np.array([[0.0, 5.0]])
    eta = heuristic(np.ones((1, 8)), moves, north, 0.01)
    assert np.argmax(eta[0]) == 0 and np.argmin(eta[0]) == 7  # along F best, against F worst
    assert eta[0, 0] == pytest.approx(1.01 * 1.01)
    assert eta[0, 7] == pytest.approx(1.01 * 0.01)
    still = heuristic(np.arange(8.0)[None, :], moves, np.zeros((1, 2)), 0.01)
    np.testing.assert_allclose(still[0], (0.01 + np.arange(8.0)) * 0.51)  # no force: mass decides


# -- the force ---------------------------------------------------------------
def test_tpm_attraction_by_hand(paper: Scenario) -> None:
    area = paper.area
    tpm = np.zeros((area.cells_x, area.cells_y))
    tpm[50, 60] = 0.5  # 10 km north: attracts
    tpm[40, 50] = 0.3  # 10 km west: attracts
    tpm[55, 50] = 0.05  # below the threshold
    tpm[50, 90] = 0.9  # 40 km away: out of range
    tpm[60, 50] = 0.9  # inside a known threat: ignored
    blocked = np.zeros_like(tpm, dtype=bool)
    blocked[60, 50] = True
    tpm[50, 50] = 0.9  # the UAV's own cell has no direction
    f = tpm_attraction(area, tpm, blocked, np.array([[50, 50], [0, 0]]), 10.0, 0.1, 26.8)
    np.testing.assert_allclose(f[0], [-3.0, 5.0], atol=1e-12)
    np.testing.assert_allclose(f[1], [0.0, 0.0], atol=1e-12)  # all sources beyond range
    assert np.array_equal(
        tpm_attraction(area, tpm, blocked, np.array([[50, 50]]), 10.0, 0.1, 26.8), f[:1]
    )
    none = tpm_attraction(area, tpm, blocked, np.array([[50, 50]]), 10.0, 0.95, 26.8)
    assert np.array_equal(none, np.zeros((1, 2)))


def test_planner_force_adds_the_shared_repulsion_fields(paper: Scenario) -> None:
    k = knowledge_at(paper, [(20, 20), (21, 20)])
    planner = AcoPlanner(paper, 0)
    planner.after_sensing(k, np.array([0, 1]))
    planner.tpm = np.zeros_like(planner.tpm)  # no attraction: only eq. (10) is left
    f = planner.force(k, np.array([0, 1]))
    assert f[0, 0] < 0.0 < f[1, 0]  # pushed apart along x
    np.testing.assert_allclose(f[0], -f[1])
    assert f[0, 1] == pytest.approx(0.0)


# -- snapshots -----------------------------------------------------------------
def test_initial_tpm_comes_from_the_priors_only(paper: Scenario) -> None:
    k = knowledge_at(paper, [(50, 0)])
    planner = AcoPlanner(paper, 0)
    planner.after_sensing(k, np.zeros(0, dtype=np.int64))  # no disc: the prior map as it is
    assert planner.tpm is not None
    ac = paper.aco
    disc = len(disc_offsets(paper.area, paper.sensor_radius_km))
    priors = scenario_priors(paper)
    assert np.count_nonzero(planner.tpm == ac.prior_mass) == len(priors) * disc  # no overlaps here
    assert planner.tpm[80, 70] == ac.prior_mass  # target 1, a prior
    assert planner.tpm[65, 60] == ac.background  # target 13, unknown to the swarm
    assert np.count_nonzero(planner.tpm == ac.background) == planner.tpm.size - len(priors) * disc


def test_after_sensing_attributes_a_new_detection_to_the_disc_with_most_mass(
    paper: Scenario,
) -> None:
    # UAV 0 over prior 1 at (80, 70) km, UAV 1 over background far away
    k = knowledge_at(paper, [(80, 70), (20, 90)], found=(1,))
    planner = AcoPlanner(paper, 0)
    planner.after_sensing(k, np.array([0, 1]))
    assert planner.tpm is not None
    ac = paper.aco
    hit = ac.p_detect * ac.prior_mass / ((ac.p_detect - ac.p_false) * ac.prior_mass + ac.p_false)
    assert planner.tpm[80, 70] == pytest.approx(hit)
    b = ac.background
    miss = (1 - ac.p_detect) * b / (1 - ac.p_false + (ac.p_false - ac.p_detect) * b)
    assert planner.tpm[20, 90] == pytest.approx(miss)
    # pheromone: reduced once in both discs, untouched elsewhere
    assert (
        planner.pheromone[80, 70]
        == planner.pheromone[20, 90]
        == pytest.approx((1 - ac.xi) * ac.tau0)
    )
    assert planner.pheromone[50, 50] == ac.tau0


def test_after_sensing_rejects_a_stale_snapshot(paper: Scenario) -> None:
    k = knowledge_at(paper, [(10, 10)])
    planner = AcoPlanner(paper, 0)
    planner.after_sensing(k, np.array([0]))
    with pytest.raises(ValueError, match="snapshot 0"):
        planner.after_sensing(k, np.array([0]))


def test_rank_needs_the_current_snapshot_and_refuses_assignments(paper: Scenario) -> None:
    k = knowledge_at(paper, [(10, 10)])
    planner = AcoPlanner(paper, 0)
    with pytest.raises(RuntimeError, match="after_sensing"):
        planner.rank(k, np.array([0]), np.full((1, 2), np.nan))
    planner.after_sensing(k, np.array([0]))
    with pytest.raises(ValueError, match="cloud server"):
        planner.rank(k, np.array([0]), np.array([[50.0, 50.0]]))
    d = planner.rank(k, np.array([0]), np.full((1, 2), np.nan))
    assert d.mode[0] == iapf.Mode.FIELD
    assert d.field_magnitude[0] == pytest.approx(np.linalg.norm(planner.force(k, np.array([0]))))
    # the ACS pick first, then the other moves by their probability
    _, p, _ = planner.probabilities(k, np.array([0]))
    order = np.argsort(d.preference[0], kind="stable")
    assert d.preference[0, order[0]] == 0.0
    assert list(p[0, order[1:]]) == sorted(p[0, order[1:]], reverse=True)


def test_probabilities_are_zero_off_the_best_tier_at_a_border(paper: Scenario) -> None:
    # heading west at the west border: the straight and left moves leave the area
    k = knowledge_at(paper, [(0, 50), (5, 50)], headings=[4, 4])
    planner = AcoPlanner(paper, 0)
    planner.after_sensing(k, np.array([0, 1]))
    _, tier = planner.tiers(k, np.array([0, 1]))
    _, p, _ = planner.probabilities(k, np.array([0, 1]))
    ok = best_tier(tier)
    assert np.all(p[~ok] == 0.0)
    np.testing.assert_allclose(p.sum(axis=1), 1.0)
    assert tier[0, 0] == INFEASIBLE and p[0, 0] == 0.0


def test_rank_is_idempotent(paper: Scenario) -> None:
    k = knowledge_at(paper, [(10, 10), (30, 10), (50, 10)])
    planner = AcoPlanner(paper, 5)
    planner.after_sensing(k, np.array([0, 1, 2]))
    idx = np.array([0, 1, 2])
    a = onboard_step(k, planner, idx)
    b = onboard_step(k, planner, idx)
    np.testing.assert_array_equal(a.cells, b.cells)


# -- whole runs ------------------------------------------------------------------
def test_same_seed_same_run(short: Scenario, runs: dict[int, RunResult]) -> None:
    again = simulate(short, Planner.HAPF_ACO, 3)
    assert again.summary() == runs[3].summary()
    np.testing.assert_array_equal(again.uav_cells, runs[3].uav_cells)


def test_different_seed_different_run(runs: dict[int, RunResult]) -> None:
    assert not np.array_equal(runs[3].uav_cells, runs[4].uav_cells)


def test_a_uav_deciding_alone_moves_as_in_the_batch(
    short: Scenario, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Every step of a run, each UAV decided by a copy of the planner on its own agrees."""
    checked = [0]

    class Checking(AcoPlanner):
        def decide(
            self, knowledge: SwarmKnowledge, chain: np.ndarray, goals_km: np.ndarray
        ) -> iapf.Decided:
            self.rank(knowledge, chain, goals_km.copy())  # the checks below
            return super().decide(knowledge, chain, goals_km)

        def rank(
            self, knowledge: SwarmKnowledge, chain: np.ndarray, goals_km: np.ndarray
        ) -> iapf.Ranking:
            batch = super().rank(knowledge, chain, goals_km)
            if chain.shape[0] < 2:
                return batch
            for row, u in enumerate(chain):
                alone = copy.deepcopy(self)  # a vehicle's own planner, same history
                alone.__class__ = AcoPlanner
                d = onboard_step(knowledge, alone, np.array([u]))
                a = AcoPlanner.rank(alone, knowledge, np.array([u]), goals_km[row : row + 1])
                assert np.array_equal(a.preference[0], batch.preference[row])
                assert np.array_equal(a.candidates.cells[0], batch.candidates.cells[row])
                assert d.field_magnitude[0] == pytest.approx(batch.field_magnitude[row], rel=1e-12)
                checked[0] += 1
            return batch

    def make(name: str, scenario: Scenario, seed: int) -> AcoPlanner:
        return Checking(scenario, seed)

    monkeypatch.setattr(gcs.sim, "make_planner", make)
    simulate(load_scenario("paper", steps=25), Planner.HAPF_ACO, 7)
    assert checked[0] == 25 * short.uavs.count


@pytest.mark.parametrize("seed", [0, 1])
def test_no_known_threat_is_ever_entered(seed: int) -> None:
    run = simulate(load_scenario("paper"), Planner.HAPF_ACO, seed)
    assert run.threat_known_step, "the test needs a run in which threats become known"
    assert run.threat_violations_known == 0
    assert run.constraint_fallbacks["stuck"] == 0
    # and the UAVs never leave the area
    cells = run.uav_cells
    area = run.scenario.area
    assert cells.min() >= 0 and cells[..., 0].max() < area.cells_x
    assert cells[..., 1].max() < area.cells_y


def test_run_searches_the_area(runs: dict[int, RunResult]) -> None:
    """A sanity floor: in 60 iterations the 10 UAVs find targets and cover fresh ground."""
    run = runs[3]
    assert run.curves.targets_found[-1] >= 3
    assert run.curves.coverage[-1] > 0.25
