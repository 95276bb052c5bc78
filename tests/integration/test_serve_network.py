"""`gcs serve` against real vehicle processes over loopback UDP.

Everything here starts OS processes (`gcs serve`, `vehicles spawn`,
`vehicles run`) on 127.0.0.1 with ports from the OS. The equivalence tests
compare whole `--json` outputs with `gcs simulate`; the fault tests kill,
stop, duplicate or delay vehicle processes. Fault tests that need to act at an
exact step run the ground station in this process (`gcs.server.serve`) with a
step observer, and the vehicles as processes.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import pytest
from tools import pid_with_udp_port

from gcs.server.config import ServeConfig
from gcs.server.flight import Flight
from gcs.server.roster import DropReason
from gcs.server.serve import ServeOutcome, serve
from gcs.server.spawn import vehicles_executable
from gcs.sim import simulate
from protocol import codec
from protocol.states import Planner
from protocol.tlog import read_tlog
from scenarios import load_scenario
from scenarios.failures import failure_schedule
from scenarios.model import Scenario

pytestmark = [pytest.mark.integration]

BIN = Path(sys.executable).parent


def gcs_command() -> list[str]:
    beside = BIN / "gcs"
    return [str(beside)] if beside.exists() else [sys.executable, "-m", "gcs"]


def simulate_json(*args: str) -> str:
    out = subprocess.run(
        [*gcs_command(), "simulate", *args, "--json"],
        capture_output=True,
        text=True,
        check=True,
        timeout=120,
    )
    return out.stdout


class Processes:
    """Every process a test starts, each in its own session; all killed at teardown."""

    def __init__(self, tmp: Path) -> None:
        self.tmp = tmp
        self.started: list[subprocess.Popen[bytes]] = []

    def vehicle(
        self,
        sysid: int,
        port: int,
        scenario_args: Sequence[str],
        *,
        count: int = 1,
        bind: Sequence[str] = (),
    ) -> subprocess.Popen[bytes]:
        """`vehicles run --sysid ID` talking to the ground station on `port`."""
        log = (self.tmp / f"vehicle-{sysid}-{len(self.started)}.log").open("wb")
        cmd = [
            *vehicles_executable(),
            "run",
            "--sysid",
            str(sysid),
            "--count",
            str(count),
            *scenario_args,
            "--gcs",
            f"udpout:127.0.0.1:{port}",
            *bind,
            "--log-level",
            "warning",
        ]
        p = subprocess.Popen(cmd, stdout=log, stderr=log, start_new_session=True)
        log.close()
        self.started.append(p)
        return p

    def kill_all(self) -> None:
        for p in self.started:
            if p.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(p.pid, signal.SIGKILL)
                p.wait(timeout=10)


@pytest.fixture
def procs(tmp_path: Path) -> Iterator[Processes]:
    p = Processes(tmp_path)
    try:
        yield p
    finally:
        p.kill_all()


class GcsProcess:
    """`gcs serve` as a child process; its stderr is read as it comes (to learn its port)."""

    def __init__(self, args: Sequence[str], tmp: Path) -> None:
        self.proc = subprocess.Popen(
            [*gcs_command(), "serve", "--out", str(tmp / "run"), *args],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            start_new_session=True,
        )
        self.lines: list[str] = []
        self._out: list[str] = []
        self._seen = threading.Condition()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        self._stdout = threading.Thread(target=self._read_stdout, daemon=True)
        self._stdout.start()

    def _read(self) -> None:
        assert self.proc.stderr is not None
        for line in self.proc.stderr:
            with self._seen:
                self.lines.append(line)
                self._seen.notify_all()

    def _read_stdout(self) -> None:
        assert self.proc.stdout is not None
        self._out.append(self.proc.stdout.read())

    def wait_for(self, pattern: str, timeout_s: float = 30.0) -> re.Match[str]:
        """The first stderr line matching `pattern` (waiting for it)."""
        rx = re.compile(pattern)
        deadline = time.monotonic() + timeout_s
        with self._seen:
            while True:
                for line in self.lines:
                    m = rx.search(line)
                    if m:
                        return m
                left = deadline - time.monotonic()
                if left <= 0 or (self.proc.poll() is not None and not self._reader.is_alive()):
                    raise AssertionError(f"no {pattern!r} in gcs serve's stderr:\n{self.stderr}")
                self._seen.wait(min(left, 0.2))

    def port(self) -> int:
        return int(self.wait_for(r"listening on 127\.0\.0\.1:(\d+)").group(1))

    def finish(self, timeout_s: float = 120.0) -> tuple[int, str]:
        """Exit code and stdout, once it has exited (killed after `timeout_s`)."""
        try:
            self.proc.wait(timeout=timeout_s)
        finally:
            if self.proc.poll() is None:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait()
        self._reader.join(timeout=10)
        self._stdout.join(timeout=10)
        return self.proc.returncode, "".join(self._out)

    @property
    def stderr(self) -> str:
        return "".join(self.lines)


def loaded(*args: str) -> tuple[Scenario, list[str]]:
    """A scenario and the command-line options that describe it (for the vehicles)."""
    opts = ["--scenario", "paper", *args]
    kw: dict[str, Any] = {"overrides": []}
    it = iter(args)
    for flag in it:
        value = next(it)
        if flag == "--steps":
            kw["steps"] = int(value)
        elif flag == "--uavs":
            kw["uavs"] = int(value)
        elif flag == "--set":
            kw["overrides"].append(value)
        else:  # pragma: no cover - a test asked for an option this helper does not know
            raise ValueError(flag)
    return load_scenario("paper", **kw), opts


class AtStep:
    """Run `action(flight)` (sync or async) after step `step` is recorded."""

    def __init__(self, step: int, action: Callable[[Flight], Any]) -> None:
        self.step = step
        self.action = action

    async def step_done(self, step: int, flight: Flight) -> None:
        if step == self.step:
            result = self.action(flight)
            if asyncio.iscoroutine(result):
                await result


def fly_in_process(
    procs: Processes,
    scenario: Scenario,
    scenario_args: list[str],
    planner: Planner,
    seed: int,
    *,
    observers: Sequence[Any] = (),
    started: dict[int, subprocess.Popen[bytes]] | None = None,
    **config: Any,
) -> ServeOutcome:
    """The ground station here, one `vehicles run` process per UAV."""
    started = {} if started is None else started

    async def on_listening(address: tuple[str, int]) -> None:
        for u in range(scenario.uavs.count):
            started[u] = procs.vehicle(u + 1, address[1], scenario_args)

    async def go() -> ServeOutcome:
        settings = {"listen": "udpin:127.0.0.1:0", "discovery_timeout_s": 60.0, **config}
        return await asyncio.wait_for(
            serve(
                scenario,
                planner,
                seed,
                ServeConfig(**settings),
                observers=observers,
                on_listening=on_listening,
            ),
            timeout=240,
        )

    return asyncio.run(go())


def summary(outcome: ServeOutcome) -> str:
    return json.dumps(outcome.result.summary(), sort_keys=True) + "\n"


# --- equivalence ----------------------------------------------------------------------


@pytest.mark.timeout(240)
def test_the_papers_mission_over_the_network_equals_the_simulator(tmp_path: Path) -> None:
    """The one full run: 250 steps, the ten vehicles in one process (`--per-process auto`
    for a small swarm), byte-identical JSON."""
    gcs = GcsProcess(["--spawn", "10", "--seed", "3", "--json"], tmp_path)
    code, out = gcs.finish(timeout_s=200)
    assert code == 0, gcs.stderr
    assert out == simulate_json("--seed", "3")
    run = tmp_path / "run"
    assert (run / "summary.json").read_text() == out
    assert len((run / "curves.csv").read_text().splitlines()) == 1 + 251
    assert json.loads((run / "serve.json").read_text())["dropouts"] == []
    log = (run / "vehicles.log").read_text()
    assert "10 vehicles (system ids 1..10) in 1 process," in log, log
    # one vehicle process in lockstep: it and the ground station share a CPU (the highest)
    allowed = os.sched_getaffinity(0)
    if len(allowed) > 1:
        cpu = max(allowed)
        assert f"vehicles spawn: on CPU {cpu}, with its vehicle processes" in log, log
        assert json.loads((run / "serve.json").read_text())["steps_cpus"] == [cpu]
        assert f"the steps run on CPU {cpu}" in gcs.stderr


@pytest.mark.timeout(180)
def test_the_lockstep_pair_is_left_to_the_scheduler_when_told(tmp_path: Path) -> None:
    args = ["--seed", "6", "--steps", "40"]
    gcs = GcsProcess(["--spawn", "10", "--lockstep-cpu", "off", *args, "--json"], tmp_path)
    code, out = gcs.finish()
    assert code == 0, gcs.stderr
    assert out == simulate_json(*args)
    run = tmp_path / "run"
    assert json.loads((run / "serve.json").read_text())["steps_cpus"] is None
    assert "--cpus" not in gcs.stderr and "the steps run on CPU" not in gcs.stderr
    assert "on CPU" not in (run / "vehicles.log").read_text()


@pytest.mark.timeout(180)
@pytest.mark.parametrize(
    "args",
    [
        # without CS_ACT the cloud server assigns from the start: many DO_REPOSITIONs
        ["--seed", "0", "--steps", "60", "--set", "cs.use_activation=false"],
        ["--seed", "11", "--steps", "60", "--set", "cs.use_activation=false"],
        ["--seed", "5", "--steps", "60", "--planner", "iapf"],
        ["--seed", "3", "--steps", "60", "--planner", "hapf-aco"],
        ["--seed", "2", "--steps", "40", "--uavs", "20", "--set", "cs.use_activation=false"],
        # ours: the belief on every vehicle, the matching's goals as DO_REPOSITION
        ["--seed", "7", "--steps", "120", "--planner", "horizon"],
        # squadrons of 7 sharing one planner, in networks of 6 (ports base..base+3)
        ["--seed", "3", "--uavs", "20", "--fail", "4@100", "--planner", "horizon"],
    ],
    ids=[
        "hl-apf-seed0",
        "hl-apf-seed11",
        "iapf-seed5",
        "hapf-aco-seed3",
        "uavs20-seed2",
        "horizon-seed7",
        "horizon-squadrons-networks-fail-seed3",
    ],
)
def test_served_runs_equal_the_simulator(args: list[str], tmp_path: Path) -> None:
    n = args[args.index("--uavs") + 1] if "--uavs" in args else "10"
    if "--fail" in args:
        swarm = ["--per-process", "7", "--network-size", "6"]
    else:
        # 10 processes either way (auto would fly a swarm this small in one)
        swarm = ["--per-process", "2" if n == "20" else "1"]
    gcs = GcsProcess(["--spawn", n, *swarm, *args, "--json"], tmp_path)
    code, out = gcs.finish()
    assert code == 0, gcs.stderr
    assert out == simulate_json(*args)
    if "cs.use_activation=false" in args or "horizon" in args:
        assert json.loads(out)["assignments"]
    if "--network-size" in swarm:  # 20 UAVs in 4 networks, each with its tlog, audited by gcs check
        assert json.loads(out)["failures"]
        tlogs = sorted(f.name for f in (tmp_path / "run").glob("*.tlog"))
        assert tlogs == [
            "mission-net1.tlog",
            "mission-net2.tlog",
            "mission-net3.tlog",
            "mission.tlog",
        ]
        check = subprocess.run(
            [*gcs_command(), "check", str(tmp_path / "run")],
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert check.returncode == 0, check.stdout + check.stderr
        assert "recomputed from the log equals the summary" in check.stdout


@pytest.mark.timeout(240)
def test_a_hundred_uavs_in_a_process_per_core_equal_the_simulator(tmp_path: Path) -> None:
    # --per-process auto (the default) past 32 vehicles: as few processes as cores
    args = ["--seed", "4", "--steps", "10", "--uavs", "100"]
    gcs = GcsProcess(["--spawn", "100", *args, "--json"], tmp_path)
    code, out = gcs.finish()
    assert code == 0, gcs.stderr
    assert out == simulate_json(*args)
    cores = os.cpu_count() or 1
    processes = min(100, -(-100 // -(-100 // cores)))
    log = (tmp_path / "run" / "vehicles.log").read_text()
    assert f"100 vehicles (system ids 1..100) in {processes} processes" in log, log


@pytest.mark.timeout(240)
def test_a_swarm_in_three_networks_equals_the_simulator_and_checks(tmp_path: Path) -> None:
    # 60 UAVs, 20 per MAVLink network: system ids 1..20 three times, on three ports
    args = ["--seed", "2", "--steps", "20", "--uavs", "60"]
    gcs = GcsProcess(
        ["--spawn", "60", "--per-process", "10", "--network-size", "20", *args, "--json"],
        tmp_path,
    )
    code, out = gcs.finish()
    assert code == 0, gcs.stderr
    assert out == simulate_json(*args)
    run = tmp_path / "run"
    assert {p.name for p in run.glob("*.tlog")} == {
        "mission.tlog",
        "mission-net1.tlog",
        "mission-net2.tlog",
    }
    keys = json.loads((run / "serve.json").read_text())["vehicles"]
    assert sorted(map(int, keys)) == [
        256 * network + sysid for network in range(3) for sysid in range(1, 21)
    ]
    check = subprocess.run(
        [*gcs_command(), "check", str(run)], capture_output=True, text=True, timeout=120
    )
    assert check.returncode == 0, check.stdout + check.stderr
    assert "recomputed from the log equals the summary" in check.stdout


@pytest.mark.timeout(180)
def test_vehicles_of_two_hosts_fly_one_mission(tmp_path: Path, procs: Processes) -> None:
    # two hosts on one machine: the second sends from 127.0.0.2 (vehicles run --bind)
    args = ["--seed", "8", "--steps", "40"]
    gcs = GcsProcess(["--listen", "udpin:127.0.0.1:0", *args, "--json"], tmp_path)
    port = int(gcs.wait_for(r"listening on 127\.0\.0\.1:(\d+)").group(1))
    steps = ["--steps", "40"]
    procs.vehicle(1, port, steps, count=5)
    procs.vehicle(6, port, steps, count=5, bind=["--bind", "127.0.0.2"])
    code, out = gcs.finish()
    assert code == 0, gcs.stderr
    assert out == simulate_json(*args)
    hosts = json.loads((tmp_path / "run" / "serve.json").read_text())["vehicles"]
    assert {k: a.split(":")[0] for k, a in hosts.items()} == {
        str(s): "127.0.0.1" if s <= 5 else "127.0.0.2" for s in range(1, 11)
    }


@pytest.mark.timeout(120)
def test_the_tlog_is_read_by_mavlogdump_and_by_our_codec(tmp_path: Path) -> None:
    tlog = tmp_path / "mission.tlog"
    gcs = GcsProcess(
        ["--spawn", "3", "--uavs", "3", "--steps", "15", "--tlog", str(tlog), "--json"], tmp_path
    )
    code, _ = gcs.finish()
    assert code == 0, gcs.stderr
    records = list(read_tlog(tlog))
    parser = codec.make_mavlink(0, 0, robust=True)
    kinds = [parser.parse_buffer(r.packet)[0].get_type() for r in records]
    assert kinds.count("HLAPF_SQUADRON_STATUS") >= 16  # one process: one status a step
    assert {"HEARTBEAT", "COMMAND_LONG", "COMMAND_ACK", "HLAPF_TICK"} <= set(kinds)
    dump = subprocess.run(
        [str(BIN / "mavlogdump.py"), str(tlog)],
        capture_output=True,
        text=True,
        timeout=60,
        env={**os.environ, "MAVLINK20": "1"},
        check=True,
    )
    lines = dump.stdout.splitlines()
    assert len(lines) == len(records)  # one message per record, nothing lost in framing
    assert any(": HEARTBEAT {" in line for line in lines)
    assert any(": COMMAND_ACK {" in line for line in lines)


# --- faults ---------------------------------------------------------------------------


@pytest.mark.timeout(240)
def test_killing_four_of_ten_at_step_100_is_the_papers_robustness_run(
    procs: Processes,
) -> None:
    """Sect. 3.5 by killing processes: equals `gcs simulate --fail 4@100` but for the hash.

    The vehicles that the seed's failure draw picks are killed (SIGKILL) after
    step 99 is recorded; lost after the link timeout, they are out from step
    100 at their cells of step 99, exactly as the simulator's failed UAVs.
    """
    seed = 7
    s, args = loaded()
    doomed = failure_schedule(load_scenario("paper", failures=[(4, 100)]), seed)[100]
    started: dict[int, subprocess.Popen[bytes]] = {}

    def kill(flight: Flight) -> None:
        for u in doomed:
            os.killpg(started[u].pid, signal.SIGKILL)
        for u in doomed:
            started[u].wait(timeout=10)

    out = fly_in_process(
        procs,
        s,
        args,
        Planner.HL_APF,
        seed,
        observers=[AtStep(99, kill)],
        started=started,
        link_timeout_s=3.0,
    )
    got = json.loads(summary(out))
    want = json.loads(simulate_json("--seed", str(seed), "--fail", "4@100"))
    got.pop("scenario_hash"), want.pop("scenario_hash")
    assert got == want
    assert got["failures"] == [{"uav": u, "step": 100} for u in doomed]
    assert [(d.uav, d.step, d.reason) for d in out.dropouts] == [
        (u, 100, DropReason.LOST) for u in doomed
    ]


@pytest.mark.timeout(120)
@pytest.mark.parametrize("rejoin", [True, False], ids=["rejoin", "no-rejoin"])
def test_a_stopped_vehicle_is_lost_and_readmitted_when_it_comes_back(
    procs: Processes, caplog: pytest.LogCaptureFixture, rejoin: bool
) -> None:
    """SIGSTOP after step 20, SIGCONT after step 30: lost from 21, in again from 31, and the
    run is the simulator's with that outage; with rejoins off it stays out."""
    s, args = loaded("--uavs", "4", "--steps", "60")
    started: dict[int, subprocess.Popen[bytes]] = {}

    def stop(flight: Flight) -> None:
        os.killpg(started[2].pid, signal.SIGSTOP)

    async def resume(flight: Flight) -> None:
        os.killpg(started[2].pid, signal.SIGCONT)
        await asyncio.sleep(2.5)  # it heartbeats at 1 Hz and resends its old report

    with caplog.at_level("WARNING", logger="gcs.server"):
        out = fly_in_process(
            procs,
            s,
            args,
            Planner.HL_APF,
            1,
            started=started,
            link_timeout_s=3.0,
            rejoin=rejoin,
            observers=[AtStep(20, stop), AtStep(30, resume)],
        )
    result = json.loads(summary(out))
    assert result["failures"] == [{"uav": 2, "step": 21}]
    assert started[2].poll() is None
    if not rejoin:
        assert result["curves"]["alive"][20:23] == [4, 3, 3] and result["curves"]["alive"][-1] == 3
        assert "system id 3 is back" in caplog.text and "rejoins are off" in caplog.text
        return
    assert result["rejoins"] == [{"uav": 2, "step": 31}]
    assert "system id 3 is back: re-admitted at the next step" in caplog.text
    want = simulate(
        load_scenario("paper", uavs=4, steps=60, outages=[(2, 21, 31)]), Planner.HL_APF, 1
    )
    expected = want.summary()
    assert result.pop("scenario_hash") != expected.pop("scenario_hash")
    assert result == json.loads(json.dumps(expected))


