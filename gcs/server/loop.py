"""The ground-station loop: every step of a mission, one loop for both clocks.

For k = 0..steps: command the scenario failures of k, checkpoint, tick k (with
the relays of k-1, or for k = 0 the announcement and priors), collect the
live vehicles' reports, resending relays and tick to those that are late,
record the step in `MissionLog` (the same code as `gcs simulate`), then relay
the positions and detections of k and send the cloud server's assignments as
DO_REPOSITION (`send_assignment`), then the next tick (docs/lockstep.md, One
step).

What differs between the two clocks is only how long the loop waits, where
it waits: `StepLoop` is written once and a `WaitPolicy` answers the waits, as
httpx writes an authentication flow once (`Auth.auth_flow`, a generator) and
its sync and async clients only drive it.

- `EveryReport` is lockstep, the ground station is the clock: every live
  vehicle's report, every acknowledgement. Nothing waits on the wall clock
  but resends, the link timeout and the report timeout, so the run is the
  simulator's run for the same scenario and seed, whatever the network's
  timing. The tick after a step's assignments goes at once, in one datagram
  with the relays and the commands: a vehicle decides with the relays' goals,
  its own included, so the acknowledgements are awaited only before the next
  step's relays. The report timeout (`ServeConfig.report_timeout_s`) bounds every
  wait on one vehicle: a vehicle that heartbeats but has not completed its
  report of a step, or acknowledged its assignment, that long after it was
  asked (or ten times the recent step time, if longer: `gcs.server.resend`)
  is out of the mission as lost (the paper's UAV failure), so no vehicle can
  hang the mission.
- `UntilDeadline` is real time, the aircraft's clocks are the clock, for
  vehicles that cannot be stepped: each step lasts `step_s` of mission time,
  the autopilots' own (`gcs.server.pace`: their time_boot_ms; for a vehicle
  that stamps none, the wall clock times `speedup`), so a SITL that runs
  slower than asked still gets its `dt_s` per step. At the end of its period
  the step records whatever came: a vehicle whose report is late is recorded
  where it last reported (alive, no new sightings, its assignment kept if it
  was flying one), and its late messages are not waited for. The
  assignments are acknowledged before the next tick (a vehicle in real time
  decides with its assignment as it came), but an
  acknowledgement that has not come within `ASSIGN_WAIT_FRACTION` of a period
  no longer holds the clock: the tick goes, the command is retried in the
  background, and the vehicle applies it late (logged). So a real-time run
  equals the lockstep run whenever the vehicles keep up.

Link faults, scenario failures, outages and rejoins are the same in both. A
complete report passes `gcs.server.validate` before it is recorded. Only
lockstep checkpoints (`gcs.server.checkpoint`) and resumes.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable, Sequence
from typing import Protocol

from gcs.cs import Assignment
from gcs.mission import StepReport, StepReports, late_report
from gcs.server import rejoin
from gcs.server.checkpoint import Journal, Restored, StepLine
from gcs.server.collect import StepCollector, to_step_report
from gcs.server.commands import wait_event
from gcs.server.flight import Flight
from gcs.server.relay import Relays, first_tick, start_bundle, step_relays
from gcs.server.resend import MAX_RESEND_S, ResendPacer
from gcs.server.roster import DropReason, key_name
from gcs.server.station import Station
from protocol import ardupilot, codec
from protocol.command import CommandLong, CommandOutcome, CommandRequest
from protocol.messages import PrivateMessage
from scenarios.failures import failure_schedule

_log = logging.getLogger("gcs.server")

ASSIGN_WAIT_FRACTION = 0.5
"""Real time: the longest an unacknowledged assignment holds the next tick, as a fraction of
a period."""
MAX_NAP_S = 0.05
"""Real time: waiting on the autopilots' clocks, look again at least this often (wall
seconds)."""


class StepObserver(Protocol):
    """Who watches the steps go by: the live status line, MQTT, the web map, the tests' fault
    injectors. Called after each step is recorded, before the relays and the next tick go
    out."""

    async def step_done(self, step: int, flight: Flight) -> None:
        """Step `step` is in `flight.log`; the next tick waits until this returns."""


class WaitPolicy(Protocol):
    """How long `StepLoop` waits where it waits: `EveryReport` (lockstep) or `UntilDeadline`
    (real time)."""

    full_ticks: bool
    """Every tick goes out with its whole bundle (step 0: the announcement too; later steps:
    the relays again after the assignments); False: after the assignments, the tick alone, and
    at step 0 the priors and the tick. Resends always carry the whole bundle."""

    tick_with_assignments: bool
    """The tick after a step's assignments goes without waiting for their acknowledgements, in
    one datagram with the relays and the commands (`Station.cork`); False: `assigned` waits."""

    def start(self, loop: StepLoop) -> None:
        """The first tick is about to go out."""

    async def collect(
        self, loop: StepLoop, collector: StepCollector, resend: list[PrivateMessage]
    ) -> None:
        """The tick of `collector.step` went out: wait for the reports, resending `resend` to
        the vehicles that are late."""

    def late(self, loop: StepLoop, uav: int, step: int) -> StepReport:
        """What is recorded for UAV `uav`, in the mission, whose report of `step` is not
        complete when the wait ended."""

    async def assigned(self, loop: StepLoop, sent: list[asyncio.Task[None]], step: int) -> None:
        """The assignments `sent` are on their way (`send_assignment`); tick `step` goes when
        this returns."""


class StepLoop:
    """Runs the steps of a set-up `Flight` over a `Station`, waiting as `policy` says."""

    def __init__(
        self,
        station: Station,
        flight: Flight,
        policy: WaitPolicy,
        observers: Sequence[StepObserver] = (),
        *,
        journal: Journal | None = None,
        resume: Restored | None = None,
    ) -> None:
        self.station = station
        self.flight = flight
        self.policy = policy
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
        self.late: dict[int, int] = {}
        """UAV -> how many steps were recorded without its report (real time only)."""
        self._background: set[asyncio.Task[None]] = set()
        self.unacknowledged: list[asyncio.Task[None]] = []
        """Lockstep: the assignments that went out with the last tick, awaited before the next
        step's relays (`EveryReport.assigned`)."""

    async def run(self) -> None:
        """Fly every step; returns when step `steps` is recorded."""
        f, station, policy = self.flight, self.station, self.policy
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
                station.send_bundle([key], bundle)
        policy.start(self)
        try:
            for k in range(start, steps + 1):
                if k > start or self.resume is None:
                    if k > 0:
                        if self.failures.get(k):
                            station.uncork()  # the terminations wait on their answers
                        await self._fail(k)
                        rejoin.start_outages(f, k, self.outages)
                    self._checkpoint(k, reports, assignments, relays)
                collector = StepCollector(
                    mission_id=f.plan.mission_id, step=k, sysids=f.active_sysids()
                )
                f.collector = collector
                station.send_bundle(f.active_sysids(), resend if policy.full_ticks else first)
                station.uncork()
                await policy.collect(self, collector, resend)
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
                await self._acknowledged()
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
                tick = relays.next_tick(f.plan.mission_id)
                resend = [*relays.messages, tick]
                if assignments:
                    if policy.tick_with_assignments:
                        station.cork()  # relays, commands and the tick: one datagram
                    station.send_bundle(f.active_sysids(), relays.messages)
                    sent = [t for a in assignments if (t := self.send_assignment(a)) is not None]
                    if sent:
                        await policy.assigned(self, sent, k + 1)
                    first = [tick]
                else:
                    first = resend
        finally:
            station.uncork()
            for task in self._background:
                task.cancel()

    async def _acknowledged(self) -> None:
        """Every assignment that went out with the last tick acknowledged, or its vehicle out of
        the mission (lockstep: they come while the vehicles fly that step)."""
        sent, self.unacknowledged = self.unacknowledged, []
        if sent:
            await asyncio.gather(*sent)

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
        if self.journal.resumable:
            self._write_line(k, reports, assignments, relays)
        if self.on_checkpoint is not None:
            self.on_checkpoint(k)

    def _write_line(
        self,
        k: int,
        reports: list[StepReport],
        assignments: list[Assignment],
        relays: Relays | None,
    ) -> None:
        """Step `k`'s line of the journal: what a resume at tick `k` needs."""
        assert self.journal is not None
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

    def _reports(self, collector: StepCollector) -> list[StepReport]:
        """One report per UAV for `MissionLog`: complete, out of the mission, or (real time)
        late as the policy records it."""
        out = []
        for u in range(self.flight.roster.uav_count):
            report = self._report_of(u, collector)
            if report is None:
                report = self.policy.late(self, u, collector.step)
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

    def send_assignment(self, a: Assignment) -> asyncio.Task[None] | None:
        """DO_REPOSITION to the centre of `a`'s cell, as a task that ends when the vehicle
        acknowledges it or leaves the mission; None if it is out already.

        The task runs on after the loop stops waiting for it (real time: the
        background retry) until the loop ends.
        """
        f = self.flight
        if not f.roster.is_active(a.uav_id):
            return None
        lat_e7, lon_e7 = f.geo.cell_to_e7(*a.centre_cell)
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

    async def _until_accepted(self, uav: int, request: CommandRequest, next_step: int) -> None:
        """Resubmit while the vehicle is up and silent, up to the report timeout; a refusal
        takes it out of the mission, from `next_step` or the first step not recorded yet."""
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
                    max(next_step, f.next_step),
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
                max(next_step, f.next_step),
                DropReason.REFUSED,
                f"answered DO_REPOSITION with {done.outcome.name}",
            )
            return


