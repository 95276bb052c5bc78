"""`gcs serve --resume RUN_DIR`'s command line: a folder it cannot resume, or options that
disagree with its checkpoint, are one line and exit code 2, and nothing in the folder changes."""

from __future__ import annotations

from pathlib import Path

import pytest
from test_checkpoint import SEED, header, simulated_lines, written

from gcs.cli.main import build_parser, main
from gcs.cli.serve import resume_from_args
from gcs.server.checkpoint import CHECKPOINT_NAME, mark_done
from protocol.states import Planner
from scenarios import load_scenario
from scenarios.model import Scenario

SCENARIO = ["--scenario", "paper", "--uavs", "4", "--steps", "40"]
SET = ["--set", "cs.use_activation=false"]


@pytest.fixture(scope="module")
def scenario() -> Scenario:
    return load_scenario("paper", uavs=4, steps=40, overrides=["cs.use_activation=false"])


@pytest.fixture
def run_dir(tmp_path: Path, scenario: Scenario) -> Path:
    """A run folder whose ground station died at tick 6."""
    lines, _ = simulated_lines(scenario, 6)
    written(tmp_path, header(scenario, listen="udpin:127.0.0.1:14599"), lines)
    (tmp_path / "mission.tlog").write_bytes(b"")
    return tmp_path


def contents(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def refused(argv: list[str], capsys: pytest.CaptureFixture[str], folder: Path) -> str:
    before = contents(folder) if folder.is_dir() else {}
    assert main(["serve", *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("gcs: error: ") and err.count("\n") == 1, err
    assert (contents(folder) if folder.is_dir() else {}) == before  # nothing written, nothing lost
    return err


@pytest.mark.parametrize(
    "extra,message",
    [
        ([*SCENARIO, "--set", "cs.use_activation=true"], "is not the checkpoint's"),
        (["--uavs", "5"], "is not the checkpoint's"),
        (["--seed", "9"], f"--seed 9, but the mission was flown with {SEED}"),
        (["--planner", "iapf"], "--planner iapf, but the mission was flown with hl-apf"),
        (["--first-sysid", "3"], "--first-sysid 3, but the mission was flown with 1"),
        (["--no-rejoin"], "--no-rejoin, but the mission was flown with rejoins on"),
        (["--realtime"], "--resume: not with --realtime (checkpoints and resumes are lockstep"),
        (["--out", "elsewhere"], "--resume: not with --out (the records go to RUN_DIR)"),
        (["--tlog", "x.tlog"], "--resume: not with --tlog"),
        (["--spawn", "4"], "--resume: not with --spawn"),
        (["--expect", "3"], "--resume: not with --expect"),
        (["--no-takeoff"], "--resume: not with --no-takeoff (the aircraft are flying)"),
        (["--web", "127.0.0.1:0"], "--resume: not with --web"),
    ],
)
def test_options_that_disagree_with_the_checkpoint_are_refused(
    run_dir: Path, extra: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert message in refused(["--resume", str(run_dir), *extra], capsys, run_dir)


def test_a_folder_it_cannot_resume_is_named_with_why(
    tmp_path: Path, scenario: Scenario, capsys: pytest.CaptureFixture[str]
) -> None:
    assert "no such run folder" in refused(["--resume", str(tmp_path / "no")], capsys, tmp_path)
    (tmp_path / "summary.json").write_text("{}\n")
    assert "no checkpoint" in refused(["--resume", str(tmp_path)], capsys, tmp_path)
    path = tmp_path / CHECKPOINT_NAME
    path.write_text('{"format": "someone-elses", "version": 1}\n')
    assert "not a gcs serve checkpoint" in refused(["--resume", str(tmp_path)], capsys, tmp_path)
    lines, _ = simulated_lines(scenario, 6)
    written(tmp_path, header(scenario), lines)
    rows = path.read_text().splitlines(keepends=True)
    rows[3] = rows[3].replace('"tick":2', '"tick":"two"')
    path.write_text("".join(rows))
    assert f"{path}:4: corrupt" in refused(["--resume", str(tmp_path)], capsys, tmp_path)
    written(tmp_path, header(scenario, spawned=True), lines)
    assert "started by its ground station (--spawn)" in refused(
        ["--resume", str(tmp_path)], capsys, tmp_path
    )
    written(tmp_path, header(scenario, signing="0badc0de"), lines)
    assert "the mission was signed (key 0badc0de): give its --signing-key" in refused(
        ["--resume", str(tmp_path)], capsys, tmp_path
    )
    written(tmp_path, header(scenario), lines)
    mark_done(path)
    assert "the mission is complete" in refused(["--resume", str(tmp_path)], capsys, tmp_path)


def test_a_resume_takes_the_checkpoints_mission_and_port(run_dir: Path) -> None:
    args = build_parser().parse_args(["serve", "--resume", str(run_dir), *SCENARIO, *SET])
    cp = resume_from_args(args)
    assert cp.last.tick == 6 and cp.header.mission_id == 1234
    assert (args.seed, args.planner, args.first_sysid) == (SEED, Planner.HL_APF, 1)
    assert args.listen == "udpin:127.0.0.1:14599"  # the vehicles send to the old port
    given = build_parser().parse_args(
        ["serve", "--resume", str(run_dir), "--listen", "udpin:127.0.0.1:0", "--seed", str(SEED)]
    )
    resume_from_args(given)
    assert given.listen == "udpin:127.0.0.1:0"
