"""`--spawn`: the vehicles' command line, and stopping a whole process group."""

from __future__ import annotations

import asyncio
import sys
import time
from pathlib import Path

import pytest

from gcs.server.errors import MissionError
from gcs.server.spawn import VehicleProcesses, gcs_address_for_vehicles, spawn_command


@pytest.mark.parametrize(
    "bound,expected",
    [
        (("0.0.0.0", 14550), "udpout:127.0.0.1:14550"),
        (("127.0.0.1", 5000), "udpout:127.0.0.1:5000"),
        (("::", 14550), "udpout:[::1]:14550"),
        (("192.168.1.5", 14550), "udpout:192.168.1.5:14550"),
    ],
)
def test_vehicles_are_pointed_at_the_bound_port(bound: tuple[str, int], expected: str) -> None:
    assert gcs_address_for_vehicles(bound) == expected


def test_the_spawn_command_hands_the_vehicles_the_scenario_file(tmp_path: Path) -> None:
    scenario_file = tmp_path / "run" / "scenario.json"
    cmd = spawn_command(4, scenario_file, ("127.0.0.1", 9), per_process=2, first_sysid=5)
    i = cmd.index("spawn")
    assert cmd[i:] == [
        "spawn",
        "-n",
        "4",
        "--per-process",
        "2",
        "--first-sysid",
        "5",
        "--scenario",
        str(scenario_file.resolve()),
        "--gcs",
        "udpout:127.0.0.1:9",
        "--takeoff-command",
    ]


def test_the_spawned_vehicles_may_be_held_to_cpus(tmp_path: Path) -> None:
    cmd = spawn_command(2, tmp_path / "scenario.json", ("127.0.0.1", 9), cpus=frozenset({0, 2, 3}))
    assert cmd[cmd.index("--cpus") + 1] == "0,2-3"
    assert "--cpus" not in spawn_command(2, tmp_path / "scenario.json", ("127.0.0.1", 9))


def test_in_real_time_the_spawned_autopilots_run_at_the_speedup(tmp_path: Path) -> None:
    cmd = spawn_command(2, tmp_path / "scenario.json", ("127.0.0.1", 9), speedup=10)
    assert cmd[cmd.index("--speedup") + 1] == "10.0"
    assert "--speedup" not in spawn_command(2, tmp_path / "scenario.json", ("127.0.0.1", 9))


CHILD_TREE = """
import os, subprocess, sys, time
kid = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
print(kid.pid, flush=True)
time.sleep(60)
"""


@pytest.mark.integration
@pytest.mark.timeout(30)
def test_stopping_reaches_the_grandchildren(tmp_path: Path) -> None:
    log = tmp_path / "vehicles.log"

    async def scenario() -> int:
        procs = VehicleProcesses([sys.executable, "-c", CHILD_TREE], log_path=log)
        await procs.start()
        for _ in range(100):
            if log.read_text().strip():
                break
            await asyncio.sleep(0.05)
        grandchild = int(log.read_text().split()[0])
        await procs.stop()
        return grandchild

    grandchild = asyncio.run(scenario())
    assert _ended(grandchild, within_s=5.0)


def _ended(pid: int, *, within_s: float) -> bool:
    """Whether `pid` is gone or a zombie (ended, not yet reaped: the orphan's reaper is
    init, which may take its time) within `within_s`."""
    deadline = time.monotonic() + within_s
    while time.monotonic() < deadline:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except (FileNotFoundError, ProcessLookupError):
            return True
        if state in ("Z", "X"):
            return True
        time.sleep(0.05)
    return False


@pytest.mark.integration
@pytest.mark.timeout(30)
def test_a_failing_spawner_aborts_with_its_exit_code(tmp_path: Path) -> None:
    async def scenario() -> None:
        procs = VehicleProcesses([sys.executable, "-c", "raise SystemExit(3)"])
        await procs.start()
        try:
            await procs.watch()
        finally:
            await procs.stop()

    with pytest.raises(MissionError, match="exited with code 3"):
        asyncio.run(scenario())
