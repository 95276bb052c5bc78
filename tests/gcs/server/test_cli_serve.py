"""`gcs serve`'s command line: bad options are one line and exit code 2, before any socket."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from gcs.cli.common import scenario_from_args
from gcs.cli.main import build_parser, main
from gcs.cli.serve import config_from_args
from gcs.server import records
from gcs.server.config import Takeoff
from scenarios import load_scenario, scenario_hash


@pytest.mark.parametrize(
    "argv,message",
    [
        (["--listen", "udpout:127.0.0.1:14550"], "the ground station listens"),
        (["--listen", "tcp:1.2.3.4:5"], "--listen: bad connection string"),
        (["--expect", "11"], "--expect must be in 1..10"),
        (["--spawn", "0"], "--spawn must be in 1..10"),
        (["--uavs", "4", "--spawn", "5"], "--spawn must be in 1..4"),
        (["--link-timeout", "0"], "--link-timeout must be > 0"),
        (["--report-timeout", "inf"], "--report-timeout must be > 0 and finite, got inf"),
        (["--signing-key", "/nonexistent/key"], "--signing-key: /nonexistent/key:"),
        (["--per-process", "0", "--spawn", "2"], "--per-process must be 'auto' or a count >= 1"),
        (["--per-process", "many", "--spawn", "2"], "got 'many'"),
        (["--first-sysid", "255"], "--first-sysid must be in 1..254"),
        (["--first-sysid", "250", "--network-size", "6"], "--network-size must be in 1..5"),
        (["--network-size", "0"], "--network-size must be in 1..254 (system ids 1..254), got 0"),
        (["--fail", "four@100"], "--fail 'four@100': expected N@STEP"),
        (["--connect", "udpin:127.0.0.1:14550"], "it dials out, use udpout"),
        (["--connect", "udpout:127.0.0.1:1", "--spawn", "2"], "not with --listen or --spawn"),
        (["--connect", "bad"], "--connect: bad connection string"),
        (["--stream-rate", "51"], "--stream-rate must be in 0..50 Hz, got 51"),
        (["--stream-rate", "0", "--realtime"], "--stream-rate 0: not with --realtime"),
        (["--lockstep-cpu", "one"], "--lockstep-cpu: must be 'auto', 'off' or a CPU number"),
        (["--lockstep-cpu", "4096", "--spawn", "2"], "--lockstep-cpu: CPU 4096 not among those"),
    ],
)
def test_bad_options_exit_2_naming_the_flag(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    assert main(["serve", "--out", str(tmp_path / "run"), *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("gcs: error: ") and message in err
    assert not (tmp_path / "run").exists()  # nothing was started or written


def test_options_become_the_servers_config() -> None:
    args = build_parser().parse_args(
        ["serve", "--spawn", "4", "--uavs", "4", "--link-timeout", "2.5", "--first-sysid", "7"]
    )
    config = config_from_args(args, load_scenario("paper", uavs=4))
    assert config.listen == "udpin:127.0.0.1:0"  # spawning: a free loopback port
    assert config.expect == 4 and config.first_sysid == 7 and config.link_timeout_s == 2.5
    plain = build_parser().parse_args(["serve"])
    assert config_from_args(plain, load_scenario("paper")).listen == "udpin:0.0.0.0:14550"


@pytest.mark.parametrize(
    "argv,pinned",
    [
        (["--spawn", "10"], True),  # one vehicle process in lockstep
        (["--spawn", "10", "--per-process", "5"], False),  # two compute side by side
        (["--spawn", "10", "--realtime"], False),
        (["--spawn", "10", "--lockstep-cpu", "off"], False),
        ([], False),  # vehicles not ours
        (["--lockstep-cpu", "0"], None),  # as said
    ],
)
def test_the_lockstep_pair_shares_a_cpu_when_the_swarm_is_one_process(
    argv: list[str], pinned: bool | None, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr("os.sched_getaffinity", lambda pid: {0, 1, 2, 3})
    monkeypatch.setattr("os.cpu_count", lambda: 4)
    config = config_from_args(build_parser().parse_args(["serve", *argv]), load_scenario("paper"))
    assert config.lockstep_cpu == {True: 3, False: None, None: 0}[pinned]


def test_connect_dials_out_and_a_step_lasts_the_scenarios_dt_by_default() -> None:
    args = build_parser().parse_args(
        ["serve", "--connect", "udpout:10.0.0.2:14550", "--realtime", "--no-takeoff"]
    )
    scenario = load_scenario("paper", overrides=["dt_s=50", "uavs.speed_m_s=20"])  # SITL
    config = config_from_args(args, scenario)
    assert config.connection == "udpout:10.0.0.2:14550" and config.takeoff is Takeoff.NONE
    assert config.step_s == 50.0 and config.period_s == 50.0  # one cell flown per step


def test_the_vehicles_get_the_resolved_scenario_as_a_file(tmp_path: Path) -> None:
    yaml = tmp_path / "mine.yaml"
    yaml.write_text("extends: paper\n")
    argv = ["--scenario", str(yaml), "--uavs", "5", "--steps", "9", "--set", "iapf.k_att=8"]
    args = build_parser().parse_args(["serve", *argv, "--fail", "1@3", "--outage", "2@4:6"])
    flown = scenario_from_args(args)
    (tmp_path / "run").mkdir()
    path = records.write_scenario(tmp_path / "run", flown)
    assert path == tmp_path / "run" / records.SCENARIO_NAME
    vehicles = load_scenario(str(path))  # what `vehicles --scenario PATH` loads
    assert vehicles == flown and scenario_hash(vehicles) == scenario_hash(flown)
    assert vehicles.failures == flown.failures and len(vehicles.outages) == 1


def _in_a_process(script: str, *args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    """`script` run by a Python of its own (a fork needs a process without other threads)."""
    return subprocess.run(
        [sys.executable, "-c", script, *args], capture_output=True, text=True, timeout=120, cwd=cwd
    )


ERROR_AFTER_PREFORK = """
import json, os, sys
import gcs.cli.serve as serve
from gcs.cli.main import main

