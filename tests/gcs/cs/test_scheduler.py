"""The CS: priority eq. (13), CS_ACT, cool-down, no double assignment, releases."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import pytest

from gcs.cs import CloudScheduler, CsSnapshot
from protocol.states import AssignmentState, Planner
from scenarios import Scenario
from scenarios.model import Area, ThreatSpec
from scenarios.priors import TargetPrior

UAVS = 10
"""The paper's swarm: UAVs a test does not name are out of the mission (not alive)."""


def small(paper: Scenario, **cs: object) -> Scenario:
    area = Area(size_km_x=20.0, size_km_y=20.0, cells_x=20, cells_y=20)
    return dataclasses.replace(
        paper, area=area, cs=dataclasses.replace(paper.cs, partitions=2, **cs)
    )


def priors(*ids: int) -> tuple[TargetPrior, ...]:
    return tuple(
        TargetPrior(
            target_id=i, position_km=(1.0, 1.0), speed_m_s=None, heading_rad=None, value=1.0
        )
        for i in ids
    )


@dataclass(frozen=True)
class Uav:
    """One UAV's row of a snapshot."""

    uav_id: int
    cell: tuple[int, int]
    field_magnitude: float
    assignment_state: AssignmentState
    alive: bool


def uav(
    i: int,
    cell: tuple[int, int],
    f: float = 0.0,
    state: AssignmentState = AssignmentState.NONE,
    alive: bool = True,
) -> Uav:
    return Uav(i, cell, f, state, alive)


def snap(
    step: int,
    *uavs: Uav,
    found: frozenset[int] = frozenset(),
    threats: tuple[ThreatSpec, ...] = (),
) -> CsSnapshot:
    cells = np.zeros((UAVS, 2), dtype=np.int64)
    f = np.zeros(UAVS)
    state = np.zeros(UAVS, dtype=np.int64)
    alive = np.zeros(UAVS, dtype=bool)
    for u in uavs:
        cells[u.uav_id] = u.cell
        f[u.uav_id] = u.field_magnitude
        state[u.uav_id] = u.assignment_state
        alive[u.uav_id] = u.alive
    return CsSnapshot(
        step=step,
        cells=cells,
        field_magnitude=f,
        assignment_state=state,
        alive=alive,
        detected_target_ids=found,
        threats=threats,
    )


def test_priority_eq_13_by_hand(paper: Scenario) -> None:
    s = small(paper, use_activation=False)
    cs = CloudScheduler(s, ())
    cs.search_map.values[:] = 0.0
    cs.search_map.values[:10, :10] = 0.5  # sub-area 0 half searched
    now = snap(0, uav(0, (4, 4), f=2.0), uav(1, (14, 14), f=0.5))
    ready = np.array([0, 1])
    table = cs.priorities(now, ready)
    # goals: the centres of the centre cells; UAVs at (4.5, 4.5), (14.5, 14.5) km
    d = np.array(
        [
            [np.hypot(*np.subtract(c, p)) for p in [(4.5, 4.5), (14.5, 14.5)]]
            for c in [(5.5, 5.5), (15.5, 5.5), (5.5, 15.5), (15.5, 15.5)]
        ]
    )
    part = np.array([0.5, 0.0, 0.0, 0.0])
    expected = 10.0 * part[:, None] + 0.1 * d + 1.0 * np.array([2.0, 0.5])[None, :]
    assert np.allclose(table, expected)
    # the minimum names the sub-area and the UAV: UAV 1 (idle, close) to sub-area 3
    best = cs.best(now, ready)
    assert best is not None
    k, chosen, value = best
    assert (k, chosen) == (3, 1) and np.isclose(value, expected[3, 1])


def test_activation_waits_for_prior_targets(paper: Scenario) -> None:
    s = small(paper, use_activation=True, activation_remaining_targets=1)
    cs = CloudScheduler(s, priors(1, 2, 3))
    far = (19, 19)  # never over the priors' positions
    assert cs.step(snap(0, uav(0, far), found=frozenset({1}))) == []
    assert not cs.active
    out = cs.step(snap(1, uav(0, far), found=frozenset({1, 2})))
    assert cs.active and cs.activated_step == 1 and len(out) == 1
    # latched: stays active
    assert cs.step(snap(2, uav(1, far), found=frozenset())) != [] and cs.active


