"""`gcs serve --spawn N`: start the vehicle processes ourselves, and always stop them.

The vehicles are `vehicles spawn -n N` with the ground station's scenario
options (they load the same scenario, or the announcement's hash check refuses
them) and `--gcs udpout:HOST:PORT` pointing at our bound port. It runs in a
session of its own, so that stopping it (SIGTERM to its process group, SIGKILL
after a grace period) reaches every vehicle process it started and nothing
else. Its output goes to a log file in the run's folder, away from the status
line. If it exits with an error while the mission runs, the mission is
aborted with that exit code instead of waiting for vehicles that will never
come.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import os
import shutil
import signal
import sys
from collections.abc import Sequence
from pathlib import Path
from types import TracebackType
from typing import IO, Self

from gcs.server.errors import MissionError
from protocol.link import Address

_log = logging.getLogger("gcs.server")

STOP_GRACE_S = 5.0
"""How long the vehicles get to exit after SIGTERM before SIGKILL."""


def vehicles_executable() -> list[str]:
    """How to run `vehicles`: the console script beside our interpreter, else on PATH."""
    beside = Path(sys.executable).with_name("vehicles")
    if beside.is_file() and os.access(beside, os.X_OK):
        return [str(beside)]
    found = shutil.which("vehicles")
    if found is not None:
        return [found]
    return [sys.executable, "-c", "import sys; from vehicles.cli import main; sys.exit(main())"]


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
    scenario_args: Sequence[str],
    bound: Address,
    *,
    per_process: int = 1,
    first_sysid: int = 1,
    network_size: int | None = None,
    signing_key_path: Path | None = None,
) -> list[str]:
    """The full `vehicles spawn` command line (a key goes by its file, never on the line)."""
    key = [] if signing_key_path is None else ["--signing-key", str(signing_key_path.resolve())]
    size = [] if network_size is None else ["--network-size", str(network_size)]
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
        *scenario_args,
        "--gcs",
        gcs_address_for_vehicles(bound),
        "--takeoff-command",  # a QuadPlane's take-off: lockstep starts without a climb
        *key,
    ]


def _group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # pragma: no cover - a reused id of someone else's group
        return False
    return True


class VehicleProcesses:
    """The `vehicles spawn` child and everything it starts, as an async context manager."""

    def __init__(self, command: Sequence[str], *, log_path: Path | None = None) -> None:
        self.command = list(command)
        self.log_path = log_path
        self.process: asyncio.subprocess.Process | None = None
        self._stopping = False

    async def start(self) -> None:
        """Start the spawner in a new session."""
        out: int | IO[bytes] = asyncio.subprocess.DEVNULL
        log_file = None
        if self.log_path is not None:
            self.log_path.parent.mkdir(parents=True, exist_ok=True)
            log_file = self.log_path.open("ab")
            out = log_file
        try:
            self.process = await asyncio.create_subprocess_exec(
                *self.command,
                stdin=asyncio.subprocess.DEVNULL,
                stdout=out,
                stderr=out,
                start_new_session=True,
            )
        finally:
            if log_file is not None:
                log_file.close()  # the child holds its own descriptor
        _log.info("started %s (pid %d)", " ".join(self.command), self.process.pid)

    async def watch(self) -> None:
        """Run beside the mission: raise MissionError if the spawner fails."""
        assert self.process is not None
        code = await self.process.wait()
        if self._stopping:
            return
        where = f" (see {self.log_path})" if self.log_path is not None else ""
        if code != 0:
            raise MissionError(f"vehicles spawn exited with code {code}{where}")
        _log.warning("vehicles spawn exited before the end of the mission%s", where)

    async def stop(self) -> None:
        """SIGTERM the spawner's process group, SIGKILL it after the grace period."""
        self._stopping = True
        p = self.process
        if p is None:
            return
        pgid = p.pid  # the session leader: its pid is the group id
        self._signal(pgid, signal.SIGTERM)
        loop = asyncio.get_running_loop()
        deadline = loop.time() + STOP_GRACE_S
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(p.wait(), timeout=STOP_GRACE_S)
        # children of the spawner may outlive it: wait for the whole group
        while _group_alive(pgid) and loop.time() < deadline:
            await asyncio.sleep(0.05)
        if _group_alive(pgid):
            _log.warning("vehicles did not stop within %g s of SIGTERM; killing them", STOP_GRACE_S)
            self._signal(pgid, signal.SIGKILL)
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(p.wait(), timeout=STOP_GRACE_S)

    @staticmethod
    def _signal(pgid: int, sig: signal.Signals) -> None:
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(pgid, sig)

    async def __aenter__(self) -> Self:
        return self

    async def __aexit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        await self.stop()
