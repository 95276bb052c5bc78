"""Shared knowledge: search-repulsion centres (eq. 7), priors, detections, goals."""

from __future__ import annotations

import numpy as np
import pytest

from scenarios import Scenario, load_scenario
from scenarios.grid import sensed_threat
from scenarios.model import ThreatSpec
from scenarios.priors import scenario_priors
from vehicles.iapf import IapfPlanner
from vehicles.knowledge import NO_GOAL, Snapshot, SwarmKnowledge


def snap(
    step: int,
    cells: list[list[int]],
    headings: list[int],
    alive: list[bool],
    *,
    found: tuple[int, ...] = (),
    threats: tuple[ThreatSpec, ...] = (),
    goals: list[list[int]] | None = None,
) -> Snapshot:
    n = len(cells)
    return Snapshot(
        step=step,
        cells=np.array(cells, dtype=np.int64),
        headings=np.array(headings, dtype=np.int64),
        alive=np.array(alive, dtype=bool),
        goal_cells=np.array(goals if goals is not None else [[NO_GOAL, NO_GOAL]] * n),
        found=found,
        threats=threats,
    )


def test_srp_centre_is_the_mean_of_n_srp_positions(paper: Scenario) -> None:
    k = SwarmKnowledge(paper, 1, ())
    for step in range(10):
        k.absorb(snap(step, [[step, 0]], [0], [True]))
    centres, births, _, _ = k.srp_sources()
    assert np.allclose(centres, [[5.0, 0.5]])  # eq. (7): mean of x = 0.5 .. 9.5
    assert births.tolist() == [9.0]  # born at the block's last iteration
    for step in range(10, 20):
        k.absorb(snap(step, [[step - 10, 1]], [0], [True]))
    centres, births, _, _ = k.srp_sources()
    assert np.allclose(centres, [[5.0, 0.5], [5.0, 1.5]]) and births.tolist() == [9.0, 19.0]


def field_on_own_path(scenario: Scenario) -> float:
    """|F| of a UAV that flew 10 cells east along y = 0 and is 3 steps past the centre."""
    k = SwarmKnowledge(scenario, 1, ())
    for step in range(13):
        k.absorb(snap(step, [[step, 0]], [0], [True]))
    # the centre (5.0, 0.5) was born at step 9; the UAV at (12.5, 0.5) is beyond L_srp1 (7.5 km)
    ranking = IapfPlanner(scenario).rank(k, np.array([0]), np.full((1, 2), np.nan))
    return float(ranking.field_magnitude[0])


def test_srp_decay_counts_periods_or_iterations() -> None:
    # eq. (8), 2nd case at d = 7.5 > L_srp2 = 6: no field; move the UAV closer via L_srp2
    periods = load_scenario("paper", overrides=["iapf.l_srp2_km=8.0"])
    iterations = load_scenario(
        "paper", overrides=["iapf.l_srp2_km=8.0", "iapf.srp_decay_unit=iteration"]
    )
    d = 7.5
    base = 3.0 * 3.0**2 / d**2  # k_srp L_srp1^2 / d^2
    assert np.isclose(field_on_own_path(periods), base * np.exp(-0.9 * 3 / 10))
    assert np.isclose(field_on_own_path(iterations), base * np.exp(-0.9 * 3))


def test_dead_uav_leaves_no_centre_for_its_block(paper: Scenario) -> None:
    k = SwarmKnowledge(paper, 2, ())
    for step in range(10):
        k.absorb(snap(step, [[step, 0], [step, 5]], [0, 0], [True, step < 5]))
    centres, _, _, _ = k.srp_sources()
    assert centres.shape == (1, 2)


