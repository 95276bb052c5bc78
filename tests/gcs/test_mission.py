"""The ground station's mission log: what it counts from the UAVs' reports."""

from __future__ import annotations

import numpy as np

from gcs.mission import MissionLog, StepReports
from protocol.states import Planner
from scenarios import load_scenario


def reports(tiers: list[int], alive: list[bool] | None = None) -> StepReports:
    n = len(tiers)
    return StepReports(
        cells=np.array([[10 + 3 * u, 5] for u in range(n)], dtype=np.int64),
        headings=np.zeros(n, dtype=np.int64),
        alive=np.array(alive if alive is not None else [True] * n),
        field_magnitude=np.zeros(n),
        assignment_state=np.zeros(n, dtype=np.int64),
        move_tier=np.array(tiers, dtype=np.int64),
    )


def test_a_move_that_broke_two_constraints_counts_as_both_fallbacks() -> None:
    scenario = load_scenario("paper", uavs=8, overrides=["cs.use_activation=false"])
    log = MissionLog(scenario, Planner.IAPF, 0)
    log.record_step(0, reports([-1] * 8))
    # 0 best, 1 separation, 2 not viable, 3 both, 4 beyond the turn limit, 5 that and
    # separation, 99 stuck; the dead UAV's tier is not counted
    log.record_step(1, reports([0, 1, 2, 3, 4, 5, 99, 3], alive=[True] * 7 + [False]))
    assert log.fallbacks == {
        "separation": 3,
        "not_viable": 2,
        "beyond_turn_limit": 2,
        "stuck": 1,
    }
    log.record_step(2, reports([0] * 8))  # a step of best moves adds nothing
    assert sum(log.fallbacks.values()) == 8
