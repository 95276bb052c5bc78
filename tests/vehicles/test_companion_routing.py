"""What a companion between two links passes on, and what it keeps."""

from __future__ import annotations

from typing import Any

import pytest

from protocol import ardupilot, codec, encoding
from protocol.messages import TargetDetection, Tick
from vehicles.companion.routing import down, up

M = codec.mavlink_module()
SYSID, OURS = 3, 191


def sent(msg: Any, sender: tuple[int, int]) -> Any:
    (parsed,) = codec.make_mavlink(0, 0).parse_buffer(codec.pack(codec.make_mavlink(*sender), msg))
    return parsed


def heartbeat() -> Any:
    return M.MAVLink_heartbeat_message(1, 3, 0, 15, 4, 3)


def ack(target: tuple[int, int]) -> Any:
    return M.MAVLink_command_ack_message(192, 0, 0, 0, *target)


TICK = encoding.to_mavlink(
    Tick(step=1, mission_id=1, state_count=0, detection_count=0, threat_count=0)
)
SEEN = encoding.to_mavlink(
    TargetDetection(mission_id=0, step=0, vehicle_id=3, target_id=1, lat_deg=0, lon_deg=0)
)


@pytest.mark.parametrize(
    "msg,sender,passes",
    [
        (heartbeat(), (SYSID, 1), True),  # the autopilot's telemetry
        (ack((255, 190)), (SYSID, 1), True),  # its answer to the ground station
        (ack((SYSID, OURS)), (SYSID, 1), False),  # its answer to us
        (heartbeat(), (SYSID, OURS), False),  # our own packet, back through a router
        (SEEN, (SYSID, 100), False),  # a payload's: it goes up in our reports
    ],
)
def test_up(msg: Any, sender: tuple[int, int], passes: bool) -> None:
    assert up(sent(msg, sender), sysid=SYSID, component=OURS) is passes


@pytest.mark.parametrize(
    "msg,passes",
    [
        (ardupilot.gcs_heartbeat(), True),  # ArduPilot's GCS failsafe wants it
        (ardupilot.set_mode(SYSID, 15).to_message(), True),  # the set-up, for the autopilot
        (ardupilot.set_mode(4, 15).to_message(), False),  # another aircraft's
        (ardupilot.arm(SYSID, target_component=OURS).to_message(), False),  # ours
        (TICK, False),  # the planner's traffic
    ],
)
def test_down(msg: Any, passes: bool) -> None:
    assert down(sent(msg, (255, 190)), sysid=SYSID, component=OURS) is passes
