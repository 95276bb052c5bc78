"""The parameter protocol: list, read by name or index, set with ArduPilot's answers."""

from __future__ import annotations

import pytest

from protocol import ardupilot, codec
from scenarios import Scenario
from vehicles.mavlink.bench import VehicleBench
from vehicles.mavlink.params import MAV_PARAM_TYPE_INT16, MAV_PARAM_TYPE_REAL32

SYSID = 7


@pytest.fixture
def bench(paper: Scenario) -> VehicleBench:
    return VehicleBench(paper, sysid=SYSID, first_sysid=1, speedup=4.0)


def request_list() -> object:
    return codec.mavlink_module().MAVLink_param_request_list_message(SYSID, 1)


def read(name: str = "", index: int = -1) -> object:
    return codec.mavlink_module().MAVLink_param_request_read_message(SYSID, 1, name.encode(), index)


def set_param(name: str, value: float, param_type: int = MAV_PARAM_TYPE_REAL32) -> object:
    return codec.mavlink_module().MAVLink_param_set_message(
        SYSID, 1, name.encode(), value, param_type
    )


def values(bench: VehicleBench) -> dict[str, float]:
    return {p.param_id: p.param_value for p in bench.send(request_list())}


def test_list_is_complete_and_indexed(bench: VehicleBench, paper: Scenario) -> None:
    params = bench.send(request_list())
    assert [p.get_type() for p in params] == ["PARAM_VALUE"] * len(params)
    assert [p.param_index for p in params] == list(range(len(params)))
    assert {p.param_count for p in params} == {len(params)}
    by_name = {p.param_id: p for p in params}
    assert len(by_name) == len(params) >= 10
    assert by_name["SYSID_THISMAV"].param_value == SYSID
    assert by_name["SYSID_THISMAV"].param_type == MAV_PARAM_TYPE_INT16
    assert by_name["AIRSPEED_CRUISE"].param_value == paper.uavs.speed_m_s
    assert by_name["SIM_SPEEDUP"].param_value == 4.0


def test_read_by_name_and_by_index(bench: VehicleBench) -> None:
    (by_name,) = bench.send(read("SR0_POSITION"))
    assert by_name.param_id == "SR0_POSITION" and by_name.param_value == 2
    (by_index,) = bench.send(read(index=by_name.param_index))
    assert by_index.param_id == "SR0_POSITION"
    assert bench.send(read("NO_SUCH_PARAM")) == []  # ArduPilot does not answer
    assert bench.send(read(index=999)) == []


def test_set_answers_the_value_held(bench: VehicleBench, paper: Scenario) -> None:
    (answer,) = bench.send(set_param("WP_RADIUS", 150.6, MAV_PARAM_TYPE_INT16))
    assert (answer.param_id, answer.param_value) == ("WP_RADIUS", 151.0)
    assert bench.vehicle.autopilot.wp_radius_m == 151.0
    (answer,) = bench.send(set_param("AIRSPEED_CRUISE", 30.0))  # read-only: the airframe's
    assert answer.param_value == paper.uavs.speed_m_s
    (answer,) = bench.send(set_param("SR0_POSITION", 500.0))  # out of range: refused
    assert answer.param_value == 2
    assert bench.send(set_param("NO_SUCH_PARAM", 1.0)) == []
    (answer,) = bench.send(set_param("TKOFF_ALT", 80.0))
    assert bench.vehicle.autopilot.takeoff_alt_m == 80.0
    assert values(bench)["TKOFF_ALT"] == 80.0


def test_stream_rates_follow_sr0_params_and_request_data_stream(bench: VehicleBench) -> None:
    bench.send(set_param("SR0_POSITION", 10.0, MAV_PARAM_TYPE_INT16))
    sent = bench.advance(2.0)
    assert 19 <= sum(r.get_type() == "GLOBAL_POSITION_INT" for r in sent) <= 21
    m = codec.mavlink_module()
    bench.send(m.MAVLink_request_data_stream_message(SYSID, 1, 0, 4, 1))  # all streams, 4 Hz
    assert {values(bench)[n] for n in ("SR0_POSITION", "SR0_EXTRA1", "SR0_EXT_STAT")} == {4.0}
    sent = bench.advance(2.0)
    assert 7 <= sum(r.get_type() == "ATTITUDE" for r in sent) <= 9
    bench.send(m.MAVLink_request_data_stream_message(SYSID, 1, 10, 4, 0))  # stop EXTRA1
    assert not any(r.get_type() == "ATTITUDE" for r in bench.advance(2.0))
    assert values(bench)["SR0_EXTRA1"] == 0


def test_sim_speedup_sets_the_pace(bench: VehicleBench) -> None:
    ap = bench.vehicle.autopilot
    ap.set_mode(ardupilot.PlaneMode.TAKEOFF, bench.vehicle.sim_s)
    ap.arm(force=False, sim_s=bench.vehicle.sim_s)
    bench.advance(10.0)  # 40 simulated seconds: 4 steps of dt 10 s
    assert bench.vehicle.stats_steps == 4
    bench.send(set_param("SIM_SPEEDUP", 10.0))
    bench.advance(10.0)  # 100 simulated seconds more
    assert bench.vehicle.stats_steps == 14
