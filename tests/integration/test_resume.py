"""A ground station killed (SIGKILL) mid-mission is resumed and the mission is the one it was.

Real processes on real UDP: `vehicles spawn` (four `vehicles run` processes)
and `gcs serve --listen` on a loopback port. The ground station is killed once
its journal reaches tick 30 of 150 (a count of its lines, not a timer), once
with a scenario outage under way at the kill; the vehicles hold their state
(the plain case resumes after their GCS failsafe loitered them, 5 s; the long
stage, which gives the mission up, is a minute away);
`gcs serve --resume RUN_DIR` on the same port finds them, continues at the
last checkpoint, and prints the `--json` of `gcs simulate` for the same
scenario and seed. The folder is then a whole run that `gcs check`
recomputes from the one, continued, mission.tlog.
"""

from __future__ import annotations

import json
import signal
import subprocess
import time
from pathlib import Path

import pytest
from tools import free_udp_port, gcs_command, start_vehicles, stop_vehicles

from gcs.server.checkpoint import CHECKPOINT_NAME
from protocol import codec
from protocol.tlog import read_tlog

pytestmark = [pytest.mark.integration, pytest.mark.timeout(180)]

UAVS = 4
STEPS = 150
SEED = 7
# without CS_ACT the cloud server assigns from step 0: DO_REPOSITIONs in flight at the kill
SCENARIO = [
    "--scenario",
    "paper",
    "--uavs",
    str(UAVS),
    "--steps",
    str(STEPS),
    "--set",
    "cs.use_activation=false",
]
KILL_AT_TICK = 30
SHORT_FAILSAFE_S = 5.0
"""FS_SHORT_TIMEOUT of the vehicles (docs/vehicles.md): silent this long, they loiter."""
OUTAGE = ["--outage", "2@20:35"]
"""UAV 2 out of the mission from step 20 to 34 (a lost link, as the ground station flies it):
killed at tick 30, the resumed ground station holds its exit, the relays it will need, and
re-admits it at 35, not when it hears it."""


def cleared(tlog: Path) -> set[int]:
    """System ids whose GCS short failsafe cleared, from the STATUSTEXTs in the log."""
    mav = codec.make_mavlink(0, 0)
    out = set()
    for record in read_tlog(tlog):
        for msg in mav.parse_buffer(record.packet) or []:
            if msg.get_type() == "STATUSTEXT" and msg.text.startswith("GCS Short Failsafe Cleared"):
                out.add(msg.get_srcSystem())
    return out


def lines_of(path: Path) -> int:
    try:
        return path.read_bytes().count(b"\n")
    except FileNotFoundError:
        return 0


@pytest.mark.parametrize("outage", [[], OUTAGE], ids=["plain", "outage"])
def test_a_killed_ground_station_resumes_the_same_mission(
    tmp_path: Path, outage: list[str]
) -> None:
    """The brief's test: kill on the journal's progress, resume, compare with simulate."""
    scenario = [*SCENARIO, *outage]
    port = free_udp_port()
    run = tmp_path / "run"
    simulated = subprocess.run(
        [*gcs_command(), "simulate", *scenario, "--seed", str(SEED), "--json"],
        capture_output=True,
        check=True,
        timeout=60,
    ).stdout
    vehicles = start_vehicles(
        tmp_path,
        "vehicles",
        ["spawn", "-n", str(UAVS), "--per-process", "1", *scenario],  # four processes
        gcs=f"udpout:127.0.0.1:{port}",
    )
    try:
        err_path = tmp_path / "gcs.err"
        with err_path.open("wb") as err:
            gcs = subprocess.Popen(
                [
                    *gcs_command(),
                    "serve",
                    "--listen",
                    f"udpin:127.0.0.1:{port}",
                    *scenario,
                    "--seed",
                    str(SEED),
                    "--expect",
                    str(UAVS),
                    "--no-takeoff",
                    "--out",
                    str(run),
                    "--json",
                ],
                stdout=subprocess.DEVNULL,
                stderr=err,
            )
        journal = run / CHECKPOINT_NAME
        deadline = time.monotonic() + 120
        while lines_of(journal) < 1 + KILL_AT_TICK:  # the header, then ticks 0..
            assert gcs.poll() is None, f"gcs serve ended early:\n{err_path.read_text()}"
            assert time.monotonic() < deadline, f"no tick {KILL_AT_TICK}:\n{err_path.read_text()}"
            time.sleep(0.005)
        gcs.send_signal(signal.SIGKILL)
        killed = time.monotonic()
        gcs.wait(timeout=10)
        assert "flying 150 step(s) in lockstep" in err_path.read_text()

        # what the crash left is readable, and says it is incomplete
        partial = json.loads((run / "summary.json").read_text())
        assert 1 <= partial["incomplete"]["recorded_steps"] < STEPS + 1
        check = subprocess.run(
            [*gcs_command(), "check", str(run)], capture_output=True, text=True, timeout=60
        )
        assert check.returncode == 2 and "the mission is incomplete" in check.stderr
        if not outage:  # away past FS_SHORT_TIMEOUT (5 s): the vehicles loiter, and hold on
            time.sleep(max(0.0, killed + SHORT_FAILSAFE_S + 1.0 - time.monotonic()))

        resumed = subprocess.run(
            [*gcs_command(), "serve", "--resume", str(run), "--json"],
            capture_output=True,
            timeout=120,
        )
        assert resumed.returncode == 0, resumed.stderr.decode()
        assert resumed.stdout == simulated
        said = resumed.stderr.decode()
        (tick,) = [
            json.loads(x)["resumed"] for x in journal.read_text().splitlines() if "resumed" in x
        ]
        assert tick >= KILL_AT_TICK - 1
        if not outage:  # each loitered and got its mode back (in the log: a text may come
            # before its HEARTBEAT registers it, and the station drops it then)
            assert cleared(run / "mission.tlog") == set(range(1, UAVS + 1))
        flying = UAVS - 1 if outage and 20 <= tick < 35 else UAVS
        assert f"resuming at step {tick} of {STEPS} in lockstep with {flying} vehicle(s)" in said

        serve = json.loads((run / "serve.json").read_text())
        assert serve["resumed_at"] == [tick]
        assert [(d["uav"], d["step"], d["back"]) for d in serve["dropouts"]] == (
            [(2, 20, 35)] if outage else []
        )
        assert "incomplete" not in json.loads((run / "summary.json").read_text())
        check = subprocess.run(
            [*gcs_command(), "check", str(run)], capture_output=True, text=True, timeout=60
        )
        assert check.returncode == 0, check.stdout + check.stderr
        again = subprocess.run(
            [*gcs_command(), "serve", "--resume", str(run)],
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert again.returncode == 2 and "the mission is complete" in again.stderr
    finally:
        stop_vehicles([vehicles], signal.SIGTERM)  # `vehicles spawn` stops its children
