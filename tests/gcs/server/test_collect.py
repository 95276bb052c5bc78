"""A step's report assembled from reordered, duplicated and stray messages."""

from __future__ import annotations

from dataclasses import replace

import pytest

from gcs.server.collect import StepCollector, VehicleReport, to_step_report
from protocol.geo import scenario_geo
from protocol.messages import PlannerStatus, TargetDetection, ThreatDetection
from protocol.states import AssignmentState
from scenarios import Scenario
from scenarios.grid import quantize_km

MID = 77


def status(sysid: int = 1, step: int = 5, *, targets: int = 0, threats: int = 0) -> PlannerStatus:
    return PlannerStatus(
        mission_id=MID,
        step=step,
        vehicle_id=sysid,
        cell_x=10,
        cell_y=20,
        heading_sector=2,
        field_magnitude=0.75,
        assignment_state=AssignmentState.ACTIVE,
        assignment_subarea=None,
        detection_count=targets,
        threat_count=threats,
        alive=True,
        move_tier=3,
    )


def target(target_id: int, sysid: int = 1, step: int = 5, mission_id: int = MID) -> TargetDetection:
    return TargetDetection(
        mission_id=mission_id,
        step=step,
        vehicle_id=sysid,
        target_id=target_id,
        lat_deg=-35.3,
        lon_deg=149.2,
    )


def threat(threat_id: int, sysid: int = 1) -> ThreatDetection:
    return ThreatDetection(
        mission_id=MID,
        step=5,
        vehicle_id=sysid,
        threat_id=threat_id,
        lat_deg=-35.2,
        lon_deg=149.3,
        radius_m=5000.0,
    )


def test_a_report_is_complete_with_its_status_and_everything_it_counts() -> None:
    c = StepCollector(mission_id=MID, step=5, sysids=[1, 2])
    assert not c.add(1, status(targets=2, threats=1))  # status overtook its detections
    assert not c.add(1, target(4))
    assert not c.add(1, target(4))  # a duplicate does not count twice
    assert not c.add(1, threat(2))
    assert c.add(1, target(9))  # completes it
    assert not c.add(1, target(9))  # no second completion
    assert c.complete(1) and c.pending([1, 2]) == [2]
    assert c.add(2, status(sysid=2))
    assert c.pending([1, 2]) == []


def test_waiting_lists_the_incomplete_reports_of_vehicles_still_in_the_mission() -> None:
    c = StepCollector(mission_id=MID, step=5, sysids=[3, 1, 2])
    assert c.waiting(lambda s: True) == [1, 2, 3]
    assert c.waiting(lambda s: s != 2) == [1, 3]  # UAV of system id 2 left the mission
    assert not c.add(1, status(targets=1))
    assert c.waiting(lambda s: True) == [1, 2, 3]  # its detection is still to come
    assert c.add(1, target(4))
    assert c.add(3, status(sysid=3))
    assert c.waiting(lambda s: True) == [2] == c.pending([1, 2, 3])
    assert not c.add(1, status(targets=2))  # a status counting one more undoes it
    assert c.waiting(lambda s: True) == [1, 2] == c.pending([1, 2, 3])


@pytest.mark.parametrize(
    "sender,message",
    [
        (1, target(4, step=4)),  # a late packet of the previous step
        (1, target(4, mission_id=MID + 1)),  # another run
        (1, target(4, sysid=2)),  # someone else's report, not its own
        (3, status(sysid=3)),  # not expected in this step
    ],
)
def test_stray_messages_are_counted_and_dropped(sender: int, message: TargetDetection) -> None:
    c = StepCollector(mission_id=MID, step=5, sysids=[1, 2])
    assert not c.add(sender, message)
    assert c.ignored == 1
    assert c.reports[1] == VehicleReport()


def test_the_step_report_carries_the_status_and_the_sightings(paper: Scenario) -> None:
    geo = scenario_geo(paper)
    lat, lon = geo.km_to_latlon(42.5, 17.25)
    report = VehicleReport(
        status=status(targets=1, threats=1),
        targets={4: target(4)},
        threats={
            2: ThreatDetection(
                mission_id=MID,
                step=5,
                vehicle_id=1,
                threat_id=2,
                lat_deg=lat,
                lon_deg=lon,
                radius_m=5500.0,
            )
        },
    )
    r = to_step_report(geo, 0, report)
    assert (r.uav, r.cell, r.heading, r.alive) == (0, (10, 20), 2, True)
    assert r.field_magnitude == 0.75 and r.move_tier == 3
    assert r.assignment_state is AssignmentState.ACTIVE
    assert [t.target_id for t in r.targets] == [4]
    (h,) = r.threats
    assert h.uav == 0 and h.threat.id == 2
    assert (quantize_km(h.threat.centre_km[0]), quantize_km(h.threat.centre_km[1])) == (42.5, 17.25)
    assert quantize_km(h.threat.radius_km) == 5.5


def test_no_move_is_the_simulators_minus_one_and_dead_reports_see_nothing(
    paper: Scenario,
) -> None:
    geo = scenario_geo(paper)
    s = status(targets=1)
    still = replace(s, move_tier=None)
    report = VehicleReport(status=still, targets={4: target(4)})
    assert to_step_report(geo, 0, report).move_tier == -1
    dead = to_step_report(geo, 0, report, alive=False)
    assert not dead.alive and dead.targets == ()
    assert dead.assignment_state is AssignmentState.NONE


def test_a_report_without_status_cannot_be_recorded(paper: Scenario) -> None:
    with pytest.raises(ValueError, match="no planner status"):
        to_step_report(scenario_geo(paper), 0, VehicleReport())
