"""The vehicles of one process as one MAVLink endpoint: one parse, one knowledge, one step.

`vehicles run --count K` (and `vehicles spawn --per-process K`) flies K
vehicles in one process. Each is still its own MAVLink system (its own
system id, autopilot, parameters, telemetry, heartbeat), but they share the
socket, so the ground station sends a step's relays once to the process
(`gcs.server.station.Station.send_bundle` sends once per address), and they
share one `LockstepPlanner`: each private message of the ground station is
decoded once and handled once for all of them, their knowledge is one
`SwarmKnowledge` and their moves one `vehicles.step.onboard_step` call
(issue 14: per step the swarm's relay cost is O(N), and K vehicles cost one
share and one compiled call, not K). Their statuses of a step go out
together, twelve to an HLAPF_SQUADRON_STATUS (`MissionRun.squadron_status`),
each from the system id of the last vehicle it reports; a process of one
vehicle sends its HLAPF_PLANNER_STATUS, the smaller message.

Everything else is per vehicle: a message addressed to a system id goes to
that vehicle, a broadcast to each. Sans I/O, like `Vehicle`: messages and
times in, (system id, message) pairs out; the runner sends each from its
vehicle's system id.

`poll` polls only the vehicles that are due: each vehicle's `deadline_s` is
kept in a heap, updated whenever the vehicle is polled or handles a message,
so a process of K vehicles woken by each of a step's messages does O(due)
work, not O(K) (at N = 1,000 in squadrons of 50 the poll of every vehicle on
every wake was most of the swarm's CPU).
"""

from __future__ import annotations

import heapq
import time
from collections.abc import Callable, Iterable, Sequence

from protocol import encoding
from protocol.codec import MavlinkMessage
from protocol.geo import scenario_geo
from scenarios.load import scenario_hash
from vehicles.mavlink.lockstep import LockstepPlanner, Outgoing
from vehicles.mavlink.vehicle import AUTOPILOT_COMPONENT, Vehicle, VehicleConfig

Sent = tuple[int, MavlinkMessage]
"""A message to send and the system id of the vehicle it comes from."""


