"""The ground-station failsafe: loiter after FS_SHORT_TIMEOUT, RTL after FS_LONG_TIMEOUT.

On the bench (`vehicles.mavlink.bench`): the vehicle's HEARTBEAT shows its
mode, its parameters are read and set over MAVLink, and a lockstep mission is
held through the short stage and given up at the long one.
"""

from __future__ import annotations

from typing import Any

import pytest

from protocol import ardupilot, codec, encoding
from protocol.ardupilot import PlaneMode
from protocol.messages import MissionStart, Planner
from scenarios import Scenario, load_scenario, scenario_hash
from vehicles.mavlink.bench import VehicleBench
from vehicles.mavlink.failsafe import (
    Cleared,
    Entered,
    FailsafeParams,
    GcsFailsafe,
    Stage,
    long_mode,
    short_mode,
)
from vehicles.mavlink.params import MAV_PARAM_TYPE_REAL32


def gcs_heartbeat() -> Any:
    return ardupilot.gcs_heartbeat()


def mode_of(sent: list[Any]) -> list[PlaneMode]:
    return [PlaneMode(m.custom_mode) for m in sent if m.get_type() == "HEARTBEAT"]


def texts(sent: list[Any]) -> list[str]:
    return [m.text for m in sent if m.get_type() == "STATUSTEXT"]


def test_nothing_happens_before_the_ground_station_was_ever_heard() -> None:
    fs = GcsFailsafe()
    assert fs.deadline_s is None and fs.poll(1e6, PlaneMode.GUIDED) is None


def test_short_then_long_then_cleared() -> None:
    fs = GcsFailsafe(FailsafeParams(short_timeout_s=5.0, long_timeout_s=60.0))
    assert fs.heard(10.0, PlaneMode.GUIDED) is None
    assert fs.deadline_s == 15.0
    assert fs.poll(14.9, PlaneMode.GUIDED) is None
    short = fs.poll(15.0, PlaneMode.GUIDED)
    assert short == Entered(Stage.SHORT, PlaneMode.CIRCLE, "GCS Short Failsafe: switched to CIRCLE")
    assert fs.deadline_s == 70.0
    long = fs.poll(70.0, PlaneMode.CIRCLE)
    assert long == Entered(Stage.LONG, PlaneMode.RTL, "GCS Failsafe On: RTL")
    assert fs.deadline_s is None and fs.poll(1e6, PlaneMode.RTL) is None
    assert fs.heard(80.0, PlaneMode.RTL) == Cleared(Stage.LONG, None, "GCS Failsafe Off")
    assert fs.stage is Stage.NONE and fs.deadline_s == 85.0


def test_heard_again_in_the_short_stage_restores_the_mode_it_had() -> None:
    fs = GcsFailsafe()
    fs.heard(0.0, PlaneMode.GUIDED)
    assert fs.poll(5.0, PlaneMode.GUIDED) is not None
    cleared = fs.heard(6.0, PlaneMode.CIRCLE)
    assert cleared == Cleared(
        Stage.SHORT, PlaneMode.GUIDED, "GCS Short Failsafe Cleared: GUIDED restored"
    )
    # a mode changed by someone else meanwhile is left alone
    fs.poll(11.0, PlaneMode.GUIDED)
    assert fs.heard(12.0, PlaneMode.AUTO) == Cleared(
        Stage.SHORT, None, "GCS Short Failsafe Cleared"
    )


def test_a_silence_longer_than_both_timeouts_goes_straight_to_the_long_stage() -> None:
    fs = GcsFailsafe()
    fs.heard(0.0, PlaneMode.GUIDED)
    entered = fs.poll(100.0, PlaneMode.GUIDED)  # a stopped process, resumed
    assert entered is not None and entered.stage is Stage.LONG and entered.mode is PlaneMode.RTL


@pytest.mark.parametrize(
    "action,mode,want",
    [
        (0, PlaneMode.GUIDED, None),
        (0, PlaneMode.MANUAL, PlaneMode.CIRCLE),
        (1, PlaneMode.GUIDED, PlaneMode.CIRCLE),
        (1, PlaneMode.RTL, None),
        (2, PlaneMode.AUTO, PlaneMode.FLY_BY_WIRE_A),
        (3, PlaneMode.GUIDED, None),
        (4, PlaneMode.GUIDED, PlaneMode.FLY_BY_WIRE_B),
    ],
)
def test_short_actions_follow_arduplane(action: int, mode: PlaneMode, want: PlaneMode) -> None:
    assert short_mode(action, mode) is want


@pytest.mark.parametrize(
    "action,mode,want",
    [
        (0, PlaneMode.GUIDED, None),  # continue
        (0, PlaneMode.CIRCLE, PlaneMode.RTL),  # from a loiter: home
        (1, PlaneMode.GUIDED, PlaneMode.RTL),
        (1, PlaneMode.RTL, None),
        (2, PlaneMode.GUIDED, PlaneMode.FLY_BY_WIRE_A),
        (3, PlaneMode.GUIDED, None),  # no parachute
        (4, PlaneMode.RTL, PlaneMode.AUTO),
        (5, PlaneMode.GUIDED, PlaneMode.RTL),  # no AUTOLAND
    ],
)
def test_long_actions_follow_arduplane(action: int, mode: PlaneMode, want: PlaneMode) -> None:
    assert long_mode(action, mode) is want