@pytest.mark.timeout(120)
def test_a_vehicle_killed_mid_mission_is_lost_and_the_rest_finish(tmp_path: Path) -> None:
    gcs = GcsProcess(
        [
            *("--spawn", "4", "--per-process", "1", "--uavs", "4", "--steps", "1000"),
            *("--link-timeout", "3", "--json"),
        ],
        tmp_path,
    )
    spawner = int(gcs.wait_for(r"started .* \(pid (\d+)\)").group(1))
    gcs.wait_for(r"4 vehicle\(s\) present")
    victim = _child_with_sysid(gcs, spawner, 2)
    gcs.wait_for(r"flying 1000 step\(s\) in lockstep with 4 vehicle\(s\)")
    time.sleep(0.3)  # past step 0 (its first report); 1000 steps take over 3 s
    os.kill(victim, signal.SIGKILL)
    code, out = gcs.finish(timeout_s=200)
    assert code == 0, gcs.stderr
    result = json.loads(out)
    (failure,) = result["failures"]
    assert failure["uav"] == 1 and 0 < failure["step"] < 1000
    assert result["curves"]["alive"][-1] == 3
    assert f"UAV 1 (system id 2) out of the mission from step {failure['step']}: lost" in gcs.stderr


def _child_with_sysid(gcs: GcsProcess, parent: int, sysid: int) -> int:
    """The pid of the vehicle process of `sysid` among `parent`'s children: the one holding
    the UDP port the ground station heard it from."""
    port = int(gcs.wait_for(rf"system id {sysid} heard at 127\.0\.0\.1:(\d+)").group(1))
    children = Path(f"/proc/{parent}/task/{parent}/children").read_text().split()
    return pid_with_udp_port(port, [int(p) for p in children])