class EveryReport:
    """Lockstep: wait for every live vehicle's complete report and every acknowledgement."""

    full_ticks = False
    tick_with_assignments = True

    def start(self, loop: StepLoop) -> None:
        """Nothing to start: the ground station is the clock."""

    async def collect(
        self, loop: StepLoop, collector: StepCollector, resend: list[PrivateMessage]
    ) -> None:
        """Every active vehicle's complete report, resending to late ones (`ResendPacer`);
        one still incomplete after the report timeout is lost."""
        station, f, pacer = loop.station, loop.flight, loop.pacer
        clock = station.clock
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

    def late(self, loop: StepLoop, uav: int, step: int) -> StepReport:
        """Never: `collect` returns once every vehicle in the mission has reported."""
        raise AssertionError(f"UAV {uav}: step {step} recorded before its report")

    async def assigned(self, loop: StepLoop, sent: list[asyncio.Task[None]], step: int) -> None:
        """The commands out, then at once the tick: a vehicle in lockstep decides with the goals
        of the relays, its own included (the simulator's call), so the tick need not wait for
        the acknowledgements; they are awaited before the relays of `step` go out
        (`StepLoop.unacknowledged`), each acknowledged or its vehicle out of the mission."""
        await asyncio.sleep(0)  # each command's first send, before the tick
        loop.unacknowledged.extend(sent)


