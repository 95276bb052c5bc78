"""The lockstep contract's rules on one vehicle: refusals, repeats, incomplete relays."""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import pytest

from protocol import encoding
from protocol.geo import scenario_geo
from protocol.messages import (
    MissionStart,
    Planner,
    PlannerStatus,
    PrivateMessage,
    SwarmState,
    TargetPrior,
    Tick,
    swarm_states,
)
from scenarios import Scenario, load_scenario, scenario_hash
from scenarios.priors import scenario_priors
from vehicles.mavlink.bench import VehicleBench

MISSION = 9
SYSID = 2


@pytest.fixture(scope="module")
def scenario() -> Scenario:
    return load_scenario("paper", uavs=3, steps=6)


def start_of(scenario: Scenario, **changes: Any) -> MissionStart:
    start = MissionStart(
        mission_id=MISSION,
        seed=1,
        steps=scenario.steps,
        planner=Planner.HL_APF,
        scenario_hash=bytes.fromhex(scenario_hash(scenario)),
        uav_count=scenario.uavs.count,
        first_sysid=1,
    )
    return replace(start, **changes)


def priors_of(scenario: Scenario) -> list[TargetPrior]:
    geo = scenario_geo(scenario)
    priors = scenario_priors(scenario)
    out = []
    for i, p in enumerate(priors):
        lat, lon = geo.km_to_latlon(*p.position_km)
        out.append(
            TargetPrior(
                mission_id=MISSION,
                target_id=p.target_id,
                index=i,
                count=len(priors),
                lat_deg=lat,
                lon_deg=lon,
                speed_m_s=p.speed_m_s,
                heading_rad=p.heading_rad,
                value=p.value,
            )
        )
    return out


def tick(step: int, states: int = 0, detections: int = 0, threats: int = 0) -> Tick:
    return Tick(
        step=step,
        mission_id=MISSION,
        state_count=states,
        detection_count=detections,
        threat_count=threats,
    )


def send(bench: VehicleBench, typed: PrivateMessage, sender: tuple[int, int] = (255, 190)) -> list:
    return bench.send(encoding.to_mavlink(typed), sender=sender)


def typed(replies: list[Any]) -> list[PrivateMessage]:
    return [t for r in replies if (t := encoding.from_mavlink(r)) is not None]


def texts(replies: list[Any]) -> list[str]:
    return [r.text for r in replies if r.get_type() == "STATUSTEXT"]


def ready(scenario: Scenario) -> VehicleBench:
    bench = VehicleBench(scenario, sysid=SYSID)
    assert texts(send(bench, start_of(scenario))) == [f"HLAPF: mission {MISSION} accepted"]
    assert texts(send(bench, start_of(scenario))) == [
        f"HLAPF: mission {MISSION} accepted"
    ]  # repeats too
    for prior in priors_of(scenario):
        send(bench, prior)
    return bench


def positions_of(status: PlannerStatus, scenario: Scenario) -> list[SwarmState]:
    """Relays of a step where every UAV sits where this vehicle reported itself (enough here)."""
    n = scenario.uavs.count
    return list(
        swarm_states(
            mission_id=MISSION,
            step=status.step,
            cells=[
                (status.cell_x + (sysid - SYSID) * 5, status.cell_y) for sysid in range(1, n + 1)
            ],
            headings=[status.heading_sector] * n,
            alive=[True] * n,
            goals=[None] * n,
        )
    )


def test_scenario_mismatch_is_refused_loudly(scenario: Scenario) -> None:
    bench = VehicleBench(scenario, sysid=SYSID)
    wrong = start_of(scenario, scenario_hash=bytes(32))
    refusal = send(bench, wrong)
    (text,) = texts(refusal[:1])
    assert text.startswith("HLAPF: scenario mismatch")
    assert refusal[0].severity == 3  # MAV_SEVERITY_ERROR
    assert "".join(texts(refusal)).find("ground station 000000000000") > 0
    assert texts(send(bench, wrong))[0].startswith("HLAPF: scenario mismatch")  # again
    for prior in priors_of(scenario):
        assert send(bench, prior) == []
    assert send(bench, tick(0)) == []  # every tick of that mission is refused


