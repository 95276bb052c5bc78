"""`vehicles spawn`: one OS process per vehicle (or per K vehicles), supervised.

Why processes: a swarm of simulated vehicles should behave like a swarm of
autopilots, each with its own clock and socket, so that one slow or crashed
vehicle cannot stall the others. The supervisor starts ``python -m vehicles
run`` children, reports any child that dies with its exit status, and on
SIGINT or SIGTERM stops every child (SIGTERM, then SIGKILL after a grace
period). Children die with it too (Linux's parent-death signal).
"""

from __future__ import annotations

import asyncio
import ctypes
import logging
import signal
import sys
from dataclasses import dataclass
from pathlib import Path

from protocol.connection import ConnectionSpec, LinkMode
from protocol.networks import SwarmLayout

_log = logging.getLogger("vehicles.spawn")

STOP_GRACE_S = 5.0
"""How long children get to stop after SIGTERM before SIGKILL."""
_PR_SET_PDEATHSIG = 1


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

    def groups(self) -> list[ProcessGroup]:
        """The vehicles of each child process."""
        return process_groups(self.layout, self.per_process)

    def command(self, group: ProcessGroup) -> list[str]:
        """The child's command line."""
        from vehicles.cli import offset_connection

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
        return cmd


def _die_with_parent() -> None:  # pragma: no cover - runs in the child before exec
    """Ask Linux to SIGTERM the child when the supervisor dies; elsewhere do nothing."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    except (OSError, AttributeError):
        pass


def _ids(group: range) -> str:
    return str(group[0]) if len(group) == 1 else f"{group[0]}..{group[-1]}"


def describe_exit(returncode: int) -> str:
    """'exited with status 3' or 'killed by SIGKILL'."""
    if returncode < 0:
        try:
            return f"killed by {signal.Signals(-returncode).name}"
        except ValueError:
            return f"killed by signal {-returncode}"
    return f"exited with status {returncode}"


async def spawn(plan: SpawnPlan) -> int:
    """Run the children until a signal; 0 after a clean stop, 1 if a child died on its own."""
    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(signum, stop.set)
    groups = plan.groups()
    children: dict[asyncio.Task[int], tuple[asyncio.subprocess.Process, ProcessGroup]] = {}
    for group in groups:
        proc = await asyncio.create_subprocess_exec(
            *plan.command(group), preexec_fn=_die_with_parent
        )
        children[asyncio.create_task(proc.wait())] = (proc, group)
    layout = plan.layout
    nets = f" in {layout.networks} networks" if layout.networks > 1 else ""
    first = layout.sysid_of(0)
    last = layout.sysid_of(min(layout.size, layout.uav_count) - 1)
    print(
        f"vehicles spawn: {layout.uav_count} vehicles (system ids {first}..{last}{nets}) "
        f"in {len(groups)} processes, ground station {plan.connection}",
        file=sys.stderr,
        flush=True,
    )

    async def stopped() -> int:
        await stop.wait()
        return 0

    stopper = asyncio.create_task(stopped())
    died = False
    while children and not stop.is_set():
        done, _ = await asyncio.wait({*children, stopper}, return_when=asyncio.FIRST_COMPLETED)
        for task in done - {stopper}:
            proc, group = children.pop(task)
            died = True
            print(
                f"vehicles spawn: vehicle process for system ids {group.name} "
                f"(pid {proc.pid}) {describe_exit(task.result())}",
                file=sys.stderr,
                flush=True,
            )
    stopper.cancel()
    await _stop_children(children)
    if not died:
        print("vehicles spawn: all vehicles stopped", file=sys.stderr, flush=True)
    return 1 if died else 0


async def _stop_children(
    children: dict[asyncio.Task[int], tuple[asyncio.subprocess.Process, ProcessGroup]],
) -> None:
    for proc, _ in children.values():
        if proc.returncode is None:
            proc.send_signal(signal.SIGTERM)
    if not children:
        return
    _, late = await asyncio.wait(children, timeout=STOP_GRACE_S)
    for task in late:
        proc, group = children[task]
        _log.warning("vehicles %s (pid %d) ignored SIGTERM: killing", group.name, proc.pid)
        proc.kill()
    await asyncio.gather(*children, return_exceptions=True)
    for task, (proc, group) in children.items():
        code = task.result()
        if code not in (0, -signal.SIGTERM, -signal.SIGINT):
            print(
                f"vehicles spawn: vehicle process for system ids {group.name} "
                f"(pid {proc.pid}) {describe_exit(code)} while stopping",
                file=sys.stderr,
                flush=True,
            )
