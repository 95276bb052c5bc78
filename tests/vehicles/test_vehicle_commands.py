"""COMMAND_LONG / COMMAND_INT: one COMMAND_ACK each, with ArduPilot's results."""

from __future__ import annotations

import math

import pytest

from protocol import ardupilot, codec
from protocol.command import CommandInt, CommandLong
from protocol.geo import deg_to_e7
from scenarios import Scenario
from vehicles.mavlink.autopilot import (
    MAV_RESULT_ACCEPTED,
    MAV_RESULT_DENIED,
    MAV_RESULT_FAILED,
    MAV_RESULT_UNSUPPORTED,
)
from vehicles.mavlink.bench import VehicleBench
from vehicles.mavlink.commands import HANDLERS

SYSID = 2


@pytest.fixture
def bench(paper: Scenario) -> VehicleBench:
    return VehicleBench(paper, sysid=SYSID, speedup=10.0)


def long(command: int, *params: float) -> CommandLong:
    names = ("param1", "param2", "param3", "param4", "param5", "param6", "param7")
    values = dict(zip(names[: len(params)], params, strict=True))
    return CommandLong(target_system=SYSID, target_component=1, command=command, **values)


def result(bench: VehicleBench, request: object) -> int:
    ack, _ = bench.command(request)
    return int(ack.result)


def heartbeat(bench: VehicleBench) -> object:
    (hb,) = [r for r in bench.advance(1.0) if r.get_type() == "HEARTBEAT"][-1:]
    return hb


def test_unknown_commands_are_unsupported_not_silence(bench: VehicleBench) -> None:
    mav = codec.mavlink_module()
    ack, after = bench.command(long(mav.MAV_CMD_USER_1))
    assert (ack.command, ack.result, after) == (mav.MAV_CMD_USER_1, MAV_RESULT_UNSUPPORTED, [])
    assert (ack.target_system, ack.target_component) == (255, 190)
    as_int = CommandInt(target_system=SYSID, target_component=1, command=31010, frame=6)
    assert result(bench, as_int) == MAV_RESULT_UNSUPPORTED


@pytest.mark.parametrize("command", sorted(HANDLERS))
def test_every_known_command_is_answered_once_in_both_encodings(
    bench: VehicleBench, command: int
) -> None:
    for request in (
        long(command),
        CommandInt(target_system=SYSID, target_component=1, command=command, frame=6),
    ):
        ack, _ = bench.command(request)  # raises unless exactly one ACK, first
        assert ack.command == command
        assert ack.result != MAV_RESULT_UNSUPPORTED


def test_commands_for_another_system_are_not_ours(bench: VehicleBench) -> None:
    request = CommandLong(target_system=SYSID + 1, target_component=1, command=400, param1=1.0)
    assert bench.send(request.to_message()) == []


def test_arming_as_ardupilot(bench: VehicleBench) -> None:
    assert result(bench, ardupilot.takeoff(SYSID, 100.0)) == MAV_RESULT_FAILED  # disarmed
    assert result(bench, ardupilot.arm(SYSID, armed=False)) == MAV_RESULT_ACCEPTED  # already
    assert result(bench, ardupilot.arm(SYSID)) == MAV_RESULT_ACCEPTED
    assert result(bench, ardupilot.arm(SYSID)) == MAV_RESULT_ACCEPTED  # twice is fine
    assert result(bench, long(400, 0.5)) == MAV_RESULT_UNSUPPORTED  # neither arm nor disarm
    # no QuadPlane: ArduPlane answers NAV_TAKEOFF with FAILED, armed or not ...
    assert result(bench, ardupilot.takeoff(SYSID, 100.0)) == MAV_RESULT_FAILED
    # ... and takes off in mode TAKEOFF once armed
    assert result(bench, ardupilot.set_mode(SYSID, ardupilot.PlaneMode.TAKEOFF)) == 0
    assert bench.vehicle.autopilot.airborne
    assert result(bench, ardupilot.arm(SYSID, armed=False)) == MAV_RESULT_FAILED  # flying
    hb = heartbeat(bench)
    assert hb.base_mode & 128  # MAV_MODE_FLAG_SAFETY_ARMED
    assert result(bench, ardupilot.arm(SYSID, armed=False, force=True)) == MAV_RESULT_ACCEPTED
    hb = heartbeat(bench)
    assert not hb.base_mode & 128
    assert not bench.vehicle.autopilot.airborne


