"""`gcs check` audits a real networked mission from its .tlog.

A mission is served to real vehicle processes over loopback UDP (HL-APF with
the cloud server active from the start, and a commanded failure), then every
figure recomputed from mission.tlog must equal summary.json; a tampered summary
is caught, naming the figure; a folder that cannot be checked says what is
missing with exit code 2.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = [pytest.mark.integration]

BIN = Path(sys.executable).parent


def gcs(*args: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    exe = [str(BIN / "gcs")] if (BIN / "gcs").exists() else [sys.executable, "-m", "gcs"]
    return subprocess.run([*exe, *args], capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def served(tmp_path_factory: pytest.TempPathFactory) -> Path:
    run = tmp_path_factory.mktemp("check") / "run"
    out = gcs(
        "serve", "--scenario", "paper", "--spawn", "6", "--uavs", "6", "--steps", "80",
        "--seed", "5", "--set", "cs.activation_remaining_targets=12", "--fail", "2@40",
        "--out", str(run), "--json",
    )  # fmt: skip
    assert out.returncode == 0, out.stderr[-2000:]
    summary = json.loads(out.stdout)
    assert summary["assignments"] and summary["failures"]  # the run exercises both
    return run


def test_every_figure_recomputed_from_the_log_equals_the_summary(served: Path) -> None:
    out = gcs("check", str(served))
    assert out.returncode == 0, out.stdout
    assert "every one of" in out.stdout and "DIFFERS" not in out.stdout
    report = json.loads(gcs("check", str(served), "--json").stdout)
    assert report["equal"] and report["differing"] == [] and report["figures"] >= 25
    assert report["shared_cells_from_positions"] == 0
    # a status from every live vehicle at every step: 6 to step 39, 4 from 40 to 80
    assert report["reports"] >= 6 * 40 + 4 * 41


def test_a_tampered_summary_is_caught(served: Path, tmp_path: Path) -> None:
    copy = tmp_path / "copy"
    shutil.copytree(served, copy)
    summary = json.loads((copy / "summary.json").read_text())
    summary["targets_found"] += 1
    summary["curves"]["coverage"][40] = 0.5
    (copy / "summary.json").write_text(json.dumps(summary))
    out = gcs("check", str(copy))
    assert out.returncode == 1
    differing = {line.split()[0] for line in out.stdout.splitlines() if "DIFFERS" in line}
    assert differing == {"targets_found", "curves.coverage"}
    assert "2 of" in out.stdout


def test_a_folder_that_cannot_be_checked_says_why(served: Path, tmp_path: Path) -> None:
    out = gcs("check", str(tmp_path / "nowhere"))
    assert out.returncode == 2 and "no such run folder" in out.stderr
    copy = tmp_path / "no-tlog"
    shutil.copytree(served, copy)
    (copy / "mission.tlog").unlink()
    out = gcs("check", str(copy))
    assert out.returncode == 2 and "mission.tlog: missing" in out.stderr
    assert "Traceback" not in out.stderr