def test_priors_are_predicted_and_dropped_once_found(paper: Scenario) -> None:
    k = SwarmKnowledge(paper, 1, scenario_priors(paper))
    k.absorb(snap(0, [[50, 50]], [2], [True]))
    pts, gains, l_uc = k.attraction_sources(0)
    assert pts.shape == (12, 2) and np.allclose(gains, 10.0) and np.allclose(l_uc, 3.0)
    pts10, _, _ = k.attraction_sources(10)
    # targets 1-8 stay at their last known position; 9-12 are dead-reckoned
    assert np.allclose(pts10[:8], pts[:8])
    assert np.allclose(pts10[8], np.array([8, 15]) + 1.0 * np.array([np.cos(1.0), np.sin(1.0)]))
    k.absorb(snap(1, [[50, 51]], [2], [True], found=(9, 13)))
    k.absorb(snap(2, [[50, 52]], [2], [True], found=(9,)))
    assert k.found_step == {9: 1, 13: 1}  # the first report is the one that counts
    assert k.attraction_sources(5)[0].shape == (11, 2)
    assert k.undetected_prior_count == 11


def test_threats_and_goals_come_with_the_snapshot(paper: Scenario) -> None:
    k = SwarmKnowledge(paper, 2, ())
    threat = sensed_threat(3, (60.0000004, 30.0), 6.0)
    assert threat.centre_km == (60.0, 30.0)  # to the 1 mm of the wire
    k.absorb(snap(0, [[10, 0], [20, 0]], [2, 2], [True, True], threats=(threat,)))
    k.absorb(
        snap(
            1,
            [[10, 1], [20, 1]],
            [2, 2],
            [True, True],
            threats=(threat,),
            goals=[[-1, -1], [12, 12]],
        )
    )
    assert k.threat_step == {3: 0} and k.threats[3] == threat
    blocked, _ = k.obstacles()
    assert blocked[60, 30] and not blocked[10, 1]
    goals = k.goals_km(np.array([0, 1]))
    assert np.isnan(goals[0]).all() and np.allclose(goals[1], [12.5, 12.5])


def test_snapshots_must_follow_each_other(paper: Scenario) -> None:
    k = SwarmKnowledge(paper, 1, ())
    k.absorb(snap(0, [[10, 0]], [2], [True]))
    with pytest.raises(ValueError, match="after step 0"):
        k.absorb(snap(2, [[10, 2]], [2], [True]))


def test_compiled_observe_is_eq_7_written_out(paper: Scenario) -> None:
    """`_kernels.observe` (the positions, goals and eq. 7's blocks) against numpy, bit for bit,
    over 60 random snapshots with goals that change and UAVs that die and come back."""
    n = 6
    k = SwarmKnowledge(paper, n, ())
    rng = np.random.default_rng(5)
    area = paper.area
    size = np.array([area.cell_km_x, area.cell_km_y])
    block = np.zeros((n, 2))
    block_alive = np.ones(n, dtype=bool)
    centres: list[np.ndarray] = []
    goals = np.full((n, 2), NO_GOAL)
    for step in range(60):
        cells = rng.integers(0, 100, size=(n, 2))
        alive = rng.random(n) < 0.97
        if step % 7 == 0:
            goals = np.where(rng.random((n, 1)) < 0.5, rng.integers(0, 100, size=(n, 2)), NO_GOAL)
        k.absorb(snap(step, cells.tolist(), [step % 8] * n, alive.tolist(), goals=goals.tolist()))
        block_alive &= alive
        block += (cells.astype(np.float64) + 0.5) * size
        if (step + 1) % paper.n_srp == 0:
            centres.extend((block / paper.n_srp)[block_alive])
            block[:] = 0.0
            block_alive = alive.copy()
        expected_km = (goals.astype(np.float64) + 0.5) * size
        expected_km[goals[:, 0] == NO_GOAL] = np.nan
        assert k.cells.tolist() == cells.tolist() and k.alive.tolist() == alive.tolist()
        assert k.goal_cells.tolist() == goals.tolist()
        assert k.goals_km(np.arange(n)).tobytes() == expected_km.tobytes()
    got, _, _, _ = k.srp_sources()
    assert len(centres) > 10 and got.tobytes() == np.array(centres).tobytes()