@pytest.mark.timeout(120)
def test_a_late_vehicle_is_waited_for(tmp_path: Path, procs: Processes) -> None:
    _, args = loaded("--uavs", "4", "--steps", "30")
    gcs = GcsProcess(
        ["--listen", "udpin:127.0.0.1:0", "--seed", "4", *args[2:], "--json"], tmp_path
    )
    port = gcs.port()
    for sysid in (1, 2, 4):
        procs.vehicle(sysid, port, args)
    gcs.wait_for(r"system id 4 heard")
    time.sleep(2.0)
    procs.vehicle(3, port, args)
    code, out = gcs.finish()
    assert code == 0, gcs.stderr
    assert out == simulate_json("--seed", "4", *args[2:])


@pytest.mark.timeout(120)
def test_a_duplicate_system_id_is_refused_and_malformed_datagrams_ignored(
    tmp_path: Path, procs: Processes
) -> None:
    _, args = loaded("--uavs", "4", "--steps", "40")
    gcs = GcsProcess(
        [
            "--listen",
            "udpin:127.0.0.1:0",
            "--seed",
            "9",
            "--link-timeout",
            "2",
            *args[2:],
            "--json",
        ],
        tmp_path,
    )
    port = gcs.port()
    for sysid in (1, 2, 3):
        procs.vehicle(sysid, port, args)
    gcs.wait_for(r"system id 3 heard")
    twin = procs.vehicle(3, port, args)  # a second process with system id 3
    # neither claimant of 3 counts while both heartbeat: the operator is told who they are
    gcs.wait_for(r"refused system id 3 from 127\.0\.0\.1:\d+: that id is registered at")
    gcs.wait_for(r"system id 3 heartbeats from 127\.0\.0\.1:\d+ and from 127\.0\.0\.1:\d+")
    os.killpg(twin.pid, signal.SIGKILL)
    twin.wait(timeout=10)
    procs.vehicle(4, port, args)
    junk = [b"\xfd\x09\x00", bytes(range(200)), b"\xfe" * 30, b"hello"]
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        for _ in range(5):
            for data in junk:
                sock.sendto(data, ("127.0.0.1", port))
    code, out = gcs.finish()
    assert code == 0, gcs.stderr
    assert out == simulate_json("--seed", "9", *args[2:])
    assert re.search(r"refused from the network: 20 malformed datagrams, \d+ duplicate", gcs.stderr)
    refused = json.loads((tmp_path / "run" / "summary.json").read_text())["refused"]
    assert refused["malformed_datagrams"] == 20 and refused["duplicate_sysid_packets"] > 0