def test_spent_priors_count_for_activation(paper: Scenario) -> None:
    s = small(paper, use_activation=True)
    s = dataclasses.replace(s, iapf=dataclasses.replace(s.iapf, prior_expiry="searched"))
    cs = CloudScheduler(s, priors(1, 2))
    cs.step(snap(0, uav(0, (19, 19))))
    assert not cs.active
    cs.step(snap(1, uav(0, (1, 1))))  # flies over both priors' position (1, 1) km
    assert cs.active and cs.prior_spent == {1, 2}


def test_cooldown_timing(paper: Scenario) -> None:
    s = small(paper, use_activation=False, use_cooldown=True, n_cool=3)
    cs = CloudScheduler(s, ())
    (a,) = cs.step(snap(0, uav(0, (4, 4))))
    assert cs.step(snap(1, uav(0, (5, 5), state=AssignmentState.ACTIVE))) == []
    # released at step 2: not ready at 3, 4, 5 (N_cool = 3), ready at 6
    assert cs.step(snap(2, uav(0, (5, 5), state=AssignmentState.RELEASED_ARRIVED))) == []
    for k in (3, 4, 5):
        assert cs.step(snap(k, uav(0, (5, 5)))) == [], k
    assert len(cs.step(snap(6, uav(0, (5, 5))))) == 1
    assert cs.releases[0].step == 2 and cs.releases[0].subarea == a.subarea


def test_without_cooldown_a_released_uav_is_ready_at_once(paper: Scenario) -> None:
    s = small(paper, use_activation=False, use_cooldown=False)
    cs = CloudScheduler(s, ())
    cs.step(snap(0, uav(0, (4, 4))))
    assert len(cs.step(snap(1, uav(0, (5, 5), state=AssignmentState.RELEASED_ARRIVED)))) == 1


def test_no_sub_area_goes_to_two_uavs(paper: Scenario) -> None:
    s = small(paper, use_activation=False, max_assignments_per_step=10)
    cs = CloudScheduler(s, ())
    uavs = [uav(i, (i, 0)) for i in range(6)]
    out = cs.step(snap(0, *uavs))
    assert len(out) == 4  # only 4 sub-areas
    assert len({a.subarea for a in out}) == 4
    held = {a.uav_id for a in out}
    again = cs.step(
        snap(
            1,
            *[
                uav(
                    u.uav_id,
                    u.cell,
                    state=AssignmentState.ACTIVE if u.uav_id in held else AssignmentState.NONE,
                )
                for u in uavs
            ],
        )
    )
    assert again == []  # every sub-area is held


def test_lost_uav_frees_its_sub_area(paper: Scenario) -> None:
    s = small(paper, use_activation=False)
    cs = CloudScheduler(s, ())
    (a,) = cs.step(snap(0, uav(0, (4, 4))))
    cs.step(snap(1, uav(0, (4, 4), alive=False)))
    assert cs.assignment_of(0) == -1 and cs.releases[-1].subarea == a.subarea


def test_centre_inside_known_threat_is_released(paper: Scenario) -> None:
    from vehicles.assignment import release_check

    s = small(paper, use_activation=False)
    centre = np.array([[15.5, 15.5]])
    state = release_check(
        s, np.array([[2.5, 2.5]]), centre, np.array([[15.0, 14.0]]), np.array([2.0])
    )
    assert state[0] == AssignmentState.RELEASED_THREAT
    state = release_check(s, np.array([[13.5, 13.5]]), centre, np.zeros((0, 2)), np.zeros(0))
    assert state[0] == AssignmentState.RELEASED_ARRIVED  # within the arrival radius R = 3 km
    state = release_check(s, np.array([[12.5, 12.5]]), centre, np.zeros((0, 2)), np.zeros(0))
    assert state[0] == AssignmentState.ACTIVE  # 4.2 km away
    state = release_check(s, np.array([[2.5, 2.5]]), centre, np.zeros((0, 2)), np.zeros(0))
    assert state[0] == AssignmentState.ACTIVE


