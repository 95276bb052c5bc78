"""Hardware in the loop without hardware: autopilots, companions and the ground station
through MAVProxy, in real time.

The topology (all on 127.0.0.1, every port free)::

    vehicles run --autopilot-only --sysid u --gcs udpout:A_u        (3 autopilots, no planner)
    vehicles attach --autopilot udpin:A_u --gcs udpout:M            (one companion each)
    mavproxy.py --master=udpin:M --out=udpin:G --non-interactive    (the bridge)
    gcs serve --realtime --connect udpout:G                         (the ground station dials out)

MAVProxy has one udpin master that every companion sends to (it writes each
packet from its out to every master peer, so target-less private messages
reach all the companions; with several masters it would send them to one
only), and an out that the ground station dials. Each companion is its
aircraft's one door to the bridge, forwarding its autopilot's traffic. The
simulated autopilots fly one cell per step period (speed-up 50: 0.2 s).
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from tools import find_tool, free_udp_port, skip_without, start_vehicles

from protocol import codec
from protocol.geo import scenario_geo
from protocol.tlog import read_tlog
from scenarios import load_scenario

pytestmark = [pytest.mark.integration, pytest.mark.timeout(120)]

MAVPROXY = find_tool("mavproxy.py")
UAVS, STEPS, SPEEDUP, SEED = 3, 30, 50.0, 0
SCENARIO_ARGS = [
    "--scenario",
    "paper",
    "--uavs",
    str(UAVS),
    "--steps",
    str(STEPS),
    "--set",
    "cs.activation_remaining_targets=20",  # the cloud server assigns from step 0
    # target 1 starts 1 km from the middle UAV's start: found at step 0 whatever the timing
    # (in real time the later steps depend on which reports are late: CI found none in 30)
    "--set",
    "targets[0].start_km=[50.5,1.5]",
]
M = codec.mavlink_module()


def packets(path: Path) -> Iterator[Any]:
    parser = codec.make_mavlink(0, 0, robust=True)
    for record in read_tlog(path):
        yield from (m for m in parser.parse_buffer(record.packet) or [] if m is not None)


class Processes:
    """Children started here (or by `start_vehicles`), stopped here by pid (SIGINT, then
    SIGKILL)."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self.children: dict[str, subprocess.Popen[bytes]] = {}

    def start(self, name: str, argv: list[str]) -> subprocess.Popen[bytes]:
        log = (self.folder / f"{name}.log").open("wb")
        child = subprocess.Popen(
            argv, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT, cwd=self.folder
        )
        self.children[name] = child
        return child

    def log(self, name: str) -> str:
        return (self.folder / f"{name}.log").read_text(errors="replace")

    def finish(self, gcs: subprocess.Popen[bytes]) -> None:
        """Wait for `gcs serve` (started here as "gcs") to end well within 90 s."""
        try:
            assert gcs.wait(timeout=90) == 0, self.log("gcs")
        except subprocess.TimeoutExpired:
            pytest.fail(f"gcs serve did not finish:\n{self.log('gcs')}")

    def stop(self) -> None:
        for child in self.children.values():
            if child.poll() is None:
                child.send_signal(signal.SIGINT)
        deadline = time.monotonic() + 10
        for child in self.children.values():
            try:
                child.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                child.kill()
                child.wait()


def start_mavproxy(procs: Processes, *, master: int, out: int) -> None:
    """The bridge: one udpin master that every vehicle side sends to, an out that the ground
    station dials, its log in the test's folder (mav.tlog)."""
    assert MAVPROXY is not None
    procs.start(
        "mavproxy",
        [
            MAVPROXY,
            f"--master=udpin:127.0.0.1:{master}",
            f"--out=udpin:127.0.0.1:{out}",
            "--non-interactive",
            f"--state-basedir={procs.folder}",
            f"--logfile={procs.folder / 'mav.tlog'}",
            "--default-modules=link,log",
        ],
    )


