"""The cloud servers (Sect. 2.3, and ours): pure code, no I/O, no truth.

`CloudScheduler` is HL-APF's (eqs. 11-13, CS_ACT, cool-down); `MatchingScheduler`
(`gcs.cs.matching`) the horizon planner's. Both take a `CsSnapshot` per step and
return the new `Assignment`s; `make_scheduler` names which one a planner flies.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
import numpy.typing as npt

from gcs.cs.scheduler import Assignment, CloudScheduler, CsEvent, CsSnapshot
from protocol.states import Planner
from scenarios.model import Scenario
from scenarios.priors import TargetPrior

__all__ = [
    "CLOUD_PLANNERS",
    "Assignment",
    "CloudScheduler",
    "CsSnapshot",
    "Scheduler",
    "make_scheduler",
]

CLOUD_PLANNERS = (Planner.HL_APF, Planner.HORIZON)
"""The planners with a cloud server (`make_scheduler` builds it)."""


class Scheduler(Protocol):
    """What the ground station needs of a cloud server (`gcs.mission.MissionLog`)."""

    releases: list[CsEvent]
    """Every release seen, in order."""
    activated_step: int | None
    """The step the server started assigning (None: never)."""

    def step(self, snap: CsSnapshot) -> list[Assignment]:
        """Absorb the reports of a step; return its new assignments."""
        ...

    def goal_cells(self) -> npt.NDArray[np.int64]:
        """(N, 2) each UAV's goal cell after the last step, -1 for none."""
        ...


def make_scheduler(
    planner: Planner, scenario: Scenario, priors: tuple[TargetPrior, ...]
) -> Scheduler | None:
    """The cloud server planner `planner` flies with, or None (an onboard-only planner)."""
    if planner is Planner.HL_APF:
        return CloudScheduler(scenario, priors)
    if planner is Planner.HORIZON:
        from gcs.cs.matching import MatchingScheduler  # scipy, loaded only when flown

        return MatchingScheduler(scenario, priors)
    return None
