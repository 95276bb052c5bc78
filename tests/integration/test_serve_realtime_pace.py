"""Real time is paced by the autopilots' clocks, not by what `--speedup` promised.

Issue 20: a SITL asked for 10x managed 6.9x, and a ground station ticking on
its own wall clock gave the aircraft too little time per step. Here the
vehicles run at 10x while the ground station is told 50x: the steps still
last `dt_s` of the vehicles' time_boot_ms (about 1 s of wall time each, not
0.2 s), every report is on time, and the run is the lockstep run.
"""

from __future__ import annotations

import json
import re
import socket
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = [pytest.mark.integration, pytest.mark.timeout(120)]

SCENARIO = ["--scenario", "paper", "--uavs", "2", "--steps", "5"]
VEHICLE_SPEEDUP, TOLD_SPEEDUP = 10.0, 50.0


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_a_vehicle_slower_than_the_speedup_still_gets_its_dt_per_step(tmp_path: Path) -> None:
    port = free_udp_port()
    vehicles = subprocess.Popen(
        [
            *(sys.executable, "-m", "vehicles", "spawn", "-n", "2", "--takeoff-command"),
            *("--speedup", str(VEHICLE_SPEEDUP), "--gcs", f"udpout:127.0.0.1:{port}"),
            *("--log-level", "warning", *SCENARIO),
        ],
        stdin=subprocess.DEVNULL,
    )
    try:
        done = subprocess.run(
            [
                *(sys.executable, "-m", "gcs", "serve", *SCENARIO, "--realtime"),
                *("--speedup", str(TOLD_SPEEDUP), "--takeoff", "command"),
                *("--listen", f"udpin:127.0.0.1:{port}", "--json", "--out", str(tmp_path)),
            ],
            capture_output=True,
            text=True,
            timeout=90,
            check=False,
        )
    finally:
        vehicles.terminate()
        vehicles.wait(timeout=15)
    assert done.returncode == 0, done.stderr
    simulated = subprocess.run(
        [sys.executable, "-m", "gcs", "simulate", *SCENARIO, "--json"],
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )
    assert done.stdout == simulated.stdout
    served = json.loads((tmp_path / "serve.json").read_text())
    assert served["late_reports"] == {}
    steps_s = float(re.search(r"steps ([0-9.]+) s", done.stderr).group(1))  # type: ignore[union-attr]
    dt_s = 10.0  # the paper's
    # 6 periods of dt / 10 = 6 s by the vehicles' clocks; by the promise it would be 1.2 s
    assert 6 * dt_s / VEHICLE_SPEEDUP * 0.9 <= steps_s < 6 * dt_s / VEHICLE_SPEEDUP * 2
