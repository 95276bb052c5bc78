"""A user's mistakes at the installed console scripts: one line, exit 2, nothing left behind.

Every row runs the real `.venv/bin/gcs` or `.venv/bin/vehicles` (the installed
copy, as a user would) in a fresh folder and checks the house rules of a bad
input: exactly one line on stderr naming the flag, file or peer at fault, no
traceback, exit code 2 for the user's mistake (1 for what is outside the
user's control), and the folder as it was (no empty `runs/serve-*`, no
half-written picture). Each is said before any long work: the rows run in
seconds although some ask for 10^12 steps or 100,000 targets.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import pytest

pytestmark = [pytest.mark.integration, pytest.mark.timeout(120)]

BIN = Path(sys.executable).parent
DEEP = "[" * 5000 + "]" * 5000
TARGET = "  - {{id: {i}, start_km: [1, 1], speed_m_s: 0, heading_rad: 0, known: []}}\n"


@dataclass(frozen=True)
class Case:
    """One mistake: the command (files it needs written first), the exit code, the line."""

    argv: list[str]
    code: int
    line: str
    files: dict[str, bytes] = field(default_factory=dict)
    stdout_closed: bool = False
    holds_port: bool = False
    """Bind a UDP port first; `{port}` in argv is replaced by it."""


def targets(n: int) -> bytes:
    return ("extends: paper\ntargets:\n" + "".join(TARGET.format(i=i) for i in range(n))).encode()


SIM = ["gcs", "simulate", "--steps", "5"]
SERVE = ["gcs", "serve", "--uavs", "1", "--steps", "3", "--discovery-timeout", "1"]
CASES = {
    "serve, port taken": Case(
        [*SERVE, "--listen", "udpin:127.0.0.1:{port}"],
        2,
        "gcs: error: --listen udpin:127.0.0.1:{port}: the port is in use",
        holds_port=True,
    ),
    "serve, host unknown": Case(
        [*SERVE, "--listen", "udpin:no-such-host.invalid:14550"],
        2,
        "--listen udpin:no-such-host.invalid:14550: cannot resolve the host",
    ),
    "plot into a missing folder": Case(
        [*SIM, "--plot", "/nonexistent/dir/x.png"],
        2,
        "gcs: error: --plot /nonexistent/dir/x.png: no such directory '/nonexistent/dir'",
    ),
    "plot of an unknown type": Case(
        [*SIM, "--plot", "run.txt"], 2, "--plot run.txt: cannot write a .txt picture"
    ),
    "plot into a folder": Case([*SIM, "--plot", "."], 2, "--plot .: no file type"),
    "stdout closed early": Case(
        [*SIM, "--json"], 1, "gcs: stdout was closed before all output was written", {}, True
    ),
    "scenario not UTF-8": Case(
        [*SIM, "--scenario", "latin1.yaml"],
        2,
        "latin1.yaml: not UTF-8 text (byte 0xe9 at offset 24); save it as UTF-8",
        {"latin1.yaml": "extends: paper\nname: caf\u00e9\n".encode("latin-1")},
    ),
    "scenario UTF-16 without a byte-order mark": Case(
        [*SIM, "--scenario", "utf16.yaml"],
        2,
        "utf16.yaml: character U+0000 at offset 1 is not allowed in YAML",
        {"utf16.yaml": "extends: paper\n".encode("utf-16-le")},
    ),
    "scenario nested too deep": Case(
        [*SIM, "--scenario", "deep.yaml"],
        2,
        "gcs: error: deep.yaml:2: nested deeper than 16 levels",
        {"deep.yaml": f"extends: paper\niapf: {DEEP}\n".encode()},
    ),
    "--set nested too deep": Case(
        [*SIM, "--set", f"iapf.k_att={DEEP}"],
        2,
        "gcs: error: --set iapf.k_att: nested deeper than 16 levels",
    ),
    "extends a misspelt name": Case(
        [*SIM, "--scenario", "mine.yaml"],
        2,
        "gcs: error: mine.yaml: extends: no scenario named 'papr'",
        {"mine.yaml": b"extends: papr\n"},
    ),
    "extends a missing file": Case(
        [*SIM, "--scenario", "mine.yaml"],
        2,
        "gcs: error: mine.yaml: extends: no such scenario file 'base.yaml'",
        {"mine.yaml": b"extends: base.yaml\n"},
    ),
    "10^12 steps": Case(
        ["gcs", "simulate", "--steps", str(10**12)],
        2,
        "gcs: error: --steps: must be in [1, 100000], got 1000000000000",
    ),
    "serve, 5e9 steps": Case(
        ["gcs", "serve", "--steps", str(5 * 10**9)],
        2,
        "gcs: error: --steps: must be in [1, 100000], got 5000000000",
    ),
    "too many recorded positions": Case(
        ["gcs", "simulate", "--steps", "100000", "--uavs", "250"],
        2,
        "--steps: 100000 steps x (250 UAVs + 20 targets) record 27,000,270 positions, "
        "more than the 10,000,000 a run may keep",
    ),
    "serve, seed 2^70": Case(
        ["gcs", "serve", "--seed", str(2**70)],
        2,
        f"gcs: error: --seed must be in 0..{2**64 - 1} (a uint64), got {2**70}",
    ),
    "5001 UAVs": Case(
        ["gcs", "simulate", "--uavs", "5001"],
        2,
        "gcs: error: --uavs: must be in [1, 5000], got 5001",
    ),
    "1001 targets": Case(
        [*SIM, "--scenario", "many.yaml"],
        2,
        "gcs: error: targets: lists 1001, more than the 1000 allowed",
        {"many.yaml": targets(1001)},
    ),
    "100,000 targets (a 7 MB file)": Case(
        [*SIM, "--scenario", "huge.yaml"],
        2,
        "more than the 524,288 a scenario file may have",
        {"huge.yaml": targets(100_000)},
    ),
    "a grid too large": Case(
        [*SIM, "--set", "area.cells_x=100000"],
        2,
        "gcs: error: area.cells_x: must be in [1, 2000], got 100000",
    ),
    "a sensor as wide as the world": Case(
        [*SIM, "--set", "uavs.sensor_radius_km=10000"],
        2,
        "gcs: error: uavs.sensor_radius_km: must be <= 100 (100 cells), got 10000",
    ),
    "serve, --out is a file": Case(
        [*SERVE, "--out", "taken"],
        2,
        "gcs: error: --out taken: is a file, not a folder",
        {"taken": b"x"},
    ),
    "reproduce, --report under a file": Case(
        ["gcs", "reproduce", "paper", "--runs", "1", "--report", "file/EXPERIMENTS.md"],
        2,
        "gcs: error: --report file/EXPERIMENTS.md: 'file' is not a folder",
        {"file": b"x"},
    ),
    "reproduce, too many runs": Case(
        ["gcs", "reproduce", "paper", "--runs", str(10**9)],
        2,
        "gcs: error: --runs: must be <= 100000, got 1000000000",
    ),
    "vehicles, scenario not UTF-8": Case(
        [
            "vehicles",
            "spawn",
            "-n",
            "1",
            "--scenario",
            "latin1.yaml",
            "--gcs",
            "udpout:127.0.0.1:9",
        ],
        2,
        "vehicles: error: latin1.yaml: not UTF-8 text (byte 0xe9 at offset 24)",
        {"latin1.yaml": "extends: paper\nname: caf\u00e9\n".encode("latin-1")},
    ),
    "vehicles, 10^12 steps": Case(
        ["vehicles", "run", "--sysid", "1", "--steps", str(10**12), "--gcs", "udpout:127.0.0.1:9"],
        2,
        "vehicles: error: --steps: must be in [1, 100000], got 1000000000000",
    ),
}


def listing(folder: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(folder)): p.read_bytes() if p.is_file() else b"<dir>"
        for p in sorted(folder.rglob("*"))
    }


@pytest.fixture
def udp_port() -> Iterator[Callable[[], int]]:
    held: list[socket.socket] = []

    def hold() -> int:
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", 0))
        held.append(s)
        return int(s.getsockname()[1])

    yield hold
    for s in held:
        s.close()


@pytest.mark.parametrize("case", CASES.values(), ids=CASES.keys())
def test_a_mistake_is_one_line_and_leaves_nothing_behind(
    case: Case, tmp_path: Path, udp_port: Callable[[], int]
) -> None:
    for name, data in case.files.items():
        (tmp_path / name).write_bytes(data)
    port = udp_port() if case.holds_port else 0
    argv = [a.replace("{port}", str(port)) for a in case.argv]
    before = listing(tmp_path)
    stdout: int = subprocess.PIPE
    if case.stdout_closed:
        read_end, stdout = os.pipe()
        os.close(read_end)  # the reader left, as `| head -c 100` does
    try:
        r = subprocess.run(
            [str(BIN / argv[0]), *argv[1:]],
            cwd=tmp_path,
            stdout=stdout,
            stderr=subprocess.PIPE,
            text=True,
            timeout=60,
            check=False,
        )
    finally:
        if case.stdout_closed:
            os.close(stdout)
    lines = [line for line in r.stderr.splitlines() if line.strip()]
    assert "Traceback" not in r.stderr
    assert r.returncode == case.code, r.stderr
    assert len(lines) == 1, r.stderr
    assert case.line.replace("{port}", str(port)) in lines[0]
    assert listing(tmp_path) == before