@pytest.mark.timeout(60)
def test_a_vehicle_with_another_scenario_leaves_and_the_rest_fly(
    tmp_path: Path, procs: Processes
) -> None:
    gcs = GcsProcess(
        ["--listen", "udpin:127.0.0.1:0", "--uavs", "2", "--steps", "10", "--json"], tmp_path
    )
    port = gcs.port()
    procs.vehicle(1, port, ["--uavs", "2", "--steps", "10"])
    procs.vehicle(2, port, ["--uavs", "2", "--steps", "10", "--set", "iapf.k_att=9"])
    code, out = gcs.finish(timeout_s=40)
    assert code == 0, gcs.stderr
    left = "UAV 1 (system id 2) out of the mission from step 0: refused (HLAPF: scenario mismatch"
    assert left in gcs.stderr
    assert json.loads(out)["failures"] == [{"uav": 1, "step": 0}]


@pytest.mark.timeout(60)
def test_missing_vehicles_are_named_when_discovery_times_out(
    tmp_path: Path, procs: Processes
) -> None:
    gcs = GcsProcess(
        [
            "--listen",
            "udpin:127.0.0.1:0",
            "--uavs",
            "3",
            "--steps",
            "10",
            "--discovery-timeout",
            "4",
        ],
        tmp_path,
    )
    procs.vehicle(2, gcs.port(), ["--uavs", "3", "--steps", "10"])
    code, _ = gcs.finish(timeout_s=40)
    assert code == 1
    assert "no HEARTBEAT within 4 s from system id(s) 1, 3" in gcs.stderr


