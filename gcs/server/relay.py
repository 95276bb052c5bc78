"""What the ground station relays to the swarm after a step, and the tick that follows.

After collecting step k (docs/lockstep.md, One step, 5) every vehicle gets the
swarm's state as HLAPF_SWARM_STATE messages of 24 consecutive UAVs each (every
UAV of the mission, failed and lost ones too with alive=0 at their last cell;
each with its cloud-server goal), and one target detection per target and one
threat detection per threat that UAVs alive at k reported (the first in UAV
order, unchanged): what a vehicle's knowledge takes from them is the set of
ids. The tick of step k+1 then counts them, so a vehicle knows when it holds
all of them. N UAVs cost ceil(N / 24) state messages to each vehicle process,
O(N) across the swarm (issue 14; one HLAPF_SWARM_POSITION per UAV was O(N^2)).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from gcs.mission import StepReport
from gcs.server.collect import VehicleReport
from gcs.server.roster import Roster
from protocol.messages import (
    MissionStart,
    PrivateMessage,
    SwarmState,
    TargetDetection,
    TargetPrior,
    ThreatDetection,
    Tick,
    swarm_states,
)


@dataclass(frozen=True, slots=True)
class Relays:
    """The relays of one step."""

    step: int
    """The step they describe."""
    states: tuple[SwarmState, ...]
    """The state of every UAV of the mission, 24 per message."""
    targets: tuple[TargetDetection, ...]
    """One detection per target that UAVs alive at `step` found."""
    threats: tuple[ThreatDetection, ...]
    """One detection per threat that UAVs alive at `step` sensed."""

    @property
    def messages(self) -> list[PrivateMessage]:
        """All of them, states first."""
        return [*self.states, *self.targets, *self.threats]

    def next_tick(self, mission_id: int) -> Tick:
        """The tick of step `step + 1`, counting these relays."""
        return Tick(
            step=self.step + 1,
            mission_id=mission_id,
            state_count=len(self.states),
            detection_count=len(self.targets),
            threat_count=len(self.threats),
        )


def step_relays(
    *,
    mission_id: int,
    step: int,
    roster: Roster,
    reports: list[StepReport],
    collected: Mapping[int, VehicleReport],
    goal_cells: npt.NDArray[np.int64],
) -> Relays:
    """The relays of `step` from the reports given to `MissionLog` and what was collected.

    `collected` maps system ids to their collected messages; only UAVs whose
    report says alive contribute detections. `goal_cells` (N, 2) are the cloud
    server's goals after the step (`MissionLog.goal_cells`, -1 for none): every
    vehicle resolves its move against its neighbours', which depend on theirs.
    """
    by_uav = sorted(reports, key=lambda r: r.uav)
    goals = [
        None if goal_cells[r.uav, 0] < 0 else (int(goal_cells[r.uav, 0]), int(goal_cells[r.uav, 1]))
        for r in by_uav
    ]
    states = swarm_states(
        mission_id=mission_id,
        step=step,
        cells=[r.cell for r in by_uav],
        headings=[r.heading for r in by_uav],
        alive=[r.alive for r in by_uav],
        goals=goals,
    )
    targets: dict[int, TargetDetection] = {}
    threats: dict[int, ThreatDetection] = {}
    for r in by_uav:
        got = collected.get(roster.sysid(r.uav))
        if not r.alive or got is None:
            continue
        for tid in sorted(got.targets):
            targets.setdefault(tid, got.targets[tid])
        for hid in sorted(got.threats):
            threats.setdefault(hid, got.threats[hid])
    return Relays(
        step=step,
        states=states,
        targets=tuple(targets[t] for t in sorted(targets)),
        threats=tuple(threats[h] for h in sorted(threats)),
    )


def first_tick(mission_id: int) -> Tick:
    """The tick of step 0: no relays before it (the priors stand in for them)."""
    return Tick(step=0, mission_id=mission_id, state_count=0, detection_count=0, threat_count=0)


def start_bundle(
    start: MissionStart, priors: tuple[TargetPrior, ...], tick: Tick
) -> list[PrivateMessage]:
    """What a vehicle needs to run step 0: the announcement, every prior, the tick."""
    return [start, *priors, tick]
