"""Whom a vehicle obeys: SYSID_MYGCS (or its own system) from the address it joined."""

from __future__ import annotations

from typing import Any

import pytest

from protocol import ardupilot, codec
from vehicles.mavlink.bench import over_the_wire
from vehicles.mavlink.sources import GcsGate

pytestmark = [pytest.mark.fuzz]

GCS = ("127.0.0.1", 14550)
ROGUE = ("127.0.0.1", 40000)
NEW_GCS = ("127.0.0.1", 14551)


def from_(sysid: int, component: int = 190) -> Any:
    m = codec.mavlink_module()
    return over_the_wire(
        m.MAVLink_command_long_message(3, 1, 185, 0, 1, 0, 0, 0, 0, 0, 0), (sysid, component)
    )


def test_a_vehicle_that_dials_out_obeys_only_that_address() -> None:
    gate = GcsGate.dialling(3, GCS)
    assert gate.admit(from_(255), GCS, 0.0, gcs_sysid=255)
    assert gate.admit(from_(3, 191), GCS, 0.0, gcs_sysid=255)  # its companion, through it
    assert not gate.admit(from_(255), ROGUE, 0.1, gcs_sysid=255)  # the right id, elsewhere
    assert not gate.admit(from_(42), GCS, 0.2, gcs_sysid=255)  # another system
    assert not gate.admit(from_(255), ROGUE, 99.0, gcs_sysid=255)  # never replaced
    assert (gate.stats.foreign_address, gate.stats.foreign_system) == (2, 1)


def test_a_listening_vehicle_joins_the_first_ground_station_and_keeps_it() -> None:
    gate = GcsGate.dialling(3, None)
    assert not gate.admit(from_(42), ROGUE, 0.0, gcs_sysid=255)  # not its ground station
    assert gate.address is None
    assert gate.admit(from_(255), GCS, 0.1, gcs_sysid=255)
    assert not gate.admit(from_(255), ROGUE, 0.2, gcs_sysid=255)
    # SYSID_MYGCS is what counts: after PARAM_SET SYSID_MYGCS 200, system 255 is foreign
    assert not gate.admit(from_(255), GCS, 0.3, gcs_sysid=200)
    assert gate.admit(from_(200), GCS, 0.4, gcs_sysid=200)


def test_a_silent_ground_station_may_be_replaced_but_not_during_a_mission() -> None:
    gate = GcsGate.dialling(3, None)
    gate.admit(from_(255), GCS, 0.0, gcs_sysid=255)
    assert not gate.admit(from_(255), NEW_GCS, 10.0, gcs_sysid=255, in_mission=True)
    assert gate.admit(from_(255), NEW_GCS, 10.0, gcs_sysid=255)
    assert gate.address == NEW_GCS and gate.stats.joins == 2
    assert not gate.admit(from_(255), GCS, 10.5, gcs_sysid=255)


def test_heartbeats_of_other_systems_are_refused_quietly(caplog: Any) -> None:
    gate = GcsGate.dialling(3, GCS)
    beat = over_the_wire(
        ardupilot.vehicle_heartbeat(ardupilot.PlaneMode.GUIDED, armed=True), (4, 1)
    )
    with caplog.at_level("WARNING", logger="vehicles"):
        assert not gate.admit(beat, GCS, 0.0, gcs_sysid=255)  # a neighbour through a router
        assert not gate.admit(from_(255), ROGUE, 0.0, gcs_sysid=255)
    assert gate.stats.refused == 2
    (line,) = [r.getMessage() for r in caplog.records]
    assert "refused COMMAND_LONG from system 255 at 127.0.0.1:40000" in line
