"""What the console scripts say about their peer: a refusal in full, a dial-out, a silence.

Real `.venv/bin/gcs` and `.venv/bin/vehicles` processes on 127.0.0.1:

- a vehicle flying another scenario refuses the mission in a STATUSTEXT longer
  than one MAVLink chunk; the ground station's one error line quotes all of it;
- `gcs serve --connect` says where it dials from, in words;
- `vehicles spawn` with nobody listening says so within seconds instead of
  heartbeating in silence.
"""

from __future__ import annotations

import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = [pytest.mark.integration, pytest.mark.timeout(90)]

BIN = Path(sys.executable).parent
VEHICLES = [str(BIN / "vehicles"), "spawn", "-n", "1", "--uavs", "1", "--log-level", "warning"]
SERVE = [str(BIN / "gcs"), "serve", "--uavs", "1"]


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def stop(proc: subprocess.Popen[str]) -> str:
    """SIGINT, then the rest of its stderr."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        _, err = proc.communicate(timeout=15)
    except subprocess.TimeoutExpired:
        proc.kill()
        _, err = proc.communicate()
    return err


def serve_with_vehicles(
    vehicle_args: list[str], serve_args: list[str]
) -> subprocess.CompletedProcess[str]:
    """`vehicles spawn` (1 UAV) sending to a `gcs serve` on a free port; serve's result."""
    port = free_udp_port()
    vehicles = subprocess.Popen(
        [*VEHICLES, *vehicle_args, "--gcs", f"udpout:127.0.0.1:{port}"],
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        return subprocess.run(
            [*SERVE, *serve_args, "--listen", f"udpin:127.0.0.1:{port}"],
            capture_output=True,
            text=True,
            timeout=60,
            check=False,
        )
    finally:
        stop(vehicles)


def test_a_refusal_reaches_the_operator_whole(tmp_path: Path) -> None:
    r = serve_with_vehicles(["--steps", "5"], ["--steps", "6", "--out", str(tmp_path / "run")])
    assert r.returncode == 1, r.stderr
    assert "Traceback" not in r.stderr
    error = [line for line in r.stderr.splitlines() if line.startswith("gcs: error:")]
    assert len(error) == 1, r.stderr
    # the vehicle's text is 96 characters, two STATUSTEXT chunks: all of it is quoted
    assert "no vehicle is left after the announcement: system id 1: refused (HLAPF: " in error[0]
    assert "scenario mismatch (mission " in error[0]
    assert "): vehicle 1 has scenario " in error[0] and ", ground station " in error[0]
    assert error[0].endswith("(start the vehicles with the ground station's --scenario, --set, "
                             "--uavs, --steps and --fail))")  # fmt: skip


def test_serve_connect_says_where_it_dials_from(tmp_path: Path) -> None:
    port, out = free_udp_port(), str(tmp_path / "run")
    r = subprocess.run(
        [*SERVE, "--discovery-timeout", "1", "--connect", f"udpout:127.0.0.1:{port}", "--out", out],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert r.returncode == 1, r.stderr  # nobody there: outside the user's control
    assert f"gcs serve: dialling udpout:127.0.0.1:{port} from 127.0.0.1:" in r.stderr
    assert "waiting up to 1 s for 1 vehicle(s)" in r.stderr
    assert "from on" not in r.stderr
    assert "gcs: error: mission aborted: no HEARTBEAT within 1 s from system id(s) 1" in r.stderr


def test_vehicles_without_a_ground_station_say_so() -> None:
    port = free_udp_port()  # nobody listens there
    t0 = time.monotonic()
    vehicles = subprocess.Popen(
        [*VEHICLES, "--gcs", f"udpout:127.0.0.1:{port}"],
        stderr=subprocess.PIPE,
        text=True,
    )
    assert vehicles.stderr is not None
    seen = ""
    try:
        while "nothing heard" not in seen and time.monotonic() - t0 < 30:
            seen += vehicles.stderr.readline()
    finally:
        rest = stop(vehicles)
    assert (
        f"vehicle 1: nothing heard on udpout:127.0.0.1:{port} for 5 s: is a ground station "
        "(gcs serve) listening there?" in seen
    ), seen + rest
    assert time.monotonic() - t0 < 20
    assert "Traceback" not in seen + rest


def test_a_flown_mission_keeps_the_folder_it_made_with_the_tlog_elsewhere(tmp_path: Path) -> None:
    out, tlog = tmp_path / "new" / "run", tmp_path / "mission.tlog"
    r = serve_with_vehicles(
        ["--steps", "3"], ["--steps", "3", "--out", str(out), "--tlog", str(tlog)]
    )
    assert r.returncode == 0, r.stderr
    assert (out / "summary.json").is_file() and tlog.stat().st_size > 0
