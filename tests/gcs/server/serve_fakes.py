"""In-process fake vehicles for the ground-station tests, around the real lockstep planner.

Each `FakeVehicle` is a MAVLink system on its own udpout link whose mission
logic is the vehicles' own `vehicles.mavlink.lockstep.LockstepPlanner` (and so
`vehicles.step`, the simulator's step), wrapped with a small autopilot that
acknowledges commands and with fault switches (`Faults`) that make it
misbehave: go silent, drop or duplicate reports, answer with another scenario,
share a system id. A fleet of them must reproduce `gcs simulate` through the
ground station; nothing of the step is copied here.

Tests may import `vehicles` and `gcs.sim`; the server never does.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from gcs.server.config import ServeConfig, Takeoff
from gcs.server.loop import StepObserver
from gcs.server.serve import OnStation, ServeOutcome, serve
from gcs.sim import simulate
from protocol import ardupilot, codec, encoding
from protocol.geo import scenario_geo
from protocol.link import MavlinkLink, open_link
from protocol.messages import PlannerStatus, PrivateMessage, SquadronStatus, Tick
from protocol.states import Planner
from scenarios.load import scenario_hash
from scenarios.model import Scenario
from vehicles.mavlink.lockstep import LockstepPlanner, StatusText

HEARTBEAT_PERIOD_S = 0.2
"""Faster than a real vehicle's 1 Hz, so tests can use link timeouts below a second."""


@dataclass
class Faults:
    """Ways a fake vehicle can misbehave."""

    silent_from_step: int | None = None
    """Stop sending anything (heartbeats too) once asked to run this step."""
    drop_first_report: set[int] = field(default_factory=set)
    """Steps whose first report is never sent (the ground station must resend the tick)."""
    wrong_scenario: bool = False
    """Answer the announcement with 'HLAPF: scenario mismatch'."""
    duplicate_reports: bool = False
    """Send every report message twice."""
    refuse_commands: bool = False
    """Answer every command with MAV_RESULT_DENIED."""
    resume_after_s: float | None = None
    """Once silent, speak again (heartbeats, stale reports) after this many seconds."""
    start_delay_s: float = 0.0
    """Start heartbeating this long after the others (a late vehicle)."""
    flap_s: float | None = None
    """After its first heartbeat, fall silent this long (a link that flaps before the start)."""
    dead_from_step: int | None = None
    """Report itself not alive from this step on (a vehicle that failed on its own)."""
    step_delay_s: float = 0.0
    """Report each step this long after its first tick, deaf to the tick meanwhile (a
    vehicle whose step is slow: the whole swarm waits for it)."""