forked = []
def prefork(*args, **kwargs):
    child = real(*args, **kwargs)
    forked.append(child.pid)
    return child
real, serve.prefork = serve.prefork, prefork
code = main(["serve", "--spawn", "2", "--uavs", "2", "--scenario", sys.argv[1]])
try:
    os.waitpid(-1, os.WNOHANG)
    left = True
except ChildProcessError:
    left = False
print(json.dumps({"code": code, "forked": len(forked), "left": left}))
"""


def test_an_error_after_the_vehicles_were_preforked_leaves_no_process(tmp_path: Path) -> None:
    """`gcs serve --spawn` forks its `vehicles spawn` first thing (`protocol.forking.prefork`);
    a bad scenario found after is the usual one-line error, and the child is ended and
    collected."""
    out = _in_a_process(ERROR_AFTER_PREFORK, str(tmp_path / "missing.yaml"), cwd=tmp_path)
    assert json.loads(out.stdout) == {"code": 2, "forked": 1, "left": False}, out.stderr
    assert out.stderr.startswith("gcs: error: ") and "missing.yaml" in out.stderr
    assert "Traceback" not in out.stderr


COLLECTOR_IN_THE_STEPS = """
import gc, json, sys
import gcs.server.loop as loop
from gcs.cli.main import main

seen = {}
run = loop.StepLoop.run
async def steps(self):
    seen.update(enabled=gc.isenabled(), frozen=gc.get_freeze_count())
    await run(self)
loop.StepLoop.run = steps
argv = ["serve", "--spawn", "2", "--uavs", "2", "--steps", "3", "--json", "--out", sys.argv[1]]
code = main(argv)
print(json.dumps({"code": code, "enabled_before": gc.isenabled(), **seen}))
"""


def test_the_station_collects_garbage_in_the_steps_with_its_start_up_frozen(
    tmp_path: Path,
) -> None:
    """The collector is off for the station's start (`protocol.collector`) and on again, what
    the start made frozen, by the time the steps fly."""
    out = _in_a_process(COLLECTOR_IN_THE_STEPS, str(tmp_path / "run"), cwd=tmp_path)
    lines = out.stdout.strip().splitlines()
    assert lines, out.stderr
    got = json.loads(lines[-1])
    assert got["code"] == 0 and got["enabled"] and got["enabled_before"], out.stderr
    assert got["frozen"] > 10_000  # the station's modules, the codec, the scenario
