"""What the ground station refuses in a report, and that nothing a report holds can crash it."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs.mission import StepReports
from gcs.server.collect import StepCollector
from gcs.server.config import ServeConfig
from gcs.server.flight import Flight, MissionPlan
from gcs.server.loop import EveryReport, StepLoop
from gcs.server.roster import DropReason
from gcs.server.validate import ReportCheck
from protocol.geo import scenario_geo
from protocol.messages import PlannerStatus, TargetDetection, ThreatDetection
from protocol.states import AssignmentState, Planner
from scenarios import load_scenario

pytestmark = [pytest.mark.fuzz]

SCENARIO = load_scenario("paper", uavs=3, steps=5)
GEO = scenario_geo(SCENARIO)
MISSION = 77


def status(**kw: object) -> PlannerStatus:
    fields: dict[str, object] = {
        "mission_id": MISSION,
        "step": 0,
        "vehicle_id": 1,
        "cell_x": 10,
        "cell_y": 0,
        "heading_sector": 2,
        "field_magnitude": 0.0,
        "assignment_state": AssignmentState.NONE,
        "assignment_subarea": None,
        "detection_count": 0,
        "threat_count": 0,
        "alive": True,
        "move_tier": None,
    }
    fields.update(kw)
    return PlannerStatus(**fields)  # type: ignore[arg-type]


def target(target_id: int, x_km: float, y_km: float) -> TargetDetection:
    lat, lon = GEO.km_to_latlon(x_km, y_km)
    return TargetDetection(
        mission_id=MISSION, step=0, vehicle_id=1, target_id=target_id, lat_deg=lat, lon_deg=lon
    )


def threat(threat_id: int, x_km: float, y_km: float, radius_m: float) -> ThreatDetection:
    lat, lon = GEO.km_to_latlon(x_km, y_km)
    return ThreatDetection(
        mission_id=MISSION,
        step=0,
        vehicle_id=1,
        threat_id=threat_id,
        lat_deg=lat,
        lon_deg=lon,
        radius_m=radius_m,
    )


@pytest.mark.parametrize(
    ("message", "reason"),
    [
        (target(999, 50.0, 50.0), "unknown_target"),
        (target(1, 150.0, 50.0), "out_of_area"),
        (status(cell_x=100), "out_of_area"),
        (status(detection_count=21), "too_many_detections"),
        (status(threat_count=200), "too_many_detections"),
        (threat(99, 50.0, 50.0, 1000.0), "unknown_threat"),
        (threat(1, 50.0, 50.0, 0.0), "bad_threat"),
        (threat(1, 250.0, 50.0, 3000.0), "out_of_area"),
    ],
)
def test_impossible_report_messages_are_refused_and_counted(message: object, reason: str) -> None:
    check = ReportCheck(SCENARIO, GEO)
    refused = check.message(message)  # type: ignore[arg-type]
    assert refused is not None and refused.startswith(f"{reason}: ")
    assert dict(check.counts) == {reason: 1}


def test_what_a_vehicle_really_reports_passes() -> None:
    check = ReportCheck(SCENARIO, GEO)
    t = SCENARIO.targets[0]
    h = SCENARIO.threats[0]
    here = status(cell_x=int(t.start_km[0]), cell_y=int(t.start_km[1]), detection_count=1)
    ok = [
        here,
        target(t.id, *t.start_km),
        threat(h.id, *h.centre_km, h.radius_km * 1000.0),
        target(t.id, 0.0, 99.9999),  # on the area's edge
    ]
    assert [check.message(m) for m in ok] == [None] * 4
    assert check.report(here, [target(t.id, *t.start_km)]) is None
    far = check.report(here, [target(t.id, t.start_km[0] + 30.0, t.start_km[1])])
    assert far is not None and far.startswith("far_detection: target 1 reported 29.50 km")
    assert check.total == 1


@st.composite
def reports(draw: st.DrawFn) -> list[object]:
    """A report of step 0 from system 1: anything the message types accept."""
    lat = st.floats(min_value=-89.9, max_value=89.9)
    lon = st.floats(min_value=-180.0, max_value=180.0)
    n_t = draw(st.integers(0, 4))
    n_h = draw(st.integers(0, 2))
    out: list[object] = []
    for _ in range(n_t):
        out.append(
            TargetDetection(
                mission_id=MISSION,
                step=0,
                vehicle_id=1,
                target_id=draw(st.integers(0, 0xFFFF)),
                lat_deg=draw(lat),
                lon_deg=draw(lon),
            )
        )
    for _ in range(n_h):
        out.append(
            ThreatDetection(
                mission_id=MISSION,
                step=0,
                vehicle_id=1,
                threat_id=draw(st.integers(0, 0xFFFF)),
                lat_deg=draw(lat),
                lon_deg=draw(lon),
                radius_m=draw(st.floats(min_value=0.0, max_value=1e9)),
            )
        )
    out.append(
        status(
            cell_x=draw(st.integers(0, 0xFFFF)),
            cell_y=draw(st.integers(0, 0xFFFF)),
            heading_sector=draw(st.integers(0, 7)),
            field_magnitude=draw(st.floats(min_value=0.0, allow_infinity=False)),
            detection_count=draw(st.integers(0, 255)) if draw(st.booleans()) else n_t,
            threat_count=draw(st.integers(0, 255)) if draw(st.booleans()) else n_h,
            alive=draw(st.booleans()),
            move_tier=draw(st.none() | st.integers(0, 254)),
        )
    )
    return out


class _NoStation:
    """The step loop's `_reports` needs no station, only its configuration."""

    config = ServeConfig()


