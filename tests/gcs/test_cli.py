"""`gcs simulate` from the command line: output, determinism, errors with exit 2."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest


def gcs(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "gcs", *args],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )


def test_simulate_json_is_deterministic_and_complete() -> None:
    a = gcs("simulate", "--planner", "iapf", "--seed", "1", "--steps", "60", "--json")
    b = gcs("simulate", "--planner", "iapf", "--seed", "1", "--steps", "60", "--json")
    assert a.returncode == 0, a.stderr
    assert a.stdout == b.stdout
    out = json.loads(a.stdout)
    for key in (
        "scenario",
        "planner",
        "seed",
        "uavs",
        "steps",
        "targets_found",
        "coverage",
        "threat_violations",
        "found_at_step",
        "curves",
    ):
        assert key in out
    assert out["seed"] == 1 and out["steps"] == 60 and len(out["curves"]["coverage"]) == 61
    assert "wall time" in a.stderr


def test_simulate_plot_and_summary(tmp_path: Path) -> None:
    png = tmp_path / "run.png"
    r = gcs("simulate", "--planner", "hl-apf", "--seed", "1", "--steps", "80", "--plot", str(png))
    assert r.returncode == 0, r.stderr
    assert "targets found" in r.stdout and "coverage" in r.stdout
    assert png.stat().st_size > 20_000 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--set", "targets[3].speed_m_s=-5"], "targets[3].speed_m_s: must be >= 0, got -5"),
        (["--set", "iapf.k_atx=1"], "iapf.k_atx: unknown key"),
        (["--scenario", "nope"], "no scenario named 'nope'"),
        (["--scenario", "missing.yaml"], "missing.yaml: no such scenario file"),
        (["--planner", "astar"], "invalid choice: 'astar'"),
        (["--uavs", "0"], "--uavs must be >= 1"),
        (["--seed", "x"], "invalid int value: 'x'"),
        (["--fail", "4at100"], "--fail '4at100': expected N@STEP"),
        (["--fail", "40@100"], "failures[0].count: must be in [0, 10], got 40"),
        (["--outage", "2@40"], "--outage '2@40': expected UAV@STEP:BACK"),
        (["--outage", "2@40:30"], "outages[0].back: must be in [41, 250]"),
    ],
)
def test_bad_input_exits_2_with_a_clear_message(args: list[str], message: str) -> None:
    r = gcs("simulate", *args)
    assert r.returncode == 2
    assert message in r.stderr
    assert "Traceback" not in r.stderr


def test_bad_yaml_file(tmp_path: Path) -> None:
    p = tmp_path / "bad.yaml"
    p.write_text("extends: paper\nuavs:\n  count: -3\n")
    r = gcs("simulate", "--scenario", str(p))
    assert r.returncode == 2 and "uavs.count: must be in [1, 5000], got -3" in r.stderr


HEAVY = ("matplotlib", "gcs.experiments", "gcs.server", "aiomqtt", "aiohttp", "pymavlink")
"""What a run of `gcs simulate` has no use for (plots, experiments, the MAVLink server, MQTT)."""


def loaded_after(*args: str) -> list[str]:
    """The HEAVY modules loaded by a run of `gcs ARGS` in a fresh interpreter."""
    code = (
        "import contextlib, io, sys\n"
        "from gcs.cli.main import main\n"
        "try:\n"
        "    with contextlib.redirect_stdout(io.StringIO()):\n"
        f"        code = main({list(args)!r})\n"
        "except SystemExit as stop:\n"
        "    code = stop.code\n"
        f"print([m for m in {HEAVY!r} if m in sys.modules], code, file=sys.stderr)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True
    )
    loaded, _, code_text = out.stderr.strip().splitlines()[-1].rpartition("] ")
    assert code_text == "0", out.stderr
    return [m.strip("' ") for m in loaded.strip("[").split(",") if m.strip()]


def test_simulate_imports_only_what_it_runs() -> None:
    """`gcs simulate` builds the parser of `simulate` alone and imports no other command."""
    assert loaded_after("simulate", "--steps", "3", "--json") == []


STATION = ("gcs.server.serve", "gcs.server.station", "gcs.server.loop", "aiomqtt", "pymavlink")
"""What `gcs serve --spawn` imports only once its vehicles are started (`gcs.cli.serve._fly`)."""


def test_serve_starts_its_vehicles_before_it_imports_the_station() -> None:
    """The command's module, its port (`gcs.server.ports`), the spawner and the records'
    scenario file come without the station: the vehicle processes start while it loads."""
    code = (
        "import sys, gcs.cli.serve, gcs.server.ports, gcs.server.spawn, gcs.server.records\n"
        f"print([m for m in {STATION!r} if m in sys.modules])"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True
    )
    assert out.stdout.strip() == "[]", out.stdout


def test_help_lists_every_command_without_importing_them() -> None:
    from gcs.cli.commands import COMMANDS

    out = gcs("--help")
    assert out.returncode == 0, out.stderr
    text = " ".join(out.stdout.split())
    for name, command in COMMANDS.items():
        assert f"{name} {command.help}" in text
    assert loaded_after("--help") == []
    bad = gcs("nonsense")
    assert bad.returncode == 2 and "invalid choice: 'nonsense'" in bad.stderr
