"""A vehicle SIGSTOPped past the link timeout is re-admitted, and the run is `gcs simulate`'s.

Real `vehicles run` processes, one per vehicle, and a real `gcs serve`. One
vehicle is stopped (SIGSTOP) mid-mission: it falls silent, the ground station
declares it lost after the link timeout and flies on without it; it is
continued (SIGCONT), heartbeats again and is re-admitted at the next step with
the relays it missed. The steps at which it was lost and back are the ground
station's (serve.json); `gcs simulate --outage UAV@STEP:BACK` with them must
print the summary `gcs serve --json` printed (but for the scenario's hash,
which holds the outage).
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from tools import free_udp_port, gcs_command, start_vehicles, stop_vehicles

pytestmark = [pytest.mark.integration, pytest.mark.timeout(180)]

UAVS = 4
STOPPED = 3
"""System id of the vehicle process stopped (UAV 2, and UAV 3 when it holds two)."""
SCENARIO = ["--scenario", "paper", "--uavs", str(UAVS), "--steps", "1500", "--seed", "7"]
LINK_TIMEOUT_S = 1.0


@pytest.fixture(params=[1, 2], ids=["alone", "squadron"])
def vehicles(
    tmp_path: Path, request: pytest.FixtureRequest
) -> Iterator[tuple[int, dict[int, subprocess.Popen[bytes]]]]:
    """One process per vehicle, or the stopped one with its neighbour (`--count 2`: one
    socket, one planner for both)."""
    port = free_udp_port()
    procs: dict[int, subprocess.Popen[bytes]] = {}
    groups = [(1, 1), (2, 1), (3, 1), (4, 1)] if request.param == 1 else [(1, 1), (2, 1), (3, 2)]
    for sysid, count in groups:
        procs[sysid] = start_vehicles(
            tmp_path,
            f"vehicle-{sysid}",
            ["run", "--sysid", str(sysid), "--count", str(count), *SCENARIO[:6]],
            gcs=f"udpout:127.0.0.1:{port}",
        )
    try:
        yield port, procs
    finally:
        stop_vehicles(procs.values())


def wait_for(path: Path, text: str, proc: subprocess.Popen[bytes], timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while text not in path.read_text():
        assert proc.poll() is None, f"gcs serve exited before {text!r}:\n{path.read_text()}"
        assert time.monotonic() < deadline, f"no {text!r}:\n{path.read_text()}"
        time.sleep(0.01)


def test_a_vehicle_stopped_past_the_link_timeout_is_readmitted_as_simulate_says(
    vehicles: tuple[int, dict[int, subprocess.Popen[bytes]]], tmp_path: Path
) -> None:
    port, procs = vehicles
    err_path = tmp_path / "gcs.err"
    out_path = tmp_path / "gcs.out"
    with err_path.open("wb") as err, out_path.open("wb") as out:
        gcs = subprocess.Popen(
            [
                *gcs_command(),
                "serve",
                "--listen",
                f"udpin:127.0.0.1:{port}",
                *SCENARIO[2:],
                "--expect",
                str(UAVS),
                "--link-timeout",
                str(LINK_TIMEOUT_S),
                "--no-takeoff",
                "--out",
                str(tmp_path / "run"),
                "--json",
            ],
            stdout=out,
            stderr=err,
            start_new_session=True,
        )
    try:
        wait_for(err_path, f"{UAVS} vehicle(s) present", gcs, 60)
        time.sleep(1.0)  # the announcement, the priors, some steps
        os.kill(procs[STOPPED].pid, signal.SIGSTOP)
        wait_for(err_path, f"UAV {STOPPED - 1} (system id {STOPPED}) leaves the mission", gcs, 30)
        time.sleep(0.3)  # the others fly on without it
        os.kill(procs[STOPPED].pid, signal.SIGCONT)
        assert gcs.wait(timeout=120) == 0, err_path.read_text()
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(gcs.pid, signal.SIGKILL)
    log = err_path.read_text()
    assert f"system id {STOPPED} is back: re-admitted at the next step" in log, log
    stopped = [STOPPED - 1] if STOPPED + 1 in procs else [STOPPED - 1, STOPPED]  # UAV indices
    record = json.loads((tmp_path / "run" / "serve.json").read_text())
    dropouts = record["dropouts"]
    assert [(d["uav"], d["reason"]) for d in dropouts] == [(u, "lost") for u in stopped], log
    for d in dropouts:
        assert d["back"] is not None and d["back"] > d["step"] >= 1, d
    served = json.loads(out_path.read_text())
    rejoins = sorted((d["back"], d["uav"]) for d in dropouts)
    assert served["rejoins"] == [{"uav": u, "step": k} for k, u in rejoins]
    assert served["failures"] == [{"uav": d["uav"], "step": d["step"]} for d in dropouts]
    outages = [f"{d['uav']}@{d['step']}:{d['back']}" for d in dropouts]
    simulated = subprocess.run(
        [
            *gcs_command(),
            "simulate",
            *SCENARIO,
            *(arg for o in outages for arg in ("--outage", o)),
            "--json",
        ],
        capture_output=True,
        check=True,
        timeout=120,
    )
    want = json.loads(simulated.stdout)
    assert served.pop("scenario_hash") != want.pop("scenario_hash")  # the outage is in it
    assert served == want