def test_modes_by_command_and_by_set_mode(bench: VehicleBench) -> None:
    mav = codec.mavlink_module()
    hb = heartbeat(bench)
    assert (hb.type, hb.autopilot, hb.custom_mode) == (1, 3, 0)  # fixed wing, ArduPilot, MANUAL
    assert hb.base_mode == 1 | 64  # custom mode + stick mixing
    assert result(bench, ardupilot.set_mode(SYSID, ardupilot.PlaneMode.GUIDED)) == 0
    hb = heartbeat(bench)
    assert hb.custom_mode == 15 and hb.base_mode == 1 | 8 | 16 | 64
    assert result(bench, ardupilot.set_mode(SYSID, 9)) == MAV_RESULT_FAILED  # no mode 9
    assert result(bench, long(mav.MAV_CMD_DO_SET_MODE, 0.0, 10.0)) == MAV_RESULT_DENIED
    ack = bench.send(mav.MAVLink_set_mode_message(SYSID, 1, 12))
    assert [(a.command, a.result) for a in ack] == [(mav.MAVLINK_MSG_ID_SET_MODE, 0)]
    assert heartbeat(bench).custom_mode == 12  # LOITER
    assert result(bench, long(mav.MAV_CMD_NAV_RETURN_TO_LAUNCH)) == MAV_RESULT_ACCEPTED
    assert heartbeat(bench).custom_mode == 11


def test_reposition_rules(bench: VehicleBench, paper: Scenario) -> None:
    geo = bench.vehicle.geo
    lat, lon = geo.cell_to_e7(20, 30)
    no_mode_change = ardupilot.do_reposition(
        SYSID, lat_e7=lat, lon_e7=lon, alt_m=120.0, change_mode=False
    )
    assert result(bench, no_mode_change) == MAV_RESULT_FAILED  # MANUAL, no change-mode flag
    # ArduPlane flies to any point; the grid airframe to the area's nearest cell
    outside = ardupilot.do_reposition(SYSID, lat_e7=lat - 20_000_000, lon_e7=lon, alt_m=120.0)
    assert result(bench, outside) == MAV_RESULT_ACCEPTED
    assert bench.vehicle.autopilot.guided_cell == (geo.e7_to_cell(lat - 20_000_000, lon).ix, 0)
    assert bench.vehicle.lockstep.run is None  # (and never an assignment of the planner)
    bad_frame = ardupilot.do_reposition(SYSID, lat_e7=lat, lon_e7=lon, alt_m=120.0, frame=1)
    assert result(bench, bad_frame) == MAV_RESULT_DENIED
    good = ardupilot.do_reposition(SYSID, lat_e7=lat, lon_e7=lon, alt_m=120.0)
    assert result(bench, good) == MAV_RESULT_ACCEPTED
    assert bench.vehicle.autopilot.guided_cell == (20, 30)
    assert heartbeat(bench).custom_mode == 15
    # COMMAND_LONG form: degrees in param5/param6
    lat_deg, lon_deg = geo.cell_to_latlon(40, 41)
    as_long = long(192, -1.0, 1.0, 0.0, math.nan, lat_deg, lon_deg, 120.0)
    assert result(bench, as_long) == MAV_RESULT_ACCEPTED
    assert bench.vehicle.autopilot.guided_cell == (40, 41)


def test_position_target_only_in_guided(bench: VehicleBench) -> None:
    geo = bench.vehicle.geo
    lat, lon = geo.cell_to_e7(12, 13)
    target = ardupilot.position_target(SYSID, lat_e7=lat, lon_e7=lon, alt_m=100.0)
    assert bench.send(target) == []  # no ack by design
    assert bench.vehicle.autopilot.guided_cell is None  # MANUAL ignores it
    bench.command(ardupilot.set_mode(SYSID, ardupilot.PlaneMode.GUIDED))
    bench.send(target)
    assert bench.vehicle.autopilot.guided_cell == (12, 13)