@pytest.mark.parametrize("seed", [0, 7])
def test_hl_apf_runs_are_seeded(seed: int) -> None:
    from gcs.sim import simulate
    from scenarios import load_scenario

    s = load_scenario("paper", steps=120, overrides=["cs.use_activation=false"])
    a, b = simulate(s, Planner.HL_APF, seed), simulate(s, Planner.HL_APF, seed)
    assert a.summary() == b.summary() and len(a.assignments) > 0
    c = simulate(s, Planner.HL_APF, seed + 1)
    assert c.summary()["assignments"] != a.summary()["assignments"]


@pytest.mark.parametrize("part_value", ["sum", "mean"])
def test_compiled_best_is_the_minimum_of_the_table(paper: Scenario, part_value: str) -> None:
    """`best` (compiled) and `priorities` (numpy) agree bit for bit on eq. (12) and (13)."""
    s = dataclasses.replace(
        paper,
        cs=dataclasses.replace(paper.cs, partitions=3, part_value=part_value, use_activation=False),
    )
    cs = CloudScheduler(s, ())
    rng = np.random.default_rng(11)
    cs.search_map.values[:] = rng.random(cs.search_map.values.shape)
    cells = rng.integers(100, size=(5, 2))
    now = snap(0, *(uav(i, (int(cells[i, 0]), int(cells[i, 1])), f=i) for i in range(5)))
    ready = np.arange(5)
    table = cs.priorities(now, ready)
    best = cs.best(now, ready)
    assert best is not None
    k, chosen, value = best
    flat = int(np.argmin(table))
    assert (k, chosen) == (flat // 5, flat % 5) and value == table.min()
    expected = cs.partition.values(cs.search_map.values, part_value)
    assert cs._chooser.part_values.tobytes() == expected.tobytes()


@pytest.mark.parametrize("seed", [3, 4, 5])
def test_one_step_of_assignments_is_the_greedy_minimum_of_the_table(
    paper: Scenario, seed: int
) -> None:
    """`step` makes its assignments in one compiled call (`Chooser.assign`): each is the
    minimum of eq. (13)'s table over the sub-areas and UAVs still free, bit for bit."""
    s = dataclasses.replace(
        paper,
        cs=dataclasses.replace(
            paper.cs, partitions=3, use_activation=False, max_assignments_per_step=4
        ),
    )
    cs = CloudScheduler(s, ())
    rng = np.random.default_rng(seed)
    cells = rng.integers(100, size=(8, 2))
    now = snap(0, *(uav(i, (int(cells[i, 0]), int(cells[i, 1])), f=rng.random()) for i in range(8)))
    cs.search_map.update(now.cells[now.alive], np.zeros((0, 2), dtype=np.int64), ())
    table = cs.priorities(now, np.arange(UAVS))
    table[:, ~now.alive] = np.inf
    expected = []
    for _ in range(4):
        flat = int(np.argmin(table))
        k, u = divmod(flat, UAVS)
        expected.append((k, u, float(table[k, u])))
        table[k, :] = np.inf
        table[:, u] = np.inf
    cs.search_map.values[:] = 0.0  # step stamps the same discs again: the same map
    made = cs.step(now)
    assert [(a.subarea, a.uav_id, a.priority) for a in made] == expected
    assert [int(cs.subarea[u]) for _, u, _ in expected] == [k for k, _, _ in expected]


def test_ready_is_alive_unassigned_and_cooled(paper: Scenario) -> None:
    """`ready` (compiled) against Sect. 2.3.5 and 2.4 written out in numpy."""
    s = dataclasses.replace(paper, cs=dataclasses.replace(paper.cs, n_cool=5))
    cs = CloudScheduler(s, ())
    rng = np.random.default_rng(2)
    cs.subarea[:] = rng.integers(-1, 3, size=UAVS)
    cs.released_step[:] = rng.integers(-1, 20, size=UAVS)
    alive = rng.random(UAVS) < 0.8
    for step in (0, 7, 12, 30):
        cooled = (cs.released_step < 0) | (step > cs.released_step + 5)
        expected = alive & (cs.subarea < 0) & cooled
        assert cs.ready(alive, step).tolist() == expected.tolist()
