"""`vehicles` command-line mistakes: one clear line on stderr, exit code 2, nothing started."""

from __future__ import annotations

import pytest

from vehicles.cli import main

GCS = ["--gcs", "udpout:127.0.0.1:14550"]


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (
            ["spawn", "-n", "10", "--first-sysid", "250", "--network-size", "10", *GCS],
            "--network-size: network size 10: must be in 1..5 (system ids 250..254)",
        ),
        (["spawn", "-n", "2", "--network-size", "0", *GCS], "network size 0: must be in 1..254"),
        (["spawn", "-n", "1", "--first-sysid", "255", *GCS], "--first-sysid: first system id 255"),
        (["spawn", "-n", "11", *GCS], "-n must be in 1..10 (the scenario's UAVs), got 11"),
        (["spawn", "-n", "0", *GCS], "-n must be in 1..10 (the scenario's UAVs), got 0"),
        (["run", "--sysid", "250", "--count", "6", "--uavs", "300", *GCS], "255 is the ground"),
        (["run", "--sysid", "1", "--first-uav", "9", "--count", "2", *GCS], "UAVs 9..10"),
        (["spawn", "-n", "2", "--gcs", "udp:127.0.0.1:14550"], "bad connection string"),
        (["spawn", "-n", "2", "--gcs", "udpout:127.0.0.1"], "--gcs"),
        (["spawn", "-n", "2", "--per-process", "0", *GCS], "--per-process must be 'auto' or"),
        (["spawn", "-n", "2", "--per-process", "2.5", *GCS], "got '2.5'"),
        (["spawn", "-n", "2", "--speedup", "0", *GCS], "--speedup must be a positive"),
        (["spawn", "-n", "2", "--set", "uavs.count=abc", *GCS], "uavs.count"),
        (["spawn", "-n", "2", "--scenario", "no-such-scenario", *GCS], "no-such-scenario"),
        (["spawn", "-n", "2", "--fail", "two@3", *GCS], "--fail 'two@3'"),
        (["spawn", "-n", "2", "--outage", "1@3", *GCS], "--outage '1@3'"),
        (["spawn", "-n", "2", "--cpus", "0-", *GCS], "--cpus: '0-' is not a CPU number or range"),
        (["spawn", "-n", "2", "--cpus", "4096", *GCS], "--cpus: CPU 4096 not among those"),
        (["run", "--sysid", "0", *GCS], "system ids 0..0 do not fit"),
        (["run", "--sysid", "3", "--first-sysid", "4", *GCS], "not all UAVs"),
        (
            [
                *("spawn", "-n", "3", "--per-process", "1", "--uavs", "3"),
                *("--gcs", "udpin:127.0.0.1:65534"),
            ],
            "port 65536 of process 3 exceeds 65535",
        ),
        (["run", "--sysid", "1", *GCS, "--bind", "192.0.2.1"], "--bind 192.0.2.1: not an address"),
        (
            ["spawn", "-n", "2", "--gcs", "udpin:127.0.0.1:14550", "--bind", "127.0.0.2"],
            "--bind 127.0.0.2: only for --gcs udpout",
        ),
    ],
)
def test_bad_command_lines_are_exit_2_with_one_line(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("vehicles: error: "), err
    assert message in err, err
    assert "Traceback" not in err


def test_no_sub_command_shows_help(capsys: pytest.CaptureFixture[str]) -> None:
    assert main([]) == 2
    assert "spawn" in capsys.readouterr().err


def test_spawn_puts_each_network_on_its_port_and_each_process_on_its_uavs() -> None:
    from protocol.connection import parse_connection
    from protocol.networks import SwarmLayout
    from vehicles.spawn import SpawnPlan

    plan = SpawnPlan(
        layout=SwarmLayout(uav_count=300, network_size=200),
        per_process=150,
        connection=parse_connection("udpout:127.0.0.1:14550"),
        scenario_args=("--scenario", "paper", "--uavs", "300"),
        speedup=1.0,
        tlog_dir=None,
        log_level="info",
        bind_host="127.0.0.2",
    )
    commands = [plan.command(g) for g in plan.groups()]
    assert all(c[c.index("--bind") + 1] == "127.0.0.2" for c in commands)

    def option(cmd: list[str], flag: str) -> str:
        return cmd[cmd.index(flag) + 1]

    assert [(option(c, "--sysid"), option(c, "--count")) for c in commands] == [
        ("1", "150"),
        ("151", "50"),
        ("1", "100"),
    ]
    assert [option(c, "--first-uav") for c in commands] == ["0", "0", "200"]
    assert [option(c, "--gcs") for c in commands] == [
        "udpout:127.0.0.1:14550",
        "udpout:127.0.0.1:14550",
        "udpout:127.0.0.1:14551",
    ]


@pytest.mark.parametrize(
    "uavs,network_size,per_process",
    [(10, None, 10), (10, None, 1), (10, 4, 3), (300, 200, 150), (1000, None, 254), (7, 3, 5)],
)
def test_the_ground_station_counts_the_processes_the_spawner_starts(
    uavs: int, network_size: int | None, per_process: int
) -> None:
    from protocol.networks import SwarmLayout, process_count
    from vehicles.spawn import process_groups

    layout = SwarmLayout(uav_count=uavs, network_size=network_size)
    assert process_count(layout, per_process) == len(process_groups(layout, per_process))