def test_request_message_and_capabilities(bench: VehicleBench) -> None:
    mav = codec.mavlink_module()
    ack, after = bench.command(long(mav.MAV_CMD_REQUEST_MESSAGE, 148))
    assert ack.result == MAV_RESULT_ACCEPTED
    (version,) = after
    assert version.get_type() == "AUTOPILOT_VERSION"
    for bit in (
        mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2,
        mav.MAV_PROTOCOL_CAPABILITY_MISSION_INT,
        mav.MAV_PROTOCOL_CAPABILITY_COMMAND_INT,
        mav.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT,
        mav.MAV_PROTOCOL_CAPABILITY_FLIGHT_TERMINATION,
    ):
        assert version.capabilities & bit
    assert version.uid == SYSID
    ack, after = bench.command(long(mav.MAV_CMD_REQUEST_MESSAGE, 33))
    assert ack.result == 0 and after[0].get_type() == "GLOBAL_POSITION_INT"
    ack, after = bench.command(long(mav.MAV_CMD_REQUEST_MESSAGE, 12345))
    assert (ack.result, after) == (MAV_RESULT_FAILED, [])
    ack, after = bench.command(long(mav.MAV_CMD_GET_HOME_POSITION))
    home = after[0]
    assert home.get_type() == "HOME_POSITION"
    lat, lon = bench.vehicle.geo.cell_to_e7(*bench.vehicle.autopilot.home_cell)
    assert (home.latitude, home.longitude) == (lat, lon)


def test_message_intervals(bench: VehicleBench) -> None:
    assert result(bench, long(511, 30, 50_000)) == MAV_RESULT_ACCEPTED  # ATTITUDE at 20 Hz
    _, after = bench.command(long(510, 30))
    assert (after[0].message_id, after[0].interval_us) == (30, 50_000)
    sent = bench.advance(2.0)
    attitudes = sum(r.get_type() == "ATTITUDE" for r in sent)
    assert 39 <= attitudes <= 41
    assert result(bench, long(511, 30, -1)) == MAV_RESULT_ACCEPTED
    assert not any(r.get_type() == "ATTITUDE" for r in bench.advance(2.0))
    assert result(bench, long(511, 30, 0)) == MAV_RESULT_ACCEPTED  # back to SR0_EXTRA1 (2 Hz)
    assert 3 <= sum(r.get_type() == "ATTITUDE" for r in bench.advance(2.0)) <= 5
    assert result(bench, long(511, 12345, 1000)) == MAV_RESULT_DENIED  # ArduPilot's answer
    assert result(bench, long(511, 30, -5)) == MAV_RESULT_DENIED
    heartbeats = sum(r.get_type() == "HEARTBEAT" for r in bench.advance(5.0))
    assert 4 <= heartbeats <= 6


def test_flight_termination(bench: VehicleBench) -> None:
    mav = codec.mavlink_module()
    bench.command(ardupilot.set_mode(SYSID, ardupilot.PlaneMode.TAKEOFF))
    bench.command(ardupilot.arm(SYSID))
    assert result(bench, long(mav.MAV_CMD_DO_FLIGHTTERMINATION, 0.0)) == MAV_RESULT_ACCEPTED
    assert result(bench, long(mav.MAV_CMD_DO_FLIGHTTERMINATION, 1.0)) == MAV_RESULT_ACCEPTED
    hb = heartbeat(bench)
    assert hb.system_status == mav.MAV_STATE_FLIGHT_TERMINATION and not hb.base_mode & 128
    assert result(bench, ardupilot.arm(SYSID)) == MAV_RESULT_FAILED
    assert result(bench, long(mav.MAV_CMD_DO_FLIGHTTERMINATION, 0.0)) == MAV_RESULT_FAILED
    position = [r for r in bench.advance(1.0) if r.get_type() == "GLOBAL_POSITION_INT"][-1]
    assert position.relative_alt == 0


