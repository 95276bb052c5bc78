"""Real time: the wall clock is the clock, for vehicles that cannot be stepped.

Each step lasts `step_s / speedup` seconds of wall time. At the start of its
period the ground station sends tick k with the relays of k-1; at the end it
records whatever came: a vehicle whose report of k is complete is recorded
from it, one whose report is late is recorded where it last reported (alive,
no new sightings, its assignment kept if it was flying one), and its late
messages are not waited for. Assignments go out as DO_REPOSITION with
acknowledgement and retry in the background, never holding up the clock.
Link faults and scenario failures are handled as in lockstep. A run in this
mode depends on the timing of the network and the vehicles; it is not meant
to equal `gcs simulate`.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Sequence
from dataclasses import replace

from gcs.cs import Assignment
from gcs.mission import StepReport, StepReports
from gcs.server.collect import StepCollector
from gcs.server.flight import Flight
from gcs.server.geo import cell_centre_e7
from gcs.server.lockstep import MAX_RESEND_S, Lockstep
from gcs.server.observe import StepObserver
from gcs.server.relay import first_tick, start_bundle, step_relays
from gcs.server.station import Station
from gcs.server.waiting import wait_event
from protocol import ardupilot
from protocol.messages import PrivateMessage
from protocol.states import AssignmentState

_log = logging.getLogger("gcs.server")


class Realtime(Lockstep):
    """The steps of a set-up `Flight` on the wall clock."""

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
        clock = station.clock
        period_s = station.config.period_s
        steps = f.plan.scenario.steps
        bundle: list[PrivateMessage] = start_bundle(
            f.start, f.priors, first_tick(f.plan.mission_id)
        )
        t0 = clock()
        try:
            for k in range(steps + 1):
                if k > 0:
                    await self._fail(k)
                collector = StepCollector(
                    mission_id=f.plan.mission_id, step=k, sysids=f.active_sysids()
                )
                f.collector = collector
                station.send_bundle(f.active_sysids(), bundle)
                await self._until(collector, t0 + (k + 1) * period_s, bundle)
                reports = self._on_time(collector)
                assignments = f.log.record_step(k, StepReports.of(reports))
                f.collector = None
                f.next_step = k + 1
                for r in reports:
                    f.last[r.uav] = r
                for observer in self.observers:
                    await observer.step_done(k, f)
                relays = step_relays(
                    mission_id=f.plan.mission_id,
                    step=k,
                    roster=f.roster,
                    reports=reports,
                    goal_cells=f.log.goal_cells(),
                    collected={s: r for s, r in collector.reports.items() if collector.complete(s)},
                )
                bundle = [*relays.messages, relays.next_tick(f.plan.mission_id)]
                for a in assignments:
                    self._send_assignment(a)
        finally:
            for task in self._background:
                task.cancel()

    async def _until(
        self, collector: StepCollector, deadline_s: float, bundle: list[PrivateMessage]
    ) -> None:
        """Wait for the end of the period, resending the tick to late vehicles within it.

        A vehicle that missed the tick or a relay would otherwise miss the step;
        the resends (as lockstep's, but within the period) make a lost datagram
        cost it only a delay. Every report in: the clock's pace is still kept.
        """
        f, station = self.flight, self.station
        clock = station.clock
        interval = min(station.config.tick_resend_s, station.config.period_s / 4)
        due = clock() + interval
        while pending := collector.pending(f.active_sysids()):
            now = clock()
            if now >= deadline_s:
                return
            if now >= due:
                station.send_bundle(pending, bundle)
                interval = min(interval * 2.0, MAX_RESEND_S)
                due = now + interval
            if await wait_event(f.changed, min(deadline_s, due) - now):
                f.changed.clear()
        # every report is in: still keep the clock's pace
        remaining = deadline_s - clock()
        if remaining > 0:
            await asyncio.sleep(remaining)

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

    def _send_assignment(self, a: Assignment) -> None:
        f = self.flight
        if not f.roster.is_active(a.uav_id):
            return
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
