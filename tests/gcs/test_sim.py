"""The in-process simulator: determinism, constraints over whole runs, failures, metrics."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs.sim import simulate
from protocol.states import Planner
from scenarios import Scenario, load_scenario
from scenarios.failures import failure_schedule
from scenarios.grid import cell_centres_km
from vehicles.airframe import DIRECTIONS


def test_twin_runs_are_identical_and_seeds_differ(paper: Scenario) -> None:
    a = json.dumps(simulate(paper, Planner.IAPF, 3).summary(), sort_keys=True)
    b = json.dumps(simulate(paper, Planner.IAPF, 3).summary(), sort_keys=True)
    c = json.dumps(simulate(paper, Planner.IAPF, 4).summary(), sort_keys=True)
    assert a == b and a != c


@settings(max_examples=6, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    planner=st.sampled_from([Planner.IAPF, Planner.HL_APF]),
    uavs=st.sampled_from([3, 10, 20]),
)
def test_constraints_hold_over_whole_runs(seed: int, planner: Planner, uavs: int) -> None:
    s = load_scenario("paper", uavs=uavs, steps=150, overrides=["cs.use_activation=false"])
    run = simulate(s, planner, seed)
    cells = run.uav_cells
    # C_b: never outside the area
    assert (cells >= 0).all() and (cells[..., 0] < 100).all() and (cells[..., 1] < 100).all()
    # every move is one cell; C_m (within 45 degrees of the previous heading) holds except
    # where a UAV turned harder to keep C_c, and the summary counts exactly those
    moves = np.diff(cells, axis=0)
    heading = np.full(uavs, 2)
    beyond = 0
    for k in range(moves.shape[0]):
        for u in range(uavs):
            if not run.uav_alive[k + 1, u]:
                continue
            h = int(np.flatnonzero((moves[k, u] == DIRECTIONS).all(axis=1))[0])
            beyond += (h - heading[u]) % 8 not in (0, 1, 7)
            heading[u] = h
    assert beyond == run.constraint_fallbacks["beyond_turn_limit"]
    assert beyond <= 0.001 * moves.shape[0] * uavs
    # C_c: no two live UAVs in one cell at any step
    for k in range(cells.shape[0]):
        live = cells[k][run.uav_alive[k]]
        assert len({tuple(c) for c in live}) == live.shape[0], k
    assert run.shared_cells == 0
    # C_r: no step inside a threat once it was known
    assert run.threat_violations_known == 0


@pytest.mark.parametrize("uavs", [10, 20])
def test_no_two_live_uavs_share_a_cell_over_a_hundred_seeds(uavs: int) -> None:
    # issue 22's done-when: the paper's mission, 100 seeds, every step, from the tracks
    # themselves and from the summary's counter (gcs serve equals these runs byte for
    # byte: tests/integration/test_serve_network.py)
    s = load_scenario("paper", uavs=uavs)
    for seed in range(100):
        run = simulate(s, Planner.HL_APF, seed)
        for k in range(run.uav_cells.shape[0]):
            live = run.uav_cells[k][run.uav_alive[k]]
            assert len({tuple(c) for c in live}) == live.shape[0], (seed, k)
        assert run.shared_cells == 0 and run.constraint_fallbacks["separation"] == 0, seed


def test_no_threat_is_ever_entered_over_seeds() -> None:
    s = load_scenario("paper", steps=250)
    for seed in range(4):
        run = simulate(s, Planner.IAPF, seed)
        pos = cell_centres_km(s.area, run.uav_cells)
        for t in s.threats:
            d = np.linalg.norm(pos - np.array(t.centre_km), axis=-1)
            assert (d >= t.radius_km).all()


def test_metrics_curves_are_monotone_and_consistent(paper: Scenario) -> None:
    run = simulate(paper, Planner.HL_APF, 2)
    c = run.curves
    assert len(c.coverage) == paper.steps + 1
    assert all(b >= a for a, b in zip(c.coverage, c.coverage[1:], strict=False))
    assert all(b >= a for a, b in zip(c.targets_found, c.targets_found[1:], strict=False))
    assert c.targets_found[-1] == len(run.found_step) == len(run.detections)
    # a detection happens where the target truly was, within R of the detecting UAV
    for d in run.detections:
        uav_km = cell_centres_km(paper.area, run.uav_cells[d.step, d.uav])
        assert np.linalg.norm(uav_km - np.array(d.position_km)) <= 3.0 + 1e-9
    # coverage at step 0: 10 UAVs on the south edge, each sensing a half disc
    assert 0.0 < c.coverage[0] < 0.02


def test_failures_disable_uavs_drawn_from_the_seed() -> None:
    s = load_scenario("paper", failures=[(4, 100)])
    sched = failure_schedule(s, 9)
    assert list(sched) == [100] and len(sched[100]) == 4
    assert failure_schedule(s, 9) == sched and failure_schedule(s, 10) != sched
    run = simulate(s, Planner.HL_APF, 9)
    assert run.curves.alive[99] == 10 and run.curves.alive[100] == 6
    dead = sched[100]
    assert (run.uav_cells[100:, dead] == run.uav_cells[99, dead]).all()  # they stop


def test_an_outage_holds_a_uav_at_its_cell_and_it_flies_on_from_there() -> None:
    s = load_scenario("paper", steps=80, outages=[(3, 20, 30)])
    run = simulate(s, Planner.HL_APF, 2)
    assert run.failures == [(3, 20)] and run.rejoins == [(3, 30)]
    assert run.curves.alive[19:31] == [10] + [9] * 10 + [10]
    assert (run.uav_cells[20:30, 3] == run.uav_cells[19, 3]).all()  # held while out
    assert (run.uav_cells[30, 3] != run.uav_cells[29, 3]).any()  # and it moves again
    assert run.summary()["rejoins"] == [{"uav": 3, "step": 30}]
    assert "rejoins" not in simulate(load_scenario("paper", steps=80), Planner.HL_APF, 2).summary()


def test_a_uav_that_fails_during_its_outage_stays_down() -> None:
    s = load_scenario("paper", steps=60, failures=[(10, 30)], outages=[(3, 20, 40)])
    run = simulate(s, Planner.IAPF, 0)
    assert run.rejoins == [] and run.curves.alive[-1] == 0


@pytest.mark.parametrize("planner", [Planner.IAPF, Planner.HL_APF])
def test_the_paper_mission_completes(planner: Planner, paper: Scenario) -> None:
    run = simulate(paper, planner, 1)
    assert run.curves.targets_found[-1] >= 10
    assert run.curves.coverage[-1] > 0.5