def test_a_system_id_outside_the_mission_is_refused(scenario: Scenario) -> None:
    bench = VehicleBench(scenario, sysid=SYSID)
    refusal = texts(send(bench, start_of(scenario, first_sysid=3)))
    assert refusal[0].startswith("HLAPF: scenario mismatch")
    assert "system id 2 is UAV 1 here; the mission has UAV 1 at system id 4" in "".join(refusal)


def test_only_the_ground_station_starts_a_mission(scenario: Scenario) -> None:
    bench = VehicleBench(scenario, sysid=SYSID)
    assert send(bench, start_of(scenario), sender=(200, 190)) == []
    assert bench.vehicle.lockstep.run is None


def test_step_zero_waits_for_every_prior(scenario: Scenario) -> None:
    bench = VehicleBench(scenario, sysid=SYSID)
    send(bench, start_of(scenario))
    priors = priors_of(scenario)
    for prior in priors[:-1]:
        send(bench, prior)
    assert send(bench, tick(0)) == []
    send(bench, priors[-1])
    (status,) = typed(send(bench, tick(0)))
    assert isinstance(status, PlannerStatus)
    assert (status.step, status.move_tier, status.field_magnitude) == (0, None, 0.0)
    assert status.assignment_subarea is None and status.alive


def test_repeated_ticks_resend_and_never_rerun(scenario: Scenario) -> None:
    bench = ready(scenario)
    first = typed(send(bench, tick(0)))
    assert typed(send(bench, tick(0))) == first  # the same report again
    (status,) = first
    assert isinstance(status, PlannerStatus)
    (relay,) = positions_of(status, scenario)  # 3 UAVs: one state message
    assert send(bench, tick(1, states=1)) == []  # the relay missing: ignored
    send(bench, relay)
    send(bench, relay)  # a duplicate relay changes nothing
    (one,) = typed(send(bench, tick(1, states=1)))
    assert isinstance(one, PlannerStatus) and one.step == 1 and one.move_tier is not None
    again = typed(send(bench, tick(1, states=1)))
    assert again == [one]
    run = bench.vehicle.lockstep.run
    assert run is not None and run.last_step == 1 and run.knowledge is not None
    assert run.knowledge.step == 0  # step 1 used the relays of step 0 once
    assert send(bench, tick(3)) == []  # no skipping ahead
    assert typed(send(bench, tick(0))) == first  # an old tick: the old report


def test_other_missions_and_wrong_counts_are_ignored(scenario: Scenario) -> None:
    bench = ready(scenario)
    (status,) = typed(send(bench, tick(0)))
    assert isinstance(status, PlannerStatus)
    for relay in positions_of(status, scenario):
        send(bench, relay)
        stale = replace(relay, mission_id=MISSION + 1, cells=((0, 0),) * len(relay.cells))
        send(bench, stale)  # a stale run's packet
    assert send(bench, replace(tick(1, states=1), mission_id=MISSION + 1)) == []
    assert send(bench, tick(1, states=1, detections=1)) == []  # counts must match exactly
    assert send(bench, tick(1, states=2)) == []
    assert typed(send(bench, tick(1, states=1)))[-1].step == 1


def test_a_new_mission_puts_the_vehicle_back_at_its_start(scenario: Scenario) -> None:
    bench = ready(scenario)
    start_cell = bench.vehicle.autopilot.cell
    bench.vehicle.autopilot.place((50, 50), 0, 0.0)
    send(bench, start_of(scenario, mission_id=MISSION + 5))
    assert bench.vehicle.autopilot.cell == start_cell
    assert bench.vehicle.lockstep.active
