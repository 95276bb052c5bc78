"""Our own programs forked instead of executed: the same program, a process of its own."""

from __future__ import annotations

import asyncio
import os
import signal
import socket
import sys
import threading
from pathlib import Path

import pytest

from protocol.forking import can_fork, fork_program
from protocol.supervisor import Supervisor

pytestmark = [
    pytest.mark.integration,
    pytest.mark.timeout(60),
    pytest.mark.skipif(not can_fork("vehicles"), reason="forks on Linux only"),
]


def test_a_forked_program_runs_its_console_script_with_its_arguments(tmp_path: Path) -> None:
    log = tmp_path / "out.log"

    async def scenario() -> tuple[int, int]:
        with log.open("wb") as out:
            ok = fork_program(
                "vehicles", ["run", "--help"], name="x", session=False, output_fd=out.fileno()
            )
            bad = fork_program(
                "vehicles", ["run", "--sysid", "0"], name="x", session=False, output_fd=out.fileno()
            )
        return await ok.wait(), await bad.wait()

    assert asyncio.run(scenario()) == (0, 2)  # --help, and a usage error's exit status
    text = log.read_text()
    assert "usage: vehicles run" in text and "--sysid" in text


def test_the_supervisor_forks_a_vehicle_that_flies_in_its_own_session_and_stops(
    tmp_path: Path,
) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as gcs:
        gcs.bind(("127.0.0.1", 0))
        gcs.settimeout(30)
        port = gcs.getsockname()[1]
        args = ["run", "--sysid", "7", "--gcs", f"udpout:127.0.0.1:{port}"]

        async def scenario() -> tuple[str, int, int, int | None]:
            supervisor = Supervisor()
            child = await supervisor.start(
                [sys.executable, "-m", "vehicles", *args],
                name="vehicle",
                session=True,
                log_path=tmp_path / "vehicle.log",
                program=("vehicles", args),
            )
            data, _ = await asyncio.get_running_loop().run_in_executor(None, gcs.recvfrom, 300)
            assert data[0] == 0xFD and data[5] == 7  # a MAVLink 2 packet of system id 7
            comm = Path(f"/proc/{child.pid}/comm").read_text().strip()
            sid = os.getsid(child.pid)
            await supervisor.stop()
            return comm, sid, child.pid, child.returncode

        comm, sid, pid, code = asyncio.run(scenario())
    assert comm == "vehicles run"
    assert sid == pid != os.getsid(0)  # a session of its own, as an executed one
    assert code in (0, -signal.SIGTERM)


def test_no_fork_while_another_thread_runs() -> None:
    release = threading.Event()
    thread = threading.Thread(target=release.wait)
    thread.start()
    try:
        assert not can_fork("vehicles")
    finally:
        release.set()
        thread.join()
    assert can_fork("vehicles")
    assert not can_fork("no-such-program")
