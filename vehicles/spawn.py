"""`vehicles spawn`: one OS process per vehicle (or per K vehicles), supervised.

Why processes: a swarm of simulated vehicles should behave like a swarm of
autopilots, each with its own clock and socket, so that one slow or crashed
vehicle cannot stall the others. The supervisor starts ``python -m vehicles
run`` children, reports any child that dies with its exit status, and on
SIGINT, SIGTERM or SIGHUP (`protocol.processes.STOP_SIGNALS`) stops every child
(SIGTERM, then SIGKILL after `protocol.supervisor.STOP_GRACE_S`), also while it
is still starting them. Children die with it too (Linux's parent-death
signal), so even a SIGKILL of the supervisor leaves no vehicle running. Both
are `protocol.supervisor.Supervisor`'s, which `gcs serve --spawn` uses too.
"""

from __future__ import annotations

import asyncio
import signal
import sys
from dataclasses import dataclass
from pathlib import Path

from protocol import affinity
from protocol.connection import ConnectionSpec, LinkMode, offset_connection
from protocol.forking import can_fork
from protocol.networks import SwarmLayout
from protocol.processes import stop_on_signals
from protocol.supervisor import Child, Supervisor, describe_exit

STOP_DEADLINE_S = 1.8
"""A stop signal ends the supervisor this soon at the latest (its children die with it)."""


@dataclass(frozen=True, kw_only=True, slots=True)
class ProcessGroup:
    """The vehicles of one child process: consecutive system ids of one network."""

    index: int
    """The process's place among the children (a listening process's port offset)."""
    network: int
    """Its MAVLink network (the ground station's port offset when dialling)."""
    sysids: range
    first_uav: int
    """The swarm index of its network's first system id."""

    @property
    def name(self) -> str:
        """System ids (and network) for the log."""
        ids = _ids(self.sysids)
        return ids if self.network == 0 else f"{ids} of network {self.network}"


def process_groups(layout: SwarmLayout, per_process: int) -> list[ProcessGroup]:
    """Each network's vehicles in processes of `per_process`."""
    out: list[ProcessGroup] = []
    for network in range(layout.networks):
        uavs = layout.uavs(network)
        sysids = range(layout.sysid_of(uavs[0]), layout.sysid_of(uavs[-1]) + 1)
        for i in range(0, len(sysids), per_process):
            out.append(
                ProcessGroup(
                    index=len(out),
                    network=network,
                    sysids=sysids[i : i + per_process],
                    first_uav=uavs[0],
                )
            )
    return out


@dataclass(frozen=True, kw_only=True, slots=True)
class SpawnPlan:
    """What to start: which UAVs in which networks, how many per process, with which options."""

    layout: SwarmLayout
    per_process: int
    connection: ConnectionSpec
    """The ground-station link of network 0 (network j dials PORT + j; a listening process
    i listens on PORT + i)."""
    scenario_args: tuple[str, ...]
    """--scenario/--set/--uavs/--steps/--fail as given, for the children."""
    speedup: float
    tlog_dir: Path | None
    log_level: str
    autopilot_only: bool = False
    """Children without the onboard planner (``--autopilot-only``)."""
    takeoff_command: bool = False
    """Children accept MAV_CMD_NAV_TAKEOFF as a QuadPlane does (``--takeoff-command``)."""
    signing_key_path: Path | None = None
    """The children's ``--signing-key`` file (the key is never on a command line)."""
    bind_host: str | None = None
    """The children's ``--bind`` address (udpout: the address they send from)."""
    cpus: frozenset[int] | None = None
    """The CPUs the spawner and so its children run on (``--cpus``; None: any)."""

    def groups(self) -> list[ProcessGroup]:
        """The vehicles of each child process."""
        return process_groups(self.layout, self.per_process)

    def command(self, group: ProcessGroup) -> list[str]:
        """The child's command line."""
        spec = offset_connection(self.connection, group.index)
        spec = offset_connection(spec, group.network, mode=LinkMode.UDPOUT, what="network")
        cmd = [
            sys.executable,
            "-m",
            "vehicles",
            "run",
            "--sysid",
            str(group.sysids[0]),
            "--count",
            str(len(group.sysids)),
            "--first-sysid",
            str(self.layout.first_sysid),
            "--first-uav",
            str(group.first_uav),
            "--gcs",
            str(spec),
            "--speedup",
            repr(self.speedup),
            "--log-level",
            self.log_level,
            *self.scenario_args,
        ]
        if self.tlog_dir is not None:
            cmd += ["--tlog-dir", str(self.tlog_dir)]
        if self.autopilot_only:
            cmd.append("--autopilot-only")
        if self.takeoff_command:
            cmd.append("--takeoff-command")
        if self.signing_key_path is not None:
            cmd += ["--signing-key", str(self.signing_key_path)]
        if self.bind_host is not None:
            cmd += ["--bind", self.bind_host]
        return cmd


def _ids(group: range) -> str:
    return str(group[0]) if len(group) == 1 else f"{group[0]}..{group[-1]}"


async def spawn(plan: SpawnPlan) -> int:
    """Run the children until a signal; 0 after a clean stop, 1 if a child died on its own."""
    stop = asyncio.Event()
    restore = stop_on_signals(
        asyncio.get_running_loop(), lambda _: stop.set(), deadline_s=STOP_DEADLINE_S
    )
    try:
        return await _supervise(plan, stop)
    finally:
        restore()


def _say(text: str) -> None:
    print(f"vehicles spawn: {text}", file=sys.stderr, flush=True)


async def _supervise(plan: SpawnPlan, stop: asyncio.Event) -> int:
    groups = plan.groups()
    if plan.cpus is not None:  # before the first child: each inherits the set
        _say(f"on CPU {affinity.cpus_text(affinity.pin(plan.cpus))}, with its vehicle processes")
    if len(groups) > 1 and can_fork("vehicles"):
        # forked, each `vehicles run` starts with the modules and the codec it runs on,
        # loaded once here for all of them (one child would only load them here instead)
        from protocol import collector
        from vehicles.mavlink import runner

        with collector.paused():
            runner.preload()
    supervisor = Supervisor()
    for group in groups:
        if stop.is_set():  # a signal during the start: start no more
            break
        command = plan.command(group)
        await supervisor.start(
            command,
            name=f"vehicle process for system ids {group.name}",
            inherit_output=True,
            program=("vehicles", command[3:]),  # forked from us where it may be
        )
    if not stop.is_set():
        layout = plan.layout
        nets = f" in {layout.networks} networks" if layout.networks > 1 else ""
        first = layout.sysid_of(0)
        last = layout.sysid_of(min(layout.size, layout.uav_count) - 1)
        _say(
            f"{layout.uav_count} vehicles (system ids {first}..{last}{nets}) "
            f"in {len(groups)} process{'es' if len(groups) > 1 else ''}, "
            f"ground station {plan.connection}"
        )
    died = False
    while (child := await supervisor.exited(stop)) is not None:
        died = True
        _say(f"{_process_of(child)} {describe_exit(child.exit.result())}")
    for child in await supervisor.stop():
        code = child.returncode
        if code is not None and code not in (0, -signal.SIGTERM, -signal.SIGINT, -signal.SIGHUP):
            _say(f"{_process_of(child)} {describe_exit(code)} while stopping")
    if not died:
        _say("all vehicles stopped")
    return 1 if died else 0


def _process_of(child: Child) -> str:
    """'vehicle process for system ids 3..4 (pid 123)'."""
    return f"{child.name} (pid {child.pid})"
