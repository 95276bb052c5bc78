"""Assemble each vehicle's report of one step from its private messages.

A vehicle reports step k as zero or more HLAPF_TARGET_DETECTION and
HLAPF_THREAT_DETECTION messages followed by its HLAPF_PLANNER_STATUS, which
counts them (docs/lockstep.md, One step, 4). UDP may reorder, lose or (after a
repeated tick) duplicate any of them, so a report is complete only when the
status is there and as many distinct detections and threats as it counts.
Detections are keyed by target id and threats by threat id, so a resent report
does not count twice.

The collector accepts only messages of its mission and step whose `vehicle_id`
is the sender's own system id (senders are vehicle keys, `gcs.server.roster`);
everything else is counted in `ignored` and dropped, so that a late packet of
an earlier step or run cannot enter this one.

Positions come in as double degrees and leave here in planner kilometres (x
east, y north: `protocol.geo.GridGeo` does the geodesy for the scenario's
grid); threat centres are rounded to the simulator's millimetre by
`MissionLog` (`scenarios.grid.quantize_km`), so a vehicle and the ground
station hold the same float.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from gcs.mission import Sighting, StepReport, ThreatSighting
from gcs.server.roster import key_sysid
from protocol.geo import GridGeo
from protocol.messages import PlannerStatus, PrivateMessage, TargetDetection, ThreatDetection
from protocol.states import AssignmentState
from scenarios.model import ThreatSpec


@dataclass(slots=True)
class VehicleReport:
    """One vehicle's messages of one step, as they arrive."""

    status: PlannerStatus | None = None
    """Its HLAPF_PLANNER_STATUS (None: not yet)."""
    targets: dict[int, TargetDetection] = field(default_factory=dict)
    """Its target detections by target id."""
    threats: dict[int, ThreatDetection] = field(default_factory=dict)
    """Its threat detections by threat id."""

    @property
    def complete(self) -> bool:
        """The status has come, with every detection and threat it counts."""
        s = self.status
        return (
            s is not None
            and len(self.targets) >= s.detection_count
            and len(self.threats) >= s.threat_count
        )


class StepCollector:
    """The reports of step `step` of mission `mission_id`, one per system id."""

    def __init__(self, *, mission_id: int, step: int, sysids: list[int]) -> None:
        self.mission_id = mission_id
        self.step = step
        self.reports: dict[int, VehicleReport] = {s: VehicleReport() for s in sysids}
        self._waiting: set[int] = set(sysids)
        """The system ids whose report is not complete (kept by `add`)."""
        self.ignored = 0
        """Messages dropped: another mission or step, a foreign vehicle id, an unexpected sender."""

    def add(self, sender: int, message: PrivateMessage) -> bool:
        """File a message from system `sender`; True when it completed that sender's report."""
        if not isinstance(message, PlannerStatus | TargetDetection | ThreatDetection):
            return False
        report = self.reports.get(sender)
        if (
            report is None
            or message.mission_id != self.mission_id
            or message.step != self.step
            or message.vehicle_id != key_sysid(sender)
        ):
            self.ignored += 1
            return False
        was_complete = report.complete
        match message:
            case PlannerStatus():
                report.status = message
            case TargetDetection():
                report.targets[message.target_id] = message
            case ThreatDetection():
                report.threats[message.threat_id] = message
        if report.complete:
            self._waiting.discard(sender)
            return not was_complete
        self._waiting.add(sender)
        return False

    def complete(self, sysid: int) -> bool:
        """Whether `sysid`'s report is complete."""
        report = self.reports.get(sysid)
        return report is not None and report.complete

    def pending(self, sysids: list[int]) -> list[int]:
        """Those of `sysids` whose report is not complete yet."""
        return [s for s in sysids if not self.complete(s)]

    def waiting(self, active: Callable[[int], bool]) -> list[int]:
        """The collected system ids still in the mission (`active`) whose report is not complete,
        ascending: O(incomplete reports), where `pending` of every active vehicle is O(N), so
        that waiting for a swarm's reports does not cost O(N) per report that comes."""
        return sorted(s for s in self._waiting if active(s))


def to_step_report(
    geo: GridGeo, uav: int, report: VehicleReport, *, alive: bool = True
) -> StepReport:
    """The `MissionLog` form of a complete report (`alive=False` drops its sightings)."""
    s = report.status
    if s is None:
        raise ValueError(f"UAV {uav}: no planner status to build a step report from")
    alive = alive and s.alive
    targets = tuple(
        Sighting(uav=uav, target_id=t.target_id, position_km=geo.latlon_to_km(t.lat_deg, t.lon_deg))
        for t in sorted(report.targets.values(), key=lambda t: t.target_id)
    )
    threats = tuple(
        ThreatSighting(
            uav=uav,
            threat=ThreatSpec(
                id=h.threat_id,
                centre_km=geo.latlon_to_km(h.lat_deg, h.lon_deg),
                radius_km=h.radius_m / 1000.0,
            ),
        )
        for h in sorted(report.threats.values(), key=lambda h: h.threat_id)
    )
    return StepReport(
        uav=uav,
        cell=(s.cell_x, s.cell_y),
        heading=int(s.heading_sector),
        alive=alive,
        field_magnitude=s.field_magnitude,
        assignment_state=s.assignment_state if alive else AssignmentState.NONE,
        move_tier=-1 if s.move_tier is None else s.move_tier,
        targets=targets if alive else (),
        threats=threats if alive else (),
    )