@settings(max_examples=200, deadline=None)
@given(messages=reports(), uav_order=st.permutations([0, 1, 2]))
def test_no_report_crashes_the_record_or_the_cloud_server(
    messages: list[object], uav_order: list[int]
) -> None:
    flight = Flight(MissionPlan.make(SCENARIO, Planner.HL_APF, 0, mission_id=MISSION))
    flight.started = True
    collector = StepCollector(mission_id=MISSION, step=0, sysids=flight.active_sysids())
    flight.collector = collector
    for message in messages:
        flight.private(1, message)  # type: ignore[arg-type]
    for sysid in (2, 3):  # the others report where they start
        u = sysid - 1
        cell = flight.last[u].cell
        flight.private(sysid, status(vehicle_id=sysid, cell_x=cell[0], cell_y=cell[1]))
    driver = StepLoop(_NoStation(), flight, EveryReport())  # type: ignore[arg-type]
    if not collector.complete(1) and flight.roster.is_active(0):
        flight.faulty(1, "incomplete", reason=DropReason.LOST)  # as the report timeout does
    reports_ = driver._reports(collector)
    flight.log.record_step(0, StepReports.of([reports_[u] for u in uav_order]))
    out = flight.roster.dropout(0)
    if out is None:  # recorded as it came: then nothing of it was refused
        assert flight.check.total == 0 and reports_[0].alive
    elif out.reason is DropReason.REFUSED:
        assert out.detail.startswith("report refused") and flight.check.total >= 1


def test_a_refusal_naming_another_mission_is_not_about_this_one() -> None:
    flight = Flight(MissionPlan.make(SCENARIO, Planner.IAPF, 0, mission_id=MISSION))
    flight.statustext(2, 3, "HLAPF: scenario mismatch (mission 12345): vehicle 2 has ...")
    assert flight.roster.dropouts == []
    flight.statustext(2, 3, f"HLAPF: scenario mismatch (mission {MISSION}): vehicle 2 has ...")
    (out,) = flight.roster.dropouts
    assert (out.sysid, out.step, out.reason) == (2, 0, DropReason.REFUSED)
    assert out.detail.startswith(f"HLAPF: scenario mismatch (mission {MISSION})")
    flight.statustext(3, 6, f"HLAPF: mission {MISSION} accepted")
    assert flight.answered == {3}