# --- the vehicle ----------------------------------------------------------------------------


@pytest.fixture
def small() -> Scenario:
    return load_scenario("paper", uavs=2, steps=20)


def flying(scenario: Scenario) -> VehicleBench:
    """A vehicle in GUIDED, armed and in the air, that has heard its ground station."""
    bench = VehicleBench(scenario, sysid=1, speedup=10.0)
    bench.vehicle.autopilot.takeoff_command = True
    for request in (
        ardupilot.set_mode(1, PlaneMode.GUIDED),
        ardupilot.arm(1),
        ardupilot.takeoff(1, 100.0),
    ):
        ack, _ = bench.command(request)
        assert ack.result == 0
    bench.send(gcs_heartbeat())
    return bench


def set_param(name: str, value: float) -> Any:
    return codec.mavlink_module().MAVLink_param_set_message(
        1, 1, name.encode(), value, MAV_PARAM_TYPE_REAL32
    )


def test_the_parameters_are_read_and_set_over_mavlink(small: Scenario) -> None:
    bench = VehicleBench(small, sysid=1)
    listed = {
        p.param_id: p.param_value
        for p in bench.send(codec.mavlink_module().MAVLink_param_request_list_message(1, 1))
    }
    assert {k: listed[k] for k in listed if k.startswith("FS_")} == {
        "FS_GCS_ENABL": 1.0,
        "FS_SHORT_ACTN": 1.0,
        "FS_SHORT_TIMEOUT": 5.0,
        "FS_LONG_ACTN": 1.0,
        "FS_LONG_TIMEOUT": 60.0,
    }
    (answer,) = bench.send(set_param("FS_LONG_TIMEOUT", 12.0))
    assert answer.param_value == 12.0 and bench.vehicle.failsafe.params.long_timeout_s == 12.0
    (answer,) = bench.send(set_param("FS_GCS_ENABL", 3.0))  # in AUTO only: not offered
    assert answer.param_value == 1.0


def test_the_vehicle_loiters_then_returns_home_in_its_telemetry(small: Scenario) -> None:
    bench = flying(small)
    bench.send(set_param("FS_SHORT_TIMEOUT", 2.0))
    bench.send(set_param("FS_LONG_TIMEOUT", 6.0))
    ap = bench.vehicle.autopilot
    bench.advance(1.5)
    assert ap.mode is PlaneMode.GUIDED
    sent = bench.advance(1.0)
    assert "GCS Short Failsafe: switched to CIRCLE" in texts(sent)
    assert mode_of(sent)[-1] is PlaneMode.CIRCLE
    sent = bench.advance(4.0)
    assert "GCS Failsafe On: RTL" in texts(sent) and mode_of(sent)[-1] is PlaneMode.RTL
    assert ap.mode is PlaneMode.RTL


def test_back_in_time_the_mode_is_restored(small: Scenario) -> None:
    bench = flying(small)
    bench.advance(5.5)
    assert bench.vehicle.autopilot.mode is PlaneMode.CIRCLE
    sent = bench.send(gcs_heartbeat())
    assert texts(sent) == ["GCS Short Failsafe Cleared: GUIDED restored"]
    assert bench.vehicle.autopilot.mode is PlaneMode.GUIDED


def test_fs_gcs_enabl_0_turns_it_off(small: Scenario) -> None:
    bench = flying(small)
    bench.send(set_param("FS_GCS_ENABL", 0.0))
    bench.advance(400.0)
    assert bench.vehicle.autopilot.mode is PlaneMode.GUIDED


def start(scenario: Scenario, mission_id: int = 9) -> Any:
    return encoding.to_mavlink(
        MissionStart(
            mission_id=mission_id,
            seed=0,
            steps=scenario.steps,
            planner=Planner.IAPF,
            scenario_hash=bytes.fromhex(scenario_hash(scenario)),
            uav_count=scenario.uavs.count,
            first_sysid=1,
        )
    )


def test_a_mission_is_held_through_the_short_stage_and_given_up_at_the_long_one(
    small: Scenario,
) -> None:
    bench = flying(small)
    assert texts(bench.send(start(small))) == ["HLAPF: mission 9 accepted"]
    lockstep, ap = bench.vehicle.lockstep, bench.vehicle.autopilot
    ap.place((15, 20), 0, bench.vehicle.sim_s)  # where the mission's steps took it
    bench.advance(30.0)  # circling: the mission waits for its ground station
    assert ap.mode is PlaneMode.CIRCLE and lockstep.active and ap.cell == (15, 20)
    bench.advance(31.0)
    assert ap.mode is PlaneMode.RTL and not lockstep.active
    bench.send(gcs_heartbeat())  # a ground station comes back for the mission: refused
    assert texts(bench.send(start(small))) == ["HLAPF: left mission 9: ground-station failsafe"]
    assert ap.mode is PlaneMode.RTL  # heard again after the long stage: it stays so

    def from_home() -> int:
        return max(abs(ap.cell[0] - ap.home_cell[0]), abs(ap.cell[1] - ap.home_cell[1]))

    far = from_home()
    bench.advance(small.dt_s * 5 / 10.0)  # five cells of flight at speed-up 10
    assert from_home() == far - 5  # on its own again, straight home
