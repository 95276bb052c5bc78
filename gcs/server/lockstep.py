"""Lockstep: the ground station is the clock (docs/lockstep.md, One step).

For k = 0..steps: command the scenario failures of k, tick k (with the relays
of k-1, or for k = 0 the announcement and priors), collect every live
vehicle's report, resending relays and tick to those that are late, record
the step in `MissionLog` (the same code as `gcs simulate`), then relay the
positions and detections of k and send the cloud server's assignments as
DO_REPOSITION, each acknowledged, before the next tick. Nothing waits on the
wall clock except resends, the link timeout and the report timeout, so the
run is the simulator's run for the same scenario and seed, whatever the
network's timing.

The report timeout (`ServeConfig.report_timeout_s`) bounds every wait on one
vehicle: a vehicle that heartbeats but has not completed its report of a step,
or acknowledged its assignment, that long after it was asked (or ten times the
recent step time, if longer: `gcs.server.resend`) is out of the mission as
lost (the paper's UAV failure), so no vehicle can hang the mission.
A complete report passes `gcs.server.validate` before it is recorded.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable, Sequence

from gcs.cs import Assignment
from gcs.mission import StepReport, StepReports
from gcs.server import rejoin
from gcs.server.checkpoint import Journal, Restored, StepLine
from gcs.server.collect import StepCollector, to_step_report
from gcs.server.flight import Flight
from gcs.server.geo import cell_centre_e7
from gcs.server.observe import StepObserver
from gcs.server.relay import Relays, first_tick, start_bundle, step_relays
from gcs.server.resend import ResendPacer
from gcs.server.roster import DropReason, key_name
from gcs.server.station import Station
from gcs.server.waiting import wait_event
from protocol import ardupilot, codec
from protocol.command import CommandLong, CommandOutcome, CommandRequest
from protocol.messages import PrivateMessage
from scenarios.failures import failure_schedule

_log = logging.getLogger("gcs.server")


class Lockstep:
    """Runs the steps of a set-up `Flight` over a `Station`."""

    def __init__(
        self,
        station: Station,
        flight: Flight,
        observers: Sequence[StepObserver] = (),
        *,
        journal: Journal | None = None,
        resume: Restored | None = None,
    ) -> None:
        self.station = station
        self.flight = flight
        self.observers = list(observers)
        self.journal = journal
        """Where each step's checkpoint goes before its tick (None: no checkpoints)."""
        self.resume = resume
        """Continue a checkpointed mission at its tick (None: fly from step 0)."""
        self.facts: Callable[[], tuple[dict[str, int], float]] = lambda: ({}, 0.0)
        """The ground station's refusals so far and the wall time of the steps, for the
        checkpoint (`gcs.server.serve` sets it)."""
        self.on_checkpoint: Callable[[int], None] | None = None
        """Called after each checkpoint with its tick (the partial records)."""
        plan = flight.plan
        self.failures = failure_schedule(plan.scenario, plan.seed)
        """Step -> UAVs that fail then (the simulator's draw from the seed)."""
        self.pacer = ResendPacer(base_s=station.config.tick_resend_s)
        """When a late vehicle gets the step again; counts the resends."""
        if resume is not None:
            self.pacer.bundles = resume.line.resends
            self.pacer.recent_s.extend(resume.line.recent_s)
        self.outages = flight.outages
        """The scenario's outages: who is out, and back, from which step."""

    async def run(self) -> None:
        """Fly every step; returns when step `steps` is recorded."""
        f = self.flight
        steps = f.plan.scenario.steps
        tick = first_tick(f.plan.mission_id)
        first: list[PrivateMessage] = [*f.priors, tick]
        resend = start_bundle(f.start, f.priors, tick)
        start = 0
        reports: list[StepReport] = []
        assignments: list[Assignment] = []
        relays: Relays | None = None
        if self.resume is not None:  # the bundle of the tick resumed, relays and all
            start, relays = self.resume.step, self.resume.relays
            if relays is not None:
                resend = [*relays.messages, relays.next_tick(f.plan.mission_id)]
            first = resend
            for key, bundle in f.rejoin_bundles.items():
                self.station.send_bundle([key], bundle)
        for k in range(start, steps + 1):
            if k > start or self.resume is None:
                if k > 0:
                    await self._fail(k)
                    rejoin.start_outages(f, k, self.outages)
                self._checkpoint(k, reports, assignments, relays)
            collector = StepCollector(
                mission_id=f.plan.mission_id, step=k, sysids=f.active_sysids()
            )
            f.collector = collector
            await self._collect(collector, first, resend)
            reports = self._reports(collector)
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
            admitted = rejoin.admit(self.station, f, k + 1, self.outages)
            relays = step_relays(
                mission_id=f.plan.mission_id,
                step=k,
                roster=f.roster,
                reports=reports,
                goal_cells=f.log.goal_cells(),
                collected=collector.reports,
            )
            relays = rejoin.relay_step(self.station, f, relays, admitted)
            tick = relays.next_tick(f.plan.mission_id)
            resend = [*relays.messages, tick]
            if assignments:
                self.station.send_bundle(f.active_sysids(), relays.messages)
                await self._assign(assignments, relays)
                first = [tick]
            else:
                first = resend

    def _checkpoint(
        self,
        k: int,
        reports: list[StepReport],
        assignments: list[Assignment],
        relays: Relays | None,
    ) -> None:
        """Tick `k` is about to go out: its checkpoint first (`gcs.server.checkpoint`)."""
        if self.journal is None:
            return
        f = self.flight
        out, past, sealed = f.roster.exits()
        refused, mission_s = self.facts()
        self.journal.ticking(
            StepLine(
                tick=k,
                reports=tuple(reports),
                assignments=tuple(assignments),
                relays=() if relays is None else tuple(relays.messages),
                out=tuple(out),
                past=tuple(past),
                sealed=tuple(sealed),
                rejoining=tuple(f.rejoin_bundles),
                refused_reports=dict(f.check.counts),
                refused=refused,
                resends=self.pacer.bundles,
                recent_s=tuple(self.pacer.recent_s),
                mission_s=mission_s,
            )
        )
        if self.on_checkpoint is not None:
            self.on_checkpoint(k)

    async def _collect(
        self,
        collector: StepCollector,
        first: list[PrivateMessage],
        resend: list[PrivateMessage],
    ) -> None:
        """Tick and wait for every active vehicle's complete report, resending to late ones."""
        station, f = self.station, self.flight
        clock = station.clock
        station.send_bundle(f.active_sysids(), first)
        pacer = self.pacer
        interval = pacer.first_s()
        timeout_s = pacer.report_timeout_s(station.config.report_timeout_s)
        ticked = clock()
        give_up = ticked + timeout_s
        due = ticked + interval
        while True:
            pending = collector.waiting(f.is_active_key)
            if not pending:
                pacer.step_took(clock() - ticked)
                return
            if clock() >= give_up:
                for sysid in pending:
                    f.faulty(
                        sysid,
                        f"no complete report of step {collector.step} within {timeout_s:g} s",
                        reason=DropReason.LOST,
                    )
                continue
            remaining = min(due, give_up) - clock()
            if remaining > 0:
                await wait_event(f.changed, remaining)
                f.changed.clear()
                continue
            rejoin.resend(station, f, pending, resend)
            pacer.resent(len(pending))
            interval = pacer.next_s(interval)
            due = clock() + interval

    def _reports(self, collector: StepCollector) -> list[StepReport]:
        """One report per UAV for `MissionLog`: every one is complete or out of the mission."""
        out = []
        for u in range(self.flight.roster.uav_count):
            report = self._report_of(u, collector)
            assert report is not None, f"UAV {u}: step {collector.step} recorded before its report"
            out.append(report)
        return out

    def _report_of(self, uav: int, collector: StepCollector) -> StepReport | None:
        """UAV `uav`'s report of the collected step; None while it is incomplete.

        A UAV out of the mission is reported not alive at its last cell. A
        vehicle that reports itself not alive is recorded so and leaves the
        mission, like a commanded failure.
        """
        f = self.flight
        dropout = f.roster.dropout(uav)
        if dropout is not None and dropout.step <= collector.step:
            return f.out_report(uav)
        sysid = f.roster.sysid(uav)
        if not collector.complete(sysid):
            return None
        collected = collector.reports[sysid]
        assert collected.status is not None
        refused = f.check.report(collected.status, collected.targets.values())
        if refused is not None:
            f.drop(uav, collector.step, DropReason.REFUSED, f"report refused ({refused})")
            return f.out_report(uav)
        report = to_step_report(f.geo, uav, collected)
        if not report.alive:
            f.drop(uav, collector.step, DropReason.FAILURE)
        return report

    async def _fail(self, step: int) -> None:
        """Scenario failures of `step`: out of the mission, and told to terminate."""
        f = self.flight
        failing = [u for u in self.failures.get(step, []) if f.drop(u, step, DropReason.FAILURE)]
        m = codec.mavlink_module()
        requests = [
            CommandLong(
                target_system=f.roster.sysid(u),
                target_component=ardupilot.AUTOPILOT_COMPONENT,
                command=m.MAV_CMD_DO_FLIGHTTERMINATION,
                param1=1.0,
            )
            for u in failing
        ]
        # Out of the mission already; the acknowledgement only tells the operator.
        for done in await asyncio.gather(*(self.station.commander.run(r) for r in requests)):
            if done is not None and not done.outcome.accepted:
                _log.warning(
                    "%s answered MAV_CMD_DO_FLIGHTTERMINATION with %s",
                    key_name(done.request.target_system),
                    done.outcome.name,
                )

    async def _assign(self, assignments: list[Assignment], relays: Relays) -> None:
        """DO_REPOSITION to each newly assigned vehicle, until it acknowledges or is lost."""
        f = self.flight
        alt_m = f.plan.scenario.uavs.altitude_m

        async def one(a: Assignment) -> None:
            lat_e7, lon_e7 = cell_centre_e7(f.geo, a.centre_cell)
            sysid = f.roster.sysid(a.uav_id)
            request = ardupilot.do_reposition(
                sysid,
                lat_e7=lat_e7,
                lon_e7=lon_e7,
                alt_m=alt_m,
                target_component=self.station.planner_component(sysid),
            )
            await self._until_accepted(a.uav_id, request, relays.step + 1)

        await asyncio.gather(*(one(a) for a in assignments if f.roster.is_active(a.uav_id)))

    async def _until_accepted(self, uav: int, request: CommandRequest, next_step: int) -> None:
        """Resubmit while the vehicle is up and silent, up to the report timeout; a refusal
        takes it out of the mission."""
        f = self.flight
        clock = self.station.clock
        timeout_s = self.pacer.report_timeout_s(self.station.config.report_timeout_s)
        give_up = clock() + timeout_s
        while f.roster.is_active(uav):
            done = await self.station.commander.run(request)
            if done is None or done.outcome.accepted:
                return
            if done.outcome is CommandOutcome.TIMED_OUT and clock() >= give_up:
                f.drop(
                    uav,
                    next_step,
                    DropReason.LOST,
                    f"no acknowledgement of DO_REPOSITION within {timeout_s:g} s",
                )
                return
            if done.outcome is CommandOutcome.TIMED_OUT:
                _log.warning(
                    "%s: no acknowledgement of DO_REPOSITION after %d attempts; trying again",
                    key_name(request.target_system),
                    done.attempts,
                )
                continue
            _log.error(
                "%s refused DO_REPOSITION (%s): it cannot follow the cloud server",
                key_name(request.target_system),
                done.outcome.name,
            )
            f.drop(
                uav,
                next_step,
                DropReason.REFUSED,
                f"answered DO_REPOSITION with {done.outcome.name}",
            )
            return
