"""The companion's sensor, pluggable: the scenario's truth, or a real payload's messages.

Both give a step's detections as the lockstep planner reports them (one
HLAPF_TARGET_DETECTION per target, one HLAPF_THREAT_DETECTION per threat the
knowledge does not hold yet), stamped with the mission, step and our system id.

- `TruthDetections` (SITL, hardware in the loop): the mock sensor of the
  simulated vehicles (`MissionRun.sense_truth`) at the cell the step reports,
  which is the aircraft's own when it is off the plan (`tracking`).
- `PayloadDetections` (a real payload): HLAPF_TARGET_DETECTION and
  HLAPF_THREAT_DETECTION sent by another component of our system (a camera
  computer, say). A detection is offered again each step until the swarm's
  knowledge holds it, so one lost with a late report is not lost for good.
"""

from __future__ import annotations

from typing import Protocol

from protocol.messages import PrivateMessage, TargetDetection, ThreatDetection
from vehicles.knowledge import SwarmKnowledge
from vehicles.mavlink.lockstep import MissionRun, Outgoing

MAX_PER_STEP = 255
"""HLAPF_PLANNER_STATUS counts detections and threats in a uint8 each."""


class Sensor(Protocol):
    """Where a step's detections come from."""

    def sense(
        self, run: MissionRun, step: int, knowledge: SwarmKnowledge, cell: tuple[int, int]
    ) -> tuple[list[Outgoing], list[Outgoing]]:
        """Targets and threats detected at ``step`` with the aircraft in ``cell``."""

    def offer(self, message: PrivateMessage) -> bool:
        """A private message from another component of our system (neither the autopilot
        nor the companion); True if this sensor takes it."""


class TruthDetections:
    """The scenario's simulated truth at the step's cell."""

    def sense(
        self, run: MissionRun, step: int, knowledge: SwarmKnowledge, cell: tuple[int, int]
    ) -> tuple[list[Outgoing], list[Outgoing]]:
        return run.sense_truth(step, knowledge, cell)

    def offer(self, message: PrivateMessage) -> bool:
        return False


class PayloadDetections:
    """Detections a payload component of our system sends, until the swarm knows them."""

    def __init__(self) -> None:
        self.targets: dict[int, TargetDetection] = {}
        """Target id -> the payload's latest sighting of it."""
        self.threats: dict[int, ThreatDetection] = {}
        """Threat id -> the payload's latest sighting of it."""
        self.received = 0

    def offer(self, message: PrivateMessage) -> bool:
        match message:
            case TargetDetection():
                self.targets[message.target_id] = message
            case ThreatDetection():
                self.threats[message.threat_id] = message
            case _:
                return False
        self.received += 1
        return True

    def sense(
        self, run: MissionRun, step: int, knowledge: SwarmKnowledge, cell: tuple[int, int]
    ) -> tuple[list[Outgoing], list[Outgoing]]:
        for target_id in [t for t in self.targets if t in knowledge.found_step]:
            del self.targets[target_id]  # the swarm holds it: reported
        for threat_id in [t for t in self.threats if t in knowledge.threats]:
            del self.threats[threat_id]
        mission_id, sysid = run.start.mission_id, run.only.sysid
        targets: list[Outgoing] = [
            TargetDetection(
                mission_id=mission_id,
                step=step,
                vehicle_id=sysid,
                target_id=t.target_id,
                lat_deg=t.lat_deg,
                lon_deg=t.lon_deg,
            )
            for t in sorted(self.targets.values(), key=lambda t: t.target_id)[:MAX_PER_STEP]
        ]
        threats: list[Outgoing] = [
            ThreatDetection(
                mission_id=mission_id,
                step=step,
                vehicle_id=sysid,
                threat_id=t.threat_id,
                lat_deg=t.lat_deg,
                lon_deg=t.lon_deg,
                radius_m=t.radius_m,
            )
            for t in sorted(self.threats.values(), key=lambda t: t.threat_id)[:MAX_PER_STEP]
        ]
        return targets, threats
