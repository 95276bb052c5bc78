"""The onboard planners behind one interface, chosen by name."""

from __future__ import annotations

from typing import Protocol

import numpy as np
import numpy.typing as npt

from protocol.states import Planner
from scenarios.model import Scenario
from vehicles.iapf import IapfPlanner, Ranking
from vehicles.knowledge import SwarmKnowledge

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


class OnboardPlanner(Protocol):
    """What `vehicles.step` needs of an onboard planner."""

    def after_sensing(self, knowledge: SwarmKnowledge, sensed_uavs: IntArray) -> None:
        """Update any planner state once `knowledge` holds snapshot `knowledge.step`.

        `sensed_uavs` are the indices of the UAVs whose sensor discs count as
        searched at this snapshot (the live ones).
        """

    def rank(self, knowledge: SwarmKnowledge, chain: IntArray, goals_km: FloatArray) -> Ranking:
        """The candidate moves of UAVs `chain` (ascending) ranked from the current snapshot.

        `goals_km` (C, 2) are their cloud-server goals, NaN rows for none. A
        UAV's rows must depend only on its own inputs and the snapshot.
        """
        ...


def make_planner(planner: Planner, scenario: Scenario, seed: int) -> OnboardPlanner:
    """The onboard planner a mission flies (HL-APF flies the IAPF onboard)."""
    if planner is Planner.HAPF_ACO:
        from vehicles.aco import AcoPlanner  # the baseline is loaded only when flown

        return AcoPlanner(scenario, seed)
    if planner is Planner.HORIZON:
        from vehicles.horizon import HorizonPlanner

        return HorizonPlanner(scenario)
    return IapfPlanner(scenario)
