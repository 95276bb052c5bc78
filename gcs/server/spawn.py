"""`gcs serve --spawn N`: start the vehicle processes ourselves, and always stop them.

The vehicles are `vehicles spawn -n N` with the ground station's scenario
options (they load the same scenario, or the announcement's hash check refuses
them) and `--gcs udpout:HOST:PORT` pointing at our bound port. It runs in a
session of its own, so that stopping it (SIGTERM to its process group, SIGKILL
after `protocol.supervisor.STOP_GRACE_S`) reaches every vehicle process it
started and nothing else; and with the parent-death signal, so that a ground
station killed outright (SIGKILL) takes it and its vehicles along (both by
`protocol.supervisor.Supervisor`, which `vehicles spawn` uses for its own).
Its output goes to a log file in the run's folder, away from the status line.
If it exits with an error while the mission runs, the mission is aborted with
that exit code instead of waiting for vehicles that will never come.
"""

from __future__ import annotations

import logging
import os
import shutil
import sys
from collections.abc import Sequence
from pathlib import Path
from types import TracebackType
from typing import Self

from gcs.server.errors import MissionError
from protocol import affinity
from protocol.forking import Preforked
from protocol.link import Address
from protocol.supervisor import Child, Supervisor

_log = logging.getLogger("gcs.server")


def vehicles_executable() -> list[str]:
    """How to run `vehicles`: the console script beside our interpreter, else on PATH."""
    beside = Path(sys.executable).with_name("vehicles")
    if beside.is_file() and os.access(beside, os.X_OK):
        return [str(beside)]
    found = shutil.which("vehicles")
    if found is not None:
        return [found]
    return [sys.executable, "-c", "import sys; from vehicles.cli import main; sys.exit(main())"]


def vehicles_program(command: Sequence[str]) -> tuple[str, list[str]] | None:
    """("vehicles", its arguments) when `command` runs the `vehicles` script beside our
    interpreter, which may then be forked from us (`protocol.forking`); else None."""
    beside = str(Path(sys.executable).with_name("vehicles"))
    return ("vehicles", list(command[1:])) if command and command[0] == beside else None


def gcs_address_for_vehicles(bound: Address) -> str:
    """The udpout string vehicles on this machine use to reach our bound address."""
    host, port = bound
    if host in ("0.0.0.0", ""):
        host = "127.0.0.1"
    elif host == "::":
        host = "::1"
    return f"udpout:[{host}]:{port}" if ":" in host else f"udpout:{host}:{port}"


def spawn_command(
    count: int,
    scenario_file: Path,
    bound: Address,
    *,
    per_process: int | str = 1,
    first_sysid: int = 1,
    network_size: int | None = None,
    signing_key_path: Path | None = None,
    speedup: float | None = None,
    cpus: frozenset[int] | None = None,
) -> list[str]:
    """The full `vehicles spawn` command line: the vehicles load `scenario_file`, the resolved
    scenario (`records.write_scenario`), as it is; a key goes by its file, never on the line.
    `speedup`: their simulated seconds per wall second (real time's `--speedup`); `cpus`: the
    CPUs they run on (`--cpus`; None: any)."""
    key = [] if signing_key_path is None else ["--signing-key", str(signing_key_path.resolve())]
    pace = [] if speedup is None else ["--speedup", repr(float(speedup))]
    size = [] if network_size is None else ["--network-size", str(network_size)]
    pinned = [] if cpus is None else ["--cpus", affinity.cpus_text(cpus)]
    return [
        *vehicles_executable(),
        "spawn",
        "-n",
        str(count),
        "--per-process",
        str(per_process),
        "--first-sysid",
        str(first_sysid),
        *size,
        "--scenario",
        str(scenario_file.resolve()),
        "--gcs",
        gcs_address_for_vehicles(bound),
        "--takeoff-command",  # a QuadPlane's take-off: lockstep starts without a climb
        *pace,
        *pinned,
        *key,
    ]


class VehicleProcesses:
    """The `vehicles spawn` child and everything it starts, as an async context manager."""

    def __init__(
        self,
        command: Sequence[str],
        *,
        log_path: Path | None = None,
        preforked: Preforked | None = None,
    ) -> None:
        self.command = list(command)
        self.log_path = log_path
        self.preforked = preforked
        """The child forked for it already (`protocol.forking.prefork`), if any: `start`
        launches the command there."""
        self._supervisor = Supervisor()
        self._child: Child | None = None
        self._stopping = False

    async def start(self) -> None:
        """Start the spawner in a new session, dying with us."""
        program = vehicles_program(self.command)
        self._child = await self._supervisor.start(
            self.command,
            name="vehicles spawn",
            session=True,
            log_path=self.log_path,
            program=program,
            preforked=self.preforked if program is not None else None,
        )
        _log.info("started %s (pid %d)", " ".join(self.command), self._child.pid)

    async def watch(self) -> None:
        """Run beside the mission: raise MissionError if the spawner fails."""
        assert self._child is not None
        code = await self._child.wait()
        if self._stopping:
            return
        where = f" (see {self.log_path})" if self.log_path is not None else ""
        if code != 0:
            raise MissionError(f"vehicles spawn exited with code {code}{where}")
        _log.warning("vehicles spawn exited before the end of the mission%s", where)

    async def stop(self) -> None:
        """SIGTERM the spawner's process group, SIGKILL it after the grace period."""
        self._stopping = True
        await self._supervisor.stop()

    async def __aenter__(self) -> Self:
        return self

    async def __aexit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        await self.stop()