class Squadron:
    """Vehicles `configs` of one process (one scenario, consecutive or not system ids)."""

    def __init__(
        self,
        configs: Sequence[VehicleConfig],
        *,
        now_s: float,
        unix_clock: Callable[[], float] = time.time,
    ) -> None:
        if not configs:
            raise ValueError("a squadron needs at least one vehicle")
        scenario = configs[0].scenario
        if any(c.scenario is not scenario and c.scenario != scenario for c in configs):
            raise ValueError("the vehicles of one process fly one scenario")
        sysids = [c.sysid for c in configs]
        if len(set(sysids)) != len(sysids):
            raise ValueError(f"system ids repeat: {sysids}")
        self.lockstep = LockstepPlanner(
            scenario=scenario,
            geo=scenario_geo(scenario),
            sysids=sysids,
            scenario_digest=bytes.fromhex(scenario_hash(scenario)),
            uav_of={c.sysid: c.uav for c in configs},
            squadron_status=len(configs) > 1,  # one vehicle: its own status, as a companion's
        )
        """The one lockstep planner of the process."""
        self.vehicles: dict[int, Vehicle] = {
            c.sysid: Vehicle(c, now_s=now_s, unix_clock=unix_clock, lockstep=self.lockstep)
            for c in sorted(configs, key=lambda c: c.sysid)
        }
        """The vehicles by system id."""
        self.bad_private_messages = 0
        """Private messages whose values our types refuse (ignored)."""
        self._planner = not configs[0].autopilot_only
        self._deadline: dict[int, float | None] = {}
        """Each vehicle's `deadline_s` when it was last touched."""
        self._due: list[tuple[float, int]] = []
        """(deadline, system id) heap; an entry that is not `_deadline`'s is stale."""
        self._reschedule(self.vehicles)

    @property
    def sysids(self) -> list[int]:
        """The vehicles' system ids, ascending."""
        return list(self.vehicles)

    @property
    def in_mission(self) -> bool:
        """Some vehicle flies a lockstep mission (its ground station may not change)."""
        return self.lockstep.active

    @property
    def deadline_s(self) -> float | None:
        """When `poll` next has work (wall time)."""
        due = self._due
        while due and self._deadline.get(due[0][1]) != due[0][0]:
            heapq.heappop(due)
        return due[0][0] if due else None

    def poll(self, now_s: float) -> list[Sent]:
        """Everything due by ``now_s`` of the vehicles that are due, in system-id order."""
        due = self._due
        ready: set[int] = set()
        while due and due[0][0] <= now_s:
            deadline, sysid = heapq.heappop(due)
            if self._deadline.get(sysid) == deadline:
                del self._deadline[sysid]  # its entry is gone: `_reschedule` pushes the next
                ready.add(sysid)
        out: list[Sent] = []
        for sysid in sorted(ready):
            out.extend((sysid, m) for m in self.vehicles[sysid].poll(now_s))
        self._reschedule(ready)
        return out

    def _reschedule(self, sysids: Iterable[int]) -> None:
        """Vehicles `sysids` were touched: their deadlines again (an unchanged one keeps its
        heap entry)."""
        for sysid in sysids:
            deadline = self.vehicles[sysid].deadline_s
            if sysid in self._deadline and self._deadline[sysid] == deadline:
                continue
            self._deadline[sysid] = deadline
            if deadline is not None:
                heapq.heappush(self._due, (deadline, sysid))

    def receive(self, msg: MavlinkMessage, now_s: float) -> list[Sent]:
        """The answers to one message: once for the swarm's messages, else per vehicle."""
        if msg.get_msgId() in encoding.PRIVATE_MESSAGE_IDS:
            return self._private(msg, now_s)
        target = getattr(msg, "target_system", 0)
        if target:
            vehicle = self.vehicles.get(target)
            if vehicle is None:
                return []
            answers = [(target, m) for m in vehicle.receive(msg, now_s)]
            self._reschedule((target,))
            return answers
        out: list[Sent] = []
        for sysid, vehicle in self.vehicles.items():
            out.extend((sysid, m) for m in vehicle.receive(msg, now_s))
        self._reschedule(self.vehicles)
        return out

    def _private(self, msg: MavlinkMessage, now_s: float) -> list[Sent]:
        if not self._planner:
            return []  # autopilots without our planner do not know these messages
        if msg.get_srcComponent() == AUTOPILOT_COMPONENT and msg.get_srcSystem() in self.vehicles:
            return []  # our own packet coming back through a router
        try:
            typed = encoding.from_mavlink(msg)
        except ValueError:
            self.bad_private_messages += 1  # a newer peer's values, say: counted, ignored
            return []
        if typed is None:
            return []
        before = self.lockstep.run
        mark = (before, None if before is None else before.last_step)  # every vehicle's
        said = self.lockstep.receive(typed, msg.get_srcSystem())
        answers: dict[int, list[Outgoing]] = {}
        for sysid, answer in said:
            answers.setdefault(sysid, []).append(answer)
        run = self.lockstep.run
        moved = run is not before or (run is not None and run.last_step != mark[1])
        # A relay that neither starts a mission nor ends a step changes no aircraft: only
        # the vehicles it answers for are followed up (the rest at their next poll), so a
        # step's N relays cost O(N), not O(N x vehicles here).
        out: list[Sent] = []
        touched = self.vehicles if moved else [s for s in self.vehicles if s in answers]
        for sysid in touched:
            vehicle = self.vehicles[sysid]
            vehicle.advance(now_s)
            sent = vehicle.after_lockstep(mark, answers.get(sysid, ())) + vehicle.events()
            out.extend((sysid, m) for m in sent)
        self._reschedule(touched)
        return out