@pytest.mark.skipif(
    skip_without(MAVPROXY, "mavproxy.py"), reason="mavproxy.py (pip install MAVProxy) not installed"
)
def test_companions_fly_the_mission_through_mavproxy_in_real_time(tmp_path: Path) -> None:
    assert MAVPROXY is not None
    procs = Processes(tmp_path)
    master, out = free_udp_port(), free_udp_port()
    run_dir = tmp_path / "run"
    try:
        for u in range(UAVS):
            sysid, port = u + 1, free_udp_port()
            procs.children[f"autopilot-{sysid}"] = start_vehicles(
                tmp_path,
                f"autopilot-{sysid}",
                [
                    "run",
                    "--autopilot-only",
                    "--sysid",
                    str(sysid),
                    "--speedup",
                    str(SPEEDUP),
                    "--tlog-dir",
                    str(tmp_path),
                    *SCENARIO_ARGS,
                ],
                gcs=f"udpout:127.0.0.1:{port}",
            )
            procs.children[f"companion-{sysid}"] = start_vehicles(
                tmp_path,
                f"companion-{sysid}",
                [
                    "attach",
                    "--autopilot",
                    f"udpin:127.0.0.1:{port}",
                    "--tlog",
                    str(tmp_path / f"companion-{sysid}.tlog"),
                    *SCENARIO_ARGS,
                ],
                gcs=f"udpout:127.0.0.1:{master}",
                log_level=None,
            )
        start_mavproxy(procs, master=master, out=out)
        gcs = procs.start(
            "gcs",
            [
                sys.executable,
                "-m",
                "gcs",
                "serve",
                *SCENARIO_ARGS,
                "--seed",
                str(SEED),
                "--realtime",
                "--speedup",
                str(SPEEDUP),
                "--connect",
                f"udpout:127.0.0.1:{out}",
                "--discovery-timeout",
                "60",
                "--out",
                str(run_dir),
                "--json",
            ],
        )
        procs.finish(gcs)
    finally:
        procs.stop()

    summary = json.loads((run_dir / "summary.json").read_text())
    served = json.loads((run_dir / "serve.json").read_text())
    gcs_log = procs.log("gcs")
    # the mission ran: every step, every UAV in it to the end, through one address
    assert summary["curves"]["alive"] == [UAVS] * (STEPS + 1), gcs_log
    assert served["dropouts"] == [], gcs_log
    assert len(set(served["vehicles"].values())) == 1  # all behind MAVProxy's one address
    late = sum(served["late_reports"].values())
    assert late <= UAVS * (STEPS + 1) // 4, served["late_reports"]  # most reports on time

    # detections reached the ground station (from the companions, component 191)
    assert summary["targets_found"] >= 1 and summary["found_at_step"]["1"] == 0, summary
    reports = [m for m in packets(run_dir / "mission.tlog") if m.get_srcComponent() == 191]
    assert {m.get_type() for m in reports} >= {"HLAPF_PLANNER_STATUS", "HLAPF_TARGET_DETECTION"}

    geo = scenario_geo(load_scenario("paper", uavs=UAVS, steps=STEPS))
    # (an assignment of the last step is recorded, never sent: no step follows)
    assigned = {
        (a["uav"] + 1, tuple(a["centre_cell"])) for a in summary["assignments"] if a["step"] < STEPS
    }
    assert assigned, summary
    # ... and the aircraft flew there: the companions released them on arrival
    assert any(r["reason"] == "released_arrived" for r in summary["releases"]), summary
    for u in range(UAVS):
        sysid = u + 1
        # the companion got its assignments from the ground station, through MAVProxy,
        # addressed to its component, and acknowledged them
        seen = list(packets(tmp_path / f"companion-{sysid}-gcs.tlog"))
        got = {
            (sysid, (c.ix, c.iy))
            for m in seen
            if m.get_type() == "COMMAND_INT"
            and m.command == M.MAV_CMD_DO_REPOSITION
            and (m.get_srcSystem(), m.target_system, m.target_component) == (255, sysid, 191)
            for c in [geo.e7_to_cell(m.x, m.y)]
        }
        assert got == {a for a in assigned if a[0] == sysid}
        acks = [
            m
            for m in seen
            if m.get_type() == "COMMAND_ACK"
            and m.get_srcComponent() == 191
            and m.command == M.MAV_CMD_DO_REPOSITION
        ]
        assert acks and all(a.result == M.MAV_RESULT_ACCEPTED for a in acks)
        # the autopilot was steered by its companion and flew: guided targets from
        # (sysid, 191), accepted, and its own track follows the companion's reports
        flown = list(packets(tmp_path / f"vehicle-{sysid}.tlog"))
        targets = [
            m
            for m in flown
            if m.get_type() == "COMMAND_INT"
            and m.command == M.MAV_CMD_DO_REPOSITION
            and (m.get_srcSystem(), m.get_srcComponent()) == (sysid, 191)
        ]
        assert len(targets) >= STEPS // 2, len(targets)
        accepted = [
            m
            for m in flown
            if m.get_type() == "COMMAND_ACK"
            and m.command == M.MAV_CMD_DO_REPOSITION
            and m.result == M.MAV_RESULT_ACCEPTED
            and m.target_component == 191
        ]
        assert len(accepted) >= len(targets) // 2
        track = [
            geo.e7_to_cell(m.lat, m.lon)
            for m in flown
            if m.get_type() == "GLOBAL_POSITION_INT" and m.get_srcSystem() == sysid
        ]
        statuses = [
            m for m in reports if m.get_type() == "HLAPF_PLANNER_STATUS" and m.vehicle_id == sysid
        ]
        last = max(statuses, key=lambda m: m.step)
        end = track[-1]
        assert len({(c.ix, c.iy) for c in track}) >= STEPS // 2  # it flew (circling covers ~8)
        assert max(abs(end.ix - last.cell_x), abs(end.iy - last.cell_y)) <= 3  # where planned


