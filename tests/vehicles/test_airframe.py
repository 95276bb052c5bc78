"""Airframe: turn limit, boundary, threats, separation, viability."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from scenarios import Scenario
from vehicles import _kernels
from vehicles.airframe import (
    DIRECTIONS,
    INFEASIBLE,
    TURNS,
    Candidates,
    Moves,
    Swarm,
    blocked_cells,
    candidates,
    resolve,
    viability_kernel,
)


def kernel_for(paper: Scenario, threats: list[tuple[float, float, float]]):
    arr = np.array(threats, dtype=float).reshape(-1, 3)
    blocked = blocked_cells(paper.area, arr[:, :2], arr[:, 2])
    return blocked, viability_kernel(paper.area, 1, blocked)


def swarm_of(paper: Scenario, cells: list[tuple[int, int]], headings: list[int]) -> Swarm:
    """A swarm snapshot: these UAVs, all alive."""
    a = paper.area
    return Swarm(
        cells=np.array(cells, dtype=np.int64).reshape(-1, 2),
        headings=np.array(headings, dtype=np.int64),
        alive=np.ones(len(cells), dtype=bool),
        scratch=np.zeros((a.cells_x, a.cells_y), dtype=np.int64),
    )


def one_uav(
    paper: Scenario, cell: tuple[int, int], heading: int, blocked: np.ndarray, kernel: np.ndarray
) -> Candidates:
    """The candidates of one UAV at `cell` with 45-degree turns."""
    return candidates(
        cells=np.array([cell]),
        headings=np.array([heading]),
        uavs=np.array([0]),
        max_turn_steps=1,
        blocked=blocked,
        kernel=kernel,
    )


def choose_alone(c: Candidates, preference: np.ndarray, swarm: Swarm, rule: str = "step") -> Moves:
    """UAV 0 of `swarm` picks among its candidates `c`, the others keeping their cells."""
    return resolve(
        c, preference, np.array([0]), swarm, rule=rule, min_separation_km=1.0, cell_km=1.0
    )


def test_three_forward_moves_for_45_degrees(paper: Scenario) -> None:
    blocked, kernel = kernel_for(paper, [])
    c = one_uav(paper, (50, 50), 2, blocked, kernel)
    forward = c.pair[0] == 0
    assert set(c.headings[0][forward]) == {1, 2, 3}  # NE, N, NW: the dark cells of Fig. 1
    assert [tuple(x) for x in c.cells[0][forward]] == [
        (50, 51),
        (49, 51),
        (51, 51),
    ]  # straight, left, right


def test_viability_kernel_at_the_border(paper: Scenario) -> None:
    _, kernel = kernel_for(paper, [])
    assert not kernel[0, 99, 50]  # at the east edge heading east: every forward move leaves
    assert kernel[0, 98, 50]  # one cell in: turn NE then N
    assert not kernel[1, 99, 98]  # heading NE on the east edge next to the corner: trapped
    assert kernel[2, 50, 0] and kernel[6, 50, 99]  # start edges, heading inwards


def kernel_by_iteration(blocked: np.ndarray, max_turn_steps: int) -> np.ndarray:
    """The viability kernel as the greatest fixed point is defined: from every unblocked
    state, keep the states with a move within the turn limit into the set, until it stays."""
    cx, cy = blocked.shape
    viable = np.broadcast_to(~blocked, (8, cx, cy)).copy()
    while True:
        nxt = np.zeros_like(viable)
        for h in range(8):
            reach = np.zeros((cx, cy), dtype=bool)
            for t in range(-max_turn_steps, max_turn_steps + 1):
                h2 = (h + t) % 8
                dx, dy = DIRECTIONS[h2]
                for x in range(cx):
                    for y in range(cy):
                        if 0 <= x + dx < cx and 0 <= y + dy < cy and viable[h2, x + dx, y + dy]:
                            reach[x, y] = True
            nxt[h] = viable[h] & reach
        if np.array_equal(nxt, viable):
            return viable
        viable = nxt


@settings(max_examples=60, deadline=None)
@given(
    cx=st.integers(1, 14),
    cy=st.integers(1, 14),
    turn=st.integers(0, 4),
    density=st.sampled_from([0.0, 0.05, 0.2, 0.5, 1.0]),
    seed=st.integers(0, 2**32 - 1),
)
def test_the_compiled_kernel_is_the_greatest_fixed_point(
    cx: int, cy: int, turn: int, density: float, seed: int
) -> None:
    blocked = np.random.default_rng(seed).random((cx, cy)) < density
    viable = np.empty((8, cx, cy), dtype=bool)
    _kernels.viability(blocked.view(np.uint8), turn, viable.view(np.uint8))
    assert np.array_equal(viable, kernel_by_iteration(blocked, turn))


def test_the_kernel_of_a_threat_on_the_paper_grid(paper: Scenario) -> None:
    blocked, kernel = kernel_for(paper, [(50.0, 50.0, 6.0), (8.0, 90.0, 5.0)])
    assert np.array_equal(kernel, kernel_by_iteration(blocked, 1))
    assert not kernel.flags.writeable  # one cached array, shared
    with pytest.raises(ValueError, match=r"out must be \(8, 100, 100\)"):
        _kernels.viability(blocked.view(np.uint8), 1, np.empty((8, 100, 99), dtype=np.uint8))


def test_a_threat_is_never_entered_and_no_trap(paper: Scenario) -> None:
    blocked, kernel = kernel_for(paper, [(50.0, 50.0, 6.0)])
    assert blocked[50, 50] and not blocked[50, 57]
    c = one_uav(paper, (50, 43), 2, blocked, kernel)
    # straight north goes into the disc: not allowed at all
    assert c.pair[0][list(TURNS).index(0)] == 3
    m = choose_alone(c, np.zeros((1, 8)), swarm_of(paper, [(50, 43)], [2]))
    assert m.tier[0] < INFEASIBLE and tuple(m.cells[0]) != (50, 44)


@pytest.mark.parametrize("rule", ["step", "snapshot"])
def test_separation_from_the_cells_before_the_move(paper: Scenario, rule: str) -> None:
    blocked, kernel = kernel_for(paper, [])
    c = one_uav(paper, (50, 50), 2, blocked, kernel)
    swarm = swarm_of(paper, [(50, 50), (50, 51)], [2, 6])  # the other in cell (50, 51)
    pref = np.zeros((1, 8))
    pref[0, 0] = -1.0  # straight north would be the first choice, into the other's cell
    m = choose_alone(c, pref + 1.0, swarm, rule)
    assert m.tier[0] == 0 and m.headings[0] == 3  # left (counter-clockwise) first on a tie
    assert not swarm.scratch.any()  # the kernel leaves its grid as it found it


def test_two_uavs_never_end_in_one_cell(paper: Scenario) -> None:
    """Both want (51, 51): the lower system id gets it, the other its next-best cell."""
    blocked, kernel = kernel_for(paper, [])
    swarm = swarm_of(paper, [(50, 50), (52, 50)], [1, 3])  # NE and NW: crossing at (51, 51)
    c = candidates(
        cells=swarm.cells,
        headings=swarm.headings,
        uavs=np.array([0, 1]),
        max_turn_steps=1,
        blocked=blocked,
        kernel=kernel,
    )
    pref = np.ones((2, 8))
    pref[:, 0] = 0.0  # both fly straight on
    both = resolve(
        c, pref, np.array([0, 1]), swarm, rule="step", min_separation_km=1.0, cell_km=1.0
    )
    assert tuple(both.cells[0]) == (51, 51) and tuple(both.cells[1]) != (51, 51)
    assert both.tier.tolist() == [0, 0]
    old = resolve(
        c, pref, np.array([0, 1]), swarm, rule="snapshot", min_separation_km=1.0, cell_km=1.0
    )
    assert [tuple(x) for x in old.cells] == [(51, 51), (51, 51)]  # release 0.1 let them share


def test_a_higher_priority_uav_yields_when_a_later_one_has_no_other_move(
    paper: Scenario,
) -> None:
    """The east-border squeeze of seed 0: UAV 2 can only go to (99, 47) or (98, 47)."""
    blocked, kernel = kernel_for(paper, [])
    swarm = swarm_of(paper, [(97, 46), (98, 46), (99, 46)], [1, 1, 2])
    chain = np.array([0, 1, 2])
    c = candidates(
        cells=swarm.cells,
        headings=swarm.headings,
        uavs=chain,
        max_turn_steps=1,
        blocked=blocked,
        kernel=kernel,
    )
    pref = np.tile(np.arange(8, dtype=np.float64), (3, 1))  # each prefers straight on
    # alone, UAVs 0 and 1 fly straight on to (98, 47) and (99, 47): UAV 2's only two moves
    first = resolve(c, pref, chain[:2], swarm, rule="step", min_separation_km=1.0, cell_km=1.0)
    assert [tuple(x) for x in first.cells] == [(98, 47), (99, 47)]
    assert [tuple(x) for x in c.cells[2][c.pair[2] == 0]] == [(99, 47), (98, 47)]
    m = resolve(c, pref, chain, swarm, rule="step", min_separation_km=1.0, cell_km=1.0)
    cells = [tuple(x) for x in m.cells]
    assert len(set(cells)) == 3 and max(m.tier) == 0  # all separated, all viable
    assert cells[0] == (97, 47)  # UAV 0 yields its first choice, so UAV 2 keeps a move


@settings(max_examples=60, deadline=None)
@given(
    st.integers(0, 99),
    st.integers(0, 99),
    st.integers(0, 7),
    st.lists(st.floats(0, 8), min_size=8, max_size=8),
)
def test_a_viable_state_always_keeps_a_viable_forward_move(
    paper: Scenario, x: int, y: int, h: int, pref: list[float]
) -> None:
    blocked, kernel = kernel_for(paper, [(60.0, 30.0, 6.0), (10.0, 40.0, 3.0)])
    if not kernel[h, x, y]:
        return
    c = one_uav(paper, (x, y), h, blocked, kernel)
    m = choose_alone(c, np.array([pref]), swarm_of(paper, [(x, y)], [h]))
    assert m.tier[0] == 0
    turn = (int(m.headings[0]) - h + 4) % 8 - 4
    assert abs(turn) <= 1
    nx, ny = m.cells[0]
    assert 0 <= nx < 100 and 0 <= ny < 100 and not blocked[nx, ny]
    assert kernel[m.headings[0], nx, ny]
    assert tuple(m.cells[0] - [x, y]) == tuple(DIRECTIONS[m.headings[0]])
