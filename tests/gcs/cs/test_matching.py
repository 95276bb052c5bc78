"""The horizon planner's cloud server: who is ready, the optimal matching, goals kept, replaced."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from gcs.cs import CLOUD_PLANNERS, CloudScheduler, CsSnapshot, make_scheduler
from gcs.cs.matching import MatchingScheduler
from protocol.states import AssignmentState, Planner
from scenarios import Scenario, load_scenario
from scenarios.model import ThreatSpec
from scenarios.priors import scenario_priors


def snap(
    s: Scenario,
    step: int,
    cells: list[tuple[int, int]],
    *,
    idle: list[float] | None = None,
    state: list[int] | None = None,
    alive: list[bool] | None = None,
    threats: tuple[ThreatSpec, ...] = (),
) -> CsSnapshot:
    n = len(cells)
    return CsSnapshot(
        step=step,
        cells=np.array(cells, dtype=np.int64),
        field_magnitude=np.array(idle if idle is not None else [0.0] * n),
        assignment_state=np.array(state if state is not None else [0] * n, dtype=np.int64),
        alive=np.array(alive if alive is not None else [True] * n),
        detected_target_ids=frozenset(),
        threats=threats,
    )


@pytest.fixture
def three() -> Scenario:
    return load_scenario("paper", uavs=3)


def test_make_scheduler_names_each_planners_cloud_server(paper: Scenario) -> None:
    priors = scenario_priors(paper)
    assert isinstance(make_scheduler(Planner.HL_APF, paper, priors), CloudScheduler)
    assert isinstance(make_scheduler(Planner.HORIZON, paper, priors), MatchingScheduler)
    assert make_scheduler(Planner.IAPF, paper, priors) is None
    assert make_scheduler(Planner.HAPF_ACO, paper, priors) is None
    assert CLOUD_PLANNERS == (Planner.HL_APF, Planner.HORIZON)


def test_idle_uavs_get_distinct_blocks_by_the_best_total_gain(three: Scenario) -> None:
    m = MatchingScheduler(three, ())
    cells = [(10, 10), (50, 90), (90, 20)]
    out = m.step(snap(three, 1, cells))
    assert sorted(a.uav_id for a in out) == [0, 1, 2]
    assert len({a.subarea for a in out}) == 3
    # the optimum over every way of giving the three UAVs three different blocks
    hz = three.horizon
    open_cells = ~m.searched
    values = m.block_values(open_cells)
    blocks = np.flatnonzero(values >= hz.min_block_cells)
    goals = {int(k): m.goal_cell(open_cells, int(k)) for k in blocks}

    def gain(u: int, k: int) -> float:
        gx, gy = goals[k]
        d = np.hypot(cells[u][0] - gx, cells[u][1] - gy)  # cell centres: the same offsets
        return float(values[k] / (d + hz.distance_offset_km))

    # an optimum gives each of 3 UAVs one of its own 3 best blocks (else swap one in), so
    # the permutations of those blocks hold it
    near = {int(k) for u in range(3) for k in sorted(blocks, key=lambda k: -gain(u, int(k)))[:3]}
    best = max(sum(gain(u, k) for u, k in enumerate(ks)) for ks in itertools.permutations(near, 3))
    assert sum(a.priority for a in out) == pytest.approx(best)
    assert all(a.step == 1 and a.centre_km == (a.centre_cell[0] + 0.5, a.centre_cell[1] + 0.5)
               for a in out)  # fmt: skip


def test_busy_uavs_and_step_zero_get_nothing(three: Scenario) -> None:
    m = MatchingScheduler(three, ())
    cells = [(10, 10), (50, 90), (90, 20)]
    assert m.step(snap(three, 0, cells)) == []  # no decision yet, so no idle state either
    busy = three.horizon.idle_value
    out = m.step(snap(three, 1, cells, idle=[busy, 0.0, busy + 5]))
    assert [a.uav_id for a in out] == [1]
    assert m.step(snap(three, 2, cells, idle=[busy, 0.0, busy])) == []  # 1 holds its goal


def test_a_release_frees_the_uav_and_its_block(three: Scenario) -> None:
    m = MatchingScheduler(three, ())
    cells = [(10, 10), (50, 90), (90, 20)]
    busy = [99.0] * 3
    (first,) = m.step(snap(three, 1, cells, idle=[0.0, 99.0, 99.0]))
    assert m.goal_cells()[0].tolist() == list(first.centre_cell)
    arrived = int(AssignmentState.RELEASED_ARRIVED)
    assert m.step(snap(three, 2, cells, idle=busy, state=[arrived, 0, 0])) == []
    assert m.goal_cells()[0].tolist() == [-1, -1]
    (event,) = m.releases
    assert (event.uav_id, event.step, event.state, event.subarea) == (
        0,
        2,
        AssignmentState.RELEASED_ARRIVED,
        first.subarea,
    )
    m.step(snap(three, 3, cells, idle=[0.0, 99.0, 99.0]))
    m.step(snap(three, 4, cells, idle=busy, alive=[False, True, True]))
    assert m.releases[-1].state is AssignmentState.NONE  # lost with its UAV
    assert m.block[0] == -1


def test_a_goal_searched_by_others_is_replaced_never_dropped(three: Scenario) -> None:
    m = MatchingScheduler(three, ())
    (a,) = m.step(snap(three, 1, [(10, 10), (60, 60), (90, 90)], idle=[0.0, 99.0, 99.0]))
    # UAVs 1 and 2 sweep the whole block of UAV 0's goal
    b = m.block_cells
    bx, by = divmod(a.subarea, m.blocks_y)
    sweep = [(bx * b + i, by * b + j) for i in range(0, b, 2) for j in range(0, b, 2)]
    for step, c in enumerate(sweep, start=2):
        out = m.step(snap(three, step, [(10, 10), c, c], idle=[99.0] * 3))
        if out:
            break
    assert [x.uav_id for x in out] == [0] and out[0].subarea != a.subarea  # a new block
    assert m.goal_cells()[0].tolist() == list(out[0].centre_cell)


def test_a_stale_goal_is_kept_when_no_block_is_left(three: Scenario) -> None:
    """The vehicle holds the last goal it was sent: without a new one the books keep it."""
    m = MatchingScheduler(three, ())
    cells = [(10, 10), (60, 60), (90, 90)]
    (a,) = m.step(snap(three, 1, cells, idle=[0.0, 99.0, 99.0]))
    m.searched[:] = True  # everything searched meanwhile: every block worthless
    assert m.step(snap(three, 2, cells, idle=[0.0, 0.0, 0.0])) == []
    assert m.goal_cells()[0].tolist() == list(a.centre_cell)
    assert m.goal_cells()[1:].tolist() == [[-1, -1], [-1, -1]]


def test_no_block_worth_a_trip_means_no_goal() -> None:
    s = load_scenario("paper", uavs=1, overrides=["horizon.min_block_cells=26"])  # 25 per block
    m = MatchingScheduler(s, ())
    assert m.step(snap(s, 1, [(10, 10)])) == []
    assert m.goal_cells()[0].tolist() == [-1, -1]


def test_goals_are_unsearched_cells_outside_known_threats() -> None:
    s1 = load_scenario("paper", uavs=1)
    m = MatchingScheduler(s1, ())
    threat = ThreatSpec(id=3, centre_km=(62.5, 32.5), radius_km=6.0)
    m.step(snap(s1, 1, [(60, 20)], idle=[99.0], threats=(threat,)))
    open_cells = ~(m.searched | m._threat_cells)
    block = 12 * m.blocks_y + 6  # the block of cells 60..64 x 30..34, inside the threat
    assert m.block_values(open_cells)[block] == 0
    for k in np.flatnonzero(m.block_values(open_cells) >= 1)[:50]:
        cell = m.goal_cell(open_cells, int(k))
        assert open_cells[cell]
    out = m.step(snap(s1, 2, [(60, 20)], idle=[0.0], threats=(threat,)))
    (a,) = out
    assert not m._threat_cells[a.centre_cell] and not m.searched[a.centre_cell]
