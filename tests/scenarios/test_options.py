"""The scenario options are one definition: both command lines parse them alike."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest

from gcs.cli import common
from gcs.cli.main import build_parser as gcs_parser
from scenarios import scenario_hash
from scenarios.options import (
    UsageError,
    add_scenario_options,
    parse_failures,
    scenario_args,
    scenario_from_args,
)
from vehicles import cli as vehicles_cli

ARGV = ["--uavs", "4", "--steps", "9", "--set", "iapf.k_att=8", "--fail", "1@3"]


def test_gcs_and_vehicles_load_the_same_scenario_from_the_same_options() -> None:
    served = gcs_parser().parse_args(["simulate", *ARGV, "--outage", "0@2:5"])
    flown = vehicles_cli.build_parser().parse_args(
        ["run", "--sysid", "1", "--gcs", "udpout:127.0.0.1:9", *ARGV, "--outage", "0@2:5"]
    )
    ground = scenario_from_args(served)
    assert scenario_hash(ground) == scenario_hash(vehicles_cli.load_args_scenario(flown))
    assert common.UsageError is vehicles_cli.UsageError is UsageError


def test_scenario_args_rebuild_the_options_for_a_child(tmp_path: Path) -> None:
    yaml = tmp_path / "mine.yaml"
    yaml.write_text("extends: paper\n")
    p = argparse.ArgumentParser()
    add_scenario_options(p, seed=False)
    args = p.parse_args(["--scenario", str(yaml), *ARGV, "--outage", "0@2:5"])
    again = p.parse_args(scenario_args(args))
    assert vars(again) == {**vars(args), "scenario": str(yaml.resolve())}


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["--uavs", "0"], "--uavs must be >= 1, got 0"),
        (["--steps", "-2"], "--steps must be >= 1, got -2"),
        (["--seed", "-1"], "--seed must be in 0.."),
        (["--outage", "1@5"], "--outage"),
    ],
)
def test_bad_values_are_usage_errors_naming_the_flag(argv: list[str], expected: str) -> None:
    p = argparse.ArgumentParser()
    add_scenario_options(p)
    with pytest.raises(UsageError, match=expected):
        scenario_from_args(p.parse_args(argv))


def test_fail_is_n_at_step() -> None:
    assert parse_failures(["4@100", " 2 @ 7 "]) == [(4, 100), (2, 7)]
    with pytest.raises(UsageError, match=r"--fail '4': expected N@STEP"):
        parse_failures(["4"])