class UntilDeadline:
    """Real time: wait until the step's deadline on the autopilots' clocks (or the wall clock
    times the speed-up), and at most `ASSIGN_WAIT_FRACTION` of a period for the
    acknowledgements."""

    full_ticks = True
    tick_with_assignments = False

    def start(self, loop: StepLoop) -> None:
        """Mission time starts at the first tick (`gcs.server.pace.AutopilotClocks`)."""
        loop.station.clocks.start(loop.station.clock())

    async def collect(
        self, loop: StepLoop, collector: StepCollector, resend: list[PrivateMessage]
    ) -> None:
        """Wait until mission time (step + 1) * step_s, resending the tick to late vehicles
        meanwhile.

        A vehicle that missed the tick or a relay would otherwise miss the step;
        the resends (as lockstep's, but within the period) make a lost datagram
        cost it only a delay. Every report in: the clock's pace is still kept.
        """
        f, station = loop.flight, loop.station
        clock = station.clock
        deadline_s = (collector.step + 1) * station.config.step_s
        interval = min(station.config.tick_resend_s, station.config.period_s / 4)
        due = clock() + interval
        while (left_s := self._wall_left_s(loop, deadline_s)) > 0:
            pending = collector.waiting(f.is_active_key)
            now = clock()
            if pending and now >= due:
                rejoin.resend(station, f, pending, resend)
                loop.pacer.resent(len(pending))
                interval = min(interval * 2.0, MAX_RESEND_S)
                due = now + interval
            nap_s = min(left_s, MAX_NAP_S)
            if pending:
                nap_s = min(nap_s, max(0.0, due - now))
                if await wait_event(f.changed, nap_s):
                    f.changed.clear()
            else:
                await asyncio.sleep(nap_s)

    @staticmethod
    def _wall_left_s(loop: StepLoop, deadline_s: float) -> float:
        """Wall seconds until mission time `deadline_s`, at the configured speed-up: mission
        time is the active autopilots' clocks since the first tick."""
        station = loop.station
        mission_s = station.clocks.elapsed_s(loop.flight.active_sysids(), station.clock())
        return (deadline_s - mission_s) / station.config.speedup

    def late(self, loop: StepLoop, uav: int, step: int) -> StepReport:
        """Where the UAV last reported: alive, no new sightings, its assignment kept if it was
        flying one (counted in `StepLoop.late`)."""
        loop.late[uav] = loop.late.get(uav, 0) + 1
        return late_report(loop.flight.last[uav])

    async def assigned(self, loop: StepLoop, sent: list[asyncio.Task[None]], step: int) -> None:
        """Wait (bounded) for the acknowledgements.

        What is not acknowledged in time goes on in the background; the
        vehicle then applies it from a later step than `step` (said once).
        """
        wait_s = ASSIGN_WAIT_FRACTION * loop.station.config.period_s
        _, pending = await asyncio.wait(sent, timeout=wait_s)
        if pending:
            _log.warning(
                "%d assignment(s) not acknowledged within %.2f s: tick %d goes without "
                "them, so they apply from a later step than in lockstep",
                len(pending),
                wait_s,
                step,
            )
