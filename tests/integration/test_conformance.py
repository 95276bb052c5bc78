"""Our simulated vehicle answers `scripts/conformance.py` as ArduPlane SITL did.

The record (tests/data/arduplane-conformance.json) is ArduPlane SITL's answers,
taken once with ``scripts/conformance.py udpin:... --json`` (its "source"
says which build). Here the same script runs against `vehicles run` over
real UDP, with the SITL recipe's scenario (docs/hardware.md: 1 km cells at
20 m/s, so AIRSPEED_MIN..MAX is plane.parm's 10..30), and every answer must
match, except the differences below; each is listed and justified in
docs/vehicles.md, "ArduPlane conformance".
"""

from __future__ import annotations

import json
import socket
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = [pytest.mark.integration, pytest.mark.timeout(180)]

ROOT = Path(__file__).resolve().parents[2]
RECORD = ROOT / "tests" / "data" / "arduplane-conformance.json"
SCRIPT = ROOT / "scripts" / "conformance.py"
DOCS = ROOT / "docs" / "vehicles.md"
SCENARIO = ["--scenario", "paper", "--set", "dt_s=50", "--set", "uavs.speed_m_s=20"]

DIFFERENCES = {
    "PARAM MAV_SYSID": "absent",
    "PARAM SYSID_THISMAV": "present",
    "PARAM MAV_GCS_SYSID": "absent",
    "PARAM SYSID_MYGCS": "present",
    "PARAM WP_LOITER_RAD": "absent",
    "AUTOPILOT_VERSION capability FLIGHT_TERMINATION": "yes",
    "AUTOPILOT_VERSION capability FTP": "no",
    "DO_SET_MODE 25": "FAILED",
}
"""Question -> our answer, where it differs from ArduPlane SITL's (docs/vehicles.md)."""


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_the_simulated_vehicle_answers_as_arduplane_sitl_except_the_listed_differences() -> None:
    record = json.loads(RECORD.read_text())
    assert "ArduPlane SITL" in record["source"]
    port = free_udp_port()
    vehicle = subprocess.Popen(
        [
            *(sys.executable, "-m", "vehicles", "run", "--sysid", "1"),
            *("--gcs", f"udpout:127.0.0.1:{port}", "--log-level", "warning", *SCENARIO),
        ],
        stdin=subprocess.DEVNULL,
    )
    try:
        done = subprocess.run(
            [sys.executable, str(SCRIPT), f"udpin:127.0.0.1:{port}", "--json"],
            capture_output=True,
            text=True,
            timeout=150,
            check=False,
        )
    finally:
        vehicle.terminate()
        vehicle.wait(timeout=10)
    assert done.returncode == 0, done.stderr
    ours = json.loads(done.stdout)["answers"]
    theirs = record["answers"]
    assert list(ours) == list(theirs)  # the same questions, in the same order
    differ = {q: ours[q] for q in theirs if ours[q] != theirs[q]}
    assert differ == DIFFERENCES
    documented = DOCS.read_text()
    for question in DIFFERENCES:
        assert f"`{question}`" in documented, f"docs/vehicles.md does not justify {question!r}"


def test_the_script_names_a_silent_endpoint_and_a_bad_one() -> None:
    silent = subprocess.run(
        [sys.executable, str(SCRIPT), f"udpin:127.0.0.1:{free_udp_port()}", "--timeout", "0.2"],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert silent.returncode == 1 and "no HEARTBEAT from udpin:127.0.0.1:" in silent.stderr
    bad = subprocess.run(
        [sys.executable, str(SCRIPT), "carrier-pigeon:nowhere"],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert bad.returncode == 2 and "carrier-pigeon:nowhere" in bad.stderr
    assert "Traceback" not in bad.stderr
