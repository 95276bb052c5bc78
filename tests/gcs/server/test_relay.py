"""The relays of a step and the tick that counts them."""

from __future__ import annotations

import numpy as np

from gcs.mission import StepReport
from gcs.server.collect import VehicleReport
from gcs.server.relay import first_tick, step_relays
from gcs.server.roster import Roster
from protocol.messages import TargetDetection, ThreatDetection
from protocol.states import AssignmentState

MID = 9


def report(uav: int, alive: bool = True) -> StepReport:
    return StepReport(
        uav=uav,
        cell=(uav, 2 * uav),
        heading=uav % 8,
        alive=alive,
        field_magnitude=1.0,
        assignment_state=AssignmentState.NONE,
        move_tier=0,
    )


def seen(sysid: int, target_id: int) -> TargetDetection:
    return TargetDetection(
        mission_id=MID, step=3, vehicle_id=sysid, target_id=target_id, lat_deg=0.0, lon_deg=0.0
    )


def sensed(sysid: int, threat_id: int) -> ThreatDetection:
    return ThreatDetection(
        mission_id=MID,
        step=3,
        vehicle_id=sysid,
        threat_id=threat_id,
        lat_deg=0.0,
        lon_deg=0.0,
        radius_m=1.0,
    )


def test_every_uav_position_and_every_live_sighting_is_relayed_and_counted() -> None:
    roster = Roster(3, 11)
    collected = {
        11: VehicleReport(targets={7: seen(11, 7), 2: seen(11, 2)}),
        12: VehicleReport(targets={5: seen(12, 5)}, threats={1: sensed(12, 1)}),  # dead at 3
        13: VehicleReport(targets={7: seen(13, 7)}, threats={1: sensed(13, 1)}),
    }
    relays = step_relays(
        mission_id=MID,
        step=3,
        roster=roster,
        reports=[report(2), report(0), report(1, alive=False)],
        collected=collected,
        goal_cells=np.array([[-1, -1], [4, 5], [-1, -1]]),
    )
    (state,) = relays.states
    assert state.first_uav == 0 and state.goals == (None, (4, 5), None)
    assert (state.cells, state.headings, state.alive) == (
        ((0, 0), (1, 2), (2, 4)),
        (0, 1, 2),
        (True, False, True),
    )
    # one detection per target (the first in UAV order): the swarm needs the ids
    assert [(t.vehicle_id, t.target_id) for t in relays.targets] == [(11, 2), (11, 7)]
    assert [(t.vehicle_id, t.threat_id) for t in relays.threats] == [(13, 1)]
    tick = relays.next_tick(MID)
    assert (tick.step, tick.state_count, tick.detection_count, tick.threat_count) == (4, 1, 2, 1)
    assert relays.messages[-1] == relays.threats[-1]


def test_a_large_swarm_is_relayed_in_messages_of_24_uavs() -> None:
    n = 250
    relays = step_relays(
        mission_id=MID,
        step=0,
        roster=Roster(n, 1),
        reports=[report(u) for u in range(n)],
        collected={},
        goal_cells=np.full((n, 2), -1),
    )
    assert len(relays.states) == 11 == relays.next_tick(MID).state_count
    assert [s.first_uav for s in relays.states] == list(range(0, n, 24))
    assert [len(s.cells) for s in relays.states] == [24] * 10 + [10]
    assert relays.states[-1].cells[-1] == (249, 498)


def test_the_first_tick_counts_nothing() -> None:
    t = first_tick(MID)
    assert (t.step, t.state_count, t.detection_count, t.threat_count) == (0, 0, 0, 0)
