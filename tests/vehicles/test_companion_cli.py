"""`vehicles attach` command-line mistakes: one line on stderr, exit code 2, no socket opened."""

from __future__ import annotations

import pytest

from vehicles.cli import main

AP = ["--autopilot", "udpin:127.0.0.1:14551"]


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--autopilot", "udp:127.0.0.1:14551"], "--autopilot: bad connection string"),
        ([*AP, "--gcs", "udpout:127.0.0.1"], "--gcs: bad connection string"),
        ([*AP, "--sysid", "255"], "--sysid must be in 1..254"),
        ([*AP, "--component", "0"], "--component must be in 1..255"),
        ([*AP, "--gcs-sysid", "256"], "--gcs-sysid must be in 1..255"),
        ([*AP, "--tolerance", "-1"], "--tolerance must be >= 0"),
        ([*AP, "--lookahead", "-2"], "--lookahead must be >= 0"),
        ([*AP, "--position-rate", "0"], "--position-rate must be in (0, 50]"),
        ([*AP, "--scenario", "no-such-scenario"], "no-such-scenario"),
        ([*AP, "--fail", "x@3"], "--fail 'x@3'"),
    ],
)
def test_bad_attach_command_lines_are_exit_2_with_one_line(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["attach", *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("vehicles: error: ") and message in err, err
    assert len(err.strip().splitlines()) == 1


def test_the_autopilot_only_flag_reaches_the_spawned_children() -> None:
    from protocol.connection import parse_connection
    from protocol.networks import SwarmLayout
    from vehicles.spawn import SpawnPlan

    plan = SpawnPlan(
        layout=SwarmLayout(uav_count=2),
        per_process=1,
        connection=parse_connection("udpout:127.0.0.1:14550"),
        scenario_args=("--scenario", "paper"),
        speedup=1.0,
        tlog_dir=None,
        log_level="info",
        autopilot_only=True,
    )
    assert all(plan.command(g)[-1] == "--autopilot-only" for g in plan.groups())