def test_deg_e7_of_command_long_rounds(bench: VehicleBench) -> None:
    lat_deg, lon_deg = bench.vehicle.geo.cell_to_latlon(3, 4)
    bench.command(ardupilot.set_mode(SYSID, ardupilot.PlaneMode.GUIDED))
    assert result(bench, long(192, -1.0, 0.0, 0.0, 0.0, lat_deg, lon_deg, 0.0)) == 0
    assert (
        bench.vehicle.autopilot.guided_cell
        == bench.vehicle.geo.e7_to_cell(deg_to_e7(lat_deg), deg_to_e7(lon_deg))[:2]
    )


def test_change_speed_as_arduplane(bench: VehicleBench) -> None:
    mav = codec.mavlink_module()
    speed = mav.MAV_CMD_DO_CHANGE_SPEED
    ap = bench.vehicle.autopilot
    assert result(bench, long(speed, 0, 100.0, -1)) == MAV_RESULT_FAILED  # MANUAL: ignored
    bench.command(ardupilot.set_mode(SYSID, ardupilot.PlaneMode.GUIDED))
    low, high = ap.airspeed_min_m_s, ap.airspeed_max_m_s  # the paper's 100 m/s: 50..150
    assert result(bench, long(speed, 0, 120.0, -1)) == MAV_RESULT_ACCEPTED
    assert ap.airspeed_m_s == 120.0
    assert result(bench, long(speed, 0, high + 1, -1)) == MAV_RESULT_FAILED
    assert result(bench, long(speed, 0, low - 1, -1)) == MAV_RESULT_FAILED
    assert ap.airspeed_m_s == 120.0  # a refused speed changes nothing
    assert result(bench, long(speed, 1, 5.0, -1)) == MAV_RESULT_ACCEPTED  # minimum ground speed
    assert result(bench, long(speed, 0, -2.0, -1)) == MAV_RESULT_ACCEPTED  # back to cruise
    assert ap.airspeed_m_s is None
    assert result(bench, long(speed, 0, 120.0, -1)) == MAV_RESULT_ACCEPTED
    bench.command(ardupilot.set_mode(SYSID, ardupilot.PlaneMode.LOITER))
    assert ap.airspeed_m_s is None  # forgotten on a mode change, as ArduPlane's


def test_arduplane_modes_a_pilot_uses_are_accepted(bench: VehicleBench) -> None:
    for mode in (3, 4, 6, 8, 14):  # TRAINING, ACRO, FBWB, AUTOTUNE, AVOID_ADSB
        assert result(bench, ardupilot.set_mode(SYSID, mode)) == MAV_RESULT_ACCEPTED
        assert heartbeat(bench).custom_mode == mode
    for mode in (9, 16, 17, 24):  # no such mode, INITIALISING, QuadPlane, THERMAL
        assert result(bench, ardupilot.set_mode(SYSID, mode)) == MAV_RESULT_FAILED


def test_timesync_and_mavftp_are_answered(bench: VehicleBench) -> None:
    mav = codec.mavlink_module()
    bench.advance(2.0)
    (sync,) = bench.send(mav.MAVLink_timesync_message(0, 123_456))
    assert sync.get_type() == "TIMESYNC" and sync.ts1 == 123_456 and sync.tc1 > 0
    assert bench.send(mav.MAVLink_timesync_message(5, 123_456)) == []  # an answer, not ours
    path = b"@PARAM/param.pck"
    header = bytes([7, 0, 0, 4, len(path), 0, 0, 0, 0, 0, 0, 0])  # seq 7, OpenFileRO
    request = mav.MAVLink_file_transfer_protocol_message(
        0, SYSID, 1, list((header + path).ljust(251, b"\0"))
    )
    (nak,) = bench.send(request)
    data = bytes(nak.payload)
    assert (data[0], data[3], data[5], data[12]) == (8, 129, 4, 10)  # NAK FileNotFound
    reset = mav.MAVLink_file_transfer_protocol_message(
        0, SYSID, 1, list(bytes([8, 0, 0, 2]).ljust(251, b"\0"))
    )
    (ack,) = bench.send(reset)
    assert bytes(ack.payload)[3] == 128  # ResetSessions: ACK
