"""Payloads without a broker: one record from both drivers, schema, units, docs in step."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from gcs.mission import MissionLog, Sighting, StepReport, StepReports, ThreatSighting
from gcs.mqtt import payloads
from gcs.mqtt.info import MissionInfo, replay_mission_id
from gcs.mqtt.payloads import LinkStatus, MissionStatus
from gcs.mqtt.records import MissionStep, VehicleSample, step_from_log, step_from_result
from gcs.result import RunResult
from protocol.states import AssignmentState, Planner
from scenarios import Scenario, load_scenario
from scenarios.schema import start_cells

DOCS = Path(__file__).resolve().parents[3] / "docs" / "mqtt.md"


@pytest.fixture(scope="module")
def scenario() -> Scenario:
    return load_scenario("paper", uavs=3, steps=3, overrides=["cs.use_activation=false"])


def reports(s: Scenario, k: int) -> list[StepReport]:
    """Three UAVs fly north; at step 1 UAV 1 sees target 1, at 2 UAV 0 a threat and UAV 2 dies."""
    cells = start_cells(s)
    threat = s.threats[0]
    return [
        StepReport(
            uav=u,
            cell=(cells[u][0], cells[u][1] + k),
            heading=2,
            alive=not (u == 2 and k >= 2),
            field_magnitude=0.25 * u,
            assignment_state=AssignmentState.NONE,
            move_tier=0 if k else -1,
            targets=(
                (Sighting(uav=u, target_id=1, position_km=(1.5, 2.5)),) if (u, k) == (1, 1) else ()
            ),
            threats=((ThreatSighting(uav=u, threat=threat),) if (u, k) == (0, 2) else ()),
        )
        for u in range(3)
    ]


@pytest.fixture(scope="module")
def flown(scenario: Scenario) -> tuple[list[MissionStep], RunResult]:
    """A ground station's log fed step by step, and the record it ends with."""
    log = MissionLog(scenario, Planner.HL_APF, 0)
    live = []
    for k in range(scenario.steps + 1):
        r = reports(scenario, k)
        log.record_step(k, StepReports.of(r))
        live.append(step_from_log(log, k, r))
    return live, log.result(np.zeros((scenario.steps + 1, len(scenario.targets), 2)), 0.0)


def test_a_live_log_and_a_finished_run_give_the_same_steps(
    flown: tuple[list[MissionStep], RunResult],
) -> None:
    live, result = flown
    assert sum(len(s.assignments) for s in live) >= 2 and sum(len(s.detections) for s in live) == 1
    for k, step in enumerate(live):
        replayed = step_from_result(result, k)
        assert replayed.metrics == step.metrics
        assert replayed.detections == step.detections
        assert replayed.assignments == step.assignments
        assert [(v.uav, v.cell, v.alive) for v in replayed.vehicles] == [
            (v.uav, v.cell, v.alive) for v in step.vehicles
        ]
    assert [s.metrics.threats_known for s in live] == [0, 0, 1, 1]
    assert [s.metrics.alive for s in live] == [3, 3, 2, 2]
    assert live[2].vehicles[0].field_magnitude == 0.0 and live[2].vehicles[2].alive is False


@pytest.fixture(scope="module")
def info(scenario: Scenario) -> MissionInfo:
    return MissionInfo(
        mission_id=42, scenario=scenario, planner=Planner.HL_APF, seed=0, first_sysid=1
    )


def every_payload(
    info: MissionInfo, flown: tuple[list[MissionStep], RunResult]
) -> dict[str, dict[str, object]]:
    live, result = flown
    step = live[1]
    (detection,) = step.detections
    return {
        "vehicles/<sysid>/state": payloads.vehicle_state(info, 1, step.vehicles[1]),
        "metrics": payloads.metrics(info, step.metrics),
        "detections": payloads.detection(info, detection),
        "assignments": payloads.assignment(info, step.assignments[0]),
        "vehicles/<sysid>/link": payloads.link(info, 2, LinkStatus.UP, step=0, reason=""),
        "status": payloads.mission_status(
            info, MissionStatus.RUNNING, step=1, reason="", dropped_count=0
        ),
        "status (last will)": payloads.last_will(info),
        "summary": payloads.summary(info, result.summary()),
        "cmd/<name>/reply": payloads.command_reply(
            info, command="pause", request_id="op-1", error=None, step=12
        ),
    }


def test_every_payload_is_versioned_json_with_the_mission_id(
    info: MissionInfo, flown: tuple[list[MissionStep], RunResult]
) -> None:
    for name, p in every_payload(info, flown).items():
        assert p["schema"] == payloads.SCHEMA_VERSION and p["mission_id"] == 42, name
        assert json.loads(payloads.encode(p)) == p, name


def test_positions_are_the_grids_own(
    info: MissionInfo, flown: tuple[list[MissionStep], RunResult]
) -> None:
    live, _ = flown
    v = payloads.vehicle_state(info, 1, live[1].vehicles[1])
    cell = live[1].vehicles[1].cell
    assert (v["cell_x"], v["cell_y"]) == cell and v["sysid"] == 2 and v["uav"] == 1
    assert (v["lat_deg"], v["lon_deg"]) == info.geo.cell_to_latlon(*cell)
    assert v["heading_sector"] == 2 and v["yaw_deg"] == 0.0  # north
    assert v["assignment_state"] == "none" and v["field_magnitude"] == 0.25
    d = payloads.detection(info, live[1].detections[0])
    assert (d["x_km"], d["y_km"]) == (1.5, 2.5)
    assert info.geo.latlon_to_km(d["lat_deg"], d["lon_deg"]) == pytest.approx((1.5, 2.5))


def test_what_a_driver_did_not_record_is_null_and_never_nan(info: MissionInfo) -> None:
    v = payloads.vehicle_state(info, 0, VehicleSample(uav=0, cell=(3, 4), alive=True))
    assert v["heading_sector"] is None and v["yaw_deg"] is None and v["move_tier"] is None
    odd = VehicleSample(uav=0, cell=(3, 4), alive=True, field_magnitude=math.nan)
    assert payloads.vehicle_state(info, 0, odd)["field_magnitude"] is None
    with pytest.raises(ValueError):
        payloads.encode({"x": math.inf})


def test_an_error_reply_has_no_step_and_says_why(info: MissionInfo) -> None:
    r = payloads.command_reply(info, command="resume", request_id=None, error="not paused", step=3)
    assert (r["result"], r["reason"], r["applied_at_step"]) == ("error", "not paused", None)


def test_a_replay_has_a_stable_mission_id(scenario: Scenario) -> None:
    a = replay_mission_id(scenario, Planner.HL_APF, 1)
    assert a == replay_mission_id(scenario, Planner.HL_APF, 1) and 0 <= a <= 0xFFFFFFFF
    assert a != replay_mission_id(scenario, Planner.HL_APF, 2)
    assert a != replay_mission_id(scenario, Planner.IAPF, 1)


def documented_examples() -> list[dict[str, object]]:
    blocks = re.findall(r"```json\n(.*?)```", DOCS.read_text(), flags=re.S)
    return [json.loads(b) for b in blocks]


def test_docs_show_every_payload_with_exactly_its_fields(
    info: MissionInfo, flown: tuple[list[MissionStep], RunResult]
) -> None:
    examples = [set(e) for e in documented_examples() if "schema" in e]
    for name, p in every_payload(info, flown).items():
        assert set(p) in examples, f"docs/mqtt.md has no example with the fields of {name}"
