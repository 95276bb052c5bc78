"""The IAPF decision through the one onboard step: eq. (15), keep-heading, eq. (14),
and a UAV deciding alone (as a vehicle does) moves as it does in the batch."""

from __future__ import annotations

import numpy as np
import pytest
from replay import run_snapshot

from protocol.states import Planner
from scenarios import Scenario, load_scenario
from scenarios.model import ThreatSpec
from scenarios.priors import TargetPrior, scenario_priors
from vehicles.iapf import IapfPlanner, Mode
from vehicles.knowledge import NO_GOAL, Snapshot, SwarmKnowledge
from vehicles.step import StepResult, onboard_step, share

NONE = np.full((1, 2), np.nan)


def lone(
    paper: Scenario,
    cell: tuple[int, int],
    heading: int,
    priors: tuple[TargetPrior, ...] = (),
    threats: tuple[ThreatSpec, ...] = (),
) -> SwarmKnowledge:
    k = SwarmKnowledge(paper, 1, priors)
    k.absorb(
        Snapshot(
            step=0,
            cells=np.array([cell]),
            headings=np.array([heading]),
            alive=np.array([True]),
            goal_cells=np.array([[NO_GOAL, NO_GOAL]]),
            threats=threats,
        )
    )
    return k


def decide(s: Scenario, k: SwarmKnowledge, uavs: np.ndarray, goals_km: np.ndarray) -> StepResult:
    return onboard_step(k, IapfPlanner(s), uavs, own_goals_km=goals_km)


def prior_at(x: float, y: float) -> tuple[TargetPrior, ...]:
    return (
        TargetPrior(target_id=1, position_km=(x, y), speed_m_s=None, heading_rad=None, value=1.0),
    )


def test_no_field_keeps_heading(paper: Scenario) -> None:
    d = decide(paper, lone(paper, (50, 50), 2), np.array([0]), NONE)
    assert d.mode[0] == Mode.KEEP and d.headings[0] == 2 and d.field_magnitude[0] == 0
    assert tuple(d.cells[0]) == (50, 51)


def test_consistent_field_turns_towards_the_target(paper: Scenario) -> None:
    # a prior 10 km east of a UAV flying north: the field points east at all 9 cells
    k = lone(paper, (50, 50), 2, prior_at(60.5, 50.5))
    d = decide(paper, k, np.array([0]), NONE)
    assert d.mode[0] == Mode.FIELD
    assert d.headings[0] == 1  # NE: the candidate closest to east within 45 degrees
    assert np.isclose(d.field_magnitude[0], 10.0 * 9.0 / 100.0)  # eq. (5)


def test_inside_l_uc_the_uav_flies_on(paper: Scenario) -> None:
    k = lone(paper, (50, 50), 2, prior_at(51.5, 50.5))  # 1 km away, within L_uc = 3
    d = decide(paper, k, np.array([0]), NONE)
    assert d.headings[0] == 2


def test_assignment_follows_eq_14(paper: Scenario) -> None:
    k = lone(paper, (50, 50), 2)
    d = decide(paper, k, np.array([0]), np.array([[20.0, 80.0]]))
    assert d.mode[0] == Mode.CS and d.headings[0] == 3  # NW is the closest move


def test_known_threat_is_avoided(paper: Scenario) -> None:
    threat = ThreatSpec(id=3, centre_km=(50.5, 50.5), radius_km=6.0)
    k = lone(paper, (50, 43), 2, threats=(threat,))
    planner = IapfPlanner(paper)
    for _ in range(12):
        d = onboard_step(k, planner, np.array([0]))
        cell = d.cells[0]
        assert np.hypot(cell[0] + 0.5 - 50.5, cell[1] + 0.5 - 50.5) >= 6.0
        share(
            k,
            planner,
            Snapshot(
                step=k.step + 1,
                cells=d.cells,
                headings=d.headings,
                alive=np.array([True]),
                goal_cells=np.array([[NO_GOAL, NO_GOAL]]),
            ),
        )


@pytest.mark.parametrize(("name", "n"), [("paper", 10), ("paper", 20), ("paper-0.1", 10)])
def test_one_uav_alone_equals_the_batch(name: str, n: int) -> None:
    """Every snapshot of a whole run: each UAV decided alone moves as in the simulator's batch."""
    s = load_scenario(name, uavs=n)
    from gcs.sim import simulate

    run = simulate(s, Planner.HL_APF, 4)
    planner = IapfPlanner(s)
    k = SwarmKnowledge(s, n, scenario_priors(s))
    goals = run.goal_cells()
    checked = 0
    for step in range(run.scenario.steps):
        share(k, planner, run_snapshot(run, step, goals))
        live = np.flatnonzero(run.uav_alive[step])
        batch = onboard_step(k, planner, live)
        assert np.array_equal(batch.cells, run.uav_cells[step + 1][live])  # it is the run
        if step % 25:
            continue
        for row, u in enumerate(live):
            alone = onboard_step(k, planner, np.array([u]))
            assert np.array_equal(alone.cells[0], batch.cells[row])
            assert alone.headings[0] == batch.headings[row]
            assert alone.field_magnitude[0] == batch.field_magnitude[row]  # bit for bit
            checked += 1
    assert checked >= 9 * n
