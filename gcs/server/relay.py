"""What the ground station relays to the swarm after a step, and the tick that follows.

After collecting step k (docs/lockstep.md, One step, 5) every vehicle gets one
HLAPF_SWARM_POSITION per UAV of the mission (failed and lost ones too, with
alive=0, at their last cell; each with its cloud-server goal) and every target
and threat detection that a UAV alive at k reported, unchanged. The tick of
step k+1 then counts them, so a vehicle knows when it holds all of them. The
relays are ordered by UAV index and then by target or threat id; a vehicle
treats them as sets, the order only makes the .tlog reproducible.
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
    SwarmPosition,
    TargetDetection,
    TargetPrior,
    ThreatDetection,
    Tick,
)


@dataclass(frozen=True, slots=True)
class Relays:
    """The relays of one step."""

    step: int
    """The step they describe."""
    positions: tuple[SwarmPosition, ...]
    """One per UAV of the mission."""
    targets: tuple[TargetDetection, ...]
    """Target detections of UAVs alive at `step`."""
    threats: tuple[ThreatDetection, ...]
    """Threat detections of UAVs alive at `step`."""

    @property
    def messages(self) -> list[PrivateMessage]:
        """All of them, positions first."""
        return [*self.positions, *self.targets, *self.threats]

    def next_tick(self, mission_id: int) -> Tick:
        """The tick of step `step + 1`, counting these relays."""
        return Tick(
            step=self.step + 1,
            mission_id=mission_id,
            position_count=len(self.positions),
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
    positions = tuple(
        SwarmPosition(
            mission_id=mission_id,
            step=step,
            vehicle_id=roster.sysid(r.uav),
            cell_x=r.cell[0],
            cell_y=r.cell[1],
            heading_sector=r.heading,
            alive=r.alive,
            goal_cell=(
                None
                if goal_cells[r.uav, 0] < 0
                else (int(goal_cells[r.uav, 0]), int(goal_cells[r.uav, 1]))
            ),
        )
        for r in by_uav
    )
    targets: list[TargetDetection] = []
    threats: list[ThreatDetection] = []
    for r in by_uav:
        got = collected.get(roster.sysid(r.uav))
        if not r.alive or got is None:
            continue
        targets.extend(got.targets[k] for k in sorted(got.targets))
        threats.extend(got.threats[k] for k in sorted(got.threats))
    return Relays(step=step, positions=positions, targets=tuple(targets), threats=tuple(threats))


def first_tick(mission_id: int) -> Tick:
    """The tick of step 0: no relays before it (the priors stand in for them)."""
    return Tick(step=0, mission_id=mission_id, position_count=0, detection_count=0, threat_count=0)


def start_bundle(
    start: MissionStart, priors: tuple[TargetPrior, ...], tick: Tick
) -> list[PrivateMessage]:
    """What a vehicle needs to run step 0: the announcement, every prior, the tick."""
    return [start, *priors, tick]
