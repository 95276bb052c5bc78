"""Third-party programs the integration tests run, found where scripts/setup puts them.

`scripts/setup` installs MAVProxy into `.venv/bin`, which is not on PATH when
the tests run as `.venv/bin/python -m pytest` (as `scripts/test` does), so a
program is looked for beside the running interpreter first, then on PATH.

A test whose program is missing skips, unless HLAPF_REQUIRE_TOOLS names it
(comma-separated; `scripts/test` sets `mavproxy.py`): then it runs and fails,
so that a broken set-up cannot pass as a green run with skips.

Also the project's own programs (`gcs_command`, `start_vehicles`) and a free port
to give them.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import socket
import subprocess
import sys
from collections.abc import Iterable, Sequence
from pathlib import Path

from gcs.server.spawn import vehicles_executable

REQUIRE_ENV = "HLAPF_REQUIRE_TOOLS"


def find_tool(name: str) -> str | None:
    """The path of program `name`: beside this Python (a virtualenv's bin), else on PATH."""
    beside = Path(sys.executable).parent / name
    if beside.is_file() and os.access(beside, os.X_OK):
        return str(beside)
    return shutil.which(name)


def required_tools() -> set[str]:
    """The programs HLAPF_REQUIRE_TOOLS says must be there."""
    return {t.strip() for t in os.environ.get(REQUIRE_ENV, "").split(",") if t.strip()}


def skip_without(path: str | None, name: str) -> bool:
    """True when a test needing `name` (found at `path`) should skip: missing and not required."""
    return path is None and name not in required_tools()


def gcs_command() -> list[str]:
    """The installed `gcs` beside the interpreter (`python -m gcs` without one)."""
    beside = Path(sys.executable).with_name("gcs")
    return [str(beside)] if beside.exists() else [sys.executable, "-m", "gcs"]


def free_udp_port() -> int:
    """A UDP port of 127.0.0.1 free a moment ago."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def start_vehicles(
    folder: Path,
    name: str,
    args: Sequence[str],
    *,
    gcs: str,
    log_level: str | None = "warning",
) -> subprocess.Popen[bytes]:
    """`vehicles ARGS --gcs GCS [--log-level LEVEL]` (`vehicles run`, `spawn` or `attach`),
    the installed program, in its own session (its group is stopped whole:
    `stop_vehicles`), run in `folder`, its output in folder/NAME.log."""
    level = [] if log_level is None else ["--log-level", log_level]
    with (folder / f"{name}.log").open("wb") as log:
        return subprocess.Popen(
            [*vehicles_executable(), *args, "--gcs", gcs, *level],
            stdin=subprocess.DEVNULL,
            stdout=log,
            stderr=subprocess.STDOUT,
            cwd=folder,
            start_new_session=True,
        )


def stop_vehicles(
    procs: Iterable[subprocess.Popen[bytes]], sig: signal.Signals = signal.SIGKILL
) -> None:
    """`sig` to the process group of each of `procs` (after SIGCONT: a stopped one too), and
    each reaped."""
    for p in procs:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(p.pid, signal.SIGCONT)
            os.killpg(p.pid, sig)
        p.wait(timeout=10)


def pid_with_udp_port(port: int, among: Iterable[int]) -> int:
    """The process of `among` that holds the UDP socket bound to local `port` (IPv4).

    How a test finds the vehicle process of a system id: by the address its
    packets come from. A forked vehicle process (`protocol.forking`) keeps its
    parent's command line, so its `--sysid` is not there to read.
    """
    inodes = set()
    for line in Path("/proc/net/udp").read_text().splitlines()[1:]:
        fields = line.split()
        if int(fields[1].rsplit(":", 1)[1], 16) == port:
            inodes.add(f"socket:[{fields[9]}]")
    for pid in among:
        with contextlib.suppress(OSError):
            for fd in Path(f"/proc/{pid}/fd").iterdir():
                with contextlib.suppress(OSError):
                    if os.readlink(fd) in inodes:
                        return pid
    raise AssertionError(f"no process of {sorted(among)} holds UDP port {port}")
