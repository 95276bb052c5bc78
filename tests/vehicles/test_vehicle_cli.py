"""`vehicles` command-line mistakes: one clear line on stderr, exit code 2, nothing started."""

from __future__ import annotations

import pytest

from vehicles.cli import main

GCS = ["--gcs", "udpout:127.0.0.1:14550"]


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["spawn", "-n", "10", "--first-sysid", "250", *GCS], "system ids 250..259 do not fit"),
        (["spawn", "-n", "1", "--first-sysid", "255", *GCS], "--first-sysid must be in 1..254"),
        (["spawn", "-n", "6", "--first-sysid", "250", "--uavs", "6", *GCS], "255 is the ground"),
        (["spawn", "-n", "11", *GCS], "not all UAVs of the scenario, which has 10"),
        (["spawn", "-n", "0", *GCS], "must be >= 1"),
        (["spawn", "-n", "2", "--gcs", "udp:127.0.0.1:14550"], "bad connection string"),
        (["spawn", "-n", "2", "--gcs", "udpout:127.0.0.1"], "--gcs"),
        (["spawn", "-n", "2", "--per-process", "0", *GCS], "--per-process must be >= 1"),
        (["spawn", "-n", "2", "--speedup", "0", *GCS], "--speedup must be a positive"),
        (["spawn", "-n", "2", "--set", "uavs.count=abc", *GCS], "uavs.count"),
        (["spawn", "-n", "2", "--scenario", "no-such-scenario", *GCS], "no-such-scenario"),
        (["spawn", "-n", "2", "--fail", "two@3", *GCS], "--fail 'two@3'"),
        (["spawn", "-n", "2", "--outage", "1@3", *GCS], "--outage '1@3'"),
        (["run", "--sysid", "0", *GCS], "system ids 0..0 do not fit"),
        (["run", "--sysid", "3", "--first-sysid", "4", *GCS], "not all UAVs"),
        (
            ["spawn", "-n", "3", "--uavs", "3", "--gcs", "udpin:127.0.0.1:65534"],
            "port 65536 of vehicle 3 exceeds 65535",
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