@pytest.mark.timeout(60)
def test_sigterm_stops_the_mission_and_every_spawned_vehicle(tmp_path: Path) -> None:
    gcs = GcsProcess(["--spawn", "3", "--uavs", "3", "--steps", "100000"], tmp_path)
    spawner = int(gcs.wait_for(r"started .* \(pid (\d+)\)").group(1))
    gcs.wait_for(r"3 vehicle\(s\) present")
    time.sleep(0.5)
    gcs.proc.send_signal(signal.SIGTERM)
    code, _ = gcs.finish(timeout_s=30)
    assert code == 128 + signal.SIGTERM, gcs.stderr
    assert "gcs: stopped by SIGTERM" in gcs.stderr
    # the spawner's whole process group is gone within the stop's 2 s (under load the
    # parent-death signals may still be on their way when gcs serve has exited)
    deadline = time.monotonic() + 3.0
    while _group_alive(spawner):
        assert time.monotonic() < deadline, f"process group {spawner} still there"
        time.sleep(0.02)


def _group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    return True


@pytest.mark.timeout(120)
def test_stream_rate_0_leaves_the_vehicles_heartbeating_only(tmp_path: Path) -> None:
    """--stream-rate 0: after the take-off every vehicle is sent REQUEST_DATA_STREAM (all
    groups, stop); from then on only its HEARTBEATs and the mission's messages come, and the
    mission's result is the one it is without the option."""
    tlog = tmp_path / "mission.tlog"
    # long enough in wall time for 1 Hz heartbeats after the request (600 steps fly in
    # about 2 s now, and once in CI no heartbeat came in what was left of them)
    args = ["--spawn", "3", "--uavs", "3", "--steps", "2000", "--seed", "2", "--json"]
    gcs = GcsProcess([*args, "--tlog", str(tlog), "--stream-rate", "0"], tmp_path)
    code, out = gcs.finish()
    assert code == 0, gcs.stderr
    assert "asked 3 vehicle(s) for heartbeats only" in gcs.stderr
    assert out == simulate_json(*args[2:-1])
    parser = codec.make_mavlink(0, 0, robust=True)
    records = [(r.timestamp_us, parser.parse_buffer(r.packet)[0]) for r in read_tlog(tlog)]
    asked = [t for t, m in records if m.get_type() == "REQUEST_DATA_STREAM"]
    assert len(asked) == 3
    settled_us = max(asked) + 300_000  # requests delivered, telemetry in flight arrived
    after = {m.get_type() for t, m in records if t > settled_us and m.get_srcSystem() != 255}
    before = {m.get_type() for t, m in records if t < min(asked) and m.get_srcSystem() != 255}
    assert {"SYS_STATUS", "GLOBAL_POSITION_INT"} <= before  # they streamed until asked
    assert "HEARTBEAT" in after and "HLAPF_SQUADRON_STATUS" in after
    streamed = {"SYS_STATUS", "GPS_RAW_INT", "GLOBAL_POSITION_INT", "ATTITUDE", "VFR_HUD"}
    assert not after & streamed, after & streamed
