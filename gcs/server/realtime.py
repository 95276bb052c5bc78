"""Real time: the aircraft's clocks are the clock, for vehicles that cannot be stepped.

Each step lasts `step_s` of mission time, which is the autopilots' own time
(`gcs.server.pace`: their time_boot_ms; for a vehicle that stamps none, the
wall clock times `speedup`), so a SITL that runs slower than asked still
gets its `dt_s` per step. At the start of its period the ground station sends
tick k with the relays of k-1; at the end it records whatever came: a vehicle
whose report of k is complete is recorded from it, one whose report is late
is recorded where it last reported (alive, no new sightings, its assignment
kept if it was flying one), and its late messages are not waited for.

The order is lockstep's: the relays of k, then the cloud server's assignments
of k as DO_REPOSITION, each acknowledged, and only then tick k+1, so that
every vehicle applies an assignment from step k+1 as in `gcs simulate`. An
acknowledgement that has not come within `ASSIGN_WAIT_FRACTION` of a period
no longer holds the clock: the tick goes, the command is retried in the
background, and the vehicle applies it late (logged). So a real-time run
equals the lockstep run whenever the vehicles keep up; link faults and
scenario failures are handled as in lockstep.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Sequence
from dataclasses import replace

from gcs.cs import Assignment
from gcs.mission import StepReport, StepReports
from gcs.server import rejoin
from gcs.server.collect import StepCollector
from gcs.server.flight import Flight
from gcs.server.geo import cell_centre_e7
from gcs.server.lockstep import Lockstep
from gcs.server.observe import StepObserver
from gcs.server.relay import first_tick, start_bundle, step_relays
from gcs.server.resend import MAX_RESEND_S
from gcs.server.station import Station
from gcs.server.waiting import wait_event
from protocol import ardupilot
from protocol.messages import PrivateMessage
from protocol.states import AssignmentState

_log = logging.getLogger("gcs.server")

ASSIGN_WAIT_FRACTION = 0.5
"""The longest an unacknowledged assignment holds the next tick, as a fraction of a period."""
MAX_NAP_S = 0.05
"""Waiting on the autopilots' clocks, look again at least this often (wall seconds)."""


