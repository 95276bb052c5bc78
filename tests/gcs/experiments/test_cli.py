"""`gcs experiment`: bad flags exit 2 naming the flag; Ctrl-C exits 130 and the rerun resumes."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from gcs.cli.main import main


def _gcs(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    try:
        rc = main(argv)
    except SystemExit as exc:  # argparse's own errors
        rc = int(exc.code or 0)
    out, err = capsys.readouterr()
    return rc, out, err


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--planners", "iapf,astar"], "--planners: unknown planner 'astar'"),
        (
            ["--planners", "iapf,,hl-apf"],
            "--planners 'iapf,,hl-apf': expected a comma-separated list",
        ),
        (["--uavs", "10,x"], "--uavs '10,x': expected UAV counts >= 1, got 'x'"),
        (["--uavs", "0"], "--uavs '0': expected UAV counts >= 1"),
        (["--runs", "0"], "--runs: must be >= 1, got 0"),
        (["--runs", "many"], "argument --runs: invalid int value: 'many'"),
        (["--seed", "-1"], "--seed: must be >= 0"),
        (["--set", "iapf.k_atx=1"], "iapf.k_atx: unknown key"),
        (["--sets", "set2:cs.use_activatio=false"], "--sets: set2: cs.use_activatio: unknown key"),
        (["--sets", "nocolon"], "--sets 'nocolon': expected NAME:PATH=VALUE"),
        (["--sets", "a:b=1", "a:c=2"], "--sets: a set name is used twice"),
        (["--fail", "4at100"], "--fail '4at100': expected N@STEP"),
        (["--fail", "40@10"], "failures[0].count: must be in [0, 10], got 40"),
        (["--failure-sets", "none,4@x"], "--failure-sets '4@x': expected none or N@STEP"),
        (["--fail", "4@10", "--failure-sets", "none"], "use --fail or --failure-sets, not both"),
        (["--workers", "0"], "--workers must be >= 1"),
        (["--workers", "2", "--dask", "tcp://127.0.0.1:8786"], "not allowed with argument"),
        (["--dask", "not an address"], "--dask 'not an address': expected a scheduler address"),
        (["--scenario", "nope"], "no scenario named 'nope'"),
    ],
)
def test_bad_flags_exit_2_with_the_flag_named(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], message: str
) -> None:
    rc, _, err = _gcs(["experiment", "--out", str(tmp_path / "o"), "--steps", "30", *args], capsys)
    assert rc == 2, err
    assert message in err
    assert "Traceback" not in err
    assert not (tmp_path / "o").exists(), "nothing runs (or is created) before validation"


def test_out_must_be_a_directory(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "file"
    f.write_text("x")
    rc, _, err = _gcs(["experiment", "--out", str(f), "--runs", "1", "--steps", "30"], capsys)
    assert rc == 2 and f"--out {f}" in err


def test_experiment_writes_outputs_and_prints_the_table(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = [
        "experiment", "--planners", "hl-apf", "--uavs", "10", "--runs", "2", "--steps", "30",
        "--sets", "set1:", "set2:cs.use_activation=false", "--failure-sets", "none,4@10",
        "--out", str(tmp_path), "--workers", "1",
    ]  # fmt: skip
    rc, out, err = _gcs(argv, capsys)
    assert rc == 0, err
    assert "| hl-apf-u10-set2-4@10 | hl-apf | 10 | set2 | 4@10 | 2 |" in out
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["complete"] and summary["runs_stored"] == 8
    assert summary["grid"]["seeds"] == [0, 1]
    first = summary["settings"][0]
    assert first["seeds"] == [0, 1] and len(first["scenario_hash"]) == 64
    assert set(first["targets_found"]) == {"n", "mean", "std", "ci95_low", "ci95_high"}
    assert summary["provenance"]["versions"]["numpy"]
    import numpy as np

    with np.load(tmp_path / "curves.npz") as npz:
        assert npz["hl-apf-u10-set2-4@10/alive"].shape == (2, 31)
        assert npz["hl-apf-u10-set2-4@10/alive"][:, -1].tolist() == [6, 6]
        assert json.loads(npz["settings"].item())["settings"][0]["key"] == "hl-apf-u10-set1-none"
    # a second invocation computes nothing
    rc, _, err = _gcs(argv, capsys)
    assert rc == 0 and "all 8 runs were already stored" in err


def _default_sigint() -> None:  # runs in the child, before exec
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.integration
def test_ctrl_c_keeps_finished_runs_and_the_rerun_resumes(tmp_path: Path) -> None:
    out = tmp_path / "res"
    cmd = [sys.executable, "-m", "gcs", "experiment", "--planners", "iapf", "--runs", "16",
           "--workers", "2", "--out", str(out)]  # fmt: skip
    # the child gets SIGINT's default disposition whatever ours is (a `&` job or nohup
    # ignores it, and an ignored SIGINT is inherited): the signal is sent to it directly
    proc = subprocess.Popen(
        cmd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_default_sigint,
    )
    runs = out / "runs.jsonl"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not (runs.exists() and runs.read_bytes().count(b"\n")):
        time.sleep(0.02)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    stored = runs.read_bytes().count(b"\n")
    assert 1 <= stored < 16
    assert f"interrupted: {stored} of 16 runs are stored" in err
    assert "re-run the same command to resume" in err
    assert "Traceback" not in err
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=False)
    assert again.returncode == 0, again.stderr
    assert f"{16 - stored} runs computed" in again.stderr
    assert runs.read_bytes().count(b"\n") == 16