class FakeVehicle:
    """One vehicle process-alike: autopilot commands, lockstep steps, mock sensing."""

    def __init__(
        self,
        scenario: Scenario,
        uav: int,
        *,
        first_sysid: int = 1,
        faults: Faults | None = None,
        squadron_status: bool = False,
    ) -> None:
        self.scenario = scenario
        self.uav = uav
        self.sysid = first_sysid + uav
        self.first_sysid = first_sysid
        self.faults = faults or Faults()
        self.geo = scenario_geo(scenario)
        self.link: MavlinkLink | None = None
        digest = bytes(32) if self.faults.wrong_scenario else bytes.fromhex(scenario_hash(scenario))
        self.planner = LockstepPlanner(
            scenario=scenario,
            geo=self.geo,
            sysids=[self.sysid],
            scenario_digest=digest,
            squadron_status=squadron_status,
        )
        """The vehicles' own lockstep planner: the mission logic of this fake."""
        self.ran_step = -1
        self.terminated = False
        self.silent = False
        self.commands: list[str] = []
        self._last_report: list[PrivateMessage | StatusText] = []
        self._tasks: list[asyncio.Task[None]] = []
        self._busy = False
        """`Faults.step_delay_s`: computing a step, not listening."""

    # --- lifecycle --------------------------------------------------------------------

    async def start(self, gcs_port: int) -> None:
        """Open the link to the ground station and start heartbeating and listening."""
        self.link = await open_link(
            f"udpout:127.0.0.1:{gcs_port}", source_system=self.sysid, source_component=1
        )
        self._tasks = [
            asyncio.create_task(self._heartbeats()),
            asyncio.create_task(self._receive()),
        ]

    async def stop(self) -> None:
        """Close the link and end the tasks."""
        for task in self._tasks:
            task.cancel()
        for task in self._tasks:
            with contextlib.suppress(asyncio.CancelledError):
                await task
        if self.link is not None:
            self.link.close()

    def _send(self, message: Any) -> None:
        if self.silent or self.link is None or self.link.closed:
            return
        self.link.send(message)

    async def _heartbeats(self) -> None:
        await asyncio.sleep(self.faults.start_delay_s)
        while True:
            armed = "arm" in self.commands
            self._send(ardupilot.vehicle_heartbeat(ardupilot.PlaneMode.GUIDED, armed=armed))
            if self.faults.flap_s is not None:
                self.silent = True
                await asyncio.sleep(self.faults.flap_s)
                self.faults.flap_s = None
                self.silent = False
            await asyncio.sleep(HEARTBEAT_PERIOD_S)

    async def _receive(self) -> None:
        assert self.link is not None
        await asyncio.sleep(self.faults.start_delay_s)
        async for received in self.link:
            if self.silent:
                continue
            self._handle(received.message)

    # --- dispatch ---------------------------------------------------------------------

    def _handle(self, msg: Any) -> None:
        kind = msg.get_type()
        if kind in ("COMMAND_LONG", "COMMAND_INT"):
            self._command(msg)
            return
        typed = encoding.from_mavlink(msg)
        if typed is None:
            return
        if isinstance(typed, Tick):
            self._tick(typed, msg.get_srcSystem())
            return
        self._emit([m for _, m in self.planner.receive(typed, msg.get_srcSystem())])

    def _emit(self, out: list[PrivateMessage | StatusText]) -> None:
        m = codec.mavlink_module()
        times = 2 if self.faults.duplicate_reports else 1
        for message in out:
            for _ in range(times):
                if isinstance(message, StatusText):
                    self._send(
                        m.MAVLink_statustext_message(message.severity, message.text.encode())
                    )
                else:
                    self._send(encoding.to_mavlink(message))

    def _command(self, msg: Any) -> None:
        m = codec.mavlink_module()
        result = m.MAV_RESULT_DENIED if self.faults.refuse_commands else m.MAV_RESULT_ACCEPTED
        if not self.faults.refuse_commands:
            if msg.command == m.MAV_CMD_DO_SET_MODE:
                self.commands.append("mode")
            elif msg.command == m.MAV_CMD_COMPONENT_ARM_DISARM:
                self.commands.append("arm")
            elif msg.command == m.MAV_CMD_NAV_TAKEOFF:
                self.commands.append("takeoff")
            elif msg.command == m.MAV_CMD_DO_FLIGHTTERMINATION:
                self.commands.append("terminate")
                self.terminated = True
                self.planner.terminate(self.sysid)
            elif msg.command == m.MAV_CMD_DO_REPOSITION:
                self.commands.append("reposition")
                lookup = self.geo.e7_to_cell(msg.x, msg.y)
                self.planner.assign(self.sysid, (lookup.ix, lookup.iy))
        self._send(
            m.MAVLink_command_ack_message(
                command=msg.command,
                result=result,
                progress=0,
                result_param2=0,
                target_system=msg.get_srcSystem(),
                target_component=msg.get_srcComponent(),
            )
        )

    # --- lockstep ---------------------------------------------------------------------

    def _tick(self, tick: Tick, source: int) -> None:
        if self.terminated or self._busy:
            return
        first = tick.step > self.ran_step
        if (
            first
            and self.faults.silent_from_step is not None
            and tick.step >= self.faults.silent_from_step
        ):
            self._go_silent()
            return
        dead = self.faults.dead_from_step
        if first and dead is not None and tick.step >= dead and self.planner.run is not None:
            self.planner.run.only.terminate()  # it fails on its own: reported not alive
        out = [m for _, m in self.planner.receive(tick, source)]
        ran = any(
            isinstance(m, PlannerStatus | SquadronStatus) and m.step == tick.step for m in out
        )
        if not ran:
            return
        if first:
            self.ran_step = tick.step
            self._last_report = out
            if tick.step in self.faults.drop_first_report:
                self.faults.drop_first_report.discard(tick.step)
                return
            if self.faults.step_delay_s > 0:
                self._busy = True
                asyncio.get_running_loop().call_later(self.faults.step_delay_s, self._done, out)
                return
        self._emit(out)

    def _done(self, out: list[PrivateMessage | StatusText]) -> None:
        self._busy = False
        self._emit(out)

    def _go_silent(self) -> None:
        self.silent = True
        self.faults.silent_from_step = None
        if self.faults.resume_after_s is not None:
            asyncio.get_running_loop().call_later(self.faults.resume_after_s, self._resume)

    def _resume(self) -> None:
        self.silent = False
        self._emit(self._last_report)  # a stale report, which the ground station must ignore


@dataclass
class Flown:
    """A mission flown against fake vehicles."""

    outcome: ServeOutcome
    fleet: list[FakeVehicle]

    @property
    def summary(self) -> str:
        return json.dumps(self.outcome.result.summary(), sort_keys=True)


async def fly(
    scenario: Scenario,
    planner: Planner,
    seed: int,
    *,
    faults: dict[int, Faults] | None = None,
    fleet_uavs: list[int] | None = None,
    extra: list[FakeVehicle] | None = None,
    observers: Sequence[StepObserver] = (),
    tlog_path: Path | None = None,
    on_port: Callable[[int], None] | None = None,
    on_station: OnStation | None = None,
    squadron_status: bool = False,
    **config: Any,
) -> Flown:
    """Serve `scenario` to fake vehicles (UAVs `fleet_uavs`, default all) on a free port, each
    reporting its status as HLAPF_PLANNER_STATUS (or, `squadron_status`, as a squadron of
    one's HLAPF_SQUADRON_STATUS)."""
    faults = faults or {}
    uavs = range(scenario.uavs.count) if fleet_uavs is None else fleet_uavs
    fleet = [
        FakeVehicle(scenario, u, faults=faults.get(u), squadron_status=squadron_status)
        for u in uavs
    ]
    fleet.extend(extra or [])

    async def on_listening(address: tuple[str, int]) -> None:
        if on_port is not None:
            on_port(address[1])
        for v in fleet:
            await v.start(address[1])

    settings = {
        "listen": "udpin:127.0.0.1:0",
        "discovery_timeout_s": 10.0,
        "takeoff": Takeoff.COMMAND,  # the fakes take off by command (no TKOFF_ALT)
        **config,
    }
    try:
        outcome = await serve(
            scenario,
            planner,
            seed,
            ServeConfig(**settings),
            observers=observers,
            on_listening=on_listening,
            tlog_path=tlog_path,
            on_station=on_station,
        )
    finally:
        for v in fleet:
            await v.stop()
    return Flown(outcome, fleet)


def simulated(scenario: Scenario, planner: Planner, seed: int) -> str:
    """`gcs simulate --json` of the same run."""
    return json.dumps(simulate(scenario, planner, seed).summary(), sort_keys=True)