class Realtime(Lockstep):
    """The steps of a set-up `Flight` on the autopilots' clocks (or the wall clock)."""

    def __init__(
        self, station: Station, flight: Flight, observers: Sequence[StepObserver] = ()
    ) -> None:
        super().__init__(station, flight, observers)
        self._background: set[asyncio.Task[None]] = set()
        self.late: dict[int, int] = {}
        """UAV -> how many steps were recorded without its report."""

    async def run(self) -> None:
        """Fly every step on the clock; returns when step `steps` is recorded."""
        f, station = self.flight, self.station
        steps = f.plan.scenario.steps
        bundle: list[PrivateMessage] = start_bundle(
            f.start, f.priors, first_tick(f.plan.mission_id)
        )
        station.clocks.start(station.clock())
        try:
            for k in range(steps + 1):
                if k > 0:
                    await self._fail(k)
                    rejoin.start_outages(f, k, self.outages)
                collector = StepCollector(
                    mission_id=f.plan.mission_id, step=k, sysids=f.active_sysids()
                )
                f.collector = collector
                station.send_bundle(f.active_sysids(), bundle)
                await self._until(collector, (k + 1) * station.config.step_s, bundle)
                reports = self._on_time(collector)
                assignments = f.log.record_step(k, StepReports.of(reports))
                f.collector = None
                f.rejoin_bundles.clear()
                f.next_step = k + 1
                for r in reports:
                    f.last[r.uav] = r
                for observer in self.observers:
                    await observer.step_done(k, f)
                if k == steps:
                    break
                admitted = rejoin.admit(station, f, k + 1, self.outages)
                relays = step_relays(
                    mission_id=f.plan.mission_id,
                    step=k,
                    roster=f.roster,
                    reports=reports,
                    goal_cells=f.log.goal_cells(),
                    collected={s: r for s, r in collector.reports.items() if collector.complete(s)},
                )
                relays = rejoin.relay_step(station, f, relays, admitted)
                bundle = [*relays.messages, relays.next_tick(f.plan.mission_id)]
                if assignments:
                    station.send_bundle(f.active_sysids(), relays.messages)
                    await self._assign_before_tick(assignments, k + 1)
        finally:
            for task in self._background:
                task.cancel()

    def mission_s(self) -> float:
        """Mission time since the first tick, by the active autopilots' clocks."""
        station = self.station
        return station.clocks.elapsed_s(self.flight.active_sysids(), station.clock())

    async def _assign_before_tick(self, assignments: Sequence[Assignment], step: int) -> None:
        """Send the assignments and wait (bounded) for their acknowledgements.

        What is not acknowledged in time goes on in the background; the
        vehicle then applies it from a later step than `step` (said once).
        """
        tasks = [t for a in assignments if (t := self._send_assignment(a)) is not None]
        if not tasks:
            return
        wait_s = ASSIGN_WAIT_FRACTION * self.station.config.period_s
        _, pending = await asyncio.wait(tasks, timeout=wait_s)
        if pending:
            _log.warning(
                "%d assignment(s) not acknowledged within %.2f s: tick %d goes without "
                "them, so they apply from a later step than in lockstep",
                len(pending),
                wait_s,
                step,
            )

    async def _until(
        self, collector: StepCollector, deadline_s: float, bundle: list[PrivateMessage]
    ) -> None:
        """Wait until mission time `deadline_s`, resending the tick to late vehicles meanwhile.

        A vehicle that missed the tick or a relay would otherwise miss the step;
        the resends (as lockstep's, but within the period) make a lost datagram
        cost it only a delay. Every report in: the clock's pace is still kept.
        """
        f, station = self.flight, self.station
        clock = station.clock
        interval = min(station.config.tick_resend_s, station.config.period_s / 4)
        due = clock() + interval
        while (left_s := self._wall_left_s(deadline_s)) > 0:
            pending = collector.waiting(f.is_active_key)
            now = clock()
            if pending and now >= due:
                rejoin.resend(station, f, pending, bundle)
                self.pacer.resent(len(pending))
                interval = min(interval * 2.0, MAX_RESEND_S)
                due = now + interval
            nap_s = min(left_s, MAX_NAP_S)
            if pending:
                nap_s = min(nap_s, max(0.0, due - now))
                if await wait_event(f.changed, nap_s):
                    f.changed.clear()
            else:
                await asyncio.sleep(nap_s)

    def _wall_left_s(self, deadline_s: float) -> float:
        """Wall seconds until mission time `deadline_s`, at the configured speed-up."""
        return (deadline_s - self.mission_s()) / self.station.config.speedup

    def _on_time(self, collector: StepCollector) -> list[StepReport]:
        """Reports for `MissionLog`: complete ones, else each UAV where it last reported."""
        f = self.flight
        out = []
        for u in range(f.roster.uav_count):
            report = self._report_of(u, collector)
            if report is None:
                self.late[u] = self.late.get(u, 0) + 1
                last = f.last[u]
                held = last.assignment_state is AssignmentState.ACTIVE
                report = replace(
                    last,
                    assignment_state=AssignmentState.ACTIVE if held else AssignmentState.NONE,
                    targets=(),
                    threats=(),
                )
            out.append(report)
        return out

    def _send_assignment(self, a: Assignment) -> asyncio.Task[None] | None:
        """DO_REPOSITION to the assigned vehicle, acknowledged or retried in the background."""
        f = self.flight
        if not f.roster.is_active(a.uav_id):
            return None
        lat_e7, lon_e7 = cell_centre_e7(f.geo, a.centre_cell)
        sysid = f.roster.sysid(a.uav_id)
        request = ardupilot.do_reposition(
            sysid,
            lat_e7=lat_e7,
            lon_e7=lon_e7,
            alt_m=f.plan.scenario.uavs.altitude_m,
            target_component=self.station.planner_component(sysid),
        )
        task = asyncio.create_task(self._until_accepted(a.uav_id, request, a.step + 1))
        self._background.add(task)
        task.add_done_callback(self._background.discard)
        return task
