"""`vehicles run --autopilot-only`: an autopilot without our planner, for the companion path."""

from __future__ import annotations

from typing import Any

from protocol import ardupilot, codec, encoding
from protocol.geo import scenario_geo
from protocol.messages import MissionStart, Planner, Tick
from scenarios import load_scenario
from scenarios.load import scenario_hash
from vehicles.mavlink.bench import VehicleBench
from vehicles.mavlink.vehicle import Vehicle, VehicleConfig

SCENARIO = load_scenario("paper")
GEO = scenario_geo(SCENARIO)
START = MissionStart(
    mission_id=7,
    seed=0,
    steps=SCENARIO.steps,
    planner=Planner.HL_APF,
    scenario_hash=bytes.fromhex(scenario_hash(SCENARIO)),
    uav_count=SCENARIO.uavs.count,
    first_sysid=1,
)


def bench(*, autopilot_only: bool) -> VehicleBench:
    b = VehicleBench(SCENARIO, sysid=2, speedup=1.0)
    config = VehicleConfig(sysid=2, scenario=SCENARIO, autopilot_only=autopilot_only)
    b.vehicle = Vehicle(config, now_s=b.now_s, unix_clock=lambda: 1.7e9 + b.now_s)
    return b


def kinds(replies: list[Any]) -> list[str]:
    return [r.get_type() for r in replies]


def test_the_full_vehicle_answers_the_announcement_the_autopilot_only_one_not_at_all() -> None:
    full, bare = bench(autopilot_only=False), bench(autopilot_only=True)
    announce = encoding.to_mavlink(START)
    assert "STATUSTEXT" in kinds(full.send(announce))
    assert bare.send(announce) == []
    tick = Tick(step=0, mission_id=7, state_count=0, detection_count=0, threat_count=0)
    assert bare.send(encoding.to_mavlink(tick)) == []
    assert bare.vehicle.lockstep.run is None


def test_the_autopilot_only_vehicle_flies_a_guided_target() -> None:
    b = bench(autopilot_only=True)
    b.send(encoding.to_mavlink(START))  # ignored: it must not take the aircraft over
    m = codec.mavlink_module()
    for request in (  # ArduPlane's take-off: armed in TAKEOFF it climbs; then GUIDED
        ardupilot.set_mode(2, ardupilot.PlaneMode.TAKEOFF),
        ardupilot.arm(2),
        ardupilot.set_mode(2, ardupilot.PlaneMode.GUIDED),
    ):
        ack, _ = b.command(request)
        assert ack.result == m.MAV_RESULT_ACCEPTED
    start = b.vehicle.autopilot.cell
    goal = (start[0] + 5, start[1] + 8)
    lat_e7, lon_e7 = GEO.cell_to_e7(*goal)
    ack, _ = b.command(
        ardupilot.do_reposition(2, lat_e7=lat_e7, lon_e7=lon_e7, alt_m=100.0, change_mode=False)
    )
    assert ack.result == m.MAV_RESULT_ACCEPTED  # in GUIDED: no mode change needed
    gaps = []
    for _ in range(14):
        b.advance(SCENARIO.dt_s)  # one cell per decision step
        here = b.vehicle.autopilot.cell
        gaps.append(max(abs(here[0] - goal[0]), abs(here[1] - goal[1])))
    assert gaps[0] == 8 - 1  # straight at it from the first step
    assert min(gaps) == 0  # it got there, and circles it
    assert max(gaps[-4:]) <= 3  # the tightest loop the turn limit allows


def test_a_companion_on_the_vehicles_own_system_is_heard_its_own_echo_is_not() -> None:
    b = bench(autopilot_only=True)
    m = codec.mavlink_module()
    mode = ardupilot.set_mode(2, ardupilot.PlaneMode.GUIDED).to_message()
    (ack,) = b.send(mode, sender=(2, 191))  # MAV_COMP_ID_ONBOARD_COMPUTER of system 2
    assert ack.get_type() == "COMMAND_ACK" and ack.result == m.MAV_RESULT_ACCEPTED
    assert (ack.target_system, ack.target_component) == (2, 191)
    assert b.send(mode, sender=(2, 1)) == []  # its own packet, back through a router