@pytest.mark.skipif(
    skip_without(MAVPROXY, "mavproxy.py"), reason="mavproxy.py (pip install MAVProxy) not installed"
)
def test_a_squadron_flies_the_simulators_run_through_mavproxy_in_lockstep(tmp_path: Path) -> None:
    """Simulated vehicles, four to a process, behind the same bridge in lockstep::

        vehicles spawn -n 4 --per-process 4 --gcs udpout:M --takeoff-command
        mavproxy.py --master=udpin:M --out=udpin:G --non-interactive
        gcs serve --connect udpout:G --takeoff command --json

    MAVProxy forwards the squadron's HLAPF_SQUADRON_STATUS (it cannot decode it: a
    target-less message goes to every link) and the ground station's relays: the run
    is `gcs simulate`'s, and MAVProxy's own log holds one status per step."""
    assert MAVPROXY is not None
    procs = Processes(tmp_path)
    master, out = free_udp_port(), free_udp_port()
    uavs, steps = 4, 20
    scenario = ["--scenario", "paper", "--uavs", str(uavs), "--steps", str(steps)]
    scenario += ["--set", "cs.activation_remaining_targets=20"]  # assignments from step 0
    try:
        procs.children["vehicles"] = start_vehicles(
            tmp_path,
            "vehicles",
            ["spawn", "-n", str(uavs), "--per-process", str(uavs), "--takeoff-command", *scenario],
            gcs=f"udpout:127.0.0.1:{master}",
        )
        start_mavproxy(procs, master=master, out=out)
        gcs = procs.start(
            "gcs",
            [
                *(sys.executable, "-m", "gcs", "serve", *scenario, "--seed", "4"),
                *("--connect", f"udpout:127.0.0.1:{out}", "--takeoff", "command"),
                *("--discovery-timeout", "60", "--out", str(tmp_path / "run"), "--json"),
            ],
        )
        procs.finish(gcs)
    finally:
        procs.stop()
    lines = [line for line in procs.log("gcs").splitlines() if line.startswith("{")]
    assert len(lines) == 1, procs.log("gcs") + procs.log("vehicles") + procs.log("mavproxy")
    served = lines[0]
    simulated = subprocess.run(
        [sys.executable, "-m", "gcs", "simulate", *scenario, "--seed", "4", "--json"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    assert served == simulated, procs.log("gcs")
    assert json.loads(served)["assignments"]  # DO_REPOSITION went through MAVProxy too
    statuses = {
        m.step
        for m in packets(tmp_path / "mav.tlog")
        if m.get_type() == "HLAPF_SQUADRON_STATUS" and list(m.vehicle_id[: m.count]) == [1, 2, 3, 4]
    }
    assert statuses == set(range(steps + 1))
